"""inertia-study: the joint-space inertia matrix of an arm along its motions, as the motors see it."""

from inertia_study.version import __version__

__all__ = ["__version__", "load_model"]


def __getattr__(name: str):
    """``load_model`` is imported on first use: python-control is slow to import."""
    if name == "load_model":
        from inertia_study.io.model_json import load_model

        return load_model
    raise AttributeError(f"module 'inertia_study' has no attribute {name!r}")
