"""A folder of generated recordings for the batch tests: MCAP and CSV, good and bad ones."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from inertia_study.io.writers.jointstate_mcap import write_jointstate_mcap
from inertia_study.io.writers.trajectory_csv import write_csv_trajectory
from inertia_study.trajectory.trajectory import Trajectory

ROBOT = "rl15"


def motion(robot, seed: int, *, rate: float = 100.0, duration: float = 3.0) -> Trajectory:
    """Smooth sinusoids inside the joint limits, different for every ``seed``, exact derivatives."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration * rate))) / rate
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    middle = lower + (upper - lower) * rng.uniform(0.35, 0.65, robot.n)
    amplitude = 0.25 * (upper - lower) / 2 * rng.uniform(0.3, 1.0, robot.n)
    w = 2 * np.pi * rng.uniform(0.2, 0.8, robot.n)
    phase = rng.uniform(0, 2 * np.pi, robot.n)
    q = middle + amplitude * np.sin(t[:, None] * w + phase)
    qd = amplitude * w * np.cos(t[:, None] * w + phase)
    qdd = -(w**2) * (q - middle)
    return Trajectory(t=t, q=q, qd=qd, qdd=qdd, joint_names=robot.joint_names, source=f"seed {seed}")


def shuffled_with_extras(trajectory: Trajectory, seed: int) -> Trajectory:
    """The same motion with the joints in another order and two joints the model lacks."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(trajectory.joint_names))
    names = tuple(trajectory.joint_names[k] for k in order) + ("gripper_left", "gripper_right")
    extra = np.full((trajectory.samples, 2), 0.01)
    return Trajectory(t=trajectory.t, q=np.hstack([trajectory.q[:, order], extra]),
                      qd=np.hstack([trajectory.qd[:, order], 0 * extra]), qdd=np.hstack([trajectory.qdd[:, order], 0 * extra]),
                      joint_names=names, source=trajectory.source)


def make_fleet(folder: Path, robot, *, good_mcap: int = 3, good_csv: int = 2) -> dict[str, list[Path]]:
    """Write the fleet into ``folder`` (in sub-folders); returns ``{"good": [...], "bad": [...]}``.

    Good: MCAP files with shuffled joint names and extra joints, CSV files. Bad: a truncated
    MCAP (cut inside its first chunk) and an MCAP whose JointState topic is not the one asked
    for (the batch runs with ``--topic /joint_states``).
    """
    (folder / "bags" / "shift1").mkdir(parents=True)
    (folder / "csv").mkdir()
    good, bad = [], []
    for k in range(good_mcap):
        path = folder / "bags" / ("shift1" if k % 2 else "") / f"episode{k:02d}.mcap"
        write_jointstate_mcap(path, shuffled_with_extras(motion(robot, k), 100 + k))
        good.append(path)
    for k in range(good_csv):
        path = folder / "csv" / f"run{k}.csv"
        write_csv_trajectory(path, motion(robot, 50 + k))
        good.append(path)
    truncated = folder / "bags" / "truncated.mcap"
    write_jointstate_mcap(truncated, motion(robot, 90))
    data = truncated.read_bytes()
    truncated.write_bytes(data[: len(data) // 3])
    bad.append(truncated)
    wrong = folder / "bags" / "shift1" / "wrong_topic.mcap"
    write_jointstate_mcap(wrong, motion(robot, 91), topic="/arm/joint_states")
    bad.append(wrong)
    (folder / "bags" / "notes.txt").write_text("not a recording\n")
    return {"good": good, "bad": bad}
