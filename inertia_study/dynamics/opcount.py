"""Counting the arithmetic a backend really performs, by running its own code on a counting scalar.

The compiled kernels are plain Python functions compiled by numba; their ``py_func`` runs
the same source on object arrays. Filled with :class:`Counted` numbers (every model constant
and every coordinate), each ``*``, ``/``, ``+``, ``-`` the code executes is tallied, and the
values are carried along so the counted run can be checked against the compiled one.

Conventions: a division counts as a multiplication and a subtraction as an addition (as in
the papers' tables); a negation, a copy or a selection costs nothing; ``x ** k`` for an
integer ``k >= 2`` costs ``k - 1`` multiplications; ``sin`` and ``cos`` are tallied apart.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np


@dataclass
class Tally:
    """Operations counted so far."""

    mul: int = 0
    add: int = 0
    trig: int = 0

    def __sub__(self, other: Tally) -> Tally:
        return Tally(self.mul - other.mul, self.add - other.add, self.trig - other.trig)


TALLY = Tally()


@dataclass(frozen=True)
class Operations:
    """Arithmetic of one sample, stage by stage, and the H the counted run produced.

    Attributes:
        stages: ``{stage name: Tally}`` in execution order.
        H: the ``(n, n)`` matrix computed by the counted run (to check it against the kernel).

    """

    stages: dict[str, Tally]
    H: np.ndarray

    @property
    def total(self) -> Tally:
        """All stages together."""
        return Tally(sum(t.mul for t in self.stages.values()), sum(t.add for t in self.stages.values()),
                     sum(t.trig for t in self.stages.values()))


def _value(x):
    return x.value if isinstance(x, Counted) else x


class Counted:
    """A float that counts the operations done with it (in the global :data:`TALLY`).

    It has no ``__float__`` on purpose: storing it into a float array fails loudly instead
    of silently dropping the count; and no ordering, so value-dependent branches fail too.
    """

    __slots__ = ("value",)

    def __init__(self, value: float) -> None:
        self.value = float(value)

    def __add__(self, other):
        TALLY.add += 1
        return Counted(self.value + _value(other))

    __radd__ = __add__

    def __sub__(self, other):
        TALLY.add += 1
        return Counted(self.value - _value(other))

    def __rsub__(self, other):
        TALLY.add += 1
        return Counted(_value(other) - self.value)

    def __mul__(self, other):
        TALLY.mul += 1
        return Counted(self.value * _value(other))

    __rmul__ = __mul__

    def __truediv__(self, other):
        TALLY.mul += 1
        return Counted(self.value / _value(other))

    def __rtruediv__(self, other):
        TALLY.mul += 1
        return Counted(_value(other) / self.value)

    def __pow__(self, k):
        if not (isinstance(k, int) and k >= 1):
            raise TypeError(f"Counted ** {k!r}: only positive integer powers are counted")
        TALLY.mul += k - 1
        return Counted(self.value**k)

    def __neg__(self):
        return Counted(-self.value)

    def __pos__(self):
        return self

    def cos(self):
        """Cosine, counted as one trigonometric call."""
        TALLY.trig += 1
        return Counted(np.cos(self.value))

    def sin(self):
        """Sine, counted as one trigonometric call."""
        TALLY.trig += 1
        return Counted(np.sin(self.value))

    def __bool__(self):
        raise TypeError("a counted value must not decide a branch")

    def __repr__(self) -> str:
        return f"Counted({self.value!r})"


def counted(values) -> np.ndarray:
    """An object array of :class:`Counted` with the shape of ``values``."""
    values = np.asarray(values, dtype=float)
    out = np.empty(values.shape, dtype=object)
    for index, x in np.ndenumerate(values):
        out[index] = Counted(x)
    return out


def scratch(shape) -> np.ndarray:
    """An object array for intermediate results, filled with ``None``.

    Reading an unset entry then fails instead of counting an operation with a made-up zero.
    """
    return np.full(shape, None, dtype=object)


def values(array: np.ndarray) -> np.ndarray:
    """The float values of an object array (exact zeros where a plain ``0.0`` was stored)."""
    out = np.empty(array.shape)
    for index, x in np.ndenumerate(array):
        out[index] = _value(x) if x is not None else np.nan
    return out


@contextlib.contextmanager
def counting() -> Iterator[Tally]:
    """Count the operations done inside the block: yields a Tally filled in on exit."""
    start = Tally(TALLY.mul, TALLY.add, TALLY.trig)
    result = Tally()
    try:
        yield result
    finally:
        spent = TALLY - start
        result.mul, result.add, result.trig = spent.mul, spent.add, spent.trig


class _ObjectNumpy:
    """numpy, except that ``empty`` and ``zeros`` make object arrays.

    For kernels that allocate their own scratch: ``empty`` holds ``None``, ``zeros`` ``0.0``.
    """

    def __getattr__(self, name):
        return getattr(np, name)

    @staticmethod
    def empty(shape, dtype=None):
        return scratch(shape)

    @staticmethod
    def zeros(shape, dtype=None):
        return np.full(shape, 0.0, dtype=object)


@contextlib.contextmanager
def python_mode(*modules, object_numpy: bool = False) -> Iterator[None]:
    """Swap every numba dispatcher of ``modules`` for its Python function inside the block.

    A kernel and the helpers it calls then all run on object arrays; with ``object_numpy``,
    their ``np`` is swapped for :class:`_ObjectNumpy` too.
    """
    swapped = []
    for module in modules:
        for name, obj in list(vars(module).items()):
            py_func = getattr(obj, "py_func", None)
            if py_func is not None and callable(py_func):
                swapped.append((module, name, obj, obj.py_func))
        if object_numpy:
            swapped.append((module, "np", module.np, _ObjectNumpy()))
    try:
        for module, name, _, replacement in swapped:
            setattr(module, name, replacement)
        yield
    finally:
        for module, name, obj, _ in swapped:
            setattr(module, name, obj)
