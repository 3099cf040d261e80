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

from inertia_study.control.tuning import FILTER_RATIO
from inertia_study.errors import OutputError
from inertia_study.io.tables import ZERO, fmt
from inertia_study.io.writers import report_plots
from inertia_study.io.writers.outputs import atomic_folder, nearest_existing
from inertia_study.version import __version__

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
              f"damping {c['damping']:g}, its derivative filtered (the filter's closed-loop pole at "
              f"{_pct(c.get('filter_ratio'))} times that frequency); the same gains at the largest and smallest "
              "inertia along the trajectory."),
        ("table", ["axis", f"J min [{unit}]", "J nominal", "J max", "kp", "kd", "w_n at J max .. J min [rad/s]",
                   "damping at J max .. J min"], rows),
        ("img", "pole-spread.png", "Closed-loop poles as the inertia sweeps from its minimum to its maximum"),
    ]


def bounds_entry(bounds, frame: str, joint_names: list[str], drives) -> dict:
    """The report summary's ``bounds``: link-frame :class:`~inertia_study.analysis.bounds.WorkspaceBounds` in ``frame``."""
    referred = bounds.referred(drives, frame).inertia
    n = len(joint_names)
    keep = np.triu(np.ones((n, n), dtype=bool))
    gap = np.nan_to_num(bounds.inertia.gap())[keep]
    return {
        "frame": frame,
        "samples": bounds.samples,
        "seed": bounds.seed,
        "held": [name for name, held in zip(joint_names, bounds.held, strict=True) if held],
        "max_abs": [[float(x) for x in row] for row in referred.max_abs],
        "min": [[float(x) for x in row] for row in referred.min],
        "max": [[float(x) for x in row] for row in referred.max],
        "largest_gap": float(gap.max(initial=0.0)),
    }


def _bounds(s: dict) -> list:
    """Table 1 over the whole box of joint limits, and how much of each axis' range the trajectory uses."""
    if "bounds" not in s:
        return []
    b, names, d = s["bounds"], s["joint_names"], s["diagonal"]
    n = len(names)
    scale = float(np.abs(np.array(b["max_abs"])).max())
    symbol = "h_a" if b["frame"] == "paper" else "h"
    rows = [[str(i + 1)] + ["" if (b["frame"] != "paper" and j < i) else _small(b["max_abs"][i][j], scale) for j in range(n)]
            for i in range(n)]
    held = f"; H does not depend on {', '.join(b['held'])}, held fixed" if b["held"] else ""
    span = [b["max"][i][i] - b["min"][i][i] for i in range(n)]
    used = [[_label(i, names), fmt(d["min"][i]), fmt(d["max"][i]), fmt(b["min"][i][i]), fmt(b["max"][i][i]),
             "-" if span[i] <= ZERO * scale else f"{(d['max'][i] - d['min'][i]) / span[i]:.0%}", s["units"][i][i]]
            for i in range(n)]
    return [
        ("h2", "Bounds over the workspace"),
        ("p", f"Over the whole box of joint limits, not only this trajectory: {b['samples']} Sobol points, then local "
              f"refinement of every extreme{held}. Each value is reached in the box, so the true range is at least this "
              f"wide; refinement moved a sampled extreme by at most {b['largest_gap']:.2%} of its range (docs/bounds.md)."),
        ("table", [f"max |{symbol}ij|", *[str(j + 1) for j in range(n)]], rows),
        ("table", ["axis", "trajectory min", "trajectory max", "workspace min", "workspace max", "range used", "unit"], used),
    ]


_CHECK = {True: "ok", False: "FAIL", None: "-"}


def _limit(value, limit, margin) -> str:
    if value is None:
        return "-"
    return fmt(value) if limit is None else f"{fmt(value)} / {fmt(limit)} ({100 * margin:+.3g} %)"


