"""Time reading rosbag2 JointState MCAP recordings into a trajectory: one topic alone, and interleaved.

Issue 13.4's target: at least 1 M JointState messages/s on real bags, where the JointState
topic is interleaved with other topics (cameras, other arms, tf), and memory proportional to
the trajectory arrays. Two recordings of the same JointState messages (6 joints, 1 kHz,
header stamps with 0.1 ms jitter, log times 0.3 ms later, positions and velocities; zstd
chunks of 1 MiB with CRCs, as rosbag2 writes them):

* ``single``: /joint_states alone;
* ``multi``: the same /joint_states interleaved in time with /tf (1 kHz, three message
  sizes in random order), /left_arm/joint_states (another arm: 7 joints at 500 Hz) and
  /camera/image_raw/compressed (30 Hz, 6 kB): every second record has another size.

    python benchmarks/bench_read_mcap.py                  # 1 h at 1 kHz (files in /tmp)
    python benchmarks/bench_read_mcap.py --seconds 360    # a shorter run

The files are written once with mcap's own writer (``--path``, default in /tmp; about a
minute per 10 min of the multi-topic bag) and reused. Each read runs in a fresh process so
that its peak RSS is its own; it reads /joint_states and builds the trajectory (time base,
order, gap check, velocity consistency check, qdd from qd). The lines printed give messages/s
(wall clock, and CPU seconds of all threads: on a shared machine the wall clock also counts
other jobs), and the ratio of each read to references measured in the same process on the same
data: the single-topic read, and ``np.load`` of the trajectory's own arrays from a ``.npy`` file.
After each timed read the trajectory is built again from the same arrays, by the compiled
loops and by the plain numpy route, timed and compared bit for bit; and the file is decoded
again by the numpy route alone (no compiled JointState pass), timed and compared bit for bit.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
LEFT_ARM = tuple(f"left_joint_{k}" for k in range(1, 8))
RATE = 1000.0  # [Hz]
BLOCK = 100_000
START_NS = 1_767_225_600 * 10**9
TF_SIZES = (96, 160, 224)  # [bytes] /tf payloads, in random order
CAMERA_SIZE = 6000  # [bytes]
CAMERA_EVERY = 33  # JointState messages per camera frame (30 Hz)


def motion(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smooth joint motion: positions and their exact velocities ``(T, 6)``."""
    w = 2 * np.pi * np.array([0.05, 0.07, 0.11, 0.13, 0.17, 0.19])
    return 1.2 * np.sin(w * t[:, None]), 1.2 * w * np.cos(w * t[:, None])


def write_file(path: Path, seconds: float, *, multi: bool) -> None:
    """A rosbag2-style recording, written in blocks with mcap's writer (chunk CRCs on, its default)."""
    from mcap.writer import CompressionType, Writer

    from inertia_study.io.codecs.jointstate_cdr import JOINT_STATE, JOINT_STATE_DEFINITION, encode

    rng = np.random.default_rng(0)  # the same JointState stream in both files
    other = np.random.default_rng(1)
    total = int(seconds * RATE)
    tmp = path.with_suffix(".part")
    with tmp.open("wb") as handle:
        writer = Writer(handle, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="bench_read_mcap")
        schema = writer.register_schema(JOINT_STATE, "ros2msg", JOINT_STATE_DEFINITION.encode())
        channel = writer.register_channel("/joint_states", "cdr", schema)
        if multi:
            tf = writer.register_channel("/tf", "cdr", writer.register_schema("tf2_msgs/msg/TFMessage", "ros2msg", b""))
            left = writer.register_channel("/left_arm/joint_states", "cdr", schema)
            camera = writer.register_channel("/camera/image_raw/compressed", "cdr",
                                             writer.register_schema("sensor_msgs/msg/CompressedImage", "ros2msg", b""))
            tf_payloads = [other.bytes(size) for size in TF_SIZES]
        for lo in range(0, total, BLOCK):
            k = np.arange(lo, min(total, lo + BLOCK))
            stamps = START_NS + k * 1_000_000 + rng.integers(-100_000, 100_000, len(k))
            q, qd = motion((stamps - START_NS) * 1e-9)
            payloads = encode(stamps, JOINTS, q, qd)
            if multi:
                left_payloads = encode(stamps, LEFT_ARM, np.hstack([q, q[:, :1]]), np.hstack([qd, qd[:, :1]]))
                tf_choice = other.integers(0, len(TF_SIZES), len(k))
            for i, stamp in enumerate(stamps.tolist()):
                writer.add_message(channel, stamp + 300_000, payloads[i].tobytes(), stamp, sequence=lo + i)
                if not multi:
                    continue
                writer.add_message(tf, stamp + 310_000, tf_payloads[tf_choice[i]], stamp)
                if (lo + i) % 2 == 0:
                    writer.add_message(left, stamp + 320_000, left_payloads[i].tobytes(), stamp)
                if (lo + i) % CAMERA_EVERY == 0:
                    writer.add_message(camera, stamp + 330_000, other.bytes(CAMERA_SIZE), stamp)
        writer.finish()
    tmp.replace(path)


