"""Kept for :mod:`inertia_study.io.model_json` only: atomic writes live in :mod:`.outputs`.

Remove once ``io/model_json.py`` imports :func:`~inertia_study.io.writers.outputs.write_text_atomic`.
"""

from inertia_study.io.writers.outputs import write_text_atomic

__all__ = ["write_text_atomic"]