def _torques(s: dict) -> list:
    t, names = s.get("torque"), s["joint_names"]
    if t is None:
        return []
    labels = [_label(i, names) for i in range(len(names))]
    parts = list(t["parts"])
    scale = max(max(t["link"]["peak"]), *(max(t["parts"][p]["peak"]) for p in parts))
    rows = [[labels[i], _small(t["link"]["peak"][i], scale), _small(t["link"]["rms"][i], scale),
             *(_small(t["parts"][p]["peak"][i], scale) for p in parts)] for i in range(len(names))]
    loads = f"gravity ({', '.join(f'{g:g}' for g in t['gravity'])}) m/s^2"
    if t["wrench"] is not None:
        w = t["wrench"]
        loads += (f"; the tool exerts f = ({', '.join(f'{x:g}' for x in w['force'])}) N and m = "
                  f"({', '.join(f'{x:g}' for x in w['moment'])}) N m on its environment (world axes, at {w['frame']})")
    checks = []
    for c in s["drive_check"]:
        m = c["margins"]
        checks.append([labels[c["axis"] - 1], _limit(c["peak_motor_torque"], c["max_torque"], m["peak_torque"]),
                       _limit(c["rms_motor_torque"], c["rated_torque"], m["rms_torque"]),
                       _limit(c["peak_motor_speed_rpm"], c["max_speed_rpm"], m["speed"]),
                       _limit(c["inertia_ratio"], c["max_inertia_ratio"], m["inertia_ratio"]),
                       fmt(c["peak_power"]), _CHECK[c["ok"]]])
    missing = [reason for c in s["drive_check"] for reason in c["not_checked"]]
    blocks = [
        ("h2", "Joint torques and drive check"),
        ("p", f"tau = H qdd + C qd + g + tau_friction + J^T k_e along the trajectory (docs/torques.md); {loads}. "
              "Link side, N m (N for a prismatic axis); peak = max |tau|, and each part peaks at its own time."),
        ("table", ["axis", "peak", "RMS", *[f"peak {p.replace('_', ' ')}" for p in parts]], rows),
        ("p", "Motor side (gearbox efficiency applied, rotor and motor friction before the gearbox): each value "
              "against the drive's limit, margin = 1 - value / limit; the load-to-rotor inertia ratio "
              "max_t (H_rigid,ii / r_i^2) / J_m,i against a sizing rule of thumb."),
        ("table", ["axis", "peak tau_m / max [N m]", "RMS tau_m / rated [N m]", "peak speed / max [rpm]",
                   "inertia ratio / limit", "peak power [W]", "check"], checks),
    ]
    if missing:
        blocks.append(("p", "Not checked: " + "; ".join(missing) + "."))
    c = s["coupling"]
    if c.get("share_required_max") is not None:
        n = len(names)
        pairs = sorted(((i, j) for i in range(n) for j in range(n) if i != j),
                       key=lambda ij: -(c["share_required_max"][ij[0]][ij[1]] or 0.0))[:2 * n]
        rows = [[f"{i + 1}-{j + 1}", _pct(100 * c["share_required_max"][i][j]), _pct(100 * c["share_required_rms"][i][j]),
                 _pct(100 * c["share_max"][i][j])] for i, j in pairs]
        blocks += [
            ("p", "Coupling torques h_ij qdd_j against the total torque axis i needs along the trajectory (not only "
                  "against the rated torque): the largest shares."),
            ("table", ["pair i-j", "max |h_ij qdd_j| / max |tau_i| [%]", "RMS / RMS tau_i [%]", "% ref i"], rows),
        ]
    return blocks


