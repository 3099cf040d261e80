"""Start-up time of the command line, beside the bare interpreter measured in the same run.

    .venv/bin/python benchmarks/bench_startup.py [--repeat 5] [--so101]

Each command runs ``--repeat`` times, the commands taking turns, and the best time of each
is kept (load from other processes only ever adds time); ``python -c pass`` is the
reference, so a loaded machine shows in both. Targets (issue 13): ``--help`` <= 0.3 s,
``analyze`` on a 2-sample trajectory <= 2 s with a warm numba cache, ``robot ur5`` and
``robot so101`` <= 1.5 s. Then the cold first run: ``analyze`` on the demo trajectory with
an empty numba cache (``NUMBA_CACHE_DIR`` pointed at a new folder: every kernel compiles),
and once more with that cache warm.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEMO_ROWS = 3  # header comment, column names, two samples: the shortest trajectory analyze takes


def timed(command: list[str], env: dict | None = None) -> float:
    start = time.perf_counter()
    subprocess.run(command, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--so101", action="store_true", help="also robot so101 (example-robot-data meshes: slow)")
    args = parser.parse_args()
    tool = [sys.executable, "-m", "inertia_study"]
    with tempfile.TemporaryDirectory() as folder:
        short = Path(folder) / "two-samples.csv"
        lines = (ROOT / "trajectories" / "rl15-demo.csv").read_text().splitlines()
        short.write_text("\n".join(lines[: DEMO_ROWS + 1]) + "\n")
        commands = {
            "python -c pass (reference)": [sys.executable, "-c", "pass"],
            "inertia-study --help": [*tool, "--help"],
            "analyze (2 samples, warm cache)": [*tool, "analyze", "--trajectory", str(short)],
            "robot ur5": [*tool, "robot", "ur5"],
        }
        if args.so101:
            commands["robot so101"] = [*tool, "robot", "so101"]
        for command in commands.values():  # warm the numba cache and the file cache
            timed(command)
        best = dict.fromkeys(commands, float("inf"))
        for _ in range(args.repeat):
            for name, command in commands.items():
                best[name] = min(best[name], timed(command))
        reference = best["python -c pass (reference)"]
        print(f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}; best of {args.repeat}")
        for name, seconds in best.items():
            print(f"{name:<36} {seconds:6.2f} s  {seconds / reference:6.1f}x the bare interpreter")
        cache = Path(folder) / "numba-cache"
        cache.mkdir()
        env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
        cold = timed([*tool, "analyze"], env)
        warm = timed([*tool, "analyze"], env)
        print(f"{'analyze demo, empty numba cache':<36} {cold:6.2f} s  (first run after install)")
        print(f"{'analyze demo, that cache warm':<36} {warm:6.2f} s")


if __name__ == "__main__":
    main()
