"""``inertia-study methods`` and ``op-counts``: thin commands over inertia_study.dynamics.methods."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from inertia_study.cli import app
from inertia_study.dynamics.methods import compare_methods
from inertia_study.io.readers.robots import load_robot


@pytest.fixture(autouse=True)
def cache_folder(tmp_path, monkeypatch):
    monkeypatch.setenv("INERTIA_STUDY_CACHE", str(tmp_path))


def test_methods_json_reports_every_requested_backend():
    args = ["methods", "--robot", "puma560", "--samples", "3000", "--json",
            "--method", "crba", "--method", "inverse-path", "--method", "symbolic-numpy"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["robot"] == "puma560" and report["samples"] == 3000
    rows = {row["method"]: row for row in report["methods"]}
    assert set(rows) == {"crba", "inverse-path", "symbolic-numpy"}
    assert rows["crba"]["max_difference"] == 0.0 and rows["crba"]["products"] is None
    assert rows["inverse-path"]["max_difference"] < 1e-12
    assert (rows["inverse-path"]["products"], rows["inverse-path"]["additions"]) == (1179 + 180, 993 + 90)
    assert rows["symbolic-numpy"]["seconds_per_sample"] > 0


def test_methods_table_and_an_unsupported_backend():
    result = CliRunner().invoke(app, ["methods", "--robot", "solo12", "--samples", "500",
                                      "--method", "composite-link", "--method", "central-path"])
    assert result.exit_code == 0, result.output
    lines = {line.split()[0]: line for line in result.stdout.splitlines()[3:5]}
    assert "e-1" in lines["composite-link"].split()[1]  # agreement like 1.0e-16
    assert "  central-path: method 'central-path' handles fixed-base robots only" in result.stdout


def test_unknown_method_is_refused():
    result = CliRunner().invoke(app, ["methods", "--method", "nope"])
    assert result.exit_code == 2 and "nope" in result.output


def test_compare_methods_library_call():
    reports = compare_methods(load_robot("rl15"), samples=200, check_samples=20, methods=["composite-link"])
    assert reports[0].supported and reports[0].max_difference < 1e-12 and reports[0].products == 807


def test_op_counts_prints_the_published_beside_the_counted():
    result = CliRunner().invoke(app, ["op-counts", "--max-joints", "6", "--symbolic-joints", "3"])
    assert result.exit_code == 0, result.output
    assert "1179" in result.stdout and "2025" in result.stdout  # six joints, the papers' figures
    assert "vibran-generic-alpha2-90" in result.stdout
