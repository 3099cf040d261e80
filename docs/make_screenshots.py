"""Screenshots of the rerun dashboard for docs/recordings.md (needs a display: run under Xvfb).

    xvfb-run -a -s "-screen 0 1600x1000x24" .venv/bin/python docs/make_screenshots.py [TAB ...]

Records the RL15 demo (DH robot, capsules) and a UR5 motion (URDF meshes) to .rrd files in a
temporary folder, then has the rerun viewer (software Vulkan is enough) save one PNG per tab
into docs/ with ``rerun FILE.rrd TAB.rbl --screenshot-to PNG``: each tab is shown by a
blueprint that differs from the recording's own only by its active tab.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from inertia_study.analysis.statistics import study_inertia
from inertia_study.analysis.torques import TorqueSink
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectories import load_trajectory
from inertia_study.io.resources import DEFAULT_TRAJECTORY
from inertia_study.io.writers.recording_rrd import APPLICATION_ID, TAB_NAMES, TORQUE_TAB_NAMES, RrdRecording
from inertia_study.io.writers.recording_series import RecordedSeries
from inertia_study.trajectory.trajectory import Trajectory

DOCS = Path(__file__).resolve().parent
WINDOW = "1600x1000"
WIDTH = 1600  # [px] of the PNG kept in docs/
TABS = (*TAB_NAMES, *TORQUE_TAB_NAMES)


def ur5_motion(robot) -> Trajectory:
    """10 s of smooth motion with exact derivatives."""
    t = np.arange(0, 10, 1e-3)
    w = 2 * np.pi * np.array([0.1, 0.15, 0.2, 0.25, 0.3, 0.35])
    middle = np.array([0.0, -1.2, 1.2, -1.5, -1.57, 0.0])
    q = middle + 0.8 * np.sin(t[:, None] * w)
    qd = 0.8 * w * np.cos(t[:, None] * w)
    return Trajectory(t=t, q=q, qd=qd, qdd=-(w**2) * (q - middle), joint_names=robot.joint_names, source="ur5 sinusoids")


def record(folder: Path, robot, motion, frame: str) -> tuple[Path, list[Path]]:
    """The .rrd (the display layout, with torques, as ``analyze --rrd`` writes it) and one blueprint file per tab."""
    path = folder / f"{robot.name}.rrd"
    series = RecordedSeries(robot, motion, torques=True)
    sink = RrdRecording(path, robot, motion, frames=(frame,), properties={"source": "docs/make_screenshots.py"},
                        series=series, lossless=False)
    study_inertia(robot, motion, sinks=[TorqueSink(robot, motion, consumers=[series.add_torques]), sink])
    tabs = []
    for index, name in enumerate(TABS):
        tabs.append(folder / f"{robot.name}-{name.lower()}.rbl")
        sink.blueprint(active_tab=index).save(APPLICATION_ID, tabs[-1])
    sink.finish()
    sink.commit()
    return path, tabs


def screenshot(recording: Path, blueprint: Path, png: Path) -> None:
    """Have the viewer render ``recording`` with ``blueprint`` into ``png``, scaled to :data:`WIDTH`."""
    from PIL import Image

    subprocess.run([sys.executable, "-m", "rerun", str(recording), str(blueprint), "--port", "0",
                    "--window-size", WINDOW, "--screenshot-to", str(png)], check=True, capture_output=True, timeout=300)
    image = Image.open(png)
    image.resize((WIDTH, round(image.height * WIDTH / image.width)), Image.LANCZOS).save(png, optimize=True)
    print(f"wrote {png}")


def main(only: list[str]) -> None:
    """Every tab of the RL15 demo and the UR5's Robot tab (or only the tabs named)."""
    wanted = [name for name in TABS if not only or name.lower() in only]
    with tempfile.TemporaryDirectory() as folder:
        rl15 = load_robot("rl15")
        path, tabs = record(Path(folder), rl15, load_trajectory(DEFAULT_TRAJECTORY, rl15), "motor")
        for tab, name in zip(tabs, TABS, strict=True):
            if name in wanted:
                screenshot(path, tab, DOCS / f"dashboard-{name.lower()}.png")
        if "Robot" in wanted:
            ur5 = load_robot("ur5")
            path, tabs = record(Path(folder), ur5, ur5_motion(ur5), "motor")
            screenshot(path, tabs[TABS.index("Robot")], DOCS / "dashboard-robot-ur5.png")


if __name__ == "__main__":
    main([arg.lower() for arg in sys.argv[1:]])
