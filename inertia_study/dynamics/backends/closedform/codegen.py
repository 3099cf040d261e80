"""Straight-line code for a closed-form inertia matrix: common subexpressions, numpy and C.

A :class:`Program` is a list of single operations (``t = a * b``, ``t = a + b``, ``t = a - b``)
on the joint functions (``C_j = cos q_j``, ``S_j = sin q_j``, ``Q_j = q_j``), numeric
constants and earlier results, ending in one operand per matrix element. Its cost is exact:
one operation per line (a negation or a copy is free). Two ways to build it are tried and
the cheaper kept:

* ``monomials`` (VIBRAN's scheme): a dictionary of the monomials, each one variable times an
  earlier monomial, then every element as ``sum c_t m_t``;
* ``horner``: multivariate Horner, ``P = P_0 + x P_1`` with x the variable in most terms,
  applied recursively, with every sub-polynomial (and every monomial) built once for all
  elements.

Before that, the terms whose coefficients are rounding noise of the float constants are
dropped (:func:`prune`), within a budget that bounds the error.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from inertia_study.dynamics.backends.closedform.derive import ClosedForm

PRUNE = 1e-13  # dropped terms sum to at most this fraction of an element's largest coefficient


def prune(terms: dict[tuple[int, ...], float], budget: float = PRUNE) -> dict[tuple[int, ...], float]:
    """``terms`` without the smallest ones whose magnitudes add up to ``budget * max |c|``.

    Joint functions are cosines, sines (``|x| <= 1``) and prismatic positions (taken as
    ``|q| <= 1 m`` here), so the dropped part changes the element by at most that much.
    """
    if not terms:
        return {}
    order = sorted(terms, key=lambda m: abs(terms[m]))
    allowance = budget * abs(terms[order[-1]])
    kept = dict(terms)
    spent = 0.0
    for monom in order:
        spent += abs(terms[monom])
        if spent > allowance:
            break
        del kept[monom]
    return kept


@dataclass
class Program:
    """Straight-line code: ``lines`` of ``(name, op, a, b)`` with op in ``* + - neg``."""

    variables: tuple[str, ...]
    sources: tuple[tuple[int, str], ...]
    n: int
    lines: list[tuple[str, str, str, str]] = field(default_factory=list)
    results: dict[tuple[int, int], str] = field(default_factory=dict)
    used: set[str] = field(default_factory=set)
    _memo: dict = field(default_factory=dict)

    @property
    def multiplications(self) -> int:
        """Multiplications per sample."""
        return sum(op == "*" for _, op, _, _ in self.lines)

    @property
    def additions(self) -> int:
        """Additions and subtractions per sample."""
        return sum(op in "+-" for _, op, _, _ in self.lines)

    @property
    def trig(self) -> int:
        """Sines and cosines per sample."""
        return sum(kind in ("cos", "sin") for name, (_, kind) in zip(self.variables, self.sources, strict=True)
                   if name in self.used)

    def emit(self, op: str, a: str, b: str = "") -> str:
        """Append one operation (or reuse an identical one); return its name."""
        key = (op, a, b) if op in ("-", "neg") else (op, *sorted((a, b)))
        if key in self._memo:
            return self._memo[key]
        for operand in (a, b):
            if operand in self.variables:
                self.used.add(operand)
        name = f"t{len(self.lines)}"
        self.lines.append((name, op, a, b))
        self._memo[key] = name
        return name

    def variable(self, index: int) -> str:
        """The name of variable ``index``."""
        return self.variables[index]


def literal(c: float) -> str:
    """A float as code (round-trip exact)."""
    return repr(float(c))


def _is_literal(operand: str) -> bool:
    return operand[0].isdigit() or operand[0] == "-"


class _Builder:
    """Builds a :class:`Program` from polynomials, sharing monomials and sub-polynomials."""

    def __init__(self, program: Program) -> None:
        self.p = program
        self.monomials: dict[tuple[int, ...], str] = {}

    def monomial(self, m: tuple[int, ...]) -> str | None:
        """The operand of monomial ``m`` (None for the constant monomial)."""
        if not any(m):
            return None
        if m in self.monomials:
            return self.monomials[m]
        if sum(m) == 1:
            name = self.p.variable(m.index(1))
            self.p.used.add(name)
        else:  # one variable times a smaller monomial, preferring one already built
            options = [k for k, e in enumerate(m) if e]
            k = next((k for k in options if self._less(m, k) in self.monomials), options[-1])
            rest = self.monomial(self._less(m, k))
            assert rest is not None  # m has degree 2 or more: the rest is not the constant monomial
            name = self.p.emit("*", self.p.variable(k), rest)
        self.monomials[m] = name
        return name

    @staticmethod
    def _less(m: tuple[int, ...], k: int) -> tuple[int, ...]:
        return m[:k] + (m[k] - 1,) + m[k + 1:]

    def term(self, m: tuple[int, ...], c: float) -> tuple[str, bool]:
        """``(operand, negative)`` with ``c m = (-1)^negative operand``."""
        base = self.monomial(m)
        if base is None:
            return literal(abs(c)), c < 0
        if abs(c) == 1.0:
            return base, c < 0
        return self.p.emit("*", literal(abs(c)), base), c < 0

    def total(self, parts: list[tuple[str, bool]]) -> str:
        """The sum of signed operands."""
        parts = sorted(parts, key=lambda part: part[1])  # a positive one first, if any
        acc, negative = parts[0]
        if negative:  # a negative constant is written as such; anything else negated (free)
            acc = literal(-float(acc)) if _is_literal(acc) else self.p.emit("neg", acc)
        for operand, neg in parts[1:]:
            acc = self.p.emit("-" if neg else "+", acc, operand)
        return acc

    def flat(self, terms: dict[tuple[int, ...], float]) -> str:
        """``sum c_t m_t`` with the monomial dictionary."""
        return self.total([self.term(m, c) for m, c in sorted(terms.items())])

    def horner(self, terms: dict[tuple[int, ...], float]) -> str:
        """Multivariate Horner form, each distinct sub-polynomial built once."""
        key = tuple(sorted(terms.items()))
        if key in self.p._memo:
            return self.p._memo[key]
        counts = [sum(1 for m in terms if m[k]) for k in range(len(self.p.variables))]
        k = max(range(len(counts)), key=lambda v: counts[v]) if counts else 0
        if not counts or counts[k] < 2:
            result = self.flat(terms)
        else:
            inner = {self._less(m, k): c for m, c in terms.items() if m[k]}
            rest = {m: c for m, c in terms.items() if not m[k]}
            product = self.p.emit("*", self.p.variable(k), self.horner(inner))
            result = self.total([(self.horner(rest), False), (product, False)]) if rest else product
        self.p._memo[key] = result
        return result


def build(form: ClosedForm, *, strategy: str, budget: float = PRUNE) -> Program:
    """The program of ``form`` with ``strategy`` ``monomials`` or ``horner``."""
    program = Program(form.variables, form.sources, form.n)
    builder = _Builder(program)
    for key in sorted(form.elements):
        terms = prune({m: float(c) for m, c in form.elements[key].items()}, budget)
        if terms:
            program.results[key] = builder.horner(terms) if strategy == "horner" else builder.flat(terms)
    return program


def best_program(form: ClosedForm, budget: float = PRUNE) -> tuple[str, Program]:
    """``(strategy, program)`` with the fewest operations."""
    programs = {s: build(form, strategy=s, budget=budget) for s in ("horner", "monomials")}
    strategy = min(programs, key=lambda s: (programs[s].multiplications + programs[s].additions, s))
    return strategy, programs[strategy]


def _expression(op: str, a: str, b: str) -> str:
    return f"-{a}" if op == "neg" else f"{a} {op} {b}"


def python_source(program: Program, function: str, *, columns: bool) -> str:
    """A Python function ``(q, out)`` evaluating the program.

    With ``columns``, on whole columns of samples (``q`` ``(T, n)``, numpy); else on one
    sample (``q`` ``(n,)``), for numba.
    """
    at = ":, " if columns else ""  # index prefix of the sample axis
    lines = [f"def {function}(q, out):"]
    if columns:
        lines.append(f'    """H at every row of q (T, {program.n}) into out (T, {program.n}, {program.n}): generated."""')
    for name, (j, kind) in zip(program.variables, program.sources, strict=True):
        if name in program.used:
            value = {"cos": f"np.cos(q[{at}{j}])", "sin": f"np.sin(q[{at}{j}])", "q": f"q[{at}{j}]"}[kind]
            lines.append(f"    {name} = {value}")
    lines += [f"    {name} = {_expression(op, a, b)}" for name, op, a, b in program.lines]
    for i in range(program.n):
        for k in range(i, program.n):
            value = program.results.get((i, k), "0.0")
            lines.append(f"    out[{at}{i}, {k}] = {value}")
            if k != i:
                lines.append(f"    out[{at}{k}, {i}] = out[{at}{i}, {k}]")
    return "\n".join(lines) + "\n"


def numpy_source(program: Program, function: str = "inertia_matrix") -> str:
    """A Python function ``(q, out)`` evaluating the program on whole columns of samples."""
    return python_source(program, function, columns=True)


def scalar_source(program: Program, function: str = "inertia_sample") -> str:
    """A Python function ``(q, out)`` for one sample (``q`` ``(n,)``), for numba."""
    return python_source(program, function, columns=False)


def c_source(program: Program, function: str = "inertia_matrix") -> str:
    """C99 source of ``void function(long T, const double *q, double *out)`` (row-major)."""
    n = program.n
    body = []
    for name, (j, kind) in zip(program.variables, program.sources, strict=True):
        if name in program.used:
            value = {"cos": f"cos(x[{j}])", "sin": f"sin(x[{j}])", "q": f"x[{j}]"}[kind]
            body.append(f"        const double {name} = {value};")
    body += [f"        const double {name} = {_expression(op, a, b)};" for name, op, a, b in program.lines]
    for i in range(n):
        for k in range(i, n):
            value = program.results.get((i, k), "0.0")
            body.append(f"        o[{i * n + k}] = {value};")
            if k != i:
                body.append(f"        o[{k * n + i}] = o[{i * n + k}];")
    return "\n".join([
        "/* Generated by inertia-study: closed-form joint-space inertia matrix (Uicker-Kahn). */",
        "#include <math.h>",
        "",
        f"void {function}(long T, const double *q, double *out)",
        "{",
        "    for (long s = 0; s < T; ++s) {",
        f"        const double *x = q + s * {n};",
        f"        double *o = out + s * {n * n};",
        *body,
        "    }",
        "}",
        "",
    ])
