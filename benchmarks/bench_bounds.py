"""Workspace bounds: how tight, and at what cost, against dense sampling alone (same run, same robot).

    PYTHONPATH=. python benchmarks/bench_bounds.py [--robot rl15] [--seeds 5]

For each seed: the default search (2^18 Sobol points, refinement from 4 starts), and sampling
only with 16 times as many points (the reference). The best extreme over all runs stands for
the truth; each run's shortfall from it is a fraction of the element's range (H in the link
frame, and |k_ij|). Prints the time ratio of the default to the reference.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from inertia_study.analysis.bounds import DEFAULT_SAMPLES, workspace_bounds
from inertia_study.io.readers.robots import load_robot


def shortfall(runs: list, best_min: np.ndarray, best_max: np.ndarray, pick) -> float:
    """Largest ``(run min - best min, best max - run max) / range`` over runs and elements."""
    span = np.where(best_max - best_min > 1e-12 * np.nanmax(np.abs(best_max)), best_max - best_min, np.inf)
    worst = 0.0
    for run in runs:
        e = pick(run)
        worst = max(worst, float(np.nanmax((e.min - best_min) / span)), float(np.nanmax((best_max - e.max) / span)))
    return worst


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--robot", default="rl15")
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    robot = load_robot(args.robot)
    workspace_bounds(robot, samples=64)  # compile and import once
    default, dense, timing = [], [], {"default": 0.0, "dense": 0.0}
    for seed in range(args.seeds):
        start = time.perf_counter()
        default.append(workspace_bounds(robot, seed=seed))
        timing["default"] += time.perf_counter() - start
        start = time.perf_counter()
        dense.append(workspace_bounds(robot, seed=seed, samples=16 * DEFAULT_SAMPLES, starts=0))
        timing["dense"] += time.perf_counter() - start
    runs = default + dense
    print(f"{robot.name}: {args.seeds} seeds; default {DEFAULT_SAMPLES} points + refinement, "
          f"reference {16 * DEFAULT_SAMPLES} points, sampling only")
    for name, pick in (("H", lambda b: b.inertia), ("|k|", lambda b: b.coupling)):
        with warnings.catch_warnings():  # the couplings' diagonal is NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            best_min = np.nanmin([pick(b).min for b in runs], axis=0)
            best_max = np.nanmax([pick(b).max for b in runs], axis=0)
        print(f"  {name:4s} shortfall from the best over all runs (fraction of the range): "
              f"default {shortfall(default, best_min, best_max, pick):.2e}, "
              f"reference {shortfall(dense, best_min, best_max, pick):.2e}; "
              f"largest sampled-to-refined gap of a default run "
              f"{max(float(np.nanmax(pick(b).gap())) for b in default):.2e}")
    print(f"  time per run: default {timing['default'] / args.seeds:.2f} s, reference {timing['dense'] / args.seeds:.2f} s, "
          f"ratio default / reference {timing['default'] / timing['dense']:.3f}")


if __name__ == "__main__":
    main()
