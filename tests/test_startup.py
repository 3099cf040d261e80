"""Start-up and profiling: what --help loads, analyze --profile, the kernels' thread count."""

from __future__ import annotations

import json
import subprocess
import sys

from conftest import ROOT, run

from inertia_study.dynamics.backends import threads


def test_help_loads_no_numerics_and_no_rich():
    # start-up time follows from what is imported: numba, Pinocchio, numpy and rich cost seconds under load
    code = ("import sys, runpy; sys.argv = ['inertia-study', '--help']\n"
            "try:\n    runpy.run_module('inertia_study', run_name='__main__')\nexcept SystemExit:\n    pass\n"
            "import json; print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('numpy', 'numba', 'pinocchio', 'rich', 'mcap', 'rerun', 'yaml', 'scipy', 'control'))))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert "analyze" in done.stdout
    assert json.loads(done.stdout.strip().splitlines()[-1]) == []


def test_analyze_profile_prints_every_stage_it_ran(tmp_path):
    result = run("analyze", "--profile", "--mcap", tmp_path / "run.mcap", "--rrd", tmp_path / "run.rrd")
    assert result.exit_code == 0, result.output
    table = result.output[result.output.index("profile"):]
    for stage in ("read", "H", "statistics", "envelopes", "MCAP encode", "MCAP compress", "MCAP write",
                  "rrd encode", "rrd write", "wall (whole command)"):
        assert f"\n{stage} " in table, stage
    assert "Maximum absolute value" in result.output  # the tables are printed as usual


def test_kernel_threads_default_to_half_the_cpus(monkeypatch):
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    monkeypatch.setattr(threads, "available_cpus", lambda: 16)
    assert threads.default_threads() == 8
    monkeypatch.setattr(threads, "available_cpus", lambda: 1)
    assert threads.default_threads() == 1
    monkeypatch.setenv("NUMBA_NUM_THREADS", "3")
    assert threads.default_threads() == 3

