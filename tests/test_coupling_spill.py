"""Pass 1's H kept for pass 2 in a temporary file (io/spill.py): the same study, bit for bit, with H computed once."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import ROOT

import inertia_study.analysis.coupling.study as coupling_study
from inertia_study.analysis.coupling.study import CouplingOptions, study_coupling
from inertia_study.dynamics.inertia import iter_inertia
from inertia_study.io import spill as spill_module
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectory_csv import read_csv_trajectory
from inertia_study.io.spill import SpilledInertia, spill_inertia, spill_size
from inertia_study.model.random_robot import random_robot, random_tree_model
from inertia_study.trajectory.trajectory import make_trajectory

DEMO = ROOT / "trajectories" / "rl15-demo.csv"


def assert_same(got, want, where="study"):
    """Every number of two results equal bit for bit (NaN equal to NaN), walking dataclasses, dicts and sequences."""
    if dataclasses.is_dataclass(want) and not isinstance(want, type):
        assert type(got) is type(want), where
        for f in dataclasses.fields(want):
            if f.name not in ("robot", "trajectory"):  # the inputs, the same objects
                assert_same(getattr(got, f.name), getattr(want, f.name), f"{where}.{f.name}")
    elif isinstance(want, dict):
        assert got.keys() == want.keys(), where
        for key in want:
            assert_same(got[key], want[key], f"{where}[{key!r}]")
    elif isinstance(want, (list, tuple)):
        assert len(got) == len(want), where
        for k, (a, b) in enumerate(zip(got, want, strict=True)):
            assert_same(a, b, f"{where}[{k}]")
    elif isinstance(want, (np.ndarray, float, np.floating)):
        np.testing.assert_array_equal(got, want, err_msg=where, strict=True)
    else:
        assert got == want, where


@pytest.fixture(scope="module")
def rl15_demo():
    robot = load_robot("rl15")
    return robot, read_csv_trajectory(DEMO, robot.joint_names)


def random_motion(robot, samples, seed):
    rng = np.random.default_rng(seed)
    t = np.arange(samples) * 0.002
    w, phase = rng.uniform(1.0, 6.0, robot.n), rng.uniform(0, 2 * np.pi, robot.n)
    arg = w * t[:, None] + phase
    return make_trajectory(t, np.sin(arg), robot.joint_names, qd=w * np.cos(arg), qdd=-w**2 * np.sin(arg),
                           source="sines")


def recomputing_pass_two_fails(monkeypatch):
    """Make pass 2's own H computation raise, so a test sees that the kept H was used."""
    def refuse(*args, **kwargs):
        raise AssertionError("pass 2 computed H again")

    monkeypatch.setattr(coupling_study, "iter_range", refuse)


@pytest.mark.parametrize("chunk_size", [16384, 97])
def test_study_with_spilled_h_equals_the_study_computing_it_twice(rl15_demo, monkeypatch, tmp_path, chunk_size):
    robot, motion = rl15_demo
    want = study_coupling(robot, motion, chunk_size=chunk_size)
    recomputing_pass_two_fails(monkeypatch)
    with SpilledInertia(robot.n, folder=str(tmp_path)) as spill:
        got = study_coupling(robot, motion, chunk_size=chunk_size, keep=spill)
        assert not spill.failed
    assert got.torques is not None
    assert_same(got, want)


@pytest.mark.parametrize("seed", [3, 4])
def test_spilled_study_of_random_robots_is_the_same(monkeypatch, tmp_path, seed):
    """Random trees (revolute and prismatic axes) on a non-default method too: the kept H is the computed H."""
    robot = random_robot(random_tree_model(seed + 2, seed=seed))
    motion = random_motion(robot, 700, seed)
    for method in ("crba-batched", "crba"):
        want = study_coupling(robot, motion, chunk_size=128, method=method, options=CouplingOptions(series=2))
        with monkeypatch.context() as patch:
            recomputing_pass_two_fails(patch)
            with SpilledInertia(robot.n, folder=str(tmp_path)) as spill:
                got = study_coupling(robot, motion, chunk_size=128, method=method, keep=spill,
                                     options=CouplingOptions(series=2))
        assert_same(got, want, f"{method}, seed {seed}")


def test_spill_reads_back_every_chunk_exactly(rl15_demo, tmp_path):
    robot, motion = rl15_demo
    written = [(chunk, H.copy()) for chunk, H in iter_inertia(robot, motion.q, chunk_size=100)]
    with SpilledInertia(robot.n, folder=str(tmp_path)) as spill:
        for chunk, H in written:
            spill(chunk, H)
        back = [(chunk, H.copy()) for chunk, H in spill.replay()]
    assert [c for c, _ in back] == [c for c, _ in written]
    for (_, got), (_, want) in zip(back, written, strict=True):
        np.testing.assert_array_equal(got, want, strict=True)


def test_a_chunk_that_is_not_symmetric_or_out_of_order_ends_the_spill(tmp_path):
    H = np.tile(np.eye(3), (4, 1, 1))
    crooked = H.copy()
    crooked[2, 0, 1] = 1e-300  # the lower triangle would not come back
    with SpilledInertia(3, folder=str(tmp_path)) as spill:
        spill(slice(0, 4), H)
        spill(slice(4, 8), crooked)
        spill(slice(8, 12), H)  # not kept either: the kept chunks are the first ones
        assert not spill.failed and [c for c, _ in spill.replay()] == [slice(0, 4)]
    with SpilledInertia(3, folder=str(tmp_path)) as spill:
        spill(slice(0, 4), H)
        spill(slice(5, 9), H)  # a gap
        assert [c for c, _ in spill.replay()] == [slice(0, 4)]


