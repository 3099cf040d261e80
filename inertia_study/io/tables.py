"""Plain-text tables for the terminal (pure formatting: strings in, strings out)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def fmt(value: float) -> str:
    """A number with 4 significant digits, never in a form that hides its size."""
    if not np.isfinite(value):
        return "-" if np.isnan(value) else str(value)
    if value == 0:
        return "0"
    if 1e-3 <= abs(value) < 1e5:
        return f"{value:.4g}"
    return f"{value:.3e}"


def table(header: Sequence[str], rows: Sequence[Sequence[str]], *, align_first_left: bool = True) -> str:
    """Columns padded to their widest cell; the first column left-aligned, the rest right."""
    widths = [max(len(str(r[k])) for r in [header, *rows]) for k in range(len(header))]

    def line(cells: Sequence[str]) -> str:
        parts = [
            str(c).ljust(w) if (k == 0 and align_first_left) else str(c).rjust(w)
            for k, (c, w) in enumerate(zip(cells, widths))
        ]
        return "  ".join(parts).rstrip()

    rule = "  ".join("-" * w for w in widths)
    return "\n".join([line(header), rule, *(line(r) for r in rows)])


ZERO = 1e-12  # relative to the largest element: below it an element is zero up to rounding


def matrix_table(values: np.ndarray, labels: Sequence[str], *, upper_only: bool, symbol: str = "h") -> str:
    """An ``(n, n)`` matrix with axis labels; the lower triangle blank when ``upper_only``.

    Elements below ``ZERO`` times the largest print as ``~0``: they are zero up to rounding
    (e.g. couplings that vanish for the robot's geometry), not small physical values.
    """
    n = len(labels)
    floor = ZERO * float(np.abs(values).max(initial=0.0))
    header = [symbol, *labels]
    rows = []
    for i in range(n):
        cells = [labels[i]]
        for j in range(n):
            if upper_only and j < i:
                cells.append("")
            else:
                cells.append("~0" if abs(values[i, j]) < floor else fmt(values[i, j]))
        rows.append(cells)
    return table(header, rows)
