"""Speed of ``inertia-study recover`` against a plain copy of the same partial file.

    .venv/bin/python benchmarks/bench_recover.py [--minutes 10] [--rate 1000] [--cut 0.8]

Records a UR5 study (MCAP and .rrd) of sinusoids in memory, cuts both files at ``--cut`` of
their length under a partial name (what ``kill -9`` leaves), then times, on the same data in
the same run: a plain copy of each partial (``shutil.copyfile``, the reference: disk speed)
and its recovery. Prints the ratio recovery / copy. The MCAP recovery decompresses and checks
every chunk and writes new indexes; the .rrd one runs rerun's own copy in a subprocess
(about 3 s of start-up).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_recordings import ur5_trajectory  # noqa: E402


def best_of(function, repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--cut", type=float, default=0.8)
    args = parser.parse_args()

    from inertia_study.analysis.statistics import study_inertia
    from inertia_study.io.writers.recordings import open_recordings
    from inertia_study.io.writers.recover import recover_recording

    samples = int(args.minutes * 60 * args.rate)
    robot, trajectory = ur5_trajectory(samples, args.rate)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        with open_recordings(robot, trajectory, mcap=out / "run.mcap", rrd=out / "run.rrd", frame="motor",
                             metadata={"bench": "recover"}) as sinks:
            study_inertia(robot, trajectory, sinks=sinks)
        print(f"UR5, {args.minutes:g} min at {args.rate:g} Hz ({samples} samples), cut at {args.cut:.0%}")
        for name in ("run.mcap", "run.rrd"):
            whole = (out / name).read_bytes()
            partial = out / f".{name}.bench0001.partial"
            partial.write_bytes(whole[: int(len(whole) * args.cut)])
            copy = best_of(lambda partial=partial: shutil.copyfile(partial, out / "copy"))
            target = out / f"recovered-{name}"

            def recover(target=target, partial=partial):
                target.unlink(missing_ok=True)
                return recover_recording(partial, target)

            seconds = best_of(recover)
            result = recover()
            extra = f", {result.chunks} chunks, {result.messages} messages" if result.kind == "mcap" else ""
            print(f"{name}: partial {partial.stat().st_size / 1e6:.1f} MB; copy {copy:.3f} s, recover {seconds:.3f} s "
                  f"({partial.stat().st_size / 1e6 / seconds:.0f} MB/s{extra}); ratio recover / copy = {seconds / copy:.1f}")


if __name__ == "__main__":
    main()
