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
POINT = 1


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


def example(model_path: Path) -> str:
    """The fenced Python example, every number from ``load_model(model_path)``."""
    import inertia_study

    model = inertia_study.load_model(model_path)
    a = model.axis(AXIS)
    gains, margins, point = a.gains, a.margins["max"], model.points[POINT]
    inertia = ", ".join(f"'{b}': {a.inertia[b]:.4g}" for b in ("min", "nominal", "max"))
    coupled = model.coupled(POINT)
    n = len(model.joint_names)
    lines = [
        "import inertia_study",
        "",
        'model = inertia_study.load_model("MODEL.json")        # or bandwidth=, damping=, controller= to re-tune',
        f'{AXIS.lower()} = model.axis("{AXIS}")',
        f"{AXIS.lower()}.gear_ratio     # {a.gear_ratio:g}: motor angle = r x joint angle, joint torque = r x motor torque",
        f"{AXIS.lower()}.inertia        # {{{inertia}}}  [kg m^2, motor side]",
        f"{AXIS.lower()}.plant[\"max\"]   # TransferFunction {transfer(a.plant['max'], 's')}, input 'tau_{AXIS}', "
        f"output 'theta_{AXIS}'",
        f"{AXIS.lower()}.sampled[\"nominal\"]        # zero-order hold at dt ({model.dt:g} s): "
        f"{transfer(a.sampled['nominal'], 'z')}",
        f"{AXIS.lower()}.gains          # Gains(kp={g(gains.kp)}, kd={g(gains.kd)}, ki={g(gains.ki)})  "
        f"{model.controller.upper()} for {model.bandwidth / (2 * np.pi):.3g} Hz, damping {model.damping:g} on the nominal J",
        f"{AXIS.lower()}.poles[\"max\"]   # {complex_list(a.poles['max'])}   same gains at the largest inertia",
        f"{AXIS.lower()}.margins[\"max\"] # Margins(gain_margin={g(margins.gain_margin)}, phase_margin="
        f"{margins.phase_margin:.1f}, phase_crossover={g(margins.phase_crossover)}, gain_crossover={margins.gain_crossover:.1f})",
        f"{AXIS.lower()}.closed_loop[\"min\"], {AXIS.lower()}.bandwidth[\"min\"]            # C G / (1 + C G), "
        "-3 dB bandwidth [rad/s]",
        f"model.points[{POINT}].reason       # {point.reason!r} (t = {point.t:g} s)",
        f"model.coupled({POINT})                    # StateSpace, {coupled.nstates} states theta_{model.joint_names[0]}.. "
        f"omega_{model.joint_names[-1]}, inputs tau_*, outputs theta_*",
        f"model.coupled({POINT}, masked=True, sampled=True)           # the exported mask applied to M, ZOH at dt",
    ]
    assert coupled.nstates == 2 * n
    return "```python\n" + "\n".join(lines) + "\n```"


def block() -> str:
    """The text between (and including) the markers, from a fresh export of the demo."""
    from typer.testing import CliRunner

    from inertia_study.cli import app

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "MODEL.json"
        result = CliRunner().invoke(app, ["--quiet", "export", "-o", str(path)])
        if result.exit_code != 0:
            raise SystemExit(f"export failed: {result.output}")
        text = example(path)
    return f"{BEGIN}\n{text}\n\n(Numbers from the RL15 demo: `inertia-study export -o MODEL.json`.)\n{END}"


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
