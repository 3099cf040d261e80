"""A Foxglove layout for the MCAP recording: import it and the dashboard is there.

Tabs Overview (effective inertia per axis in a grid, each panel with its own y axis; the
couplings), Joints (q, qd, qdd), with torques Drives (the motor torque of each axis, its
limits in the panel's title; motor speeds and powers) and Torque parts (each axis' link
torque with its parts), and one tab per frame with one Plot panel per matrix row in
a grid of :data:`GRID_COLUMNS` columns. Plot paths index the ``data`` arrays of the display
layout (``/inertia/motor.data[3]``) or the JointState ``position`` arrays of the lossless one
(``/inertia/motor.position[3]``); each series is labelled with its name and unit, each
panel's title ends with the unit of its y axis. Written beside the MCAP file as
``<stem>.layout.json``; the mosaic follows Foxglove's layout format (nodes split ``row`` or
``column``, tested in tests/test_foxglove_layout.py).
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
    TOPIC_JOINTS,
    TOPIC_MOTOR_POWER,
    TOPIC_MOTOR_SPEED,
    TOPIC_TORQUE,
    display_topics,
    recording_topics,
)
from inertia_study.model.drives import FRAMES
from inertia_study.model.robot import Robot

LAYOUT_SUFFIX = ".layout.json"
PAIR_COLORS = ["#f3c300", "#875692", "#f38400", "#a1caf1", "#be0032", "#c2b280", "#848482", "#008856", "#e68fac",
               "#0067a5", "#f99379", "#604e97", "#f6a600", "#b3446c", "#dcd300", "#882d17", "#8db600", "#654522",
               "#e25822", "#2b3d26"]  # the couplings: Kelly's colours of maximum contrast, as in the rerun dashboard
COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]


def layout_path(mcap: Path) -> Path:
    """``run.mcap`` -> ``run.layout.json``, beside it."""
    return Path(mcap).with_suffix(LAYOUT_SUFFIX)


PLOT_FIELDS = {  # Foxglove's Plot panel configuration keys (foxglove.layouts.PlotConfig), the ones written here
    "paths", "foxglovePanelTitle", "showLegend", "legendDisplay", "showXAxisLabels", "showYAxisLabels",
    "isSynced", "xAxisVal", "sidebarDimension", "showPlotValuesInLegend",
}
GRID_COLUMNS = 2


def plot(title: str, series: list[tuple[str, str, str]], unit: str) -> dict:
    """A Plot panel config: ``series`` are ``(message path, label, colour)``; ``unit`` ends the title.

    Foxglove's Plot panel has no y-axis title, so the unit of the y axis is in the panel's
    title (``... [kg m^2]``) and in every series label. The legend sits above the plot, so
    that a panel in a grid keeps its width for the curves.
    """
    return {
        "foxglovePanelTitle": f"{title} [{unit}]",
        "paths": [{"value": path, "label": label, "color": color, "enabled": True, "timestampMethod": "receiveTime"}
                  for path, label, color in series],
        "showLegend": True,
        "legendDisplay": "top",
        "showPlotValuesInLegend": False,
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "isSynced": True,
        "xAxisVal": "timestamp",
        "sidebarDimension": 240,
    }


def stack(panels: list, direction: str = "column"):
    """A mosaic of panel ids split evenly in ``direction``."""
    if len(panels) == 1:
        return panels[0]
    half = len(panels) // 2
    return {"first": stack(panels[:half], direction), "second": stack(panels[half:], direction),
            "direction": direction, "splitPercentage": 100 * half / len(panels)}


def grid(panels: list, columns: int = GRID_COLUMNS):
    """A mosaic of rows of ``columns`` panels side by side (``row`` splits), the rows stacked (``column`` splits)."""
    rows = [stack(panels[k:k + columns], "row") for k in range(0, len(panels), columns)]
    return stack(rows, "column")


def common_unit(units: list[str]) -> str:
    """The unit of a panel's y axis: the one unit of its series, or the distinct ones joined by ``or``."""
    return " or ".join(sorted(set(units), key=units.index))


