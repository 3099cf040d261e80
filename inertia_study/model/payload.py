"""A payload carried by the robot, and the robot with it merged into a body.

A payload is a rigid body fixed in a frame of the model (the tool frame unless another is
named, :mod:`inertia_study.model.frames`): mass [kg], centre of mass [m] in that frame, and
rotational inertia [kg m^2] about its centre of mass, axes parallel to the frame's. Merging
it adds its spatial inertia to the body of the frame's parent joint (Pinocchio's
``appendBodyToJoint`` on a copy of the model), which is what a heavier last link would be:
every later computation (H, torques, bounds) sees it without knowing about payloads.

The text form (``parse_payload``) is ``MASS[@X,Y,Z[,IXX,IYY,IZZ]]``: ``15``, ``15@0,0,0.1``,
``15@0,0,0.1,0.05,0.05,0.02`` (principal moments about the centre of mass along the frame's axes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from inertia_study.errors import InertiaStudyError
from inertia_study.model.frames import find_frame, tool_frame_name
from inertia_study.model.robot import Robot

FORM = "MASS[@X,Y,Z[,IXX,IYY,IZZ]]"


class PayloadError(InertiaStudyError, ValueError):
    """A payload that is not a physical rigid body, or text that is not one."""

    def __init__(self, message: str) -> None:
        super().__init__(f"{{payload}}: {message}", parameters=("payload",))


@dataclass(frozen=True)
class Payload:
    """A rigid body carried in a frame of the robot.

    Attributes:
        mass: [kg], finite and >= 0.
        com: ``(3,)`` centre of mass in the frame [m].
        inertia: ``(3, 3)`` rotational inertia about the centre of mass, axes parallel to the
            frame's [kg m^2]: symmetric, positive semi-definite, its principal moments obeying
            the triangle inequality (``I1 + I2 >= I3``); ``(3,)`` gives the diagonal.

    """

    mass: float
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self) -> None:
        mass = float(self.mass)
        if not (math.isfinite(mass) and mass >= 0):
            raise PayloadError(f"mass must be a finite number >= 0 [kg], found {self.mass!r}")
        com = np.asarray(self.com, dtype=float)
        if com.shape != (3,) or not np.all(np.isfinite(com)):
            raise PayloadError(f"centre of mass must be 3 finite numbers [m], found {np.asarray(self.com).tolist()}")
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape == (3,):
            inertia = np.diag(inertia)
        check_inertia(inertia)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "inertia", inertia)

    def with_mass(self, mass: float) -> Payload:
        """The same body scaled to ``mass``: the centre of mass stays, the inertia scales with the mass.

        A body of zero mass has zero inertia; scaling from zero keeps the inertia given.
        """
        factor = mass / self.mass if self.mass > 0 else (0.0 if mass == 0 else 1.0)
        return replace(self, mass=mass, inertia=self.inertia * factor)

    def describe(self) -> str:
        """One line: ``15 kg at (0, 0, 0.1) m, inertia diag (0.05, 0.05, 0.02) kg m^2``."""
        com = ", ".join(f"{x:.6g}" for x in self.com)
        text = f"{self.mass:.6g} kg at ({com}) m"
        if np.any(self.inertia):
            text += ", inertia diag (" + ", ".join(f"{x:.6g}" for x in np.diag(self.inertia)) + ") kg m^2"
        return text


def check_inertia(inertia: np.ndarray) -> None:
    """Raise :class:`PayloadError` unless ``inertia`` ``(3, 3)`` is a rigid body's rotational inertia."""
    if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
        raise PayloadError(f"inertia must be 3 finite moments [kg m^2], found {inertia.tolist()}")
    if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12 * max(1.0, float(np.abs(inertia).max()))):
        raise PayloadError("inertia must be symmetric")
    moments = np.linalg.eigvalsh(inertia)
    tol = 1e-12 * max(1.0, float(moments.max()))
    if moments.min() < -tol:
        raise PayloadError(f"inertia must have moments >= 0 [kg m^2], found principal moments {moments.tolist()}")
    if moments[0] + moments[1] < moments[2] - tol:
        raise PayloadError(
            f"principal moments {moments.tolist()} [kg m^2] break the triangle inequality I1 + I2 >= I3: "
            "not a physical rigid body"
        )


