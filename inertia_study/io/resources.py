"""Where the shipped data lives: ``robots/`` and ``trajectories/`` beside the package."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "robots"
TRAJECTORIES = ROOT / "trajectories"
DEFAULT_ROBOT = "rl15"
DEFAULT_TRAJECTORY = TRAJECTORIES / "rl15-workspace.yaml"  # a motion program (docs/programs.md)
