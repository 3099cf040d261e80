"""The report's figures (matplotlib, headless Agg backend, imported lazily): ``*_figure`` builds one, ``*_png`` renders it."""

from __future__ import annotations

import io
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # matplotlib is imported on first use
    from matplotlib.figure import Figure

DPI = 110


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _png(fig: Figure) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI)
    _pyplot().close(fig)
    return buffer.getvalue()


def time_series_figure(t: np.ndarray, low: np.ndarray, high: np.ndarray, labels: Sequence[str], unit: Sequence[str],
                    *, title: str = "", partner: dict[int, tuple[np.ndarray, np.ndarray, str]] | None = None) -> Figure:
    """Fig. 3 style: one panel per element, its range over each bucket of samples.

    Args:
        t: bucket times ``(B,)`` [s].
        low: per bucket minimum ``(B, m)``.
        high: per bucket maximum ``(B, m)`` (equal to ``low`` when a bucket is one sample).
        labels: ``m`` panel titles, e.g. ``h_a11``.
        unit: ``m`` units for the y axes.
        title: the figure's title (robot, frame, trajectory).
        partner: panel -> ``(low, high, label)`` of a second element drawn in the same panel
            (``h_a32`` beside ``h_a23``: the paper frame is not symmetric).

    """
    plt = _pyplot()
    partner = partner or {}
    m = len(labels)
    cols = 3 if m > 4 else max(m, 1)
    rows = -(-m // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.0 * cols, 2.2 * rows + 0.5), squeeze=False, sharex=True)
    for k, ax in enumerate(axes.ravel()):
        if k >= m:
            ax.set_visible(False)
            continue
        ax.plot(t, high[:, k], lw=0.9, color="C0", label=labels[k])
        if not np.array_equal(low[:, k], high[:, k]):
            ax.fill_between(t, low[:, k], high[:, k], color="C0", alpha=0.35, lw=0)
        lo, hi = low[:, k], high[:, k]
        if k in partner:
            p_low, p_high, p_label = partner[k]
            ax.plot(t, p_high, lw=0.9, color="C1", ls="--", label=p_label)
            if not np.array_equal(p_low, p_high):
                ax.fill_between(t, p_low, p_high, color="C1", alpha=0.25, lw=0)
            lo, hi = np.minimum(lo, p_low), np.maximum(hi, p_high)
            ax.legend(fontsize=7, loc="best")
            ax.set_title(f"{labels[k]}, {p_label}", fontsize=9)
        else:
            ax.set_title(labels[k], fontsize=9)
        _flat_limits(ax, lo, hi)
        ax.set_ylabel(unit[k], fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for column in range(cols):  # the x axis under the lowest visible panel of every column
        lowest = max(r for r in range(rows) if r * cols + column < m) if column < m else None
        if lowest is not None:
            axes[lowest, column].set_xlabel("t [s]", fontsize=8)
            axes[lowest, column].xaxis.set_tick_params(labelbottom=True)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def _flat_limits(ax, low: np.ndarray, high: np.ndarray) -> None:
    """No offset notation; a series constant to rounding gets a +-0.1 % window, not its noise."""
    ax.ticklabel_format(axis="y", useOffset=False)
    lo, hi = float(np.min(low)), float(np.max(high))
    middle = 0.5 * (lo + hi)
    if hi - lo <= 1e-9 * max(abs(middle), 1e-300):
        pad = 1e-3 * abs(middle) if middle != 0 else 1.0
        ax.set_ylim(middle - pad, middle + pad)


def coupling_heatmap_figure(k_max: np.ndarray, share: np.ndarray, droppable: np.ndarray, labels: Sequence[str],
                         *, title: str = "") -> Figure:
    """Two heatmaps: ``max |k_ij|`` and the pair torque share [% of reference]; droppable cells hatched."""
    plt = _pyplot()
    n = len(labels)
    off = ~np.eye(n, dtype=bool)
    fig, axes = plt.subplots(1, 2, figsize=(4.2 * 2 + 1, 4.6))
    panels = (
        (np.where(off, k_max, np.nan), "max |k_ij| (normalised coupling)", "{:.2f}"),
        (np.where(off, 100 * share, np.nan), "max coupling torque [% of reference torque]", "{:.2g}"),
    )
    for ax, (values, panel_title, fmt) in zip(axes, panels, strict=True):
        image = ax.imshow(values, cmap="viridis", vmin=0)
        fig.colorbar(image, ax=ax, fraction=0.046)
        for i in range(n):
            for j in range(n):
                if not off[i, j]:
                    continue
                ax.text(j, i, fmt.format(values[i, j]), ha="center", va="center", fontsize=7,
                        color="white" if values[i, j] < np.nanmax(values) * 0.6 else "black")
                if droppable[i, j]:
                    ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="///", ec="0.75", lw=0))
        ax.set_xticks(range(n), labels, fontsize=8)
        ax.set_yticks(range(n), labels, fontsize=8)
        ax.set_xlabel("axis j", fontsize=8)
        ax.set_ylabel("axis i", fontsize=8)
        ax.set_title(panel_title, fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, NOTE_MARGIN, 1, 1))  # room below for the note, inside the figure
    fig.text(0.5, NOTE_MARGIN / 2, "hatched: droppable pair", ha="center", va="center", fontsize=8)
    return fig