def _sweep(s: dict) -> list:
    sweep = s.get("payload_sweep")
    if not sweep:
        return []
    names, points = s["joint_names"], sweep["points"]
    header = ["", *(f"{p['mass']:g} kg" for p in points)]
    rows = []
    for i in range(len(names)):
        rows.append([f"{_label(i, names)}: max/min", *(f"{p['diagonal']['ratio'][i]:.4f} ({p['diagonal']['variation'][i]})"
                                                       for p in points)])
    for i in range(len(names)):
        rows.append([f"{_label(i, names)}: max h_{i + 1}{i + 1}", *(fmt(p["diagonal"]["max"][i]) for p in points)])
    for k in range(max(len(p["largest_couplings"]) for p in points)):
        rows.append([f"coupling #{k + 1} (pair, max |k|, share)", *(
            "-" if k >= len(p["largest_couplings"]) else
            "{}-{}, {:.3g}, {} %".format(*p["largest_couplings"][k]["pair"], p["largest_couplings"][k]["k_max"] or 0.0,
                                         _pct(100 * (p["largest_couplings"][k]["share"] or 0.0)))
            for p in points)])
    rows.append(["recommended model", *(p["recommended"]["label"] for p in points)])
    if any(p["drive_check"] for p in points):
        for i in range(len(names)):
            rows.append([f"{_label(i, names)}: peak tau_m / max", *(
                _limit(p["drive_check"][i]["peak_motor_torque"], p["drive_check"][i]["max_torque"],
                       p["drive_check"][i]["margins"]["peak_torque"]) + f" {_CHECK[p['drive_check'][i]['ok']]}"
                for p in points)])
    return [
        ("h2", "Payload sweep"),
        ("p", f"The whole study rerun for each payload mass along the same trajectory ({sweep['frame']} frame for the "
              "diagonal); the payload keeps its centre of mass, its inertia scales with the mass."),
        ("table", header, rows),
    ]


