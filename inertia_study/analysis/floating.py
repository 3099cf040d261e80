"""Floating-base robots: the partitions of H (Khalil, section 7).

For a robot whose root is a free flyer, the six base axes come first (:class:`Robot`), and

    H = [[A11, A12], [A12^T, A22]]

* ``A11`` (6x6): the inertia of the composite link 0, every link referred to the base frame;
  its linear block is ``M E`` (M the robot's total mass), its angular block the rotational
  inertia of the whole robot about the base origin;
* ``A12`` (6 x n): the coupling of the joint accelerations with the base motion (and the
  dual effect of base accelerations on the joints);
* ``A22`` (n x n): the inertia matrix of the joints with the base held fixed.

Rows and columns of the base are its twist in the base frame, linear then angular velocity
(Pinocchio's free-flyer convention); H does not depend on the base pose then.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from inertia_study.model.pinocchio_model import pinocchio_configuration

BLOCKS = ("A11", "A12", "A22")


def partitions(H: np.ndarray, base_dofs: int = 6) -> dict[str, np.ndarray]:
    """``{A11, A12, A22}`` views of ``H`` ``(..., n, n)``.

    Shapes ``(..., 6, 6)``, ``(..., 6, n - 6)`` and ``(..., n - 6, n - 6)``.
    """
    b = base_dofs
    return {"A11": H[..., :b, :b], "A12": H[..., :b, b:], "A22": H[..., b:, b:]}


def composite_inertia(model, q: np.ndarray) -> np.ndarray:
    """``(T, 6, 6)`` spatial inertia of all bodies about the base origin, in the base frame.

    Summed body by body (``^0X_i^* I_i ^iX_0``) from Pinocchio's forward kinematics: a route
    to A11 independent of any inertia-matrix algorithm.

    Args:
        model: a Pinocchio model with a free-flyer root.
        q: coordinates ``(T, nv)`` (base axes first; the base pose is taken at identity).

    """
    data = model.createData()
    q = np.array(q, dtype=float)
    q[:, :6] = 0.0
    out = np.empty((len(q), 6, 6))
    for k, qk in enumerate(pinocchio_configuration(model, q)):
        pin.forwardKinematics(model, data, qk)
        total = pin.Inertia.Zero()
        for jid in range(1, model.njoints):
            total += data.oMi[jid].act(model.inertias[jid])
        out[k] = total.matrix()
    return out


def block_summary(stats, base_dofs: int, joint_names: tuple[str, ...]) -> dict:
    """Per block: row and column names and the ``max_abs``, ``min``, ``max``, ``mean`` (lists)."""
    names = {"base": list(joint_names[:base_dofs]), "joints": list(joint_names[base_dofs:])}
    axes = {"A11": ("base", "base"), "A12": ("base", "joints"), "A22": ("joints", "joints")}
    out: dict[str, object] = {}
    for block in BLOCKS:
        rows, cols = axes[block]
        values = {key: partitions(getattr(stats, key), base_dofs)[block] for key in ("max_abs", "min", "max", "mean")}
        out[block] = {"rows": names[rows], "columns": names[cols],
                      **{key: [[float(x) for x in row] for row in value] for key, value in values.items()}}
    out["total_mass"] = float(stats.mean[0, 0])  # A11's linear block is M E at every sample
    return out
