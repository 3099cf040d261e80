"""Speed and memory of the inertia computation along a 1 h, 1 kHz UR5 trajectory.

    .venv/bin/python benchmarks/bench_inertia.py [--hours 1.0] [--rate 1000]

Prints samples per second for H alone, for H referred to all three frames, and for the
whole study (statistics), with the peak resident memory; and, for comparison, a Python loop
over pin.crba on a slice. The trajectory is generated in memory (smooth sinusoids).
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np
import pinocchio as pin

from inertia_study.analysis.statistics import study_inertia
from inertia_study.dynamics.inertia import iter_inertia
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


def timed(label: str, samples: int, func) -> None:
    start = time.perf_counter()
    func()
    elapsed = time.perf_counter() - start
    print(f"{label:<44} {samples / elapsed / 1e6:6.2f} M samples/s  ({elapsed:6.2f} s)  peak RSS {peak_rss_mb():7.0f} MB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--rate", type=float, default=1000.0)
    args = parser.parse_args()
    robot = load_robot("ur5")
    samples = int(args.hours * 3600 * args.rate)
    trajectory = sine_trajectory(robot.n, samples, args.rate)
    print(f"UR5, {samples} samples ({args.hours} h at {args.rate:g} Hz); trajectory arrays {3 * trajectory.q.nbytes / 1e6:.0f} MB")
    list(iter_inertia(robot, trajectory.q[:1000]))  # load the compiled kernel (cached on disk)
    print(f"{'start':<44} {'':>21}  {'':>10}  peak RSS {peak_rss_mb():7.0f} MB")

    def h_alone():
        for _ in iter_inertia(robot, trajectory.q):
            pass

    scales = {frame: robot.drives.scale(frame) for frame in ("paper", "motor")}

    def three_frames():
        buffers = None
        for _, H in iter_inertia(robot, trajectory.q):
            if buffers is None or len(buffers["paper"]) != len(H):
                buffers = {frame: np.empty_like(H) for frame in scales}
            for frame, scale in scales.items():
                np.multiply(H, scale, out=buffers[frame])

    timed("H alone (crba-batched)", samples, h_alone)
    timed("H in link, paper and motor frames", samples, three_frames)
    timed("whole study (statistics of every element)", samples, lambda: study_inertia(robot, trajectory))
    subset = min(samples, 200_000)
    model = robot.model
    data = model.createData()
    Q = pinocchio_configuration(model, trajectory.q[:subset])
    out = np.empty((subset, robot.n, robot.n))

    def pin_loop():
        for k in range(subset):
            out[k] = pin.crba(model, data, Q[k])

    timed(f"reference: Python loop over pin.crba ({subset})", subset, pin_loop)


if __name__ == "__main__":
    main()
