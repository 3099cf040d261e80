"""Speed and memory of the coupling study (two streaming passes) on a long RL15 trajectory, as ratios.

    .venv/bin/python benchmarks/bench_coupling.py [--hours 0.1] [--rate 1000]

Prints samples per second of the whole coupling study (metrics and flags, then the five
simplified models' torque errors and positive-definiteness checks, and the plot envelopes)
with the peak resident memory, beside the plain statistics study and a Python loop over
``pin.crba`` on the same samples, run in the same process: the target is a coupling study
at least as fast per sample as the statistics pass (ratio >= 1 to ``study_inertia``). The
trajectory is generated in memory (smooth sinusoids with exact derivatives).

A fourth line, ``H and joint torques``, is one pass computing H and the torques (RNEA) with
their statistics, work the coupling study contains on top of a second H pass: it bounds what
the study's own accumulators can still win.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from inertia_study.analysis.coupling.study import study_coupling
from inertia_study.analysis.statistics import study_inertia
from inertia_study.analysis.torques import study_torques
from inertia_study.io.readers.robots import load_robot
from inertia_study.trajectory.trajectory import Trajectory


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def sine_trajectory(robot, samples: int, rate: float) -> Trajectory:
    t = np.arange(samples) / rate
    w = 2 * np.pi * (0.05 + 0.03 * np.arange(robot.n))
    a = 0.8
    q = a * np.sin(w * t[:, None])
    return Trajectory(t=t, q=q, qd=a * w * np.cos(w * t[:, None]), qdd=-a * w**2 * np.sin(w * t[:, None]),
                      joint_names=robot.joint_names)


def timed(label: str, samples: int, func):
    start = time.perf_counter()
    result = func()
    elapsed = time.perf_counter() - start
    print(f"{label:<40} {samples / elapsed / 1e6:6.3f} M samples/s  ({elapsed:6.2f} s)  peak RSS {peak_rss_mb():7.0f} MB")
    return result, elapsed


def pin_loop(robot, q: np.ndarray) -> None:
    """``for qk in Q: out[k] = pin.crba(model, data, qk)`` over ``q`` (the reference)."""
    import pinocchio as pin

    from inertia_study.model.pinocchio_model import pinocchio_configuration

    model, data = robot.model, robot.model.createData()
    out = np.empty((1 << 16, robot.n, robot.n))
    for a in range(0, len(q), len(out)):
        for k, qk in enumerate(pinocchio_configuration(model, q[a:a + len(out)])):
            out[k] = pin.crba(model, data, qk)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=0.1)
    parser.add_argument("--rate", type=float, default=1000.0)
    args = parser.parse_args()
    robot = load_robot("rl15")
    samples = int(args.hours * 3600 * args.rate)
    trajectory = sine_trajectory(robot, samples, args.rate)
    print(f"RL15, {samples} samples ({args.hours} h at {args.rate:g} Hz); trajectory arrays {4 * trajectory.q.nbytes / 1e6:.0f} MB")
    study_coupling(robot, sine_trajectory(robot, 2000, args.rate))  # load the compiled kernel
    print(f"{'start':<40} {'':>22}  {'':>10}  peak RSS {peak_rss_mb():7.0f} MB")
    _, loop = timed("reference: Python loop over pin.crba", samples, lambda: pin_loop(robot, trajectory.q))
    _, stats = timed("statistics study (study_inertia)", samples, lambda: study_inertia(robot, trajectory))
    timed("H and joint torques (one pass)", samples, lambda: study_torques(robot, trajectory))
    study, coupling = timed("coupling study (2 passes, 5 models)", samples, lambda: study_coupling(robot, trajectory))
    print(f"coupling study: {loop / coupling:.2f}x the pin.crba loop, {stats / coupling:.2f}x the statistics study "
          f"(target >= 1); statistics study {loop / stats:.2f}x the loop")
    print(f"recommended: {study.model(study.recommended).label}")


if __name__ == "__main__":
    main()