def _closed_loop(s: dict) -> list:
    c = s.get("closed_loop")
    if c is None:
        return []
    names, ctl = s["joint_names"], c["controller"]
    rows = []
    for m in c["models"]:
        errors = [_pct(None if x is None else 1e3 * x) for x in m["max_error"]]
        rows.append([m["label"], str(m["kept_pairs"]), *errors, _pct(m["tool_error_mm"]["max"]),
                     _pct(m["tool_error_mm"]["rms"]), f"{sum(m['saturated_s']):.3g}", "yes" if m["within_budget"] else "no"])
    label = {m["name"]: m["label"] for m in c["models"]}
    budget = c["tool_budget_mm"]
    if c["recommended_within_budget"]:
        verdict = (f"Recommended in closed loop (the simplest model whose worst tool error stays within {budget:g} mm and "
                   f"whose motors all leave saturation): {label[c['recommended']]}: {c['statement']}.")
    else:
        verdict = (f"No model keeps the worst tool error within {budget:g} mm, not even the full model: "
                   f"{c['statement']}; the controller, not the inertia model, limits the tracking.")
    torque = c["torque_recommended"]
    within = next(m["within_budget"] for m in c["models"] if m["name"] == torque)
    agree = ("The torque-error budget of the simplified models recommends the same model." if torque == c["recommended"]
             else f"The torque-error budget recommends {label[torque]}, which {'is' if within else 'is NOT'} within the "
                  f"{budget:g} mm budget in closed loop: {c['torque_statement']}.")
    if c["monotone"] and not c["containments"]:
        order = "No model is reported better than a model it contains (one that keeps every term it keeps)."
    else:
        order = " ".join(
            f"{label[x['larger']]} keeps every term of {label[x['smaller']]} yet tracks {x['excess_mm']:.3g} mm worse: "
            + ("equal within 1 %, the resolution of the comparison." if x["equal"] else
               "the terms it adds happen to offset part of the error the others leave (errors of opposite sign).")
            for x in c["containments"])
    warnings = [("p", f"Warning, model {m['name']}: {w}.") for m in c["models"] for w in m["warnings"]]
    peak = [[m["label"], *(_pct(x) for x in m["peak_motor_torque"]),
             *(f"{x:.3g}" for x in m["saturated_s"])] for m in c["models"]]
    return [
        ("h2", "Closed loop"),
        ("p", f"Each model's feedforward H_s(q_ref) qdd_ref + {c['compensation']} compensation"
              f"{' + friction' if c['friction_compensation'] else ''}, with the same decentralised "
              f"{ctl['kind'].upper()} ({ctl['bandwidth_hz']:.4g} Hz, damping {ctl['damping']:g}, derivative filter ratio "
              f"{_pct(ctl['filter_ratio'])}, tuned in the {ctl['frame']} frame), sampled every "
              f"{1e3 * c['control_period']:g} ms (Tustin, zero-order hold, {ctl['delay_periods']} period of computation "
              f"delay), on the full nonlinear robot (Pinocchio's dynamics, rotor inertia, friction, each motor's peak "
              f"torque) for {c['duration_s']:.4g} s. Joint errors in mrad; tool error at the origin of frame "
              f"{c['tool_frame']!r} in mm (docs/simulation.md)."),
        ("table", ["model", "pairs kept", *[f"{i + 1} {names[i]} [mrad]" for i in range(len(names))], "tool max [mm]",
                   "tool rms [mm]", "saturated [s]", f"within {budget:g} mm"], rows),
        ("p", verdict), ("p", agree), ("p", order), *warnings,
        ("table", ["model", *[f"peak motor torque {i + 1} [N m]" for i in range(len(names))],
                   *[f"saturated {i + 1} [s]" for i in range(len(names))]], peak),
        ("img", "closed-loop.png", "Tool error of each model over time (largest in each bucket of samples), and the budget"),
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
    if s.get("payload"):
        intro += f" Payload {s['payload']['description']} in frame {s['payload']['frame']}."
    run = s.get("run") or {}
    made = f"Made by {run.get('tool', 'inertia-study')} {run.get('tool_version', '')}".rstrip()
    made += f": {run['command_line']}" if run.get("command_line") else "."
    return [("h1", f"Inertial coupling report: {s['robot']}"), ("p", intro), ("p", made),
            *_table1(s), *_variation(s), *_bounds(s), *_couplings(s), *_models(s), *_poles(s), *_torques(s), *_sweep(s),
            *_closed_loop(s)]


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


def figure_title(s: dict, what: str) -> str:
    """``what: robot, FRAME frame, trajectory SOURCE``: every figure says what it shows."""
    return f"{what}: {s['robot']}, {s['frame']} frame, trajectory {Path(str(s['trajectory']['source'])).name}"


def figures(s: dict, envelope, scale: np.ndarray, loci: list, labels: list[str]) -> dict[str, bytes]:
    """The four PNG figures of the report.

    In the paper frame ``h_aij = h_ij / r_i`` differs from ``h_aji``: a coupling's panel draws
    both (the envelope of ``h_ij``, scaled by each row's ratio).
    """
    frame, names = s["frame"], s["joint_names"]
    symbol = "h_a" if frame == "paper" else "h"
    titles = [f"{symbol}{i + 1}{j + 1}" for i, j in envelope.elements]
    units = [s["units"][i][j] for i, j in envelope.elements]
    factor = np.array([scale[i, j] for i, j in envelope.elements])
    low, high = envelope.low * factor, envelope.high * factor
    partner = {}
    if frame == "paper":
        for k, (i, j) in enumerate(envelope.elements):
            if i != j:
                a, b = envelope.low[:, k] * scale[j, i], envelope.high[:, k] * scale[j, i]
                partner[k] = (np.minimum(a, b), np.maximum(a, b), f"{symbol}{j + 1}{i + 1}")
                if s["units"][j][i] != units[k]:
                    units[k] = f"{units[k]} / {s['units'][j][i]}"
    c = s["coupling"]
    metric = s["thresholds"]["budget_metric"]
    errors = {m["name"]: np.array([np.nan if x is None else x for x in m[f"{metric}_percent"]]) for m in s["models"]}
    marks = [{b: np.array([complex(*p) for p in a["poles"][b]]) for b in ("min", "nominal", "max")}
             for a in s["controller"]["axes"]]
    return {
        "time-series.png": report_plots.time_series_png(
            envelope.t, np.minimum(low, high), np.maximum(low, high), titles, units, partner=partner,
            title=figure_title(s, "The diagonal and the largest couplings over time")),
        "couplings.png": report_plots.coupling_heatmap_png(
            np.array(c["k_max_abs"]), np.array(c["pair_share"]), np.array(c["droppable"]), labels,
            title=figure_title(s, "Couplings")),
        "model-errors.png": report_plots.model_errors_png(
            errors, labels, s["thresholds"]["error_budget"], metric,
            title=figure_title(s, f"{metric} torque error of the simplified models")),
        "pole-spread.png": report_plots.pole_spread_png(
            loci, marks, [f"{i + 1} {n}" for i, n in enumerate(names)],
            title=figure_title(s, "Closed-loop poles over the inertia range")),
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
    parent = nearest_existing(path.parent if str(path.parent) else Path("."))  # missing folders are created
    if not parent.is_dir():
        raise OutputError(f"{path}: cannot create the folder: {parent} is a file")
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


def closed_loop_figure(closed_loop, points: int = 2000) -> bytes:
    """The closed-loop figure: each model's tool error, the largest in each of at most ``points`` buckets."""
    t = closed_loop.reference.t
    step = max(1, -(-len(t) // points))
    errors = {}
    for run in closed_loop.runs:
        e = 1e3 * run.tool_error
        pad = (-len(e)) % step
        errors[run.name] = np.pad(e, (0, pad), mode="edge").reshape(-1, step).max(axis=1)
    labels = {run.name: run.label for run in closed_loop.runs}
    return report_plots.tool_error_png(t[::step], errors, labels, closed_loop.options.tool_budget_mm)


def build_report(
    study, *, frame: str = "paper", bandwidth_hz: float | None = None, damping: float, controller: str = "pd",
    integral_ratio: float = 1.0, filter_ratio: float = FILTER_RATIO, closed_loop=None, bandwidth: float | None = None,
    payload: dict | None = None, sweep: list | None = None, bounds=None, command_line: str | None = None,
) -> Report:
    """The whole report of a coupling study; Table 1 and the time plots in ``frame``.

    Args:
        study: the coupling study.
        frame: of Table 1 and the time plots.
        bandwidth_hz: the per-axis controllers' natural frequency [Hz] (default 10).
        damping: their damping ratio.
        controller: ``pd`` or ``pid``.
        integral_ratio: the PID's real pole at ``-integral_ratio * bandwidth``.
        filter_ratio: the derivative filter's closed-loop pole at ``-filter_ratio * bandwidth``.
        closed_loop: a :class:`~inertia_study.control.simulation.study.ClosedLoopStudy` of the
            same study, for the closed-loop section (None: no section).
        bandwidth: deprecated, the natural frequency in rad/s.
        payload: describes the payload the study's robot carries (``summary["payload"]``).
        sweep: the study per payload mass, ``(mass, CouplingStudy)``, tabulated side by side.
        bounds: link-frame workspace bounds of the same robot, for the section on them.
        command_line: the command that made it, shown in the report with the tool's version
            (``summary["run"]``).

    """
    from inertia_study.control.export import bandwidth_in_rad
    from inertia_study.control.simulation.study import closed_loop_summary
    from inertia_study.control.summary import coupling_summary, pole_loci, report_tuning, sweep_summary

    w = bandwidth_in_rad(bandwidth_hz, bandwidth, 10.0)
    tuning = report_tuning(study, bandwidth=w, damping=damping, controller=controller, integral_ratio=integral_ratio,
                           filter_ratio=filter_ratio)
    summary = coupling_summary(study, frame=frame, tuning=tuning)
    summary["payload"] = payload
    if sweep is not None:
        summary["payload_sweep"] = sweep_summary(sweep, frame=frame)
    if bounds is not None:
        summary["bounds"] = bounds_entry(bounds, frame, list(study.robot.joint_names), study.robot.drives)
    if closed_loop is not None:
        summary["closed_loop"] = closed_loop_summary(closed_loop, study.robot.joint_names)
    summary["run"] = {"tool": "inertia-study", "tool_version": __version__, "command_line": command_line}
    labels = [str(i + 1) for i in range(study.robot.n)]
    scale = study.robot.drives.scale(frame)
    images = figures(summary, study.envelope, scale, pole_loci(study, *tuning), labels)
    if closed_loop is not None:
        images["closed-loop.png"] = closed_loop_figure(closed_loop)
    return render_report(summary, images)
