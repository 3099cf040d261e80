"""Common ground of the link-frame backends: model preparation and operation counting.

A backend here is a compiled per-sample kernel in stages (link kinematics, then the paper's
recursion), driven over a chunk of samples in parallel by numba. The same stage functions,
run as plain Python on :class:`~inertia_study.dynamics.opcount.Counted` numbers, count the
multiplications and additions one sample really costs (:meth:`count_operations`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import replace
from typing import ClassVar, cast

import numpy as np

from inertia_study.dynamics import opcount
from inertia_study.dynamics.backends import spatial
from inertia_study.dynamics.backends.batched import unrelated_pairs
from inertia_study.dynamics.backends.linkframe import LinkChain, link_chain_from_model
from inertia_study.dynamics.opcount import Operations


def counted_links(links: LinkChain) -> LinkChain:
    """``links`` with every real constant as a counted number (integers stay integers)."""
    base = None
    if links.base is not None:
        mass, first, inertia = links.base
        counted_mass = cast(float, opcount.Counted(mass))  # stands in for the float (the arrays hold Counted too)
        base = (counted_mass, opcount.counted(first), opcount.counted(inertia))
    return replace(
        links,
        rotation=opcount.counted(links.rotation),
        translation=opcount.counted(links.translation),
        mass=opcount.counted(links.mass),
        first_moment=opcount.counted(links.first_moment),
        inertia=opcount.counted(links.inertia),
        base=base,
    )


class LinkKernelBackend:
    """A backend built on :class:`LinkChain` with counted stages.

    Subclasses set ``name``, ``serial`` (serial chains only), ``floating`` (free-flyer root
    supported), and implement ``compute`` and ``stages``.
    """

    name = "link-kernel"
    serial = False
    floating = False

    def __init__(self, model) -> None:
        self.links = link_chain_from_model(model, self.name, serial=self.serial, floating=self.floating)
        self.unrelated = unrelated_pairs(self.links.parent)

    @property
    def size(self) -> int:
        """Rows of H: the joints, plus 6 for a floating base."""
        return self.links.n + (6 if self.links.base is not None else 0)

    def coordinates(self, q: np.ndarray) -> np.ndarray:
        """The joint coordinates of ``q`` ``(T, size)`` as C-contiguous float64 ``(T, n)``.

        A floating base's six leading columns (its pose) are dropped: H does not depend on them.
        """
        if self.links.base is not None:
            q = q[:, 6:]
        return np.ascontiguousarray(q, dtype=np.float64)

    def stages(self, q, links: LinkChain, scratch):
        """``([(stage name, thunk), ...], out)`` evaluating one sample ``q`` ``(n,)`` into ``out``."""
        raise NotImplementedError

    def count_operations(self, q: np.ndarray) -> Operations:
        """Count the arithmetic of one sample at coordinates ``q`` ``(size,)``."""
        q = self.coordinates(np.asarray(q, dtype=float)[None])[0]
        stages, out = self.stages(opcount.counted(q), counted_links(self.links), opcount.scratch)
        tallies = {}
        with opcount.python_mode(sys.modules[type(self).__module__], spatial):
            for stage, thunk in stages:
                with opcount.counting() as tally:
                    thunk()
                tallies[stage] = tally
        return Operations(tallies, opcount.values(out))


class SerialPathBackend(LinkKernelBackend):
    """Gehlot and Alsina's path methods: serial chains, one compiled batch kernel each.

    Subclasses set ``batch`` to their kernel ``(q, prismatic, rotation, translation, mass,
    first_moment, inertia, out)`` and implement ``stages``.
    """

    serial = True
    batch: ClassVar[Callable[..., None]]  # set by each subclass

    def compute(self, q: np.ndarray, out: np.ndarray) -> None:
        """Fill ``out`` ``(T, n, n)`` with H at joint coordinates ``q`` ``(T, n)``."""
        c = self.links
        type(self).batch(self.coordinates(q), c.prismatic, c.rotation, c.translation, c.mass, c.first_moment,
                         c.inertia, out)
