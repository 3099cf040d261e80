#!/usr/bin/env python3
"""Time per sample of every inertia-matrix backend, against a Python loop over pin.crba.

    python benchmarks/bench_methods.py [--robot ur5] [--samples 200000] [--repeat 5]

Configurations are random within the joint limits; every backend computes the whole
trajectory in the study's chunks (16384 samples) after a warm-up call (compilation, cache).
The backends take turns, repetition after repetition, and the best of ``--repeat`` runs is
reported, so that load from other processes on a shared machine hits all of them alike
(``NUMBA_NUM_THREADS=1`` gives figures less sensitive to it). The reference loop is what the
issue names: ``for qk in Q: out[k] = pin.crba(model, data, qk)``.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
import pinocchio as pin
from bench_inertia import best_times  # the same turn-taking timer (benchmarks/ is on the path when run)

from inertia_study.dynamics.backends import BACKENDS, DEFAULT_METHOD, make_backend
from inertia_study.dynamics.inertia import CHUNK_SIZE
from inertia_study.dynamics.methods import random_configurations
from inertia_study.errors import InertiaStudyError
from inertia_study.io.readers.robots import load_robot
from inertia_study.model.pinocchio_model import pinocchio_configuration


def crba_loop(model, Q: np.ndarray, out: np.ndarray) -> None:
    data = model.createData()
    for k, qk in enumerate(Q):
        out[k] = pin.crba(model, data, qk)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="ur5")
    parser.add_argument("--samples", type=int, default=200_000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    robot = load_robot(args.robot)
    q = random_configurations(robot, args.samples, seed=0)
    n = robot.n
    print(f"robot {robot.name} ({n} axes), {args.samples} samples, best of {args.repeat}; "
          f"{os.cpu_count()} CPUs, NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'default')}")
    model = robot.model.copy()
    model.armature[:] = 0.0
    Q = pinocchio_configuration(model, q)
    big = np.empty((args.samples, n, n))
    crba_loop(model, Q[:2000], big[:2000])
    reference = big[:2000].copy()
    buffer = np.empty((CHUNK_SIZE, n, n))
    runs, errors = {"python loop over pin.crba": lambda: crba_loop(model, Q, big)}, {}
    for method in BACKENDS:
        try:
            backend = make_backend(robot.model, method)
        except InertiaStudyError as err:
            print(f"{method:28s} unsupported: {err}")
            continue
        check = np.empty((2000, n, n))
        backend.compute(q[:2000], check)  # also the warm-up
        errors[method] = np.abs(check - reference).max() / np.abs(reference).max()

        def run(backend=backend):
            for lo in range(0, len(q), CHUNK_SIZE):
                hi = min(lo + CHUNK_SIZE, len(q))
                backend.compute(q[lo:hi], buffer[: hi - lo])

        runs[method] = run
    seconds = {name: t / args.samples for name, t in best_times(runs, args.repeat).items()}
    loop = seconds.pop("python loop over pin.crba")
    print(f"{'python loop over pin.crba':28s} {loop * 1e9:8.0f} ns/sample  (reference)")
    results = {}
    for method, t in seconds.items():
        results[method] = (t, errors[method])
        print(f"{method:28s} {t * 1e9:8.0f} ns/sample  {loop / t:5.2f}x the loop  "
              f"max |H - H_crba| / max |H| = {errors[method]:.1e}")
    correct = {m: s for m, (s, e) in results.items() if e < 1e-12}
    fastest = min(correct, key=correct.get)
    print(f"fastest correct: {fastest} ({correct[fastest] * 1e9:.0f} ns/sample); "
          f"default {DEFAULT_METHOD}: {correct[DEFAULT_METHOD] * 1e9:.0f} ns/sample")


if __name__ == "__main__":
    main()
