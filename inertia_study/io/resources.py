"""Where the shipped data lives: the ``robots/`` and ``trajectories/`` folders.

In a checkout (and an editable install) they are the repository's top-level folders, the
one copy that is edited. A wheel carries them as package data under ``inertia_study/data/``
(setup.py copies them there when it builds), found with :mod:`importlib.resources`, so a
non-editable ``pip install`` keeps rl15, puma560, the drive overlays and the default
trajectory.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

DATA_FOLDERS = ("robots", "trajectories")  # shipped in the wheel as inertia_study/data/<folder>
CHECKOUT = Path(__file__).resolve().parents[2]  # the repository root, when running from one


def data_folder(name: str) -> Path:
    """The shipped folder ``name`` (one of :data:`DATA_FOLDERS`): the package's copy, else the checkout's."""
    packaged = Path(str(files("inertia_study").joinpath("data", name)))
    return packaged if packaged.is_dir() else CHECKOUT / name


ROBOTS = data_folder("robots")
TRAJECTORIES = data_folder("trajectories")
DEFAULT_ROBOT = "rl15"
DEFAULT_TRAJECTORY = TRAJECTORIES / "rl15-workspace.yaml"  # a motion program (docs/programs.md)
