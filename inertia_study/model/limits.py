"""Input limits: how much work one input may ask for, checked before the work starts.

A careless or hostile input (a period of 1e-12 s, a ``wait`` of 1e20 s, a billion-laughs
YAML file, a 30-joint chain for the closed-form backend) must be refused in one line, not
run for minutes or fill the memory. Each limit has a default and an environment variable
that overrides it (``INERTIA_STUDY_MAX_SAMPLES=50000000``); docs/input-limits.md lists them.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass

from inertia_study.errors import InertiaStudyError

MAX_MAGNITUDE = 1e12  # largest |value| in SI units of a physical input (mass, length, inertia, q, qd, qdd):
# no robot has more, and products and squares of larger ones overflow


class LimitExceeded(InertiaStudyError, ValueError):
    """An input that asks for more than a limit allows (the message names the limit and how to raise it).

    Attributes:
        limit: the :class:`Limit`.
        found: the amount the input asked for.

    """

    def __init__(self, message: str, *, limit: Limit, found: float, parameters: Iterable[str] = ()) -> None:
        self.limit = limit
        self.found = found
        super().__init__(message, parameters=parameters)


class BadLimit(InertiaStudyError, ValueError):
    """An environment variable that sets a limit to something other than a positive integer."""


@dataclass(frozen=True)
class Limit:
    """One input limit.

    Attributes:
        name: its name; the environment variable is ``INERTIA_STUDY_`` + the name in capitals.
        default: the value when the variable is not set.
        what: what it counts, for messages ("samples in one trajectory").

    """

    name: str
    default: int
    what: str

    @property
    def variable(self) -> str:
        """The environment variable that overrides the default."""
        return f"INERTIA_STUDY_{self.name.upper()}"

    def value(self) -> int:
        """The limit in force: the environment variable if set, else the default."""
        text = os.environ.get(self.variable, "").strip()
        if not text:
            return self.default
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value <= 0:
            raise BadLimit(f"{self.variable}={text!r}: must be a positive integer ({self.what}; default {self.default})")
        return value

    def check(self, found: float, context: str = "", *, parameters: Iterable[str] = ()) -> None:
        """Raise :class:`LimitExceeded` when ``found`` is above the limit in force (or NaN).

        ``context`` starts the message (a location such as ``"prog.yaml:12: "`` and what is
        being counted); the rest says the amount, the limit and the variable that raises it.
        ``parameters`` are the caller's parameters that ``context`` names (``{name}``).
        """
        limit = self.value()
        if not found <= limit:
            raise LimitExceeded(
                f"{context}{_amount(found)} {self.what}, more than the limit of {limit} "
                f"(set {self.variable} to allow more)",
                limit=self, found=found, parameters=parameters,
            )


def _amount(found: float) -> str:
    if not found < float("inf"):  # inf or NaN
        return "unboundedly many"
    return str(int(found)) if found < 1e15 else f"{found:.3g}"


MAX_SAMPLES = Limit("max_samples", 10_000_000, "samples")
MAX_YAML_BYTES = Limit("max_yaml_bytes", 4 << 20, "bytes")
MAX_YAML_DEPTH = Limit("max_yaml_depth", 64, "levels of nesting")
MAX_YAML_NODES = Limit("max_yaml_nodes", 200_000, "YAML nodes once aliases are expanded")
MAX_XML_BYTES = Limit("max_xml_bytes", 64 << 20, "bytes")
MAX_JOINTS = Limit("max_joints", 100, "joints")  # H is (chunk, n, n): 16384 x 100 x 100 doubles = 1.3 GB
MAX_SYMBOLIC_JOINTS = Limit("max_symbolic_joints", 7, "joints")

LIMITS = (MAX_SAMPLES, MAX_YAML_BYTES, MAX_YAML_DEPTH, MAX_YAML_NODES, MAX_XML_BYTES, MAX_JOINTS, MAX_SYMBOLIC_JOINTS)
