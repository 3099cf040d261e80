"""Time reading a rosbag2 JointState MCAP recording into a trajectory.

The issue's target: a 1 h, 1 kHz, 6-joint recording (3.6 M messages) read at >= 200 k
messages/s with memory proportional to the trajectory arrays.

    python benchmarks/bench_read_mcap.py                  # 1 h at 1 kHz, file in /tmp
    python benchmarks/bench_read_mcap.py --seconds 360    # a shorter run

The file is written once (``--path``, default in /tmp; about 40 s for 1 h with mcap's
writer) and reused. The read runs in a fresh process so that its peak RSS is its own; it
reads the messages (header stamps with 0.1 ms jitter, log times 0.3 ms later, positions and
velocities of 6 joints, zstd chunks of 1 MiB as rosbag2 writes them) and builds the
trajectory: time base, order, gap check, velocity consistency check, qdd from qd.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
RATE = 1000.0  # [Hz]
BLOCK = 100_000


def motion(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smooth joint motion: positions and their exact velocities ``(T, 6)``."""
    w = 2 * np.pi * np.array([0.05, 0.07, 0.11, 0.13, 0.17, 0.19])
    return 1.2 * np.sin(w * t[:, None]), 1.2 * w * np.cos(w * t[:, None])


def write_file(path: Path, seconds: float) -> None:
    """A rosbag2-style JointState recording, written in blocks with mcap's writer."""
    from mcap.writer import CompressionType, Writer

    from inertia_study.io.codecs.jointstate_cdr import JOINT_STATE, JOINT_STATE_DEFINITION, encode

    rng = np.random.default_rng(0)
    total = int(seconds * RATE)
    start_ns = 1_767_225_600 * 10**9
    tmp = path.with_suffix(".part")
    with tmp.open("wb") as handle:
        writer = Writer(handle, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="bench_read_mcap")
        schema = writer.register_schema(JOINT_STATE, "ros2msg", JOINT_STATE_DEFINITION.encode())
        channel = writer.register_channel("/joint_states", "cdr", schema)
        for lo in range(0, total, BLOCK):
            k = np.arange(lo, min(total, lo + BLOCK))
            stamps = start_ns + k * 1_000_000 + rng.integers(-100_000, 100_000, len(k))
            q, qd = motion((stamps - start_ns) * 1e-9)
            payloads = encode(stamps, JOINTS, q, qd)
            for i, stamp in enumerate(stamps.tolist()):
                writer.add_message(channel, stamp + 300_000, payloads[i].tobytes(), stamp, sequence=lo + i)
        writer.finish()
    tmp.replace(path)


def read(path: Path) -> dict:
    """Read ``path`` into a trajectory; timings and peak memory."""
    from inertia_study.io.readers.jointstate_mcap import read_recording
    from inertia_study.trajectory.recorded import recording_trajectory

    begin = time.perf_counter()
    held = [read_recording(path)]
    decoded = time.perf_counter()
    messages = held[0].messages
    trajectory = recording_trajectory(held.pop(), JOINTS)  # passed on as load_trajectory does
    done = time.perf_counter()
    arrays = sum(a.nbytes for a in (trajectory.t, trajectory.q, trajectory.qd, trajectory.qdd))
    return {
        "messages": messages,
        "decode_s": decoded - begin,
        "total_s": done - begin,
        "messages_per_s": messages / (done - begin),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "trajectory_arrays_mb": arrays / 2**20,
        "derivatives": trajectory.derivatives,
        "notes": list(trajectory.notes),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3600.0, help="recording length [s] at 1 kHz")
    parser.add_argument("--path", type=Path, default=None, help="the MCAP file (written if missing)")
    parser.add_argument("--read-only", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    path = args.path or Path(f"/tmp/inertia-study-bench-jointstate-{int(args.seconds)}s.mcap")
    if args.read_only:
        print(json.dumps(read(path)))
        return
    if not path.exists():
        begin = time.perf_counter()
        write_file(path, args.seconds)
        print(f"wrote {path} ({path.stat().st_size / 2**20:.0f} MiB) in {time.perf_counter() - begin:.1f} s")
    out = subprocess.run([sys.executable, __file__, "--read-only", "--path", str(path)],
                         check=True, capture_output=True, text=True).stdout
    result = json.loads(out)
    print(f"file      {path} ({path.stat().st_size / 2**20:.0f} MiB)")
    print(f"messages  {result['messages']}")
    print(f"decode    {result['decode_s']:.2f} s (records, chunks, cdr payloads)")
    print(f"total     {result['total_s']:.2f} s -> {result['messages_per_s'] / 1e3:.0f} k messages/s (target >= 200 k)")
    print(f"peak RSS  {result['peak_rss_mb']:.0f} MB (trajectory arrays {result['trajectory_arrays_mb']:.0f} MB)")
    print(f"qd, qdd   {result['derivatives']}")
    for note in result["notes"]:
        print(f"note      {note}")


if __name__ == "__main__":
    main()
