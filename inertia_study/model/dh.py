"""Denavit-Hartenberg rows as the fixed transforms around a joint's motion (standard and modified)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin


def rot_x(angle: float) -> np.ndarray:
    """Rotation matrix about x by ``angle`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(angle: float) -> np.ndarray:
    """Rotation matrix about z by ``angle`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def dh_split(convention: str, a: float, alpha: float, d: float, theta: float) -> tuple[pin.SE3, pin.SE3]:
    """The fixed transforms before and after the joint motion of one DH row.

    Returns ``(pre, post)`` with ``T_i = pre * Joint(q) * post``; the joint moves about
    (or along) the z axis of the frame ``pre`` leads to, and ``post`` leads to link frame i.
    """
    pre_rz = pin.SE3(rot_z(theta), np.array([0.0, 0.0, d]))
    if convention == "standard_dh":
        post = pin.SE3(rot_x(alpha), np.array([a, 0.0, 0.0]))
        return pre_rz, post
    pre = pin.SE3(rot_x(alpha), np.array([a, 0.0, 0.0])) * pre_rz
    return pre, pin.SE3.Identity()
