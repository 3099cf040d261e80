"""The joint-space inertia matrix along a trajectory, and its three frames.

``H(q) = H_rigid(q) + diag(J_m r^2)``: the rigid bodies from a backend, plus the rotor
inertia reflected to the link side, added exactly once here.

Frames (docs/conventions.md), all of them elementwise scalings of H by a constant ``(n, n)``
matrix, so a statistic of one frame maps exactly onto the others:

* ``link``  : ``H`` itself, link torque per link acceleration.
* ``paper`` : ``h_aij = h_ij / r_i``, motor torque per link acceleration (the RL15 paper's
  Eq. 3); not symmetric.
* ``motor`` : ``R^-1 H R^-1`` with ``R = diag(r)``, motor torque per motor acceleration;
  symmetric, with diagonal ``J_m,i + H_rigid,ii / r_i^2``, the effective inertia each motor
  sees.

A negative gear ratio flips the sign of row i in ``paper`` and of row and column i in
``motor`` (the diagonal keeps its sign: ``r_i^2 > 0``).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from inertia_study.dynamics.backends import DEFAULT_METHOD, make_backend
from inertia_study.errors import InertiaStudyError
from inertia_study.model.robot import Robot

FRAMES = ("link", "paper", "motor")
CHUNK_SIZE = 16384  # samples per chunk: 16384 x 6 x 6 doubles = 4.7 MB


class UnknownFrame(InertiaStudyError, ValueError):
    """A frame name other than link, paper or motor."""

    def __init__(self, frame: str) -> None:
        super().__init__(f"unknown frame {frame!r} (choose from {', '.join(FRAMES)})")


def frame_scale(gear_ratio: np.ndarray, frame: str) -> np.ndarray:
    """The ``(n, n)`` matrix S with ``H_frame = S * H`` (elementwise).

    Args:
        gear_ratio: ``r`` per axis ``(n,)`` [-].
        frame: ``link``, ``paper`` or ``motor``.

    """
    r = np.asarray(gear_ratio, dtype=float)
    if frame == "link":
        return np.ones((r.size, r.size))
    if frame == "paper":
        return np.repeat((1.0 / r)[:, None], r.size, axis=1)
    if frame == "motor":
        return 1.0 / np.outer(r, r)
    raise UnknownFrame(frame)


def refer(H: np.ndarray, gear_ratio: np.ndarray, frame: str) -> np.ndarray:
    """``H`` ``(T, n, n)`` (link side, rotors included) in ``frame``, same shape."""
    if frame == "link":
        return H
    return H * frame_scale(gear_ratio, frame)


def iter_inertia(
    robot: Robot, q: np.ndarray, *, method: str = DEFAULT_METHOD, chunk_size: int = CHUNK_SIZE
) -> Iterator[tuple[slice, np.ndarray]]:
    """``(samples, H)`` chunk by chunk: H ``(k, n, n)`` link side, rotors included.

    Memory is one chunk whatever the trajectory length; the yielded array is reused, so a
    consumer that keeps it must copy it.
    """
    backend = make_backend(robot.model, method)
    reflected = robot.drives.reflected_inertia
    diagonal = np.arange(robot.n)
    buffer = np.empty((min(chunk_size, len(q)), robot.n, robot.n))
    for start in range(0, len(q), chunk_size):
        stop = min(start + chunk_size, len(q))
        H = buffer[: stop - start]
        backend.compute(q[start:stop], H)
        H[:, diagonal, diagonal] += reflected
        yield slice(start, stop), H


def inertia_matrices(
    robot: Robot, q: np.ndarray, *, frame: str = "link", method: str = DEFAULT_METHOD
) -> np.ndarray:
    """H at every sample of ``q`` ``(T, n)`` in ``frame``, as one ``(T, n, n)`` array."""
    out = np.empty((len(q), robot.n, robot.n))
    scale = frame_scale(robot.drives.gear_ratio, frame)
    for samples, H in iter_inertia(robot, q, method=method):
        out[samples] = H * scale
    return out
