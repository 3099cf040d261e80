"""``python -m inertia_study``."""

from inertia_study.cli import main

if __name__ == "__main__":  # not when a worker process started by `batch` re-imports this module
    main()