def read(path: Path) -> dict:
    """Read /joint_states of ``path`` into a trajectory; timings, peak memory, the np.load reference."""
    from inertia_study.io.readers.jointstate_mcap import read_recording
    from inertia_study.trajectory.recorded import recording_trajectory

    begin, cpu = time.perf_counter(), time.process_time()
    held = [read_recording(path, "/joint_states")]
    decoded, decoded_cpu = time.perf_counter(), time.process_time()
    messages = held[0].messages
    trajectory = recording_trajectory(held.pop(), JOINTS)  # passed on as load_trajectory does
    done, done_cpu = time.perf_counter(), time.process_time()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    arrays = (trajectory.t, trajectory.q, trajectory.qd, trajectory.qdd)
    with tempfile.TemporaryDirectory() as folder:
        files = [Path(folder) / f"{k}.npy" for k in range(len(arrays))]
        for name, array in zip(files, arrays):
            np.save(name, array)
        loading = time.perf_counter()
        back = [np.load(name) for name in files]
        loaded = time.perf_counter()
    assert all(np.array_equal(a, b) for a, b in zip(arrays, back))
    del back
    building = build_reference(trajectory)
    decoding = decode_reference(path, trajectory)
    return {
        "messages": messages,
        "decode_s": decoded - begin,
        "decode_cpu_s": decoded_cpu - cpu,
        "total_s": done - begin,
        "total_cpu_s": done_cpu - cpu,
        "messages_per_s": messages / (done - begin),
        "decode_messages_per_s": messages / (decoded - begin),
        "np_load_s": loaded - loading,
        "peak_rss_mb": peak,
        "trajectory_arrays_mb": sum(a.nbytes for a in arrays) / 2**20,
        "digest": float(np.sum(trajectory.q[::997]) + np.sum(trajectory.qd[::991]) + np.sum(trajectory.t[::983])),
        "derivatives": trajectory.derivatives,
        "notes": list(trajectory.notes),
        **building,
        **decoding,
    }


def decode_reference(path: Path, trajectory) -> dict:
    """Decode the file again by the numpy route (no compiled decoding pass), timed, and compare it bit for bit.

    After the timed read, in the same process (numba started, the file in the page cache):
    the payloads decoded by numpy gathers as before the compiled pass, the records still
    found as the timed read found them. Positions and velocities are compared with the
    trajectory's (the recording's own arrays when its joints are the model's in order).
    """
    from inertia_study.io.readers.jointstate_mcap import read_recording

    begin = time.perf_counter()
    recording = read_recording(path, "/joint_states", compiled=False)
    seconds = time.perf_counter() - begin
    series = recording.series
    same = (len(series) == 1 and series[0].position.tobytes() == trajectory.q.tobytes()
            and series[0].velocity is not None and series[0].velocity.tobytes() == trajectory.qd.tobytes())
    return {"decode_numpy_s": seconds, "decode_same": same}


