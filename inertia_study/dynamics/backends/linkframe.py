"""A chain re-expressed in link frames whose joint axes are all z, as the papers write it.

The seed papers (Khalil; Gehlot and Alsina; Uicker-Kahn) work in link frames with the joint
axis along z, so that a joint's motion subspace is a unit vector ``J_j`` (``e_6``, angular z,
for a revolute joint; ``e_3``, linear z, for a prismatic one) and products with it are
selections. A Pinocchio joint turns about any fixed axis ``u``: a constant rotation ``C_j``
with ``C_j e_z = u`` turns its frame into one whose z is the axis,
``Rot(u, q) C_j = C_j Rz(q)``, and the placements and inertias are rotated to match.

Per sample, the transform from link ``j`` to its parent ``p`` is then

    ^pR_j = E_j Rz(q_j),  ^pP_j = t_j          (revolute)
    ^pR_j = E_j,          ^pP_j = t_j + q_j E_j e_z   (prismatic)

with ``E_j``, ``t_j`` constant. Spatial vectors are ordered (linear, angular): velocity
``V = (v, w)`` of the frame origin, force ``F = (f, n)`` with the moment about the origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from inertia_study.dynamics.backends.chain import Chain, chain_from_model
from inertia_study.errors import UnsupportedModel

SNAP = 1e-14  # constants closer than this to 0 or +-1 are rounding noise (cos(pi/2) = 6e-17)


@dataclass(frozen=True)
class LinkChain:
    """Kinematic tree and inertias in z-axis link frames (``float64``, SI units).

    Attributes:
        parent: ``(n,)`` parent joint, -1 for the base (or the floating base body).
        prismatic: ``(n,)`` 1 for prismatic joints, 0 for revolute.
        rotation: ``(n, 3, 3)`` ``E_j``, rotation of link frame j at q = 0 in its parent's.
        translation: ``(n, 3)`` ``t_j``, origin of link frame j in its parent's frame [m].
        mass: ``(n,)`` link masses [kg].
        first_moment: ``(n, 3)`` ``h_j = m_j c_j``, centre of mass in link frame [kg m].
        inertia: ``(n, 3, 3)`` rotational inertia about the link-frame origin [kg m^2].
        subtree_start: ``(n + 1,)`` joint k carries ``subtree[subtree_start[k]:subtree_start[k + 1]]``
            (itself first, then its descendants in increasing order).
        subtree: the concatenated subtrees.
        base: ``(mass, first_moment, inertia)`` of a floating base body in its own frame,
            or ``None`` for a fixed base.

    """

    parent: np.ndarray
    prismatic: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    mass: np.ndarray
    first_moment: np.ndarray
    inertia: np.ndarray
    subtree_start: np.ndarray
    subtree: np.ndarray
    base: tuple[float, np.ndarray, np.ndarray] | None = None

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.parent)

    @property
    def serial(self) -> bool:
        """True for a serial chain (joint j carried by joint j - 1)."""
        return bool(np.all(self.parent == np.arange(self.n) - 1))


def axis_frame(axis: np.ndarray) -> np.ndarray:
    """A rotation ``C`` whose third column is the unit ``axis`` (identity for ``e_z``)."""
    z = axis / np.linalg.norm(axis)
    if np.allclose(z, [0.0, 0.0, 1.0], atol=0.0, rtol=0.0):
        return np.eye(3)
    if np.allclose(z, [0.0, 0.0, -1.0], atol=0.0, rtol=0.0):
        return np.diag([1.0, -1.0, -1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def snap(values: np.ndarray) -> np.ndarray:
    """``values`` with entries within :data:`SNAP` of 0, 1 or -1 set to them exactly."""
    out = np.array(values, dtype=float)
    for target in (0.0, 1.0, -1.0):
        out[np.abs(out - target) < SNAP] = target
    return out


def origin_inertia(mass: float, lever: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """Rotational inertia about the frame origin, ``I_c + m (|c|^2 E - c c^T)`` [kg m^2]."""
    return inertia_com + mass * (lever @ lever * np.eye(3) - np.outer(lever, lever))


def subtrees(parent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(start, joints)``: the joints each joint carries, itself first, in increasing order.

    Parents come before children in a Pinocchio model, so this order is topological.
    """
    members: list[list[int]] = [[k] for k in range(len(parent))]
    for j in range(len(parent)):
        k = parent[j]
        while k >= 0:
            members[k].append(j)
            k = parent[k]
    start = np.cumsum([0] + [len(m) for m in members]).astype(np.int64)
    return start, np.array([j for m in members for j in m], dtype=np.int64)


def link_chain(chain: Chain) -> LinkChain:
    """Re-express ``chain`` in z-axis link frames (:func:`axis_frame`)."""
    n = chain.n
    C = np.array([axis_frame(chain.axis[j]) for j in range(n)]).reshape(n, 3, 3)
    rotation = np.empty((n, 3, 3))
    translation = np.empty((n, 3))
    first = np.empty((n, 3))
    inertia = np.empty((n, 3, 3))
    for j in range(n):
        Cp = C[chain.parent[j]] if chain.parent[j] >= 0 else np.eye(3)
        rotation[j] = Cp.T @ chain.placement_rotation[j] @ C[j]
        translation[j] = Cp.T @ chain.placement_translation[j]
        lever = C[j].T @ chain.lever[j]
        first[j] = chain.mass[j] * lever
        inertia[j] = origin_inertia(chain.mass[j], lever, C[j].T @ chain.inertia[j] @ C[j])
    start, joints = subtrees(chain.parent)
    base = None
    if chain.base is not None:
        mass, lever, inertia_com = chain.base
        base = (float(mass), mass * np.asarray(lever, dtype=float), origin_inertia(mass, lever, inertia_com))
    return LinkChain(
        parent=chain.parent.copy(),
        prismatic=chain.prismatic.copy(),
        rotation=snap(rotation),
        translation=snap(translation),
        mass=chain.mass.copy(),
        first_moment=first,
        inertia=inertia,
        subtree_start=start,
        subtree=joints,
        base=base,
    )


def link_chain_from_model(model, method: str, *, serial: bool = False, floating: bool = False) -> LinkChain:
    """The :class:`LinkChain` of a Pinocchio model, or :class:`UnsupportedModel` for ``method``.

    Args:
        model: a Pinocchio model of 1-DoF joints (with a free-flyer root if ``floating``).
        method: the backend's name, for the error message.
        serial: the method handles serial chains only.
        floating: the method handles a free-flyer root.

    """
    try:
        chain = chain_from_model(model)
    except ValueError as err:
        raise UnsupportedModel(f"method {method!r}: {err}") from None
    if chain.base is not None and not floating:
        raise UnsupportedModel(
            f"method {method!r} handles fixed-base robots only; {model.name or 'this robot'} has a "
            "floating base (use crba, crba-batched or composite-link)"
        )
    lc = link_chain(chain)
    if serial and not lc.serial:
        raise UnsupportedModel(
            f"method {method!r} handles serial chains only; {model.name or 'this robot'} is a tree "
            "(use crba, crba-batched, composite-link or unit-acceleration)"
        )
    return lc
