"""One exception hierarchy for the whole tool.

Every error a user can cause derives from :class:`InertiaStudyError`, and also from the
builtin it resembles, so callers can catch either. Messages say what was expected, what was
found, and where (file, line, column, joint name); the CLI prints them as one line.

A message about one of the caller's parameters names it by its parameter name, never by a
command-line flag: the error lists the names in ``parameters`` and its message writes each as
``{name}`` (or ``{name=value}`` for a suggested value). ``str(err)`` spells them as
parameters (``dt``, ``time='log'``); the CLI passes its flags to :meth:`InertiaStudyError.spelled`
(``--dt``, ``--time log``).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from pathlib import Path

_PARAMETER = re.compile(r"\{(\w+)(?:=([^{}]*))?\}")


class InertiaStudyError(Exception):
    """Root of the project's errors; ``str(err)`` is the one line shown to the user.

    Attributes:
        parameters: the caller's parameters the message is about, each written ``{name}`` or
            ``{name=value}`` in the message (empty: a plain message).

    """

    parameters: tuple[str, ...] = ()

    def __init__(self, *args: object, parameters: Iterable[str] = ()) -> None:
        super().__init__(*args)
        self.parameters = tuple(parameters)

    def spelled(self, names: Mapping[str, str] | None = None) -> str:
        """The message with each parameter written as ``names`` has it (a flag ``"--dt"``).

        A parameter missing from ``names`` is written as itself: ``dt``, ``time='log'``.
        """
        text = str(self.args[0]) if len(self.args) == 1 else super().__str__()
        if not self.parameters:
            return text

        def spell(match: re.Match) -> str:
            name, value = match.group(1), match.group(2)
            if name not in self.parameters:
                return match.group(0)
            if names and name in names:
                return names[name] if value is None else f"{names[name]} {value}"
            return name if value is None else f"{name}={value!r}"

        return _PARAMETER.sub(spell, text)

    def __str__(self) -> str:
        return self.spelled()


def where(path: str | Path | None, line: int | None = None, column: str | None = None) -> str:
    """Format a location prefix such as ``robots/rl15.yaml:12: `` (empty when unknown)."""
    if path is None:
        return ""
    text = str(path)
    if line is not None:
        text += f":{line}"
    if column is not None:
        text += f" (column {column!r})"
    return text + ": "


class RobotNotFound(InertiaStudyError, LookupError):
    """A robot name that is neither in ``robots/`` nor in example-robot-data, nor a file."""

    def __init__(self, name: str, close: list[str]) -> None:
        self.name = name
        self.close = close
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        super().__init__(
            f"unknown robot {name!r}{hint} (`inertia-study robots` lists them; a path to a "
            ".yaml, .urdf or MJCF .xml file also works)"
        )


class DescriptionError(InertiaStudyError, ValueError):
    """An invalid robot description or drives overlay (YAML, URDF, MJCF)."""


class TrajectoryError(InertiaStudyError, ValueError):
    """An invalid trajectory (file contents, shapes, time axis)."""


class JointNotFound(InertiaStudyError, KeyError):
    """A joint name that the model lacks."""

    def __init__(self, name: str, joint_names: tuple[str, ...], context: str, *, parameters: Iterable[str] = ()) -> None:
        self.name = name
        self.joint_names = joint_names
        super().__init__(f"{context}joint {name!r} is not in the model (joints: {', '.join(joint_names)})",
                         parameters=parameters)


class UnsupportedModel(InertiaStudyError, ValueError):
    """A model the chosen computation cannot handle (for example a joint type)."""


class OutputError(InertiaStudyError, OSError):
    """An output that cannot be written."""


class ProgramError(InertiaStudyError, ValueError):
    """An invalid motion program (unknown move or field, value out of range), with its line."""


class MotionError(InertiaStudyError, ValueError):
    """A move that cannot be executed: unreachable pose, singularity, joint limit, jump.

    Attributes:
        move: 1-based index of the move in the program.
        sample: the sample of the move where it fails (``None`` before sampling).

    """

    def __init__(self, message: str, *, move: int, sample: int | None = None) -> None:
        self.move = move
        self.sample = sample
        super().__init__(message)