def build_reference(trajectory) -> dict:
    """Build the same trajectory again from its messages' arrays: compiled loops, then the numpy route.

    After the timed read (its peak RSS is already taken): the building alone, warm (numba
    started), against the plain numpy route of the same steps (``COMPILED_FROM`` raised past
    the length), and
    whether both give the same arrays bit for bit.
    """
    from inertia_study.trajectory import trajectory as module
    from inertia_study.trajectory.recorded import JointStateSeries, Recording, recording_trajectory

    stamps = trajectory.start_time_ns + np.rint(trajectory.t * 1e9).astype(np.int64)
    if not np.array_equal((stamps - stamps[0]) * 1e-9, trajectory.t):
        return {}

    def build(threshold: int):
        saved = module.COMPILED_FROM, module.IMPORT_NUMBA_FROM
        module.COMPILED_FROM, module.IMPORT_NUMBA_FROM = threshold, 0  # the compiled loops from threshold samples
        try:
            series = JointStateSeries(names=JOINTS, header_ns=stamps, log_ns=stamps, position=trajectory.q.copy(),
                                      velocity=trajectory.qd.copy())
            begin = time.perf_counter()
            built = recording_trajectory(Recording("/joint_states", (series,), "reference"), JOINTS)
            return built, time.perf_counter() - begin
        finally:
            module.COMPILED_FROM, module.IMPORT_NUMBA_FROM = saved

    build(module.COMPILED_FROM)  # numba's start-up and the loops' cached code, once
    compiled, compiled_s = build(module.COMPILED_FROM)
    plain, plain_s = build(len(stamps) + 1)
    same = all(np.array_equal(getattr(compiled, k), getattr(plain, k)) for k in ("t", "q", "qd", "qdd"))
    return {"build_s": compiled_s, "build_numpy_s": plain_s, "build_same": same}


def measure(path: Path) -> dict:
    """:func:`read` in a fresh process (its own peak RSS)."""
    out = subprocess.run([sys.executable, __file__, "--read-only", "--path", str(path)],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3600.0, help="recording length [s] at 1 kHz")
    parser.add_argument("--path", type=Path, default=None, help="the single-topic MCAP file (written if missing)")
    parser.add_argument("--multi-path", type=Path, default=None, help="the multi-topic MCAP file (written if missing)")
    parser.add_argument("--read-only", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    single = args.path or Path(f"/tmp/inertia-study-bench-jointstate-{int(args.seconds)}s.mcap")
    if args.read_only:
        print(json.dumps(read(single)))
        return
    multi = args.multi_path or Path(f"/tmp/inertia-study-bench-jointstate-multi-{int(args.seconds)}s.mcap")
    for path, is_multi in ((single, False), (multi, True)):
        if not path.exists():
            begin = time.perf_counter()
            write_file(path, args.seconds, multi=is_multi)
            print(f"wrote {path} ({path.stat().st_size / 2**20:.0f} MiB) in {time.perf_counter() - begin:.1f} s")
    measure(single)  # warms the page cache and numba's on-disk cache for both timed reads
    results = {"single": measure(single), "multi": measure(multi)}
    if results["single"]["digest"] != results["multi"]["digest"]:
        raise SystemExit("the multi-topic bag read differs from the single-topic one")
    base = results["single"]
    for name, path in (("single", single), ("multi", multi)):
        r = results[name]
        print(f"{name:7s} {path} ({path.stat().st_size / 2**20:.0f} MiB), {r['messages']} JointState messages")
        print(f"        decode {r['decode_s']:.2f} s ({r['decode_messages_per_s'] / 1e6:.2f} M msg/s; CPU "
              f"{r['decode_cpu_s']:.2f} s, all threads), into a trajectory {r['total_s']:.2f} s -> "
              f"{r['messages_per_s'] / 1e6:.2f} M msg/s (CPU {r['total_cpu_s']:.2f} s; target >= 1 M)")
        print(f"        ratios: {r['total_s'] / base['total_s']:.2f} x the single-topic read, "
              f"{r['total_s'] / r['np_load_s']:.1f} x np.load of the trajectory arrays ({r['np_load_s']:.2f} s)")
        print(f"        peak RSS {r['peak_rss_mb']:.0f} MB = {r['peak_rss_mb'] / r['trajectory_arrays_mb']:.2f} x the "
              f"trajectory arrays ({r['trajectory_arrays_mb']:.0f} MB; target <= 2); qd, qdd {r['derivatives']}")
        if "build_s" in r:
            print(f"        building the trajectory again, warm: {r['build_s']:.2f} s, the numpy route "
                  f"{r['build_numpy_s']:.2f} s ({r['build_numpy_s'] / r['build_s']:.1f} x; "
                  f"{'the same arrays bit for bit' if r['build_same'] else 'ARRAYS DIFFER'})")
        if "decode_numpy_s" in r:
            print(f"        decoding again by the numpy route (no compiled pass), warm: {r['decode_numpy_s']:.2f} s "
                  f"({r['decode_numpy_s'] / r['decode_s']:.1f} x the timed decode; "
                  f"{'the same positions and velocities bit for bit' if r['decode_same'] else 'VALUES DIFFER'})")
        for note in r["notes"]:
            print(f"        note: {note}")


if __name__ == "__main__":
    main()
