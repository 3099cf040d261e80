"""A non-editable install carries the shipped data and runs the README's demo from anywhere.

Builds the package from a copy of the sources into a fresh virtual environment, offline: no
build isolation and no dependencies installed, the test environment's own site-packages
reached through ``.pth`` files (its path and its hooks, but not the editable-install hook of
this checkout, so ``import inertia_study`` finds the installed copy).
"""

from __future__ import annotations

import os
import shutil
import site
import subprocess
import venv
from pathlib import Path

import pytest
from conftest import ROOT

from inertia_study.version import __version__

SOURCES = ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md", "inertia_study", "robots", "trajectories")


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """``(bin folder, environment)`` of a venv with the package installed from a wheel."""
    base = tmp_path_factory.mktemp("install")
    source = base / "source"
    source.mkdir()
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, source / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(ROOT / name, source / name)
    env_dir = base / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    purelib = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    shared = [Path(p) for p in site.getsitepackages()]
    Path(purelib, "00-test-environment.pth").write_text("\n".join(map(str, shared)) + "\n")  # read first
    for folder in shared:  # their hooks (cmeel's path to pinocchio), but not the editable install of this checkout
        for hook in folder.glob("*.pth"):
            if not hook.name.startswith("__editable__"):
                shutil.copy2(hook, Path(purelib, hook.name))
    environment = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    environment["MPLBACKEND"] = "Agg"
    result = subprocess.run([python, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index",
                             "--disable-pip-version-check", "-q", str(source)],
                            capture_output=True, text=True, env=environment, cwd=base, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return env_dir / "bin", environment


@pytest.mark.slow
def test_the_wheel_carries_robots_and_trajectories(installed):
    bin_dir, environment = installed
    code = ("import inertia_study, inertia_study.io.resources as r; "
            "print(inertia_study.__file__); print(r.ROBOTS); print(r.DEFAULT_TRAJECTORY)")
    out = subprocess.run([bin_dir / "python", "-c", code], capture_output=True, text=True, env=environment,
                         cwd=bin_dir.parent, check=True).stdout.splitlines()
    package, robots, trajectory = (Path(line) for line in out)
    prefix = bin_dir.parent.resolve()
    assert prefix in package.resolve().parents, "imported the checkout, not the installed package"
    assert robots.parent.name == "data" and prefix in robots.resolve().parents
    assert {p.name for p in robots.glob("*.yaml")} == {p.name for p in (ROOT / "robots").glob("*.yaml")}
    assert trajectory.is_file() and prefix in trajectory.resolve().parents


@pytest.mark.slow
def test_the_readme_demo_runs_from_another_folder(installed, tmp_path):
    bin_dir, environment = installed
    elsewhere = tmp_path / "somewhere" / "else"
    elsewhere.mkdir(parents=True)
    demo = subprocess.run([bin_dir / "inertia-study", "analyze"], capture_output=True, text=True,
                          env=environment, cwd=elsewhere, timeout=300)  # `python3 tasks.py demo` runs this
    assert demo.returncode == 0, demo.stderr
    assert "robot       rl15" in demo.stdout and "Maximum absolute value" in demo.stdout
    listing = subprocess.run([bin_dir / "inertia-study", "robots"], capture_output=True, text=True,
                             env=environment, cwd=elsewhere, timeout=300)
    assert listing.returncode == 0, listing.stderr
    assert "rl15" in listing.stdout and "puma560" in listing.stdout and "ur5-drives.yaml" in listing.stdout
    version = subprocess.run([bin_dir / "inertia-study", "--version"], capture_output=True, text=True, env=environment)
    assert version.stdout.strip() == f"inertia-study {__version__}"
