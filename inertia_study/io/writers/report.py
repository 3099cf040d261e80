"""The coupling report: Markdown, a self-contained HTML page, PNG figures and summary.json.

The report is a list of blocks (headings, paragraphs, tables, figures) rendered twice: to
Markdown (figures as files under ``figures/``) and to HTML (figures embedded as base64
``data:`` URIs, so the page is one file). :func:`write_report` builds the whole folder
next to the target and renames it into place, so a failed run never leaves a
complete-looking report.
"""

from __future__ import annotations

import base64
import html
import json
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inertia_study.errors import OutputError
from inertia_study.io.tables import ZERO, fmt
from inertia_study.io.writers import report_plots
from inertia_study.io.writers.outputs import atomic_folder

MARKER = "report.md"  # a folder holding this file is a report we may replace


@dataclass(frozen=True)
class Report:
    """A rendered report: file names (relative) to contents, and the JSON summary."""

    files: dict[str, bytes]
    summary: dict


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{x:.3g}"


def _small(value: float, scale: float, text: str | None = None) -> str:
    """``~0`` for a value that is zero up to rounding next to ``scale`` (as in ``analyze``)."""
    return "~0" if abs(value) < ZERO * scale else (fmt(value) if text is None else text)


def _label(i: int, names: list[str]) -> str:
    return f"{i + 1} {names[i]}"


def _table1(s: dict) -> list:
    frame, n = s["frame"], len(s["joint_names"])
    values = s["elements"][frame]["max_abs"]
    units = sorted({u for row in s["units"] for u in row})
    scale = float(np.abs(np.array(values)).max())
    rows = [[str(i + 1)] + ["" if (frame != "paper" and j < i) else _small(values[i][j], scale) for j in range(n)]
            for i in range(n)]
    symbol = "h_a" if frame == "paper" else "h"
    return [
        ("h2", f"Table 1: maximum |{symbol}ij| over the trajectory [{', '.join(units)}], {frame} frame"),
        ("table", [symbol, *[str(j + 1) for j in range(n)]], rows),
    ]


def _variation(s: dict) -> list:
    d, t, names = s["diagonal"], s["thresholds"]["variation"], s["joint_names"]
    rows = [[_label(i, names), fmt(d["min"][i]), fmt(d["max"][i]), f"{d['ratio'][i]:.4f}", d["variation"][i], s["units"][i][i]]
            for i in range(len(names))]
    return [
        ("h2", "Effective inertia: variation of the diagonal"),
        ("p", f"max/min below {t['somewhat']:g}: varies negligibly; from {t['somewhat']:g}: somewhat; "
              f"from {t['significantly']:g}: significantly (docs/coupling.md). The ratio is the same in every frame."),
        ("table", ["axis", "min", "max", "max/min", "varies", "unit"], rows),
        ("img", "time-series.png", "Fig. 3 style: the diagonal and the largest couplings over time "
                                   f"({s['frame']} frame; shaded: range within each plotted bucket)"),
    ]


def _couplings(s: dict) -> list:
    c, names, ref = s["coupling"], s["joint_names"], s["reference_torque"]
    th = s["thresholds"]
    n = len(names)
    torque = float(np.abs(np.array(c["torque_max"])).max())
    rows = []
    for i in range(n):
        for j in range(i + 1, n):
            tij, tji = c["torque_max"][i][j], c["torque_max"][j][i]
            rows.append([
                f"{i + 1}-{j + 1}", _small(c["k_max_abs"][i][j], 1.0, f"{c['k_max_abs'][i][j]:.3g}"),
                _small(tij, torque), _small(tij, torque, _pct(100 * c["share_max"][i][j])),
                _small(tji, torque), _small(tji, torque, _pct(100 * c["share_max"][j][i])),
                _small(tij, torque, f"{c['own_ratio_rms'][i][j]:.3g}") + " / "
                + _small(tji, torque, f"{c['own_ratio_rms'][j][i]:.3g}"),
                "droppable" if c["droppable"][i][j] else "significant",
            ])
    basis = ", ".join(f"{names[i]}: {fmt(ref['values'][i])} N m ({ref['basis'][i]})" for i in range(n))
    return [
        ("h2", "Couplings"),
        ("p", f"k_ij = h_ij / sqrt(h_ii h_jj); coupling torque h_ij qdd_j (link side) against the link-side reference "
              f"torque of axis i, |r_i| times the motor's {th['reference']} torque where known, else the full model's "
              f"peak inertial torque along the trajectory (inertial): {basis}. "
              f"A pair is droppable when both rows' max share <= {100 * th['torque_share']:g} % and max |k_ij| <= "
              f"{th['coupling']:g}."),
        ("table", ["pair i-j", "max |k|", "max |h_ij qdd_j| [N m]", "% ref i", "max |h_ji qdd_i| [N m]", "% ref j",
                   "RMS / own RMS (i / j)", "flag"], rows),
        ("img", "couplings.png", "Normalised coupling and coupling-torque share; hatched pairs are droppable"),
    ]


