"""The joint-space inertia matrix along a trajectory, chunk by chunk.

``H(q) = H_rigid(q) + diag(J_m r^2)``: the rigid bodies from a backend, plus the rotor
inertia reflected to the link side, added exactly once here. The frames (link, paper, motor)
are :class:`~inertia_study.model.drives.Frame`; :meth:`Drives.refer` maps H onto them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from inertia_study.dynamics.backends import DEFAULT_METHOD, make_backend
from inertia_study.model.robot import Robot
from inertia_study.stages import stage

CHUNK_SIZE = 16384  # samples per chunk: 16384 x 6 x 6 doubles = 4.7 MB

InertiaFunction = Callable[..., np.ndarray]  # (q (k, n), out=None) -> H (k, n, n)


def iter_inertia(
    robot: Robot, q: np.ndarray, *, method: str = DEFAULT_METHOD, chunk_size: int = CHUNK_SIZE
) -> Iterator[tuple[slice, np.ndarray]]:
    """``(samples, H)`` chunk by chunk: H ``(k, n, n)`` link side, rotors included.

    Memory is one chunk whatever the trajectory length; the yielded array is reused, so a
    consumer that keeps it must copy it.
    """
    evaluate = inertia_function(robot, method=method)
    buffer = np.empty((min(chunk_size, len(q)), robot.n, robot.n))
    for start in range(0, len(q), chunk_size):
        stop = min(start + chunk_size, len(q))
        with stage("H"):
            H = evaluate(q[start:stop], buffer[: stop - start])
        yield slice(start, stop), H


def inertia_function(robot: Robot, *, method: str = DEFAULT_METHOD) -> InertiaFunction:
    """``H = f(q, out=None)``: H ``(k, n, n)`` link side, rotors included, at ``q`` ``(k, n)``.

    The backend is built once, so many small calls (an optimiser's) cost no set-up; ``out``,
    when given, is filled and returned, else a new array is.
    """
    backend = make_backend(robot.model, method)
    reflected = robot.drives.reflected_inertia
    diagonal = np.arange(robot.n)

    def evaluate(q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        H = np.empty((len(q), robot.n, robot.n)) if out is None else out
        backend.compute(q, H)
        if H.flags.c_contiguous:  # the diagonals as one strided view: no fancy-index gather and scatter
            H.reshape(len(H), -1)[:, :: robot.n + 1] += reflected
        else:
            H[:, diagonal, diagonal] += reflected
        return H

    return evaluate


def inertia_matrices(
    robot: Robot, q: np.ndarray, *, frame: str = "link", method: str = DEFAULT_METHOD
) -> np.ndarray:
    """H at every sample of ``q`` ``(T, n)`` in ``frame``, as one ``(T, n, n)`` array."""
    out = np.empty((len(q), robot.n, robot.n))
    scale = robot.drives.scale(frame)
    for samples, H in iter_inertia(robot, q, method=method):
        np.multiply(H, scale, out=out[samples])
    return out
