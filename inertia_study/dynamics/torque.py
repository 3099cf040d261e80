"""Joint torques along a trajectory, chunk by chunk, split into their parts.

``tau = H(q) qdd + C(q, qd) qd + g(q) + tau_friction + tau_ext`` [N m, or N for a prismatic
axis], link side (the torque each joint's drive must apply to its link), with

* ``H`` the inertia matrix with the reflected rotors (:mod:`inertia_study.dynamics.inertia`),
  so the rotors' ``J_m r^2 qdd`` is part of the inertial diagonal;
* ``C qd`` Coriolis and centrifugal, ``g`` gravity (the model's, or ``Loads.gravity``),
  ``J^T k_e`` the wrench ``k_e`` the tool exerts on its environment (RL15, Eq. 1),
  all from :mod:`inertia_study.dynamics.rnea`;
* friction from the drive data, motor side, referred to the link side
  (:meth:`~inertia_study.model.drives.Drives.friction_torque`: viscous, and Coulomb with the
  smooth sign ``tanh(qd / v_eps)``).

The parts (:data:`PARTS`) sum to the total. The motor torque is the motor-side torque that
produces it (:meth:`~inertia_study.model.drives.Drives.motor_side_torque`): the rotor's inertia
and the motor's friction act before the gearbox, everything else goes through it with the
gearbox efficiency, in the direction the power flows. Signs: a torque is positive along the
joint's positive direction; ``tau qd > 0`` is power flowing from the drive into the robot.

Floating-base robots are refused (:class:`~inertia_study.errors.UnsupportedModel`): their base
axes are not driven.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from inertia_study.dynamics.backends import DEFAULT_METHOD
from inertia_study.dynamics.backends.batched import chain_structure, unrelated_pairs
from inertia_study.dynamics.backends.chain import chain_from_model
from inertia_study.dynamics.inertia import CHUNK_SIZE, iter_inertia
from inertia_study.dynamics.rnea import bias_terms, inertia_and_bias_terms, joint_kinds
from inertia_study.errors import InertiaStudyError, UnsupportedModel
from inertia_study.model.frames import find_frame
from inertia_study.model.robot import Robot
from inertia_study.stages import stage
from inertia_study.trajectory.trajectory import Trajectory

PARTS = ("inertial_diagonal", "inertial_coupling", "coriolis", "gravity", "friction", "external")
PART_MEANING = {
    "inertial_diagonal": "H_ii qdd_i (rotors included)",
    "inertial_coupling": "sum_{j != i} H_ij qdd_j",
    "coriolis": "C(q, qd) qd, Coriolis and centrifugal",
    "gravity": "g(q)",
    "friction": "viscous and Coulomb friction of the drive, referred to the link side",
    "external": "J^T k_e, the wrench the tool exerts on its environment",
}
COULOMB_SPEED = 1e-3  # [rad/s or m/s, joint side]: tanh(qd / v_eps) of the Coulomb friction
_KERNEL_PARTS = {"inertial_diagonal": "diagonal", "inertial_coupling": "coupling", "coriolis": "coriolis",
                 "gravity": "gravity", "external": "external"}


class LoadError(InertiaStudyError, ValueError):
    """A gravity vector, wrench or friction setting that cannot be used."""


def parse_numbers(text: str, sizes: tuple[int, ...], *, parameter: str, form: str) -> np.ndarray:
    """Comma-separated finite numbers, as many as one of ``sizes``; :class:`LoadError` naming ``parameter``."""
    try:
        values = [float(item) for item in str(text).split(",")]
    except ValueError:
        raise LoadError(f"{{{parameter}}}: expected {form}, found {text!r}", parameters=(parameter,)) from None
    if len(values) not in sizes:
        counts = " or ".join(str(s) for s in sizes)
        raise LoadError(f"{{{parameter}}}: expected {form} ({counts} numbers), found {len(values)} in {text!r}",
                        parameters=(parameter,))
    if not all(math.isfinite(v) for v in values):
        raise LoadError(f"{{{parameter}}}: every component must be finite, found {text!r}", parameters=(parameter,))
    return np.array(values)


def parse_wrench(text: str) -> np.ndarray:
    """``FX,FY,FZ[,MX,MY,MZ]`` [N, N m] as a ``(6,)`` wrench (moments 0 when not given)."""
    values = parse_numbers(text, (3, 6), parameter="wrench", form="FX,FY,FZ[,MX,MY,MZ] [N, N m]")
    return np.concatenate([values, np.zeros(6 - len(values))])


def parse_gravity(text: str) -> np.ndarray:
    """``GX,GY,GZ`` [m/s^2] as a ``(3,)`` vector in world axes."""
    return parse_numbers(text, (3,), parameter="gravity", form="GX,GY,GZ [m/s^2]")


@dataclass(frozen=True)
class Loads:
    """What acts on the robot besides its own motion.

    Attributes:
        gravity: ``(3,)`` gravity acceleration in world axes [m/s^2]; ``None``: the model's.
        wrench: ``(6,)`` ``(f, m)`` [N, N m] the tool exerts on its environment (RL15's
            ``k_e``), components in **world** axes, the moment about the origin of
            ``wrench_frame``; ``(3,)`` is a force alone; ``None`` for none.
        wrench_frame: the frame whose origin the wrench acts at; ``None``: the tool frame
            (:func:`~inertia_study.model.frames.tool_frame_name`).
        coulomb_speed: ``v_eps`` of the smooth sign ``tanh(qd / v_eps)`` of Coulomb friction
            [rad/s or m/s, joint side].

    """

    gravity: np.ndarray | None = None
    wrench: np.ndarray | None = None
    wrench_frame: str | None = None
    coulomb_speed: float = COULOMB_SPEED

    def __post_init__(self) -> None:
        if self.gravity is not None:
            gravity = np.asarray(self.gravity, dtype=float)
            if gravity.shape != (3,) or not np.all(np.isfinite(gravity)):
                raise LoadError(f"{{gravity}} must be 3 finite numbers [m/s^2], found {np.asarray(self.gravity).tolist()}",
                                parameters=("gravity",))
            object.__setattr__(self, "gravity", gravity)
        if self.wrench is not None:
            wrench = np.asarray(self.wrench, dtype=float).ravel()
            if wrench.shape not in ((3,), (6,)) or not np.all(np.isfinite(wrench)):
                raise LoadError(f"{{wrench}} must be 3 or 6 finite numbers [N, N m], found {np.asarray(self.wrench).tolist()}",
                                parameters=("wrench",))
            object.__setattr__(self, "wrench", np.concatenate([wrench, np.zeros(6 - len(wrench))]))
        elif self.wrench_frame is not None:
            raise LoadError("{wrench_frame} names where a wrench acts, but no {wrench} is given",
                            parameters=("wrench_frame", "wrench"))
        if not (math.isfinite(self.coulomb_speed) and self.coulomb_speed > 0):
            raise LoadError(f"{{coulomb_speed}} must be > 0, found {self.coulomb_speed!r}", parameters=("coulomb_speed",))


@dataclass
class TorqueChunk:
    """The torques of one chunk of samples, each ``(k, n)``; arrays are reused between chunks.

    Attributes:
        parts: link-side parts by name (:data:`PARTS`) [N m or N].
        link: their sum, the torque each drive applies to its link.
        motor: the motor torque [N m] (gearbox efficiency applied).
        motor_speed: the motor speed [rad/s].
        power: the motor's mechanical power ``tau_m w_m`` [W] (computed once for the
            statistics and the recordings), or None where a chunk is built without it.

    """

    parts: dict[str, np.ndarray]
    link: np.ndarray
    motor: np.ndarray
    motor_speed: np.ndarray = field(repr=False)
    power: np.ndarray | None = field(default=None, repr=False)


class TorqueModel:
    """Computes :class:`TorqueChunk` from chunks of H along a trajectory of one robot.

    Use it beside :func:`~inertia_study.dynamics.inertia.iter_inertia` (or as the body of a
    sink of the study), so H is computed once for the statistics and the torques.
    """

    def __init__(self, robot: Robot, loads: Loads | None = None) -> None:
        if robot.base_dofs:
            raise UnsupportedModel(f"robot {robot.name!r} has a floating base: its base axes are not driven, so "
                                   "joint torques are not computed for it (fix the base in the description)")
        self.robot = robot
        self.loads = loads or Loads()
        self.chain = chain_from_model(robot.model)
        self.kinds = joint_kinds(self.chain)
        self.gravity = (np.array(robot.model.gravity.linear, dtype=float) if self.loads.gravity is None
                        else self.loads.gravity)
        self.wrench_joint, self.wrench_point, self.wrench_frame = -1, np.zeros(3), None
        if self.loads.wrench is not None:
            where = find_frame(robot.model, self.loads.wrench_frame, what="wrench frame")
            self.wrench_joint, self.wrench_point, self.wrench_frame = where.joint - 1, where.translation, where.name
        drives = robot.drives
        self.friction = bool(drives.viscous.any() or drives.coulomb.any())
        self.lossless = bool(np.all(drives.efficiency == 1.0))
        self._buffers: dict[str, np.ndarray] = {}
        self._unrelated: np.ndarray | None = None
        self._structure: tuple[np.ndarray, np.ndarray] | None = None
        from inertia_study.dynamics.backends.threads import configure_threads

        configure_threads()  # the kernels' thread count, as make_backend sets it (the one-pass kernel needs no backend)

    def _buffer(self, name: str, k: int) -> np.ndarray:
        array = self._buffers.get(name)
        if array is None or len(array) < k:
            array = self._buffers[name] = np.empty((k, self.robot.n))
        return array[:k]

    def compute(self, samples: slice, H: np.ndarray, trajectory: Trajectory) -> TorqueChunk:
        """The torques of ``samples`` of ``trajectory``, given their H ``(k, n, n)`` (link side, rotors included)."""
        return self._compute(samples, H, trajectory, with_inertia=False)

    def compute_with_inertia(self, samples: slice, H: np.ndarray, trajectory: Trajectory,
                             out: TorqueChunk | None = None) -> TorqueChunk:
        """:meth:`compute`, H computed in the same compiled pass into ``H`` ``(k, n, n)``.

        ``out``: arrays of at least ``k`` rows to fill (a writer's buffers, so nothing is
        copied for it), instead of this model's own.

        H is the batched CRBA's with the rotors (what :func:`~inertia_study.dynamics.inertia.iter_inertia`
        gives with ``crba-batched``, the same numbers), and the torques are those of that H:
        the kinematics' cosines and sines are taken once for both (:func:`~inertia_study.dynamics.rnea.inertia_and_bias_terms`).
        """
        return self._compute(samples, H, trajectory, with_inertia=True, out=out)

    def _compute(self, samples: slice, H: np.ndarray, trajectory: Trajectory, *, with_inertia: bool,
                 out: TorqueChunk | None = None) -> TorqueChunk:
        q, qd, qdd = trajectory.q[samples], trajectory.qd[samples], trajectory.qdd[samples]
        k = len(q)
        if out is None or out.power is None:
            power = self._buffer("power", k)
        else:
            power = out.power[:k]
        if out is None:
            parts = {name: self._buffer(name, k) for name in PARTS}
            link, motor, speed = (self._buffer(name, k) for name in ("link", "motor", "motor_speed"))
        else:
            parts = {name: out.parts[name][:k] for name in PARTS}
            link, motor, speed = out.link[:k], out.motor[:k], out.motor_speed[:k]
        kernel_out = {kernel: parts[name] for name, kernel in _KERNEL_PARTS.items()}
        loads: dict[str, Any] = {"gravity": self.gravity, "wrench": self.loads.wrench, "wrench_joint": self.wrench_joint,
                 "wrench_point": self.wrench_point, "out": {**kernel_out, "total": link}, "kinds": self.kinds}
        if with_inertia:
            if self._unrelated is None:
                self._unrelated = unrelated_pairs(self.chain.parent)
                self._structure = chain_structure(self.chain)
            with stage("H"):
                inertia_and_bias_terms(self.chain, q, qd, qdd, reflected=self.robot.drives.reflected_inertia, H=H,
                                       unrelated=self._unrelated, structure=self._structure, **loads)
        else:
            bias_terms(self.chain, q, qd, qdd, np.ascontiguousarray(H), **loads)
        drives = self.robot.drives
        friction = parts["friction"]
        if self.friction:
            np.copyto(friction, drives.friction_torque(qd, coulomb_speed=self.loads.coulomb_speed))
            link += friction
        else:
            friction.fill(0.0)
        if self.lossless:
            drives.motor_torque(link, out=motor)
        else:  # the rotors and the motor friction act before the gearbox
            motor_side = drives.reflected_inertia * qdd + friction
            np.copyto(motor, drives.motor_side_torque(link - motor_side, motor_side, qd))
        drives.motor_speed(qd, out=speed)
        np.multiply(motor, speed, out=power)
        return TorqueChunk(parts=parts, link=link, motor=motor, motor_speed=speed, power=power)


def iter_torques(
    robot: Robot,
    trajectory: Trajectory,
    *,
    loads: Loads | None = None,
    method: str = DEFAULT_METHOD,
    chunk_size: int = CHUNK_SIZE,
) -> Iterator[tuple[slice, TorqueChunk]]:
    """``(samples, TorqueChunk)`` chunk by chunk along ``trajectory``; memory is one chunk.

    The yielded arrays are reused: a consumer that keeps them must copy them. This is the
    series a recording writer consumes (torque per axis, per part, motor side).
    """
    model = TorqueModel(robot, loads)
    for samples, H in iter_inertia(robot, trajectory.q, method=method, chunk_size=chunk_size):
        yield samples, model.compute(samples, H, trajectory)


def joint_torques(robot: Robot, trajectory: Trajectory, *, loads: Loads | None = None,
                  method: str = DEFAULT_METHOD) -> dict[str, np.ndarray]:
    """Whole ``(T, n)`` series: every part of :data:`PARTS`, ``link``, ``motor``, ``motor_speed``."""
    out = {name: np.empty((trajectory.samples, robot.n)) for name in (*PARTS, "link", "motor", "motor_speed")}
    for samples, chunk in iter_torques(robot, trajectory, loads=loads, method=method):
        for name in PARTS:
            out[name][samples] = chunk.parts[name]
        for name in ("link", "motor", "motor_speed"):
            out[name][samples] = getattr(chunk, name)
    return out
