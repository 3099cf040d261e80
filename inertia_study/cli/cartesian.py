"""``analyze --cartesian``: the operational-space inertia at the tool, as text and JSON."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # for annotations only: the modules load when a command runs, not for --help
    from inertia_study.analysis.cartesian import CartesianStats
    from inertia_study.analysis.statistics import ElementStats

REFERENCE = "the tool frame's origin, world axes (LOCAL_WORLD_ALIGNED); linear rows first"


def number(x: float) -> float | None:
    """A float for JSON; None for inf (singular somewhere) or NaN."""
    return float(x) if math.isfinite(x) else None


def block(stats: ElementStats | None, used: int, condition_max: float, m: int) -> dict:
    """Statistics of one block (m x m) as plain lists; null where no sample was usable."""
    import numpy as np


    def matrix(values: np.ndarray | None) -> list | None:
        return None if values is None else [[float(x) for x in row[:m]] for row in values[:m]]

    return {
        "samples_used": used,
        "condition_max": number(condition_max),
        "max_abs": matrix(stats.max_abs if stats else None),
        "min": matrix(stats.min if stats else None),
        "max": matrix(stats.max if stats else None),
        "mean": matrix(stats.mean if stats else None),
    }


def cartesian_summary(c: CartesianStats) -> dict:
    """The ``cartesian`` object of ``analyze --json``: ``max_abs``, ``min``, ``max`` (6 x 6), ``condition_max``, and the translational block."""
    from inertia_study.analysis.cartesian import AXES, cartesian_units

    units = cartesian_units()
    return {
        "tool_frame": c.tool_frame,
        "reference": REFERENCE,
        "axes": list(AXES),
        "units": units,
        "samples": c.samples,
        "condition_limit": c.condition_limit,
        **block(c.full, c.full_samples, c.condition_max, 6),
        "translational": {"axes": list(AXES[:3]), "units": [row[:3] for row in units[:3]],
                          **block(c.translational, c.translational_samples, c.translational_condition_max, 3)},
    }


def element_rows(stats: ElementStats, m: int) -> list[list[str]]:
    """``[element, min, max, max |L|, unit]`` of the upper triangle of an m x m block."""
    from inertia_study.analysis.cartesian import AXES, cartesian_units
    from inertia_study.io.tables import fmt

    units = cartesian_units()
    return [[f"L_{AXES[i]}_{AXES[j]}", fmt(stats.min[i, j]), fmt(stats.max[i, j]), fmt(stats.max_abs[i, j]), units[i][j]]
            for i in range(m) for j in range(i, m)]


def cartesian_report(c: CartesianStats) -> list[str]:
    """The lines of ``analyze --cartesian`` after Table 1."""
    from inertia_study.io.tables import fmt, table

    lines = [f"Operational-space inertia at the tool frame {c.tool_frame!r} ({REFERENCE}): Lambda = (J H^-1 J^T)^-1"]
    for name, stats, used, condition, m in (
        ("6 x 6", c.full, c.full_samples, c.condition_max, 6),
        ("translational block (J_v H^-1 J_v^T)^-1, 3 x 3", c.translational, c.translational_samples,
         c.translational_condition_max, 3),
    ):
        lines.append(f"{name}: {used} of {c.samples} samples with cond <= {c.condition_limit:g}; "
                     f"largest condition number {fmt(condition) if math.isfinite(condition) else 'inf (singular)'}")
        if stats is None:
            lines.append("  singular at every sample: the tool cannot move in every direction of this block")
        else:
            lines.append(table(["element", "min", "max", "max |L|", "unit"], element_rows(stats, m)))
    return lines