def _models(s: dict) -> list:
    names, th = s["joint_names"], s["thresholds"]
    metric = th["budget_metric"]
    rows = []
    for m in s["models"]:
        cells = ["0" if not x else "~0" if p is not None and p < 100 * ZERO else f"{_pct(p)} % ({fmt(x)} N m)"
                 for p, x in zip(m[f"{metric}_percent"], m[metric], strict=True)]
        rows.append([m["label"], str(m["kept_pairs"]), *cells, str(m["pd_failures"]), "yes" if m["meets_budget"] else "no"])
    recommended = next(m for m in s["models"] if m["name"] == s["recommended"])
    return [
        ("h2", "Simplified models"),
        ("p", f"Inertial-torque error tau_s - tau = (H_s - H) qdd along the trajectory, {metric} per axis in % of the "
              f"reference torque (in brackets: link side, N m); budget {100 * th['error_budget']:g} %; not PD: samples "
              "where H_s is not positive definite."),
        ("table", ["model", "pairs kept", *[f"{i + 1} {names[i]}" for i in range(len(names))], "not PD", "in budget"], rows),
        ("p", f"Recommended (the simplest within the budget): {recommended['label']}."),
        ("img", "model-errors.png", f"{metric} torque error of each model per axis"),
    ]


def _poles(s: dict) -> list:
    c = s["controller"]
    rows = []
    for i, a in enumerate(c["axes"]):
        rows.append([
            _label(i, s["joint_names"]), *(fmt(a["inertia"][b]) for b in ("min", "nominal", "max")),
            fmt(a["gains"]["kp"]), fmt(a["gains"]["kd"]),
            f"{a['natural_frequency']['max']:.4g} .. {a['natural_frequency']['min']:.4g}",
            f"{a['damping']['max']:.3f} .. {a['damping']['min']:.3f}",
        ])
    unit = "kg m^2" if c["frame"] == "motor" else "link side"
    return [
        ("h2", "Pole spread per axis"),
        ("p", f"{c['kind'].upper()} per axis on the {c['frame']}-frame plant 1 / (J s^2 + B s), tuned on the nominal "
              f"inertia for a natural frequency of {c['bandwidth']:.4g} rad/s ({c['bandwidth'] / (2 * np.pi):.3g} Hz) and "
              f"damping {c['damping']:g}; the same gains at the largest and smallest inertia along the trajectory."),
        ("table", ["axis", f"J min [{unit}]", "J nominal", "J max", "kp", "kd", "w_n at J max .. J min [rad/s]",
                   "damping at J max .. J min"], rows),
        ("img", "pole-spread.png", "Closed-loop poles as the inertia sweeps from its minimum to its maximum"),
    ]


def report_blocks(s: dict) -> list:
    """The report's content as blocks: ``("h1"|"h2"|"p", text)``, ``("table", header, rows)``, ``("img", file, caption)``."""
    t = s["trajectory"]
    drives = ("drive data for every axis" if all(s["drives_known"]) else
              "no drive data for " + ", ".join(n for n, k in zip(s["joint_names"], s["drives_known"], strict=True) if not k)
              + " (r = 1, J_m = 0)")
    intro = (f"Robot {s['robot']} ({', '.join(s['joint_names'])}); {drives}. Trajectory {t['source']}: {t['samples']} "
             f"samples over {t['duration_s']:.6g} s (period {1e3 * t['period_s']:.4g} ms; velocities {t['derivatives']}). "
             f"Inertia backend {s['method']}.")
    return [("h1", f"Inertial coupling report: {s['robot']}"), ("p", intro),
            *_table1(s), *_variation(s), *_couplings(s), *_models(s), *_poles(s)]


def render_markdown(blocks: list) -> str:
    """Markdown with figures referenced as ``figures/NAME``."""
    out = []
    for block in blocks:
        kind = block[0]
        if kind in ("h1", "h2"):
            out.append(("# " if kind == "h1" else "## ") + block[1])
        elif kind == "p":
            out.append(block[1])
        elif kind == "table":
            header, rows = block[1], block[2]
            cells = [[c.replace("|", "\\|") for c in row] for row in [header, *rows]]
            out.append("\n".join(["| " + " | ".join(cells[0]) + " |", "|" + "---|" * len(header),
                                  *("| " + " | ".join(r) + " |" for r in cells[1:])]))
        elif kind == "img":
            out.append(f"![{block[2]}](figures/{block[1]})\n\n*{block[2]}*")
    return "\n\n".join(out) + "\n"


