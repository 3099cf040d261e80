"""Time reading a 10 M-row CSV trajectory against ``pyarrow.csv.read_csv`` on the same file.

Issue 13.4's target: a 10 M-row CSV into a trajectory in at most 5 x the time
``pyarrow.csv.read_csv`` takes on it, in the same run, with peak memory at most 2 x the
trajectory's arrays (t, q, qd, qdd).

    python benchmarks/bench_read_csv.py                      # 10 M rows (files in /tmp)
    python benchmarks/bench_read_csv.py --rows 2000000       # a shorter run
    python benchmarks/bench_read_csv.py --variants positions # one of: positions, full

Two files of a UR5's smooth motion at 1 kHz, written once (pyarrow's writer, shortest
round-trip digits) and reused:

* ``positions``: ``t`` and 6 positions; the reader derives qd and qdd (local cubic fit);
* ``full``: also ``<joint>.qd`` and ``<joint>.qdd`` (what ``trajectory generate`` writes);
  the reader checks them against the positions' derivative instead.

Each variant runs in a fresh process, after the file was read once (page cache): first the
reader (``read_csv_trajectory``, peak RSS taken right after it), then the reference
``pyarrow.csv.read_csv`` of the same file in the same process. Printed: both times, their
ratio, the reader's CPU time, peak RSS against the trajectory arrays.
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
W = 2 * np.pi * np.array([0.05, 0.07, 0.11, 0.13, 0.17, 0.19])  # [rad/s]
RATE = 1000.0  # [Hz]
BLOCK = 1_000_000


def write_file(path: Path, rows: int, *, full: bool) -> None:
    """``rows`` samples of ``q = 1.2 sin(w t)`` (with exact qd, qdd when ``full``), block by block."""
    import pyarrow as pa
    from pyarrow import csv as pacsv

    names = ["t", *JOINTS]
    if full:
        names += [f"{j}.qd" for j in JOINTS] + [f"{j}.qdd" for j in JOINTS]
    tmp = path.with_suffix(".part")
    with tmp.open("wb") as handle:
        handle.write((",".join(names) + "\n").encode())
        for lo in range(0, rows, BLOCK):
            t = np.arange(lo, min(rows, lo + BLOCK)) / RATE
            phase = t[:, None] * W
            columns = [t, *(1.2 * np.sin(phase)).T]
            if full:
                columns += [*(1.2 * W * np.cos(phase)).T, *(-1.2 * W**2 * np.sin(phase)).T]
            pacsv.write_csv(pa.table(dict(zip(names, columns))), handle,
                            write_options=pacsv.WriteOptions(include_header=False))
    tmp.replace(path)


def measure(path: Path) -> dict:
    """The reader, then the reference, in this process."""
    from pyarrow import csv as pacsv

    from inertia_study.io.readers.trajectory_csv import read_csv_trajectory

    begin, cpu = time.perf_counter(), time.process_time()
    trajectory = read_csv_trajectory(path, JOINTS)
    wall, cpu = time.perf_counter() - begin, time.process_time() - cpu
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    arrays = sum(a.nbytes for a in (trajectory.t, trajectory.q, trajectory.qd, trajectory.qdd)) / 2**20
    rows, derivatives = trajectory.samples, trajectory.derivatives
    del trajectory
    begin = time.perf_counter()
    table = pacsv.read_csv(path)
    reference = time.perf_counter() - begin
    assert table.num_rows == rows
    return {"rows": rows, "reader_s": wall, "reader_cpu_s": cpu, "pyarrow_s": reference, "peak_rss_mb": peak,
            "arrays_mb": arrays, "derivatives": derivatives}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=10_000_000, help="samples (rows) in each file")
    parser.add_argument("--variants", default="positions,full", help="comma-separated: positions, full")
    parser.add_argument("--folder", type=Path, default=Path("/tmp"), help="where the CSV files are kept")
    parser.add_argument("--measure", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure is not None:
        print(json.dumps(measure(args.measure)))
        return
    for variant in args.variants.split(","):
        path = args.folder / f"inertia-study-bench-{variant}-{args.rows}.csv"
        if not path.exists():
            begin = time.perf_counter()
            write_file(path, args.rows, full=variant == "full")
            print(f"wrote {path} ({path.stat().st_size / 2**20:.0f} MiB) in {time.perf_counter() - begin:.1f} s")
        with path.open("rb") as handle:  # into the page cache, so that both reads start equal
            while handle.read(1 << 24):
                pass
        out = subprocess.run([sys.executable, __file__, "--measure", str(path)], check=True,
                             capture_output=True, text=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        print(f"{variant:9s} {path.name}: {r['rows']} rows, {path.stat().st_size / 2**20:.0f} MiB")
        print(f"          reader {r['reader_s']:.2f} s (CPU {r['reader_cpu_s']:.2f} s), pyarrow.csv.read_csv "
              f"{r['pyarrow_s']:.2f} s: ratio {r['reader_s'] / r['pyarrow_s']:.2f} (target <= 5)")
        print(f"          peak RSS {r['peak_rss_mb']:.0f} MB = {r['peak_rss_mb'] / r['arrays_mb']:.2f} x the "
              f"trajectory arrays ({r['arrays_mb']:.0f} MB; target <= 2); qd, qdd {r['derivatives']}")


if __name__ == "__main__":
    main()
