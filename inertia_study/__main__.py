"""``python -m inertia_study``."""

from inertia_study.cli import main

main()
