"""A Foxglove layout for the MCAP recording: import it and the dashboard is there.

Tabs Overview (effective inertia, couplings), Joints (q, qd, qdd), and one tab per frame
with one Plot panel per matrix row. Plot paths index the JointState ``position`` arrays of
:mod:`inertia_study.io.writers.recording_mcap` (``/inertia/motor.position[3]``); each series is
labelled with its name and unit. Written beside the MCAP file as ``<stem>.layout.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

from inertia_study.analysis.elements import coupling_pairs, element_names, frame_elements
from inertia_study.io.writers.outputs import AtomicOutput, write_error
from inertia_study.io.writers.recording_topics import (
    TOPIC_COUPLING,
    TOPIC_EFFECTIVE_INERTIA,
    TOPIC_INERTIA,
    TOPIC_JOINT_ACCELERATIONS,
    TOPIC_JOINT_STATES,
    recording_topics,
)
from inertia_study.model.drives import FRAMES
from inertia_study.model.robot import Robot

LAYOUT_SUFFIX = ".layout.json"
COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]


def layout_path(mcap: Path) -> Path:
    """``run.mcap`` -> ``run.layout.json``, beside it."""
    return Path(mcap).with_suffix(LAYOUT_SUFFIX)


def plot(title: str, series: list[tuple[str, str, str]]) -> dict:
    """A Plot panel config: ``series`` are ``(message path, label, colour)``."""
    return {
        "title": title,
        "foxglovePanelTitle": title,
        "paths": [{"value": path, "label": label, "color": color, "enabled": True, "timestampMethod": "receiveTime"}
                  for path, label, color in series],
        "showLegend": True,
        "legendDisplay": "left",
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "isSynced": True,
        "xAxisVal": "timestamp",
    }


def stack(panels: list, direction: str = "column"):
    """A mosaic of panel ids split evenly in ``direction``."""
    if len(panels) == 1:
        return panels[0]
    half = len(panels) // 2
    return {"first": stack(panels[:half], direction), "second": stack(panels[half:], direction),
            "direction": direction, "splitPercentage": 100 * half / len(panels)}


def foxglove_layout(robot: Robot) -> dict:
    """The layout document for a recording of ``robot``."""
    units = {topic.topic: topic.units for topic in recording_topics(robot)}
    configs: dict[str, dict] = {}
    joints = list(robot.joint_names)

    def panel(key: str, title: str, series: list[tuple[str, str, str]]) -> str:
        configs[f"Plot!{key}"] = plot(title, series)
        return f"Plot!{key}"

    def by_axis(topic: str, field: str) -> list[tuple[str, str, str]]:
        return [(f"{topic}.{field}[{k}]", f"{name} [{units[topic][field][k]}]", COLORS[k % len(COLORS)])
                for k, name in enumerate(joints)]

    pairs = element_names(*coupling_pairs(robot.n), prefix="k")
    overview = [
        panel("effective", "Effective inertia per axis, motor side", by_axis(TOPIC_EFFECTIVE_INERTIA, "position")),
        panel("coupling", "Couplings k_ij = h_ij / sqrt(h_ii h_jj) [-]",
              [(f"{TOPIC_COUPLING}.position[{k}]", name, COLORS[k % len(COLORS)]) for k, name in enumerate(pairs)]),
    ]
    joint_panels = [
        panel("q", "q", by_axis(TOPIC_JOINT_STATES, "position")),
        panel("qd", "qd", by_axis(TOPIC_JOINT_STATES, "velocity")),
        panel("qdd", "qdd", by_axis(TOPIC_JOINT_ACCELERATIONS, "position")),
    ]
    tabs = [{"title": "Overview", "layout": stack(overview)}, {"title": "Joints", "layout": stack(joint_panels)}]
    for frame in FRAMES:
        tabs.append({"title": f"Matrix {frame}", "layout": stack(matrix_rows(robot, frame, units, panel), "row")})
    configs["Tab!inertia"] = {"activeTabIdx": 0, "tabs": tabs}
    return {"configById": configs, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1},
            "layout": "Tab!inertia"}


def matrix_rows(robot: Robot, frame: str, units: dict, panel) -> list[str]:
    """One Plot per row i of ``frame``: ``h_i_j`` for every j (symmetric frames store j >= i)."""
    topic = TOPIC_INERTIA.format(frame=frame)
    rows, cols = frame_elements(robot.n, frame)
    where = {(int(i), int(j)): k for k, (i, j) in enumerate(zip(rows, cols))}
    panels = []
    for i in range(robot.n):
        series = []
        for j in range(robot.n):
            k = where.get((i, j), where.get((j, i)))
            series.append((f"{topic}.position[{k}]", f"h_{i + 1}_{j + 1} [{units[topic]['position'][k]}]",
                           COLORS[j % len(COLORS)]))
        panels.append(panel(f"{frame}-row-{i + 1}", f"{frame} row {i + 1}", series))
    return panels


class LayoutFile:
    """The layout of ``robot`` written to a partial file; :meth:`commit` names it ``path``."""

    def __init__(self, path: Path, robot: Robot) -> None:
        self.path = Path(path)
        self._output = AtomicOutput(self.path)
        try:
            self._output.stream.write(json.dumps(foxglove_layout(robot), indent=1).encode())
            self._output.stream.flush()
        except OSError as err:
            self._output.abort()
            raise write_error(self.path, err) from err

    def commit(self) -> None:
        """Give the file its final name."""
        self._output.commit()

    def abort(self) -> None:
        """Remove the partial file."""
        self._output.abort()
