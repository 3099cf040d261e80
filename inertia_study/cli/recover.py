"""``inertia-study recover``: a valid recording from the partial file a killed run left."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from inertia_study.cli import app, user_errors
from inertia_study.cli.outputs import check_outputs, size_text


@app.command("recover")
@user_errors
def recover(
    partial: Annotated[Path, typer.Argument(help="The partial file (.NAME.mcap.XXXXXXXX.partial or .NAME.rrd.XXXXXXXX.partial).")],
    output: Annotated[Path | None, typer.Option("-o", "--output",
        help="The recovered recording (default: NAME.recovered.mcap or .rrd beside it).")] = None,
    keep: Annotated[bool, typer.Option(help="Keep the partial file (by default it is deleted once recovered).")] = False,
    force: Annotated[bool, typer.Option(help="Replace an existing output.")] = False,
) -> None:
    """Turn a partial recording of a killed run into a valid one, up to its last complete chunk.

    MCAP: the complete chunks are copied with new indexes, summary and footer. rerun .rrd:
    rerun copies every complete message into a file with a footer (the dashboard blueprint,
    sent at the end of a run, is not in a partial file).
    """
    from inertia_study.io.writers.recover import RecoveryError, recover_recording, recovered_path

    if partial.is_dir():
        raise RecoveryError(f"{partial}: a folder; give one partial file (the warning of the next run names them)")
    if not partial.is_file():
        raise RecoveryError(f"{partial}: no such file")
    target = output or recovered_path(partial)
    check_outputs([target], inputs=[partial], force=force)
    result = recover_recording(partial, target)
    if result.kind == "mcap":
        what = (f"{result.chunks} complete chunk(s), {result.messages} messages"
                + (" (every message: the run was killed while finishing)" if result.complete
                   else f"; {result.dropped} bytes cut short at the end dropped" if result.dropped else ""))
    else:
        what = "every complete message (no dashboard blueprint: a run sends it when it finishes)"
    print(f"wrote {target} ({size_text(target)}): {what}")
    if not keep:
        partial.unlink()
        print(f"deleted {partial}")