NOTE_MARGIN = 0.07  # fraction of the figure height kept below the axes for a note
ZERO_BAR = 1e-12  # [% of reference] a bar below this is drawn as a marked zero


def model_errors_figure(errors: dict[str, np.ndarray], labels: Sequence[str], budget: float, metric: str,
                     *, title: str = "") -> Figure:
    """Grouped bars: each model's torque error per axis [% of reference], and the budget line.

    A zero error (the full model, by construction) has no bar to see: it is marked with a
    ``0`` at the bar's place, so a missing bar never reads as a missing model.
    """
    plt = _pyplot()
    names = list(errors)
    n = len(labels)
    width = 0.8 / max(len(names), 1)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * n + 2), 4.0))
    x = np.arange(n)
    top = max([100 * budget, *(float(np.nanmax(v)) for v in errors.values() if np.isfinite(v).any())])
    for k, name in enumerate(names):
        where = x + (k - (len(names) - 1) / 2) * width
        bars = ax.bar(where, errors[name], width, label=name)
        zero = np.isfinite(errors[name]) & (np.abs(errors[name]) < ZERO_BAR)
        for position in where[zero]:
            ax.text(position, 0.01 * top, "0", ha="center", va="bottom", fontsize=6, color=bars.patches[0].get_facecolor())
    ax.axhline(100 * budget, color="k", ls="--", lw=1, label=f"budget {100 * budget:g} %")
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_xlabel("axis", fontsize=8)
    ax.set_ylabel(f"{metric} |tau_s - tau| [% of reference]", fontsize=8)
    ax.set_ylim(0, 1.15 * top)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(axis="y", alpha=0.3)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def pole_spread_figure(loci: Sequence[np.ndarray], marks: Sequence[dict[str, np.ndarray]], labels: Sequence[str],
                    *, title: str = "") -> Figure:
    """Per axis the closed-loop poles as the inertia sweeps from its min to its max.

    Args:
        loci: per axis an array ``(steps, poles)`` of complex poles along the sweep.
        marks: per axis ``{"min", "nominal", "max"}`` poles to mark.
        labels: axis names.
        title: the figure's title.

    """
    plt = _pyplot()
    n = len(labels)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.0 * rows + 0.5), squeeze=False)
    styles = {"min": ("v", "C2"), "nominal": ("o", "k"), "max": ("^", "C3")}
    for k, ax in enumerate(axes.ravel()):
        if k >= n:
            ax.set_visible(False)
            continue
        ax.plot(loci[k].real, loci[k].imag, ".", ms=2, color="0.6")
        for bound, (marker, color) in styles.items():
            p = marks[k][bound]
            ax.plot(p.real, p.imag, marker, color=color, ms=6, mfc="none", label=f"{bound} J")
        ax.axvline(0, color="k", lw=0.5)
        _pole_limits(ax, np.concatenate([np.ravel(loci[k]), *(np.ravel(marks[k][b]) for b in styles)]))
        ax.set_title(labels[k], fontsize=9)
        ax.set_xlabel("Re s [rad/s]", fontsize=8)
        ax.set_ylabel("Im s [rad/s]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def _pole_limits(ax, poles: np.ndarray) -> None:
    """Axis limits holding every pole with a margin (markers are not cut at the frame) and Re s = 0."""
    poles = poles[np.isfinite(poles)]
    re = np.append(poles.real, 0.0)
    im = poles.imag
    span = max(float(re.max() - re.min()), float(im.max() - im.min()), 1e-9)
    pad = 0.12 * span
    ax.set_xlim(float(re.min()) - pad, float(re.max()) + pad)
    ax.set_ylim(float(im.min()) - pad, float(im.max()) + pad)


def time_series_png(*args, **kwargs) -> bytes:
    """:func:`time_series_figure` as PNG bytes."""
    return _png(time_series_figure(*args, **kwargs))


def coupling_heatmap_png(*args, **kwargs) -> bytes:
    """:func:`coupling_heatmap_figure` as PNG bytes."""
    return _png(coupling_heatmap_figure(*args, **kwargs))


def model_errors_png(*args, **kwargs) -> bytes:
    """:func:`model_errors_figure` as PNG bytes."""
    return _png(model_errors_figure(*args, **kwargs))


def pole_spread_png(*args, **kwargs) -> bytes:
    """:func:`pole_spread_figure` as PNG bytes."""
    return _png(pole_spread_figure(*args, **kwargs))


def tool_error_png(t: np.ndarray, errors: dict[str, np.ndarray], labels: dict[str, str], budget_mm: float) -> bytes:
    """The closed loop: each model's tool error over time [mm] on a log axis, with the budget.

    Args:
        t: bucket times ``(B,)`` [s].
        errors: per model name the largest tool error in each bucket ``(B,)`` [mm].
        labels: per model name its legend label.
        budget_mm: the tool budget [mm], drawn as a dashed line.

    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 3.6))
    floor = budget_mm * 1e-6
    for k, (name, values) in enumerate(errors.items()):
        ax.plot(t[: len(values)], np.maximum(values, floor), lw=0.9, color=f"C{k}", label=labels[name])
    ax.axhline(budget_mm, ls="--", lw=1.0, color="0.3", label=f"budget {budget_mm:g} mm")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]", fontsize=8)
    ax.set_ylabel("tool error [mm]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return _png(fig)
