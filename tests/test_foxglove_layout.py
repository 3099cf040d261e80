"""The Foxglove layout against Foxglove's documented layout format, and readable as a dashboard.

The format (Foxglove's layout files, and ``foxglove.layouts`` of the Foxglove SDK for the
Plot panel's settings): ``configById`` maps panel ids ``Type!key`` to their settings,
``layout`` is the root of a mosaic whose nodes are a panel id or
``{"direction": "row" | "column", "first": node, "second": node, "splitPercentage": 0..100}``;
a ``Tab`` panel holds ``tabs: [{"title", "layout": node}]`` and ``activeTabIdx``. Plot
settings (PlotConfig): ``paths`` (series with ``value``, ``label``, ``color``, ``enabled``,
``timestampMethod``), ``legendDisplay`` one of floating, top, left, ``showLegend``,
``showXAxisLabels``, ``showYAxisLabels``, ``isSynced``, ``xAxisVal``, ``sidebarDimension``,
``showPlotValuesInLegend``, and the panel title ``foxglovePanelTitle``.
"""

from __future__ import annotations

import re

import pytest

from inertia_study.io.readers.robots import load_robot
from inertia_study.io.writers.foxglove_layout import PLOT_FIELDS, foxglove_layout
from inertia_study.io.writers.recording_topics import display_topics, recording_topics

DOCUMENTED_PLOT = {"paths", "foxglovePanelTitle", "title", "showLegend", "legendDisplay", "showXAxisLabels",
                   "showYAxisLabels", "isSynced", "xAxisVal", "sidebarDimension", "showPlotValuesInLegend",
                   "minYValue", "maxYValue", "minXValue", "maxXValue", "followingViewWidth", "axisScalesMode",
                   "playbackBarPosition", "xAxisPath"}
SERIES_FIELDS = {"value", "label", "color", "enabled", "timestampMethod"}


def nodes(node, configs, found):
    """Check a mosaic node; collect the panel ids it places."""
    if isinstance(node, str):
        assert node in configs, node
        found.append(node)
        return
    assert set(node) == {"direction", "first", "second", "splitPercentage"}, node
    assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
    nodes(node["first"], configs, found)
    nodes(node["second"], configs, found)


def widest_row(node) -> int:
    """The most panels side by side in one row of a mosaic."""
    if isinstance(node, str):
        return 1
    first, second = widest_row(node["first"]), widest_row(node["second"])
    return first + second if node["direction"] == "row" else max(first, second)


@pytest.mark.parametrize("name", ["rl15", "ur5"])
@pytest.mark.parametrize("lossless", [False, True])
def test_the_layout_follows_foxgloves_format(name, lossless):
    robot = load_robot(name)
    layout = foxglove_layout(robot, lossless=lossless)
    configs = layout["configById"]
    assert set(layout) >= {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"}
    root = configs[layout["layout"]]
    assert layout["layout"].startswith("Tab!") and set(root) == {"activeTabIdx", "tabs"}
    placed: list[str] = []
    for tab in root["tabs"]:
        assert set(tab) == {"title", "layout"}
        nodes(tab["layout"], configs, placed)
        assert widest_row(tab["layout"]) <= 2, tab["title"]  # a grid: no six plots side by side
    assert sorted(placed) == sorted(key for key in configs if key != layout["layout"])
    lengths = ({t.topic: {"data": len(t.names)} for t in display_topics(robot)} if not lossless else
               {t.topic: t.lengths for t in recording_topics(robot)})
    for key, config in configs.items():
        assert re.fullmatch(r"[A-Za-z0-9]+![A-Za-z0-9_-]+", key), key
        if not key.startswith("Plot!"):
            continue
        assert set(config) <= DOCUMENTED_PLOT and set(config) == PLOT_FIELDS
        assert config["legendDisplay"] in ("floating", "top", "left")
        assert re.search(r"\[[^\]]+\]$", config["foxglovePanelTitle"]), config["foxglovePanelTitle"]  # the y unit
        for series in config["paths"]:
            assert set(series) == SERIES_FIELDS
            topic, field, index = re.fullmatch(r"(/[\w/]+)\.(\w+)\[(\d+)\]", series["value"]).groups()
            assert int(index) < lengths[topic][field], series["value"]
            assert series["label"].endswith("]") or topic == "/coupling"


def test_each_axis_has_its_own_effective_inertia_panel():
    robot = load_robot("ur5")
    configs = foxglove_layout(robot)["configById"]
    panels = [c for k, c in configs.items() if k.startswith("Plot!effective-")]
    assert len(panels) == robot.n and all(len(p["paths"]) == 1 for p in panels)  # no wrist flat at zero
    assert panels[5]["foxglovePanelTitle"].endswith("[kg m^2]")
