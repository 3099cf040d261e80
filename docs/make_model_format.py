"""Writes the example in docs/model-format.md ("Using it") from the code, so it cannot drift.

    .venv/bin/python docs/make_model_format.py           # rewrite the block in docs/model-format.md
    .venv/bin/python docs/make_model_format.py --check   # exit 1 if the file differs from what it would write

Runs what the page describes, `inertia-study export -o MODEL.json` on the shipped RL15 demo
program, loads the file with `inertia_study.load_model` and prints each value the example
shows. The block sits between the two MARKER comments; tests/test_docs.py checks it.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

DOCS = Path(__file__).resolve().parent
PAGE = DOCS / "model-format.md"
BEGIN = "<!-- begin: written by docs/make_model_format.py -->"
END = "<!-- end: written by docs/make_model_format.py -->"
AXIS = "A1"
DEMO = DOCS.parent / "trajectories" / "rl15-demo.csv"
POINT = 2


def g(x: float) -> str:
    """Four significant digits, as the page prints them."""
    return f"{x:.4g}"


def polynomial(coefficients, variable: str) -> str:
    """``0.01154 s^2 + 0.5 s`` from the highest power down, zero terms left out."""
    coefficients = [float(c) for c in np.atleast_1d(np.squeeze(coefficients))]
    order = len(coefficients) - 1
    terms = []
    for k, c in enumerate(coefficients):
        if c == 0:
            continue
        power = order - k
        base = variable if power == 1 else f"{variable}^{power}" if power else ""
        number = "" if (abs(c) == 1 and base) else g(abs(c))
        terms.append(("-" if c < 0 else "+", f"{number} {base}".strip()))
    if not terms:
        return "0"
    text = ("-" if terms[0][0] == "-" else "") + terms[0][1]
    return text + "".join(f" {sign} {term}" for sign, term in terms[1:])


def transfer(system, variable: str) -> str:
    """``(num) / (den)`` of a SISO transfer function."""
    num, den = system.num[0][0], system.den[0][0]
    top, bottom = polynomial(num, variable), polynomial(den, variable)
    wrap = lambda text: text if " " not in text else f"({text})"  # noqa: E731
    return f"{wrap(top)} / {wrap(bottom)}"


def complex_list(poles) -> str:
    """``[-31.6-42.87j, -31.6+42.87j]``."""
    return "[" + ", ".join(f"{g(p.real)}{'+' if p.imag >= 0 else '-'}{g(abs(p.imag))}j" for p in sorted(poles, key=lambda p: p.imag)) + "]"


def margins_text(m, *, full: bool = True) -> str:
    """``Margins(gain_margin=11.16, phase_margin=47.8, ...)``."""
    head = f"Margins(gain_margin={g(m.gain_margin)}, phase_margin={m.phase_margin:.1f}"
    if not full:
        return head + ", ...)"
    return head + f", phase_crossover={g(m.phase_crossover)}, gain_crossover={m.gain_crossover:.1f})"


def pole_list(poles) -> str:
    """Poles, real ones as plain numbers, the rest as complex, from the most negative real part."""
    items = []
    for p in sorted(poles, key=lambda p: (p.real, p.imag)):
        items.append(g(p.real) if abs(p.imag) < 1e-9 * max(1.0, abs(p.real)) else
                     f"{g(p.real)}{'+' if p.imag >= 0 else '-'}{g(abs(p.imag))}j")
    return "[" + ", ".join(items) + "]"


def example(model_path: Path) -> str:
    """The fenced Python example, every number from ``load_model(model_path)``."""
    import inertia_study

    model = inertia_study.load_model(model_path)
    a = model.axis(AXIS)
    x = AXIS.lower()
    gains, point = a.gains, model.points[POINT]
    inertia = ", ".join(f"'{b}': {a.inertia[b]:.4g}" for b in ("min", "nominal", "max"))
    names = model.joint_names
    plant = model.plant(POINT)
    n = len(names)
    cost = a.continuous_margins["max"].phase_margin - a.margins["max"].phase_margin
    lines = [
        "import inertia_study",
        "import control as ct",
        "",
        'model = inertia_study.load_model("MODEL.json")   # or bandwidth_hz=, damping=, controller=, filter_ratio= to re-tune',
        f"model             # {model!r}",
        f'{x} = model.axis("{AXIS}")                            # or model.axis(0): axes by name or 0-based index',
        f"{x}.gear_ratio     # {a.gear_ratio!r}: motor angle = r x joint angle, joint torque = r x motor torque",
        f"{x}.inertia        # {{{inertia}}}  [kg m^2, motor side]",
        f"{x}.plant[\"max\"]   # TransferFunction {transfer(a.plant['max'], 's')}, input 'tau_{AXIS}', output 'theta_{AXIS}'",
        f"{x}.sampled[\"nominal\"]        # zero-order hold at dt, the control period ({1e3 * model.dt:g} ms)",
        f"{x}.gains          # Gains(kp={g(gains.kp)}, kd={g(gains.kd)}, ki={g(gains.ki)}, tf={g(gains.tf)})  "
        f"{model.kind.upper()} for {model.bandwidth / (2 * np.pi):.3g} Hz, damping {model.damping:g} on the nominal J",
        f"{x}.controller     # {transfer(a.controller, 's')}: kp + kd s / (tf s + 1), proper",
        f"{x}.sampled_controller        # Tustin at dt, then one period of computation delay "
        f"(states {', '.join(a.sampled_controller.state_labels)})",
        f"{x}.continuous_poles[\"max\"]   # {pole_list(a.continuous_poles['max'])}   same gains at the largest inertia",
        f"{x}.poles[\"max\"]   # {pole_list(a.poles['max'])}  the sampled loop's, as ln(z) / dt",
        f"{x}.margins[\"max\"] # {margins_text(a.margins['max'])}  sampled",
        f"{x}.continuous_margins[\"max\"] # {margins_text(a.continuous_margins['max'], full=False)}: the sampling and "
        f"delay cost {cost:.0f} deg",
        f"{x}.closed_loop[\"min\"], {x}.sampled_loop[\"min\"], {x}.bandwidth[\"min\"]   # C G / (1 + C G), -3 dB bandwidth [rad/s]",
        f"model.points[{POINT}]   # {point!r}",
        f"P = model.plant({POINT})                # coupled MIMO plant: inputs tau_{names[0]}..tau_{names[-1]}, outputs "
        f"theta_{names[0]}..theta_{names[-1]}, {plant.nstates} states",
        f"C = model.controller()            # decentralised controller: inputs e_{names[0]}.., outputs tau_{names[0]}.., proper",
        f"T = model.closed_loop({POINT})          # ct.interconnect of P, C and e = theta_ref - theta: inputs theta_ref_{names[0]}..",
        f"Td = model.closed_loop({POINT}, discrete=True)    # all sampled at dt: ZOH plant, Tustin controller, one period of delay",
        "ct.ss(T), ct.step_response(Td), ct.poles(Td)           # plain python-control from here",
        f"model.plant({POINT}, masked=True, discrete=True)            # the exported mask applied to M, ZOH at dt",
    ]
    assert plant.nstates == 2 * n
    return "```python\n" + "\n".join(lines) + "\n```"


def block() -> str:
    """The text between (and including) the markers, from a fresh export of the demo."""
    from typer.testing import CliRunner

    from inertia_study.cli import app

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "MODEL.json"
        result = CliRunner().invoke(app, ["--quiet", "export", "-o", str(path), "--trajectory", str(DEMO)])
        if result.exit_code != 0:
            raise SystemExit(f"export failed: {result.output}")
        text = example(path)
    return (f"{BEGIN}\n{text}\n\n(Numbers from the RL15 demo: `inertia-study export -o MODEL.json "
            f"--trajectory trajectories/{DEMO.name}`.)\n{END}")


def rewritten(page: str, new_block: str) -> str:
    """``page`` with its marked block replaced by ``new_block``."""
    start, stop = page.index(BEGIN), page.index(END) + len(END)
    return page[:start] + new_block + page[stop:]


def main(argv: list[str]) -> int:
    """Rewrite the page, or with ``--check`` say whether it is current."""
    page = PAGE.read_text()
    new = rewritten(page, block())
    if "--check" in argv:
        if new != page:
            print(f"{PAGE} is out of date: run python docs/make_model_format.py", file=sys.stderr)
            return 1
        return 0
    PAGE.write_text(new)
    print(f"wrote {PAGE}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
