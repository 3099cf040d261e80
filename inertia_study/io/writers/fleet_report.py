"""The batch report page: Markdown text and its PNG figures (matplotlib, headless, imported lazily).

Figures: ``ratios.png`` (the distribution of each axis' diagonal ``max/min`` over the
recordings), ``envelope.png`` (heat map of the fleet maximum of every element) and
``worst.png`` (the recordings closest to the envelope).
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np

from inertia_study.analysis.fleet import (
    FleetCouplings,
    FleetEnvelope,
    fleet_drive_check,
    ok_rows,
    worst_drive_recordings,
)
from inertia_study.io.tables import fmt, matrix_table, table
from inertia_study.model.robot import Robot
from inertia_study.model.units import element_units

DPI = 110
SYMBOL = {"link": "h", "paper": "h_a", "motor": "h_m"}


def pyplot():
    """The pyplot module of matplotlib, on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def png(fig) -> bytes:
    """The figure as PNG bytes (closed afterwards)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI)
    pyplot().close(fig)
    return buffer.getvalue()


def ratios_png(ratios: np.ndarray, names: Sequence[str]) -> bytes:
    """Box plot and points of each axis' diagonal ``max/min`` over the recordings ``(R, n)``."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(1.2 * len(names) + 2.5, 3.6))
    ax.boxplot(ratios, tick_labels=list(names), showfliers=False)
    jitter = np.random.default_rng(0).uniform(-0.12, 0.12, ratios.shape)
    for i in range(len(names)):
        ax.plot(i + 1 + jitter[:, i], ratios[:, i], ".", color="C1", alpha=0.6, ms=4)
    ax.set_ylabel("max / min of the diagonal element [-]")
    ax.set_title(f"Variation of each axis' inertia over {len(ratios)} recordings", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return png(fig)


def envelope_png(envelope: FleetEnvelope, names: Sequence[str], frame: str) -> bytes:
    """Heat map of ``log10`` of the fleet maximum of each ``|h_ij|``, values written in the cells."""
    plt = pyplot()
    values = envelope.max_abs
    floor = 1e-12 * float(values.max(initial=0.0))
    shown = np.log10(np.where(values > floor, values, np.nan))
    n = len(names)
    fig, ax = plt.subplots(figsize=(0.9 * n + 2.5, 0.8 * n + 1.5))
    image = ax.imshow(shown, cmap="viridis")
    for i in range(n):
        for j in range(n):
            text = fmt(values[i, j]) if values[i, j] > floor else "~0"
            ax.text(j, i, text, ha="center", va="center", fontsize=7, color="w" if np.isfinite(shown[i, j]) else "k")
    ax.set_xticks(range(n), names, fontsize=8)
    ax.set_yticks(range(n), names, fontsize=8)
    ax.set_title(f"Fleet max |{SYMBOL[frame]}ij| ({frame} frame), log10", fontsize=10)
    fig.colorbar(image, ax=ax, shrink=0.8)
    fig.tight_layout()
    return png(fig)


def worst_png(worst: list[dict]) -> bytes:
    """Horizontal bars of the worst recordings' scores."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 0.35 * len(worst) + 1.2))
    labels = [item["path"] if len(item["path"]) < 48 else "..." + item["path"][-45:] for item in worst]
    ax.barh(range(len(worst)), [item["score"] for item in worst], color="C3")
    ax.set_yticks(range(len(worst)), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(0, 1.0)
    ax.set_xlabel("mean of max|h_ij| / fleet max [-]")
    ax.set_title("Recordings closest to the fleet envelope", fontsize=10)
    fig.tight_layout()
    return png(fig)


def fleet_figures(rows: Sequence[dict], *, robot: Robot, frame: str, envelope: FleetEnvelope,
                  worst: list[dict]) -> dict[str, bytes]:
    """The report's figures by file name."""
    ratios = np.array([row["ratio"] for row in ok_rows(rows)])
    return {
        "ratios.png": ratios_png(ratios, robot.joint_names),
        "envelope.png": envelope_png(envelope, robot.joint_names, frame),
        "worst.png": worst_png(worst),
    }


def ratio_table(envelope: FleetEnvelope, rows: Sequence[dict], names: Sequence[str]) -> str:
    """Per axis: the median and the largest diagonal ratio over the fleet, and where."""
    ratios = np.array([row["ratio"] for row in ok_rows(rows)])
    lines = []
    for i, name in enumerate(names):
        where = envelope.ratio_where[i]
        lines.append([f"{i + 1} {name}", f"{np.median(ratios[:, i]):.4f}", f"{envelope.ratio[i]:.4f}", where["path"],
                      f"{fmt(where['t_min'])} / {fmt(where['t_max'])}"])
    return table(["axis", "median max/min", "fleet max/min", "recording", "t of min / max [s]"], lines)


def limit_text(value: float | None, limit: float | None) -> str:
    """``value / limit``, the value alone without a limit, ``-`` without a value."""
    if value is None:
        return "-"
    return fmt(value) if limit is None else f"{fmt(value)} / {fmt(limit)}"


def drive_check_section(rows: Sequence[dict]) -> list[str]:
    """The fleet's worst drive check per axis and the recordings closest to a limit (none without checks)."""
    fleet = fleet_drive_check(rows)
    if not fleet:
        return []
    verdict = {True: "ok", False: "FAIL", None: "-"}
    axes = []
    for axis in fleet:
        where = axis["where"]
        axes.append([f"{axis['axis']} {axis['joint']}",
                     limit_text(axis["peak_motor_torque"], axis["max_torque"]),
                     limit_text(axis["rms_motor_torque"], axis["rated_torque"]),
                     limit_text(axis["peak_motor_speed_rpm"], axis["max_speed_rpm"]),
                     limit_text(axis["inertia_ratio"], axis["max_inertia_ratio"]),
                     where["peak_motor_torque"]["path"] if where["peak_motor_torque"] else "-",
                     f"{verdict[axis['ok']]}" + (f" ({len(axis['failed'])} failed)" if axis["failed"] else "")])
    lines = ["## Drive check: the fleet's worst case per axis (motor side)", "",
             "The largest value over the recordings of each figure of `analyze`'s drive check; `summary.json`'s "
             "`drive_check` says where each occurs. Check: ok when every recording passes.", "", "```",
             table(["axis", "peak tau_m / max [N m]", "RMS tau_m / rated [N m]", "peak speed / max [rpm]",
                    "load/rotor inertia / limit", "peak torque in", "check"], axes), "```", ""]
    worst = worst_drive_recordings(rows)
    if worst:
        lines += ["### Recordings closest to a drive limit", "",
                  "Use: the largest value / limit of any check on any axis (above 1: exceeded).", "", "```",
                  table(["recording", "use", "where", "failing axes"],
                        [[w["path"], f"{w['use']:.3f}", f"{w['axis']} {w['joint']} {w['check']}",
                          " ".join(w["failed"]) or "none"] for w in worst]), "```", ""]
    return lines


def pairs_text(items: Sequence[Sequence[int]], names: Sequence[str]) -> str:
    """``1-2 (A1-A2), ...`` or ``none``."""
    return ", ".join(f"{i + 1}-{j + 1} ({names[i]}-{names[j]})" for i, j in items) or "none"


def fleet_markdown(rows: Sequence[dict], *, robot: Robot, frame: str, envelope: FleetEnvelope | None,
                   couplings: FleetCouplings, worst: list[dict], run: dict, figures: Sequence[str]) -> str:
    """The report page."""
    names = robot.joint_names
    good = ok_rows(rows)
    units = sorted({u for line in element_units(robot, frame) for u in line})
    lines = [
        f"# Fleet report: {robot.name}, {len(rows)} recordings",
        "",
        f"- robot {robot.name} ({robot.n} axes: {', '.join(names)}), frame `{frame}`",
        f"- {len(good)} recordings studied, {len(rows) - len(good)} failed; {sum(r['samples'] for r in good)} samples, "
        f"{sum(r['duration_s'] for r in good):.6g} s in all",
        f"- this run: {run['computed']} computed on {run['workers']} worker(s), {run['cache_hits']} from the cache",
        "",
    ]
    if envelope is not None:
        lines += [
            f"## Fleet envelope: max |{SYMBOL[frame]}ij| over all recordings [{', '.join(units)}]", "",
            "Where each maximum occurs (recording and time) is in `summary.json` and `envelope.csv`.", "",
            "```", matrix_table(envelope.max_abs, [str(k + 1) for k in range(robot.n)], upper_only=frame != "paper"),
            "```", "",
            "## Variation of each axis' inertia (diagonal max/min)", "",
            "```", ratio_table(envelope, rows, names), "```", "",
        ]
    lines += [
        "## Couplings", "",
        f"- significant in at least one recording: {pairs_text(couplings.significant, names)}",
        f"- droppable in every recording: {pairs_text(couplings.droppable_everywhere, names)}",
        "",
    ]
    if worst:
        lines += ["## Worst recordings", "",
                  "Score: mean over the elements of the recording's max |h_ij| divided by the fleet's; held: "
                  "elements whose fleet maximum is in this recording.", "", "```",
                  table(["recording", "score", "held", "largest max/min"],
                        [[w["path"], f"{w['score']:.3f}", str(w["held"]), f"{w['max_ratio']:.4f}"] for w in worst]),
                  "```", ""]
    lines += drive_check_section(rows)
    failed = [row for row in rows if row["error"] is not None]
    if failed:
        lines += ["## Recordings that failed", ""] + [f"- `{row['path']}`: {row['error']}" for row in failed] + [""]
    if figures:
        lines += ["## Figures", ""] + [f"![{name}]({name})" for name in figures] + [""]
    return "\n".join(lines)
