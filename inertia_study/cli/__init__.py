"""The ``inertia-study`` command line: thin commands over library functions.

Each command validates its input, calls one library function and formats the result; a
user mistake (any :class:`~inertia_study.errors.InertiaStudyError`) becomes one line
``ERROR: ...`` on stderr and exit status 1, never a traceback.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any

import typer

from inertia_study.errors import InertiaStudyError

app = typer.Typer(
    name="inertia-study",
    help="The joint-space inertia matrix of a robot arm along its motions, as the motors see it.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


FLAGS = {  # library parameter names (InertiaStudyError.parameters) -> the options that set them
    "at": "--at",
    "drives": "--drives",
    "dt": "--dt",
    "fix": "--fix",
    "force": "--force",
    "frame": "--frame",
    "mask": "--model",
    "method": "--method",
    "resample": "--resample",
    "resample_period": "--resample",
    "time": "--time",
    "topic": "--topic",
    "workers": "--workers",
}


def fail(message: str) -> typer.Exit:
    """Print ``ERROR: message`` on stderr; return the exit to raise."""
    print(f"ERROR: {message}", file=sys.stderr)
    return typer.Exit(1)


def warn(message: str) -> None:
    """Print ``warning: message`` on stderr."""
    print(f"warning: {message}", file=sys.stderr)


def user_errors(func: Callable[..., Any]) -> Callable[..., Any]:
    """Turn the project's errors into one line on stderr and exit status 1, naming options by their flags."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except InertiaStudyError as err:
            raise fail(err.spelled(FLAGS)) from None
        except KeyboardInterrupt:
            raise fail("interrupted") from None

    return wrapper


def _register() -> None:
    # each module adds its commands to ``app``
    from inertia_study.cli import analyze, batch, methods, report, robots, trajectory, view  # noqa: F401


_register()


def main() -> None:
    """Console-script entry point."""
    app()
