"""Wall time, peak memory and file sizes of a study with its recordings (MCAP and .rrd).

    .venv/bin/python benchmarks/bench_recordings.py [--hours 1.0] [--rate 1000] [--out DIR]
        [--variants study,mcap,rrd,both]

Runs what ``inertia-study analyze --mcap --rrd`` runs (output checks, run metadata, the study
with both writers as sinks, the statistics) on a UR5 trajectory generated in memory: smooth
sinusoids with their analytic velocities and accelerations. Each variant runs in a fresh
process so that its peak RSS is its own, once the files of the one before are deleted and
written back (``os.sync``): 6 GB still being flushed to disk would slow it down. Target (issue 4): ``both`` on 1 h at 1 kHz in at most
30 s and 1.5 GB.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

FREQUENCIES = np.array([0.05, 0.07, 0.11, 0.13, 0.17, 0.19])  # [Hz], one per axis
AMPLITUDE = 1.2  # [rad]


def ur5_trajectory(samples: int, rate: float):
    """``q = A sin(2 pi f t)`` per axis with exact ``qd``, ``qdd``."""
    from inertia_study.io.readers.robots import load_robot
    from inertia_study.trajectory.trajectory import Trajectory

    robot = load_robot("ur5")
    t = np.arange(samples) / rate
    w = 2 * np.pi * FREQUENCIES[: robot.n]
    q, qd, qdd = (np.empty((samples, robot.n)) for _ in range(3))
    for start in range(0, samples, 1 << 16):  # in blocks: no full-size temporaries
        block = slice(start, start + (1 << 16))
        phase = t[block, None] * w
        q[block] = AMPLITUDE * np.sin(phase)
        qd[block] = AMPLITUDE * w * np.cos(phase)
        qdd[block] = -(w**2) * q[block]
    return robot, Trajectory(t=t, q=q, qd=qd, qdd=qdd, joint_names=robot.joint_names, source="generated: UR5 sinusoids")


def run_variant(variant: str, hours: float, rate: float, out: Path) -> dict:
    """One variant in this process; returns its figures."""
    from inertia_study.analysis.statistics import study_inertia
    from inertia_study.cli.analyze import FRAME_MEANING
    from inertia_study.io.writers.recordings import (
        check_recordings,
        open_recordings,
        recording_attachments,
        run_metadata,
    )
    from inertia_study.trajectory.trajectory import Trajectory

    samples = int(hours * 3600 * rate)
    robot, trajectory = ur5_trajectory(samples, rate)
    mcap = out / "bench.mcap" if variant in ("mcap", "both") else None
    rrd = out / "bench.rrd" if variant in ("rrd", "both") else None
    warm = slice(0, 2000)
    study_inertia(robot, Trajectory(t=trajectory.t[warm], q=trajectory.q[warm], qd=trajectory.qd[warm], qdd=trajectory.qdd[warm],
                                    joint_names=robot.joint_names))  # loads the compiled kernel
    start = time.perf_counter()
    if variant == "study":
        stats = study_inertia(robot, trajectory)
    else:
        check_recordings(mcap=mcap, rrd=rrd, inputs=[robot.source], force=True)
        metadata = run_metadata(robot, trajectory, trajectory_path=None, frame="paper", method="crba-batched",
                                frame_meanings=FRAME_MEANING, command_line="benchmarks/bench_recordings.py")
        with open_recordings(robot, trajectory, mcap=mcap, rrd=rrd, frame="paper", metadata=metadata,
                             attachments=recording_attachments(robot, None)) as sinks:
            stats = study_inertia(robot, trajectory, sinks=sinks)
    stats.referred(robot.drives, "paper")
    wall = time.perf_counter() - start
    sizes = {p.name: p.stat().st_size for p in (mcap, rrd) if p is not None}
    return {"variant": variant, "samples": samples, "wall_s": wall,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "cpu_s": sum(resource.getrusage(resource.RUSAGE_SELF)[:2]), "sizes": sizes}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--out", type=Path, default=None, help="folder for the files (default: a temporary one)")
    parser.add_argument("--variants", default="study,mcap,rrd,both")
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_variant(args.one, args.hours, args.rate, args.out)))
        return
    with tempfile.TemporaryDirectory(dir=args.out) as folder:
        print(f"UR5, {int(args.hours * 3600 * args.rate)} samples ({args.hours:g} h at {args.rate:g} Hz), "
              f"{os.cpu_count()} CPUs; files in {folder}")
        for variant in args.variants.split(","):
            for path in Path(folder).iterdir():  # earlier variants' files would share the disk's write-back
                path.unlink()
            os.sync()
            command = [sys.executable, __file__, "--one", variant, "--hours", str(args.hours),
                       "--rate", str(args.rate), "--out", folder]
            result = json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout.splitlines()[-1])
            sizes = ", ".join(f"{name} {size / 1e6:.0f} MB" for name, size in result["sizes"].items())
            print(f"{variant:<6} wall {result['wall_s']:6.1f} s  cpu {result['cpu_s']:6.1f} s  "
                  f"peak RSS {result['peak_rss_mb']:6.0f} MB  {sizes}")


if __name__ == "__main__":
    main()