def render_html(blocks: list, images: dict[str, bytes], title: str) -> str:
    """One self-contained HTML page: figures embedded as base64 PNG data URIs."""
    e = html.escape
    body = []
    for block in blocks:
        kind = block[0]
        if kind in ("h1", "h2", "p"):
            body.append(f"<{kind}>{e(block[1])}</{kind}>")
        elif kind == "table":
            head = "".join(f"<th>{e(h)}</th>" for h in block[1])
            rows = "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in block[2])
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        elif kind == "img":
            data = base64.b64encode(images[block[1]]).decode("ascii")
            body.append(f'<figure><img alt="{e(block[2])}" src="data:image/png;base64,{data}">'
                        f"<figcaption>{e(block[2])}</figcaption></figure>")
    style = ("body{font-family:sans-serif;max-width:70em;margin:2em auto;padding:0 1em}"
             "table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}"
             "td:first-child{text-align:left}img{max-width:100%}figcaption{font-style:italic;font-size:90%}")
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{e(title)}</title>'
            f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


def figures(s: dict, envelope, scale: np.ndarray, loci: list, labels: list[str]) -> dict[str, bytes]:
    """The four PNG figures of the report."""
    frame, names = s["frame"], s["joint_names"]
    symbol = "h_a" if frame == "paper" else "h"
    titles = [f"{symbol}{i + 1}{j + 1}" for i, j in envelope.elements]
    units = [s["units"][i][j] for i, j in envelope.elements]
    factor = np.array([scale[i, j] for i, j in envelope.elements])
    low, high = envelope.low * factor, envelope.high * factor
    c = s["coupling"]
    metric = s["thresholds"]["budget_metric"]
    errors = {m["name"]: np.array([np.nan if x is None else x for x in m[f"{metric}_percent"]]) for m in s["models"]}
    marks = [{b: np.array([complex(*p) for p in a["poles"][b]]) for b in ("min", "nominal", "max")}
             for a in s["controller"]["axes"]]
    return {
        "time-series.png": report_plots.time_series_png(envelope.t, np.minimum(low, high), np.maximum(low, high), titles, units),
        "couplings.png": report_plots.coupling_heatmap_png(np.array(c["k_max_abs"]), np.array(c["pair_share"]),
                                                           np.array(c["droppable"]), labels),
        "model-errors.png": report_plots.model_errors_png(errors, labels, s["thresholds"]["error_budget"], metric),
        "pole-spread.png": report_plots.pole_spread_png(loci, marks, [f"{i + 1} {n}" for i, n in enumerate(names)]),
    }


def render_report(summary: dict, images: dict[str, bytes]) -> Report:
    """Markdown, HTML, figures and summary.json as one :class:`Report`."""
    blocks = report_blocks(summary)
    files = {
        "report.md": render_markdown(blocks).encode("utf-8"),
        "report.html": render_html(blocks, images, f"Inertial coupling report: {summary['robot']}").encode("utf-8"),
        "summary.json": (json.dumps(summary, indent=1, allow_nan=False) + "\n").encode("utf-8"),
        **{f"figures/{name}": data for name, data in images.items()},
    }
    return Report(files=files, summary=summary)


def check_report_target(path: Path, *, inputs: Iterable[Path | str | None] = (), force: bool = False) -> None:
    """Refuse a target that exists and is not an earlier report (never overwrite other data).

    An earlier report is replaced only with ``force``, like every other output; a folder
    that holds one of ``inputs`` is never replaced.
    """
    if path.exists() and not path.is_dir():
        raise OutputError(f"{path}: exists and is not a folder")
    if path.is_dir() and any(path.iterdir()) and not (path / MARKER).is_file():
        raise OutputError(f"{path}: folder exists and is not an inertia-study report (no {MARKER}); choose another -o")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{path}: cannot write: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"{path}: cannot write: folder {parent} is not writable")
    if path.is_dir():
        folder = path.resolve()
        for source in inputs:
            if source is not None and Path(source).exists() and folder in Path(source).resolve().parents:
                raise OutputError(f"{path}: replacing the report folder would delete the input file {source}")
        if any(path.iterdir()) and not force:
            raise OutputError(f"{path}: a report already exists there (use {{force}} to replace it)", parameters=("force",))


def write_report(path: Path, report: Report) -> None:
    """Write the report folder: built beside ``path``, then renamed into place (an earlier report is replaced)."""
    check_report_target(path, force=True)
    with atomic_folder(path) as folder:
        for name, data in report.files.items():
            target = folder / name
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)


def build_report(
    study, *, frame: str = "paper", bandwidth: float, damping: float, controller: str = "pd", integral_ratio: float = 1.0
) -> Report:
    """The whole report of a coupling study; Table 1 and the time plots in ``frame``."""
    from inertia_study.control.summary import coupling_summary, pole_loci, report_tuning

    tuning = report_tuning(study, bandwidth=bandwidth, damping=damping, controller=controller, integral_ratio=integral_ratio)
    summary = coupling_summary(study, frame=frame, tuning=tuning)
    labels = [str(i + 1) for i in range(study.robot.n)]
    scale = study.robot.drives.scale(frame)
    images = figures(summary, study.envelope, scale, pole_loci(study, *tuning), labels)
    return render_report(summary, images)