def foxglove_layout(robot: Robot, *, lossless: bool = False, torques: bool = False) -> dict:
    """The layout document for a recording of ``robot`` (``lossless``: the JointState layout; else ``display``).

    ``torques``: the recording has the torque series (the Drives and Torque parts tabs).
    """
    if lossless:
        units = {topic.topic: topic.units for topic in recording_topics(robot, torques=torques)}
        joint_paths = {"q": (TOPIC_JOINT_STATES, "position"), "qd": (TOPIC_JOINT_STATES, "velocity"),
                       "qdd": (TOPIC_JOINT_ACCELERATIONS, "position")}
        field = "position"
    else:
        units = {topic.topic: {"data": topic.units} for topic in display_topics(robot, torques=torques)}
        joint_paths = {name: (TOPIC_JOINTS.format(name=name), "data") for name in ("q", "qd", "qdd")}
        field = "data"
    configs: dict[str, dict] = {}
    joints = list(robot.joint_names)

    def panel(key: str, title: str, series: list[tuple[str, str, str]], unit: str) -> str:
        configs[f"Plot!{key}"] = plot(title, series, unit)
        return f"Plot!{key}"

    def by_axis(topic: str, field: str, axes=None) -> list[tuple[str, str, str]]:
        return [(f"{topic}.{field}[{k}]", f"{joints[k]} [{units[topic][field][k]}]", COLORS[k % len(COLORS)])
                for k in (range(robot.n) if axes is None else axes)]

    pairs = element_names(*coupling_pairs(robot.n), prefix="k")
    effective_units = units[TOPIC_EFFECTIVE_INERTIA][field]
    effective = [panel(f"effective-{k + 1}", f"Effective inertia, axis {k + 1} ({joints[k]}), motor side",
                       by_axis(TOPIC_EFFECTIVE_INERTIA, field, [k]), effective_units[k]) for k in range(robot.n)]
    coupling_panel = panel("coupling", "Couplings k_ij = h_ij / sqrt(h_ii h_jj)",
                           [(f"{TOPIC_COUPLING}.{field}[{k}]", name, PAIR_COLORS[k % len(PAIR_COLORS)])
                            for k, name in enumerate(pairs)], "-")
    overview = {"first": grid(effective), "second": coupling_panel, "direction": "column", "splitPercentage": 60}
    joint_panels = []
    for name, (topic, array) in joint_paths.items():
        joint_panels.append(panel(name, name, by_axis(topic, array), common_unit(units[topic][array])))
    tabs = [{"title": "Overview", "layout": overview}, {"title": "Joints", "layout": stack(joint_panels)}]
    if torques:
        tabs += drive_tabs(robot, units, by_axis, panel, field)
    for frame in FRAMES:
        tabs.append({"title": f"Matrix {frame}", "layout": grid(matrix_rows(robot, frame, units, panel, field))})
    configs["Tab!inertia"] = {"activeTabIdx": 0, "tabs": tabs}
    return {"configById": configs, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1},
            "layout": "Tab!inertia"}


def limits_title(robot: Robot, k: int) -> str:
    """The limits of axis ``k``'s motor for a panel title (``max 12 N m, rated 4 N m``, or ``no limits given``)."""
    drives = robot.drives
    found = [f"{label} {value:.4g} N m" for label, value in (("max", drives.max_torque[k]), ("rated", drives.rated_torque[k]))
             if value == value]
    return ", ".join(found) or "no limits given"


def drive_tabs(robot: Robot, units: dict, by_axis, panel, field: str) -> list[dict]:
    """Tabs Drives (motor torque per axis with its limits; motor speed and power) and Torque parts."""
    from inertia_study.dynamics.torque import PARTS

    joints = list(robot.joint_names)
    motor = TOPIC_TORQUE.format(name="motor")
    torque_panels = [panel(f"motor-torque-{k + 1}", f"Motor torque, axis {k + 1} ({joints[k]}; {limits_title(robot, k)})",
                           by_axis(motor, field, [k]), units[motor][field][k]) for k in range(robot.n)]
    speed = panel("motor-speed", "Motor speed", by_axis(TOPIC_MOTOR_SPEED, field),
                  common_unit(units[TOPIC_MOTOR_SPEED][field]))
    power = panel("motor-power", "Motor power tau_m w_m", by_axis(TOPIC_MOTOR_POWER, field), "W")
    drives = {"first": grid(torque_panels), "second": stack([speed, power], "row"), "direction": "column",
              "splitPercentage": 70}
    names = ["link", *PARTS]
    parts = []
    for k in range(robot.n):
        series = [(f"{TOPIC_TORQUE.format(name=name)}.{field}[{k}]", "total" if name == "link" else name,
                   COLORS[number % len(COLORS)]) for number, name in enumerate(names)]
        parts.append(panel(f"torque-parts-{k + 1}", f"Joint torque and its parts, axis {k + 1} ({joints[k]}), link side",
                           series, units[TOPIC_TORQUE.format(name="link")][field][k]))
    return [{"title": "Drives", "layout": drives}, {"title": "Torque parts", "layout": grid(parts)}]


def matrix_rows(robot: Robot, frame: str, units: dict, panel, field: str = "position") -> list[str]:
    """One Plot per row i of ``frame``: ``h_i_j`` for every j (symmetric frames store j >= i)."""
    topic = TOPIC_INERTIA.format(frame=frame)
    rows, cols = frame_elements(robot.n, frame)
    where = {(int(i), int(j)): k for k, (i, j) in enumerate(zip(rows, cols))}
    panels = []
    for i in range(robot.n):
        series = []
        row_units = []
        for j in range(robot.n):
            k = where.get((i, j), where.get((j, i)))
            series.append((f"{topic}.{field}[{k}]", f"h_{i + 1}_{j + 1} [{units[topic][field][k]}]",
                           COLORS[j % len(COLORS)]))
            row_units.append(units[topic][field][k])
        panels.append(panel(f"{frame}-row-{i + 1}", f"{frame} row {i + 1}", series, common_unit(row_units)))
    return panels


class LayoutFile:
    """The layout of ``robot`` written to a partial file; :meth:`commit` names it ``path``."""

    def __init__(self, path: Path, robot: Robot, *, lossless: bool = False, torques: bool = False) -> None:
        self.path = Path(path)
        self._output = AtomicOutput(self.path)
        try:
            document = foxglove_layout(robot, lossless=lossless, torques=torques)
            self._output.stream.write(json.dumps(document, indent=1).encode())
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
