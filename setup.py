"""Build hook: the top-level robots/ and trajectories/ folders go into the wheel as package data.

Everything else about the package is in pyproject.toml. The folders stay where users and the
docs expect them (``trajectories/puma560-square.yaml``); a wheel (and so a non-editable
``pip install .``) carries a copy under ``inertia_study/data/``, which
``inertia_study/io/resources.py`` finds with importlib.resources.
"""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
DATA = {"robots": ("*.yaml",), "trajectories": ("*.yaml", "*.csv")}  # folder -> files shipped


class BuildWithData(build_py):
    """``build_py`` that also copies the data folders into ``inertia_study/data/``."""

    def run(self) -> None:
        """Build the package, then copy the data (not for an editable install)."""
        super().run()
        if getattr(self, "editable_mode", False):  # an editable install reads the checkout itself
            return
        for folder, patterns in DATA.items():
            target = Path(self.build_lib, "inertia_study", "data", folder)
            self.mkpath(str(target))
            for pattern in patterns:
                for source in sorted((ROOT / folder).glob(pattern)):
                    self.copy_file(str(source), str(target / source.name))


setup(cmdclass={"build_py": BuildWithData})