def parse_payload(text: str) -> Payload:
    """A :class:`Payload` from ``MASS[@X,Y,Z[,IXX,IYY,IZZ]]`` (kg, m, kg m^2)."""
    mass_text, at, rest = text.strip().partition("@")
    try:
        mass = float(mass_text)
        values = [float(item) for item in rest.split(",")] if at else []
    except ValueError:
        raise PayloadError(f"expected {FORM} (kg, m, kg m^2), found {text!r}") from None
    if len(values) not in (0, 3, 6) or (at and not values):
        raise PayloadError(f"expected {FORM}: 3 coordinates, then optionally 3 moments; found {len(values)} "
                           f"numbers after '@' in {text!r}")
    com = values[:3] if values else [0.0, 0.0, 0.0]
    inertia = values[3:] if len(values) == 6 else [0.0, 0.0, 0.0]
    return Payload(mass=mass, com=np.array(com), inertia=np.array(inertia))


def with_payload(robot: Robot, payload: Payload, frame: str | None = None) -> Robot:
    """The robot carrying ``payload`` in ``frame`` (default: the tool frame), as a new Robot.

    The payload's spatial inertia is expressed in the frame's parent joint and added to that
    joint's body on a copy of the model; the robot passed in is unchanged.
    """
    import pinocchio as pin

    where = find_frame(robot.model, frame, what="payload frame")
    if where.joint == 0:
        raise PayloadError(f"frame {where.name!r} is fixed to the base: a payload there moves with no joint")
    model = pin.Model(robot.model)
    body = pin.Inertia(payload.mass, payload.com, payload.inertia)
    model.appendBodyToJoint(where.joint, body, pin.SE3(where.rotation, where.translation))
    return replace(robot, model=model)


def payload_summary(payload: Payload, frame: str | None, robot: Robot) -> dict:
    """The ``payload`` object of the JSON outputs: mass [kg], com [m], inertia [kg m^2], frame, description."""
    return {"mass": payload.mass, "com": [float(x) for x in payload.com],
            "inertia": [[float(x) for x in row] for row in payload.inertia],
            "frame": frame or tool_frame_name(robot.model), "description": payload.describe()}


class SweepError(InertiaStudyError, ValueError):
    """A payload sweep that gives no masses, or masses that are not ones."""

    def __init__(self, message: str) -> None:
        super().__init__(f"{{payload_sweep}}: {message}", parameters=("payload_sweep",))


SWEEP_FORM = "START:STOP:STEP or M1,M2,... [kg]"


def parse_sweep(text: str) -> tuple[float, ...]:
    """Payload masses [kg] from ``START:STOP:STEP`` (STOP included when the steps reach it) or ``M1,M2,...``."""
    text = text.strip()
    items = text.split(":") if ":" in text else [item for item in text.split(",") if item.strip()]
    try:
        numbers = [float(item) for item in items]
    except ValueError:
        raise SweepError(f"expected {SWEEP_FORM}, found {text!r}") from None
    if not all(math.isfinite(x) for x in numbers):
        raise SweepError(f"expected finite numbers ({SWEEP_FORM}), found {text!r}")
    if ":" in text:
        if len(numbers) != 3:
            raise SweepError(f"expected {SWEEP_FORM}, found {text!r}")
        start, stop, step = numbers
        if step <= 0:
            raise SweepError(f"the step must be > 0, found {step:g} in {text!r}")
        count = math.floor((stop - start) / step * (1 + 1e-12) + 1e-9) + 1
        numbers = [round(start + k * step, 12) for k in range(max(count, 0))]
    if not numbers:
        raise SweepError(f"no masses in {text!r} (STOP below START?); expected {SWEEP_FORM}")
    bad = [m for m in numbers if m < 0]
    if bad:
        raise SweepError(f"masses must be >= 0 [kg], found {bad[0]!r} in {text!r}")
    return tuple(numbers)


def payload_series(robot: Robot, masses: tuple[float, ...], *, payload: Payload | None = None,
                   frame: str | None = None) -> list[tuple[float, Robot]]:
    """``(mass, robot carrying it)`` for each of ``masses``.

    ``payload`` is scaled to each mass (:meth:`Payload.with_mass`); without one, each mass is
    a point mass at the frame's origin.
    """
    base = payload or Payload(mass=0.0)
    return [(mass, with_payload(robot, base.with_mass(mass), frame)) for mass in masses]
