"""Speed of the inertia computation along a UR5 trajectory, as ratios to a Python loop over pin.crba.

    .venv/bin/python benchmarks/bench_inertia.py [--hours 0.1] [--rate 1000] [--repeat 3] [--sweep]

Every figure is the time of a Python loop over ``pin.crba`` on the same samples, measured in
the same process, divided by the variant's time ("x the loop": higher is faster), so
machines compare by ratio; the samples/s are printed beside. The runs take turns,
``--repeat`` times, and the best of each is kept, so that load from other processes hits
all of them alike. Variants: H alone (``crba-batched``), H referred to all three frames, the
whole study (statistics of every element). ``--sweep`` adds the kernel's thread count (1 to
the CPUs) against the study chunk size (what docs/architecture.md's speed section
discusses). Peak RSS is that of the process (the trajectory arrays included). The
trajectory is generated in memory (smooth sinusoids).
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import numpy as np
import pinocchio as pin

from inertia_study.analysis.statistics import study_inertia
from inertia_study.dynamics.backends.threads import available_cpus, configure_threads
from inertia_study.dynamics.inertia import CHUNK_SIZE, iter_inertia
from inertia_study.io.readers.robots import load_robot
from inertia_study.model.pinocchio_model import pinocchio_configuration
from inertia_study.trajectory.trajectory import Trajectory


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def sine_trajectory(n: int, samples: int, rate: float) -> Trajectory:
    t = np.arange(samples) / rate
    freq = 0.05 + 0.03 * np.arange(n)
    q = np.sin(2 * np.pi * freq * t[:, None]) * 2.0
    zeros = np.zeros_like(q)
    return Trajectory(t=t, q=q, qd=zeros, qdd=zeros, joint_names=tuple(map(str, range(n))))


def best_times(runs: dict, repeat: int) -> dict[str, float]:
    """Best wall time of each run, the runs taking turns ``repeat`` times."""
    best = dict.fromkeys(runs, np.inf)
    for _ in range(repeat):
        for name, run in runs.items():
            start = time.perf_counter()
            run()
            best[name] = min(best[name], time.perf_counter() - start)
    return best


def pin_loop(robot, q: np.ndarray):
    """``for qk in Q: out[k] = pin.crba(model, data, qk)`` over ``q``, in blocks of 65536 (memory)."""
    model = robot.model
    data = model.createData()
    out = np.empty((1 << 16, robot.n, robot.n))
    blocks = [pinocchio_configuration(model, q[a:a + len(out)]) for a in range(0, len(q), len(out))]

    def run() -> None:
        for Q in blocks:
            for k, qk in enumerate(Q):
                out[k] = pin.crba(model, data, qk)

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=0.1)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--sweep", action="store_true", help="threads against chunk size")
    args = parser.parse_args()
    robot = load_robot("ur5")
    samples = int(args.hours * 3600 * args.rate)
    trajectory = sine_trajectory(robot.n, samples, args.rate)
    threads = configure_threads()
    import numba

    list(iter_inertia(robot, trajectory.q[:1000]))  # load the compiled kernel (cached on disk)
    study_inertia(robot, Trajectory(t=trajectory.t[:1000], q=trajectory.q[:1000], qd=trajectory.qd[:1000],
                                    qdd=trajectory.qdd[:1000], joint_names=trajectory.joint_names))
    print(f"UR5, {samples} samples ({args.hours:g} h at {args.rate:g} Hz); {available_cpus()} CPUs, "
          f"kernel threads {threads} (NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'unset')}, "
          f"layer {numba.threading_layer()}), load {os.getloadavg()[0]:.1f}, best of {args.repeat}")
    scales = {frame: robot.drives.scale(frame) for frame in ("paper", "motor")}

    def h_alone(chunk: int = CHUNK_SIZE):
        def run() -> None:
            for _ in iter_inertia(robot, trajectory.q, chunk_size=chunk):
                pass
        return run

    def three_frames() -> None:
        buffers = None
        for _, H in iter_inertia(robot, trajectory.q):
            if buffers is None or len(buffers["paper"]) != len(H):
                buffers = {frame: np.empty_like(H) for frame in scales}
            for frame, scale in scales.items():
                np.multiply(H, scale, out=buffers[frame])

    def study(chunk: int = CHUNK_SIZE):
        return lambda: study_inertia(robot, trajectory, chunk_size=chunk)

    runs = {"reference: Python loop over pin.crba": pin_loop(robot, trajectory.q),
            "H alone (crba-batched)": h_alone(), "H in link, paper and motor frames": three_frames,
            "whole study (statistics of every element)": study()}
    best = best_times(runs, args.repeat)
    loop = best["reference: Python loop over pin.crba"]
    for name, seconds in best.items():
        ratio = "(reference)" if seconds == loop else f"{loop / seconds:5.2f}x the loop"
        print(f"{name:<44} {samples / seconds / 1e6:6.2f} M samples/s ({seconds:6.2f} s)  {ratio}")
    print(f"peak RSS {peak_rss_mb():.0f} MB (trajectory arrays {4 * trajectory.q.nbytes / 1e6:.0f} MB)")
    if not args.sweep:
        return
    counts = sorted({1, 2, available_cpus() // 2, available_cpus()} - {0})
    for chunk in (2048, CHUNK_SIZE, 65536):
        line = []
        for count in counts:
            configure_threads(count)
            found = best_times({"H": h_alone(chunk), "study": study(chunk), "loop": pin_loop(robot, trajectory.q)},
                               args.repeat)
            line.append(f"{count} threads: H {found['loop'] / found['H']:5.2f}x, study {found['loop'] / found['study']:5.2f}x")
        print(f"chunk {chunk:6d}  " + "   ".join(line))
    configure_threads(threads)


if __name__ == "__main__":
    main()
