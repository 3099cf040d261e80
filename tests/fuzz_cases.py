"""Seeded mutations of valid input files, and the readers they go through (tests/test_fuzz.py).

Each reader takes a file and either returns a valid result or raises an
:class:`~inertia_study.errors.InertiaStudyError`; anything else is a bug. A case is the
pair (reader, seed): :func:`mutate` derives the same bytes from the same seed everywhere,
so a failing seed is a regression case for good.
"""

from __future__ import annotations

import random
import warnings
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
from recording_cases import sinusoids

ROOT = Path(__file__).resolve().parent.parent

# values a careless or hostile user puts where a number goes
HOSTILE = [
    b"1e308", b"-1e308", b"1e-300", b"nan", b".nan", b"inf", b"-.inf", b"0", b"-1", b"-0", b"1" + b"0" * 400,
    b"100000000000000000000", b"0x1F", b"0o17", b"1:30", b"yes", b"~", b"[]", b"{}", b"[1, [2, [3]]]", b"*a", b"&a x",
    b"!!python/object/apply:os.system ['true']", b"!!binary 'abc'", b"<<: *a", b"'\xff\xfe'", b"\x00", b"\x01",
    b"\xc3\x28", b"\xef\xbb\xbf", b"\"", b"'", b"#", b",", b";", b"\t", b"\r", b"1e3", b"4e-05", b"1.5.3",
    b"\xe9", b"-", b"e", b"&", b"<", b">", b"</", b"<!ENTITY a 'b'>", b"&amp;", b"\"\"",
]


def mutate(data: bytes, seed: int) -> bytes:
    """A damaged copy of ``data``: 1-3 of byte flips, insertions, deletions, truncation, line and value edits."""
    rng = random.Random(seed)
    out = bytearray(data)
    for _ in range(rng.randint(1, 3)):
        kind = rng.choice(("flip", "insert", "delete", "truncate", "line_delete", "line_duplicate", "value", "value",
                           "repeat"))
        if not out:
            out = bytearray(rng.choice(HOSTILE))
            continue
        at = rng.randrange(len(out))
        if kind == "flip":
            out[at] ^= 1 << rng.randrange(8)
        elif kind == "insert":
            out[at:at] = rng.choice(HOSTILE) if rng.random() < 0.7 else bytes([rng.randrange(256)])
        elif kind == "delete":
            del out[at:at + rng.randint(1, 40)]
        elif kind == "truncate":
            del out[at:]
        elif kind in ("line_delete", "line_duplicate"):
            lines = bytes(out).split(b"\n")
            k = rng.randrange(len(lines))
            lines[k:k + 1] = [] if kind == "line_delete" else [lines[k], lines[k]]
            out = bytearray(b"\n".join(lines))
        elif kind == "value":
            out = bytearray(_swap_value(bytes(out), rng))
        else:  # repeat a stretch many times (long lines, big files)
            stretch = bytes(out[at:at + rng.randint(1, 64)])
            out[at:at] = stretch * rng.randint(2, 2000)
    return bytes(out)


def _swap_value(data: bytes, rng: random.Random) -> bytes:
    """Replace one number-looking token with a hostile value."""
    import re

    tokens = [m.span() for m in re.finditer(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?", data)]
    if not tokens:
        return data + rng.choice(HOSTILE)
    a, b = rng.choice(tokens)
    return data[:a] + rng.choice(HOSTILE) + data[b:]


@dataclass(frozen=True)
class Reader:
    """One reader under fuzzing: the name of its seed file and the call that reads it."""

    name: str
    suffix: str

    def seed(self) -> bytes:
        return SEEDS[self.name]()

    def read(self, path: Path):
        """Read ``path``; return something to check, or raise."""
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a warning that reaches the user is a failure too
            return READS[self.name](path)


# -- seed files ----------------------------------------------------------------------------


@cache
def robot():
    from inertia_study.io.readers.robots import load_robot

    return load_robot("rl15")


def csv_seed() -> bytes:
    lines = (ROOT / "trajectories" / "rl15-demo.csv").read_text().splitlines()
    return ("\n".join(lines[:40]) + "\n").encode()


PROGRAM = b"""robot: rl15
period: 0.02
angle_unit: deg
defaults: &slow {speed: 0.5, accel: 0.5}
start: [0, -20, 30, 0, 30, 0]
moves:
  - ptp: [10, -20, 30, 0, 30, 0]
    <<: *slow
  - wait: 0.1
  - ptp: {A1: 0, A4: 10}
  - lin: {translate: [0.01, 0, 0]}
"""


@cache
def mcap_seed() -> bytes:
    import tempfile

    from inertia_study.io.writers.jointstate_mcap import write_jointstate_mcap

    motion = sinusoids(robot(), rate=50.0, duration=0.6)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "seed.mcap"
        write_jointstate_mcap(path, motion, topic="/joint_states", robot="rl15")
        return path.read_bytes()


URDF = b"""<robot name="two">
  <link name="base"/>
  <link name="l1"><inertial><mass value="1"/><origin xyz="0.2 0 0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><mass value="1"/><origin xyz="0.2 0 0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.4 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
</robot>
"""

MJCF = b"""<mujoco model="two">
  <worldbody>
    <body name="l1">
      <joint name="j1" type="hinge" axis="0 0 1"/>
      <inertial pos="0.2 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <body name="l2" pos="0.4 0 0">
        <joint name="j2" type="hinge" axis="0 0 1"/>
        <inertial pos="0.2 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

DRIVES = b"""source: fuzz seed
x-harmonic: &h {gear_ratio: 100, rotor_inertia: 4e-05, rated_torque: 1.2, max_torque: 3.5}
drives:
  A1: *h
  A2: {<<: *h, gear_ratio: 121}
  A3: {gear_ratio: -50, rotor_inertia: 1.3e-4, max_speed_rpm: 3000, viscous: 0.001, coulomb: 0.02}
"""

SEEDS = {
    "csv": csv_seed,
    "program": lambda: PROGRAM,
    "robot": lambda: (ROOT / "robots" / "rl15.yaml").read_bytes(),
    "drives": lambda: DRIVES,
    "urdf": lambda: URDF,
    "mjcf": lambda: MJCF,
    "mcap": mcap_seed,
}


# -- reads ---------------------------------------------------------------------------------


def read_trajectory(path: Path):
    from inertia_study.io.readers.trajectories import load_trajectory

    trajectory = load_trajectory(path, robot())
    for name in ("t", "q", "qd", "qdd"):
        assert np.all(np.isfinite(getattr(trajectory, name))), f"{name} not finite"
    assert np.all(np.diff(trajectory.t) > 0) and trajectory.samples >= 2
    return trajectory


def read_robot(path: Path):
    from inertia_study.io.readers.robots import load_robot

    loaded = load_robot(str(path))
    assert loaded.n > 0
    return loaded


def read_drives(path: Path):
    from inertia_study.io.readers.drives_yaml import load_drives

    drives = load_drives(path, robot().joint_names)
    for scale in (drives.scale("motor"), drives.scale("paper"), drives.reflected_inertia):
        assert np.all(np.isfinite(scale)), "drives overflow a frame"
    return drives


READS = {
    "csv": read_trajectory,
    "program": read_trajectory,
    "robot": read_robot,
    "drives": read_drives,
    "urdf": read_robot,
    "mjcf": read_robot,
    "mcap": read_trajectory,
}

READERS = [Reader("csv", ".csv"), Reader("program", ".yaml"), Reader("robot", ".yaml"), Reader("drives", ".yaml"),
           Reader("urdf", ".urdf"), Reader("mjcf", ".xml"), Reader("mcap", ".mcap")]
