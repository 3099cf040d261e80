"""End to end with the recordings (MCAP and .rrd), as ratios to references run in the same process.

    .venv/bin/python benchmarks/bench_recordings.py [--hours 0.25] [--rate 1000] [--out DIR]
        [--variants study,display,lossless] [--repeat 1]

Runs what ``inertia-study analyze --mcap --rrd`` runs (output checks, run metadata, the study
with the joint torques and both writers as sinks, the torque series recorded too, the
statistics) on a UR5 trajectory generated in memory: smooth
sinusoids with their analytic velocities and accelerations. Each variant runs in a fresh
process so that its peak RSS is its own, and there, on the same samples, the two references:

* ``pin.crba loop``: a Python loop over ``pin.crba`` for every sample (the issue's 1.5x target
  is the variant's wall time over this one's), run before and after the variant, the faster
  of the two kept (the same loop varies by 1.5x between runs on this shared machine; the
  faster one gives the stricter ratio);
* ``np.save``: the arrays a full-rate float64 archive would hold (t, q, qd, qdd and the
  link-frame matrix's unique elements), saved chunk by chunk with ``np.save`` into one file in
  the same folder (the I/O reference).

Variants: ``study`` (statistics and torques, no files), ``display`` (both recordings, the default layout),
``lossless`` (both recordings, every series at every sample); a variant with ``-h`` after its
name (``study-h``, ``display-h``) leaves the torques out: H, its statistics and its series
only, what ``analyze`` ran before it computed torques. Before each, the files of the
one before are deleted and written back (``os.sync``). Sizes are also given per hour of
trajectory (they are proportional to its length), and the peak RSS beyond the trajectory's
own arrays (t, q, qd, qdd), which should not grow with its length. ``--repeat R`` runs the variants R times,
in turn, and ends with each variant's median ratio and range: on a shared machine one run's
ratio moves by 10-20 % (the disk's speed, what the other hyperthread runs).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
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


def pin_loop_seconds(robot, q: np.ndarray) -> float:
    """Wall time of ``for qk in Q: out[k] = pin.crba(model, data, qk)`` over every sample, in blocks."""
    import pinocchio as pin

    from inertia_study.model.pinocchio_model import pinocchio_configuration

    model = robot.model
    data = model.createData()
    out = np.empty((1 << 16, robot.n, robot.n))
    elapsed = 0.0
    for start in range(0, len(q), len(out)):
        Q = pinocchio_configuration(model, q[start:start + len(out)])
        begin = time.perf_counter()
        for k, qk in enumerate(Q):
            out[k] = pin.crba(model, data, qk)
        elapsed += time.perf_counter() - begin
    return elapsed


def np_save_seconds(robot, trajectory, folder: Path) -> tuple[float, int]:
    """Wall time and size of ``np.save`` of t, q, qd, qdd and the link frame's unique H, chunk by chunk, synced."""
    from inertia_study.analysis.elements import frame_elements
    from inertia_study.dynamics.inertia import iter_inertia

    rows, cols = frame_elements(robot.n, "link")
    path = folder / "reference.npy"
    elapsed = 0.0
    with open(path, "wb") as handle:
        for samples, H in iter_inertia(robot, trajectory.q):
            arrays = [trajectory.t[samples], trajectory.q[samples], trajectory.qd[samples], trajectory.qdd[samples],
                      H[:, rows, cols]]
            begin = time.perf_counter()
            for array in arrays:
                np.save(handle, np.ascontiguousarray(array))
            elapsed += time.perf_counter() - begin
        begin = time.perf_counter()
        handle.flush()
        os.fsync(handle.fileno())
        elapsed += time.perf_counter() - begin
    size = path.stat().st_size
    path.unlink()
    return elapsed, size


