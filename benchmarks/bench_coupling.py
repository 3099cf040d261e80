"""Speed and memory of the coupling study (two streaming passes) on a long RL15 trajectory, as ratios.

    .venv/bin/python benchmarks/bench_coupling.py [--hours 0.1] [--rate 1000] [--repeat 5]

Prints samples per second of the whole coupling study (metrics and flags, then the five
simplified models' torque errors and positive-definiteness checks, and the plot envelopes)
with the peak resident memory, beside the plain statistics study and a Python loop over
``pin.crba`` on the same samples, run in the same process: the target is a coupling study
at least as fast per sample as the statistics pass (ratio >= 1 to ``study_inertia``). The
trajectory is generated in memory (smooth sinusoids with exact derivatives).

The coupling study runs as ``report`` and ``export`` run it: pass 1's H kept for pass 2 in
an unlinked temporary file (:mod:`inertia_study.io.spill`); a second line runs it with H
computed again in pass 2 (no room for the file, or a range task of ``batch``). Two more
lines: ``H and joint torques``, one pass computing H and the torques (RNEA) with their
statistics, work the coupling study contains; and the statistics study with the torques, what
``analyze`` computes by default (``study_inertia`` with a ``TorqueSink``), for a
like-for-like ratio. ``--repeat`` runs every line that many times, alternated, and reports
medians (wall and CPU seconds).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time

import numpy as np

from inertia_study.analysis.coupling.study import study_coupling
from inertia_study.analysis.statistics import study_inertia
from inertia_study.analysis.torques import TorqueSink, study_torques
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.spill import spill_inertia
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


def timed(func) -> tuple[object, float, float]:
    """``func()``, its wall and CPU seconds."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = func()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def spilled_coupling(robot, trajectory):
    """The coupling study as ``report`` runs it: H kept between the passes in a temporary file."""
    spill = spill_inertia(robot.n, trajectory.samples)
    try:
        return study_coupling(robot, trajectory, keep=spill)
    finally:
        if spill is not None:
            spill.close()


def statistics_with_torques(robot, trajectory):
    """What ``analyze`` computes by default: ``study_inertia`` with the torques as a sink."""
    sink = TorqueSink(robot, trajectory)
    study_inertia(robot, trajectory, sinks=[sink])
    return sink.result()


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
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    robot = load_robot("rl15")
    samples = int(args.hours * 3600 * args.rate)
    trajectory = sine_trajectory(robot, samples, args.rate)
    print(f"RL15, {samples} samples ({args.hours} h at {args.rate:g} Hz); trajectory arrays {4 * trajectory.q.nbytes / 1e6:.0f} MB")
    spilled_coupling(robot, sine_trajectory(robot, 2000, args.rate))  # load the compiled kernels
    study_coupling(robot, sine_trajectory(robot, 2000, args.rate))
    statistics_with_torques(robot, sine_trajectory(robot, 2000, args.rate))
    spill = spill_inertia(robot.n, samples)
    print("H kept between the passes: " + ("no folder with room, computed twice" if spill is None
                                            else f"temporary file in {spill.folder}"))
    if spill is not None:
        spill.close()
    print(f"{'start':<44} {'':>22}  peak RSS {peak_rss_mb():7.0f} MB; load average {os.getloadavg()[0]:.2f}")
    runs = {
        "reference: Python loop over pin.crba": lambda: pin_loop(robot, trajectory.q),
        "statistics study (study_inertia)": lambda: study_inertia(robot, trajectory),
        "statistics study with torques (analyze)": lambda: statistics_with_torques(robot, trajectory),
        "H and joint torques (one pass)": lambda: study_torques(robot, trajectory),
        "coupling study, H computed twice": lambda: study_coupling(robot, trajectory),
        "coupling study (2 passes, 5 models)": lambda: spilled_coupling(robot, trajectory),
    }
    walls: dict[str, list[float]] = {label: [] for label in runs}
    cpus: dict[str, list[float]] = {label: [] for label in runs}
    study = None
    for _ in range(args.repeat):  # alternated, so a change of load touches every line alike
        for label, func in runs.items():
            result, wall, cpu = timed(func)
            walls[label].append(wall)
            cpus[label].append(cpu)
            if label.startswith("coupling study (2"):
                study = result
    median = {label: statistics.median(values) for label, values in walls.items()}
    for label in runs:
        print(f"{label:<44} {samples / median[label] / 1e6:6.3f} M samples/s  ({median[label]:6.3f} s wall, "
              f"{statistics.median(cpus[label]):6.3f} s CPU)  peak RSS {peak_rss_mb():7.0f} MB")
    loop, stats = median["reference: Python loop over pin.crba"], median["statistics study (study_inertia)"]
    coupling = median["coupling study (2 passes, 5 models)"]
    print(f"coupling study: {loop / coupling:.2f}x the pin.crba loop, {stats / coupling:.2f}x the statistics study "
          f"(target >= 1); statistics study {loop / stats:.2f}x the loop")
    print(f"coupling study: {median['statistics study with torques (analyze)'] / coupling:.2f}x the statistics study "
          f"with torques (like for like); {median['coupling study, H computed twice'] / coupling:.2f}x "
          f"the speed with H computed twice")
    print(f"load average {os.getloadavg()[0]:.2f}; medians of {args.repeat} alternated runs")
    assert study is not None
    print(f"recommended: {study.model(study.recommended).label}")


if __name__ == "__main__":
    main()
