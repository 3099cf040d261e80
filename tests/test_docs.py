"""The docs' generated parts match what their scripts would write now."""

from __future__ import annotations

import importlib.util

import pytest
from conftest import ROOT


def load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "docs" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_the_model_format_example_is_current():
    script = load_script("make_model_format")
    page = script.PAGE.read_text()
    assert script.BEGIN in page and script.END in page
    assert script.rewritten(page, script.block()) == page, "docs/model-format.md is stale: run docs/make_model_format.py"


def test_the_example_formats_transfer_functions_like_the_page():
    script = load_script("make_model_format")
    assert script.polynomial([0.01154, 0.0, 0.0], "s") == "0.01154 s^2"
    assert script.polynomial([1.0, -2.0, 1.0], "z") == "z^2 - 2 z + 1"
    assert script.polynomial([0.5], "s") == "0.5"
