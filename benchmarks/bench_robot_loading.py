"""Loading example-robot-data robots: ours (URDF kinematics and inertias, no meshes) vs the loader.

    .venv/bin/python benchmarks/bench_robot_loading.py [NAME ...]     # default: ur5 so101

The reference is example_robot_data.load(NAME) (what inertia-study called before: it also
builds the visual and collision geometry, reading every mesh), measured in the same process
on the same files; the ratio is reference time / our time. Peak RSS grows with the meshes.
"""

from __future__ import annotations

import resource
import sys
import time


def best_of(function, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main(names: list[str]) -> None:
    import example_robot_data

    from inertia_study.io.readers.robots import load_robot

    load_robot("ur5")  # imports and first-call costs out of the way
    for name in names:
        ours = best_of(lambda name=name: load_robot(name))
        before = rss_mb()
        reference = best_of(lambda name=name: example_robot_data.load(name), repeat=1)
        print(f"{name:8s} load_robot {ours * 1e3:8.1f} ms   example_robot_data.load {reference * 1e3:9.1f} ms   "
              f"ratio {reference / ours:7.1f}x   peak RSS after the loader {rss_mb():.0f} MB (before {before:.0f} MB)")


if __name__ == "__main__":
    main(sys.argv[1:] or ["ur5", "so101"])
