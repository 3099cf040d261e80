"""``inertia-study view FILE``: open a recording in the rerun viewer."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from inertia_study.cli import app, user_errors


@app.command()
@user_errors
def view(
    file: Annotated[Path, typer.Argument(help="A recording: .rrd (rerun) or .mcap (ROS 2 cdr).")],
) -> None:
    """Open an .rrd or .mcap recording in the rerun viewer."""
    from inertia_study.io.viewer import open_viewer

    open_viewer(file)
    print(f"opened {file} in the rerun viewer (its server listens on localhost only)")