def test_a_first_chunk_that_is_not_symmetric_is_kept_whole(tmp_path):
    rng = np.random.default_rng(5)
    chunks = [rng.normal(size=(4, 3, 3)) for _ in range(3)]
    chunks[1] = chunks[1] + chunks[1].transpose(0, 2, 1)  # symmetric ones too
    with SpilledInertia(3, folder=str(tmp_path)) as spill:
        for k, H in enumerate(chunks):
            spill(slice(4 * k, 4 * k + 4), H)
        back = [H.copy() for _, H in spill.replay()]
    for got, want in zip(back, chunks, strict=True):
        np.testing.assert_array_equal(got, want, strict=True)


def test_a_floating_base_study_spills_whole_matrices_and_is_the_same(monkeypatch, tmp_path):
    robot = random_robot(random_tree_model(5, seed=2, floating=True))
    motion = random_motion(robot, 500, 2)
    want = study_coupling(robot, motion, chunk_size=128)
    recomputing_pass_two_fails(monkeypatch)
    with SpilledInertia(robot.n, folder=str(tmp_path)) as spill:
        got = study_coupling(robot, motion, chunk_size=128, keep=spill)
        assert spill._square and [c.stop for c, _ in spill.replay()] == [128, 256, 384, 500]
    assert_same(got, want)


def test_a_failed_write_falls_back_to_computing_h_again(rl15_demo, tmp_path):
    robot, motion = rl15_demo
    want = study_coupling(robot, motion, chunk_size=500)
    with SpilledInertia(robot.n, folder=str(tmp_path)) as spill:
        class Full:  # the folder fills up after the first chunk
            def __init__(self, file):
                self.file, self.calls = file, 0

            def write(self, data):
                self.calls += 1
                if self.calls > 1:
                    raise OSError(28, "No space left on device")
                return self.file.write(data)

            def close(self):
                self.file.close()

        spill._file = Full(spill._file)
        got = study_coupling(robot, motion, chunk_size=500, keep=spill)
        assert spill.failed
    assert_same(got, want)


def test_no_spill_without_room(tmp_path, monkeypatch):
    assert spill_size(6, 1000) == 1000 * 21 * 8
    free = 10 * spill_size(6, 1000)
    monkeypatch.setattr(spill_module.shutil, "disk_usage", lambda where: type("Usage", (), {"free": free})())
    with spill_inertia(6, 1000, folder=str(tmp_path)) as spill:
        assert spill is not None
    assert spill_inertia(6, 6 * 1000, folder=str(tmp_path)) is None  # 2 x 6 = 12 times the size > 10 free


def test_missing_folder_gives_no_spill(tmp_path):
    assert spill_inertia(6, 1000, folder=str(tmp_path / "missing")) is None


def test_mount_type_takes_the_deepest_mount_holding_the_path():
    table = [line.split() for line in (
        "/dev/vda / ext4 rw 0 0",
        "tmpfs /tmp tmpfs rw 0 0",
        "/dev/vdb /tmp/disk ext4 rw 0 0",
        "tmpfs /mnt/my\\040ram tmpfs rw 0 0",
    )]
    assert spill_module.mount_type("/tmp", table) == "tmpfs"
    assert spill_module.mount_type("/tmp/x/y", table) == "tmpfs"
    assert spill_module.mount_type("/tmp/disk/z", table) == "ext4"
    assert spill_module.mount_type("/tmpfiles", table) == "ext4"  # not inside /tmp
    assert spill_module.mount_type("/mnt/my ram/a", table) == "tmpfs"
    assert spill_module.mount_type("/var/tmp", table) == "ext4"
    assert spill_module.mount_type("/var/tmp", []) == ""


def test_a_temporary_folder_held_in_memory_is_passed_over(tmp_path, monkeypatch):
    ram, disk = tmp_path / "ram", tmp_path / "disk"
    ram.mkdir()
    disk.mkdir()
    monkeypatch.setattr(spill_module.tempfile, "gettempdir", lambda: str(ram))
    monkeypatch.setattr(spill_module, "ram_backed", lambda folder: folder == str(ram))
    chosen = []
    monkeypatch.setattr(spill_module, "SpilledInertia", lambda n, folder: chosen.append(folder) or folder)
    real_usage = spill_module.shutil.disk_usage
    monkeypatch.setattr(spill_module.shutil, "disk_usage",
                        lambda where: real_usage(disk if where == "/var/tmp" else where))
    assert spill_inertia(6, 1000) == "/var/tmp" and chosen == ["/var/tmp"]
    assert spill_inertia(6, 1000, folder=str(ram)) == str(ram)  # a folder given is used as given
    monkeypatch.setattr(spill_module, "ram_backed", lambda folder: True)
    assert spill_inertia(6, 1000) is None


def test_a_spill_at_its_limit_keeps_the_first_chunks_and_pass_two_computes_the_rest(rl15_demo, monkeypatch,
                                                                                     tmp_path):
    robot, motion = rl15_demo
    want = study_coupling(robot, motion, chunk_size=200)
    computed = []
    real = coupling_study.iter_range

    def recording(robot, trajectory, samples, **kwargs):
        computed.append(samples)
        return real(robot, trajectory, samples, **kwargs)

    monkeypatch.setattr(coupling_study, "iter_range", recording)
    with SpilledInertia(robot.n, folder=str(tmp_path), limit=spill_size(robot.n, 650)) as spill:
        got = study_coupling(robot, motion, chunk_size=200, keep=spill)
        assert not spill.failed
        assert [c.stop for c, _ in spill.replay()] == [200, 400, 600]  # 3 chunks fit in 650 samples' bytes
    assert computed == [slice(600, motion.samples)]
    assert_same(got, want)
