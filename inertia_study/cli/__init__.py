"""The ``inertia-study`` command line: thin commands over library functions.

Each command validates its input, calls one library function and formats the result; a
user mistake (any :class:`~inertia_study.errors.InertiaStudyError`) becomes one line
``ERROR: ...`` on stderr and exit status 1, never a traceback.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Sequence
from typing import Annotated, Any

import typer
from typer.core import TyperGroup

from inertia_study.cli.console import SETTINGS
from inertia_study.errors import InertiaStudyError
from inertia_study.version import __version__

QUIET_FLAGS = ("--quiet", "-q")


class OneLineErrors(TyperGroup):
    """The root command: usage errors (bad option values, unknown options) as one ``ERROR:`` line.

    Click would print a usage block and a boxed message; every other user mistake is one line
    on stderr, so these are too, with where to find help. Exit status 2, as Click's.
    """

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        """``--quiet`` anywhere before ``--`` (``inertia-study analyze -q``) counts as the root option."""
        end = args.index("--") if "--" in args else len(args)
        head = [a for a in args[:end] if a not in QUIET_FLAGS]
        quiet = [QUIET_FLAGS[0]] if len(head) < end else []
        return super().parse_args(ctx, quiet + head + args[end:])

    def main(self, args: Sequence[str] | None = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, windows_expand_args: bool = True, **extra: Any) -> Any:
        """Run the command line; a usage error is one line on stderr and exit status 2."""
        try:
            result = super().main(args, prog_name, complete_var, standalone_mode=False,
                                  windows_expand_args=windows_expand_args, **extra)
        except typer.TyperException as err:
            if type(err).__name__ == "NoArgsIsHelpError":  # `inertia-study trajectory`: the help is the answer
                print(err.format_message(), file=sys.stderr)
                code = 2
            else:
                print(f"ERROR: {usage_message(err)}", file=sys.stderr)
                code = err.exit_code
        except typer.Abort:
            print("ERROR: interrupted", file=sys.stderr)
            code = 1
        else:
            code = result if isinstance(result, int) else 0
            if not standalone_mode:
                return result
        if standalone_mode:
            sys.exit(code)
        return code


def usage_message(err: typer.TyperException) -> str:
    """One line: Click's message, and the command whose ``--help`` explains it."""
    text = " ".join(err.format_message().split()).rstrip(".")
    text = text[0].lower() + text[1:] if text[:1].isupper() and not text[1:2].isupper() else text
    context = getattr(err, "ctx", None)
    path = context.command_path if context is not None else "inertia-study"
    return f"{text} (see `{path} --help`)"


app = typer.Typer(
    cls=OneLineErrors,
    name="inertia-study",
    help="The joint-space inertia matrix of a robot arm along its motions, as the motors see it.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain help: rich's formatter alone costs 0.1 s of every --help
    context_settings={"help_option_names": ["-h", "--help"]},
)


def print_version(value: bool) -> None:
    """``--version``: the version, then exit."""
    if value:
        print(f"inertia-study {__version__}")
        raise typer.Exit(0)


@app.callback()
def root(
    quiet: Annotated[bool, typer.Option("--quiet", "-q",
        help="No progress and no 'wrote FILE' lines on stderr (warnings and errors still show).")] = False,
    version: Annotated[bool, typer.Option("--version", "-V", callback=print_version, is_eager=True,
        help="Print the version and exit.")] = False,
) -> None:
    """The joint-space inertia matrix of a robot arm along its motions, as the motors see it."""
    SETTINGS.quiet = quiet


FLAGS = {  # library parameter names (InertiaStudyError.parameters) -> the options that set them
    "at": "--at",
    "base": "--base",
    "coulomb_speed": "--coulomb-speed",
    "bandwidth_hz": "--bandwidth-hz",
    "compensation": "--compensation",
    "control_period": "--control-period",
    "drives": "--drives",
    "dt": "--dt",
    "filter_ratio": "--filter-ratio",
    "fix": "--fix",
    "force": "--force",
    "frame": "--frame",
    "gravity": "--gravity",
    "mask": "--model",
    "method": "--method",
    "payload": "--payload",
    "payload_sweep": "--payload-sweep",
    "resample": "--resample",
    "resample_period": "--resample",
    "samples": "--samples",
    "starts": "--starts",
    "robot": "--robot",
    "substeps": "--substeps",
    "time": "--time",
    "tool": "--tool",
    "tool_budget_mm": "--tool-budget-mm",
    "topic": "--topic",
    "wrench": "--wrench",
    "wrench_frame": "--wrench-frame",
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
    from inertia_study.cli import (  # noqa: F401
        analyze,
        batch,
        bounds,
        methods,
        recover,
        report,
        robots,
        simulate,
        trajectory,
        view,
    )


_register()


def main() -> None:
    """Console-script entry point."""
    app()