def run_variant(variant: str, hours: float, rate: float, out: Path) -> dict:
    """One variant in this process, then its references; returns the figures."""
    from inertia_study.analysis.statistics import study_inertia
    from inertia_study.analysis.summary import FRAME_MEANING
    from inertia_study.analysis.torques import TorqueSink
    from inertia_study.io.writers.recordings import (
        check_recordings,
        open_recordings,
        recording_attachments,
        run_metadata,
    )
    from inertia_study.trajectory.trajectory import Trajectory

    layout, _, only_h = variant.partition("-")
    with_torques = only_h != "h"
    samples = int(hours * 3600 * rate)
    robot, trajectory = ur5_trajectory(samples, rate)
    files = layout != "study"
    mcap, rrd = (out / "bench.mcap", out / "bench.rrd") if files else (None, None)
    warm = slice(0, 2000)
    short = Trajectory(t=trajectory.t[warm], q=trajectory.q[warm], qd=trajectory.qd[warm], qdd=trajectory.qdd[warm],
                       joint_names=robot.joint_names)
    # load the compiled kernels from numba's disk cache outside the timing (the study's, the torques' and the
    # envelopes'); the writers start inside it, as in analyze, so their start-up and memory count
    from inertia_study.io.writers.recording_series import RecordedSeries

    series = RecordedSeries(robot, short, torques=True)
    study_inertia(robot, short, sinks=[TorqueSink(robot, short, consumers=[series.add_torques]), series.points])
    first_loop = pin_loop_seconds(robot, trajectory.q)  # the reference before and after: the faster counts
    start = time.perf_counter()
    torques = TorqueSink(robot, trajectory) if with_torques else None
    extra = [torques] if torques is not None else []
    if not files:
        stats = study_inertia(robot, trajectory, sinks=extra)
    else:
        check_recordings(mcap=mcap, rrd=rrd, inputs=[robot.source], force=True)
        metadata = run_metadata(robot, trajectory, trajectory_path=None, frame="paper", method="crba-batched",
                                frame_meanings=FRAME_MEANING, command_line="benchmarks/bench_recordings.py",
                                loads=None if torques is None else torques.model)
        with open_recordings(robot, trajectory, mcap=mcap, rrd=rrd, frame="paper", metadata=metadata,
                             attachments=recording_attachments(robot, None), layout=layout,
                             time_origin_ns=1_767_225_600 * 10**9, torques=torques) as sinks:
            stats = study_inertia(robot, trajectory, sinks=[*extra, *sinks])
    if torques is not None:
        torques.result()
    stats.referred(robot.drives, "paper")
    wall = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    cpu = sum(resource.getrusage(resource.RUSAGE_SELF)[:2])
    sizes = {p.name: p.stat().st_size for p in (mcap, rrd) if p is not None}
    loop = min(pin_loop_seconds(robot, trajectory.q), first_loop)
    save, save_size = np_save_seconds(robot, trajectory, out)
    arrays = sum(a.nbytes for a in (trajectory.t, trajectory.q, trajectory.qd, trajectory.qdd)) / 2**20
    return {"variant": variant, "samples": samples, "wall_s": wall, "peak_rss_mb": peak, "cpu_s": cpu,
            "sizes": sizes, "pin_loop_s": loop, "np_save_s": save, "np_save_bytes": save_size, "arrays_mb": arrays}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=0.25)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--out", type=Path, default=None, help="folder for the files (default: a temporary one)")
    parser.add_argument("--variants", default="study,display,lossless")
    parser.add_argument("--repeat", type=int, default=1, help="runs of each variant, in turn (medians at the end)")
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_variant(args.one, args.hours, args.rate, args.out)))
        return
    if args.out is not None:
        Path(args.out).mkdir(parents=True, exist_ok=True)  # the files go into a fresh folder inside it
    with tempfile.TemporaryDirectory(dir=args.out) as folder:
        print(f"UR5, {int(args.hours * 3600 * args.rate)} samples ({args.hours:g} h at {args.rate:g} Hz), "
              f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}; files in {folder}")
        print(f"{'variant':<9} {'wall':>7} {'/ pin loop':>10} {'/ np.save':>9} {'cpu':>7} {'peak RSS':>9}  files (per hour)")
        variants = args.variants.split(",")
        ratios: dict[str, list[float]] = {variant: [] for variant in variants}
        for variant in variants * max(1, args.repeat):
            result = run_one(variant, args.hours, args.rate, folder)
            ratios[variant].append(result["wall_s"] / result["pin_loop_s"])
            print_result(variant, result, args.rate)
        if args.repeat > 1:
            print(f"medians of {args.repeat} runs each (wall / pin.crba loop of the same run):")
            for variant, found in ratios.items():
                print(f"  {variant:<9} {statistics.median(found):.2f}x (range {min(found):.2f}-{max(found):.2f}x)")


def run_one(variant: str, hours: float, rate: float, folder: str) -> dict:
    """One variant in a fresh process, after the files of the one before are deleted and written back."""
    for path in Path(folder).iterdir():  # earlier variants' files would share the disk's write-back
        path.unlink()
    os.sync()
    command = [sys.executable, __file__, "--one", variant, "--hours", str(hours), "--rate", str(rate), "--out", folder]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode:
        sys.exit(done.stderr)
    return json.loads(done.stdout.splitlines()[-1])


def print_result(variant: str, result: dict, rate: float) -> None:
    """The variant's line and its references'."""
    per_hour = 3600 * rate / result["samples"]
    total = sum(result["sizes"].values())
    sizes = ", ".join(f"{name} {size / 1e6:.0f} MB ({size * per_hour / 1e9:.2f} GB/h)"
                      for name, size in result["sizes"].items())
    if total:
        sizes += f"; together {total * per_hour / 1e9:.2f} GB/h (np.save {result['np_save_bytes'] * per_hour / 1e9:.2f} GB/h)"
    print(f"{variant:<9} {result['wall_s']:6.1f}s {result['wall_s'] / result['pin_loop_s']:9.2f}x "
          f"{result['wall_s'] / result['np_save_s']:8.2f}x {result['cpu_s']:6.1f}s {result['peak_rss_mb']:7.0f}MB  {sizes}",
          flush=True)
    print(f"{'':<9} references: pin.crba loop {result['pin_loop_s']:.1f} s "
          f"({result['samples'] / result['pin_loop_s'] / 1e6:.2f} M samples/s), np.save {result['np_save_s']:.1f} s; "
          f"peak RSS beyond the trajectory's arrays ({result['arrays_mb']:.0f} MB): "
          f"{result['peak_rss_mb'] - result['arrays_mb']:.0f} MB", flush=True)


if __name__ == "__main__":
    main()
