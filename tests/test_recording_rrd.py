"""The rerun recording read back with ``rerun.chunk.RrdReader``: series, heatmap, robot, blueprint."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
from conftest import assert_one_line_error, run
from recording_cases import fill_disk_after, record
from rerun.chunk import RrdReader

from inertia_study.analysis.elements import coupling_pairs, element_names, normalised_coupling
from inertia_study.dynamics.inertia import inertia_matrices
from inertia_study.io import viewer
from inertia_study.io.writers.recording_rrd import (
    DISPLAY_RATE,
    ENTITY_COUPLING,
    ENTITY_EFFECTIVE_INERTIA,
    ENTITY_JOINTS,
    ENTITY_MATRIX,
    TAB_NAMES,
    TIMELINE,
    axis_colors,
    display_samples,
)
from inertia_study.io.writers.rerun_robot import (
    ENTITY_ROBOT,
    TRANSFORMS,
    joint_motion,
    joint_transforms,
    quaternion_multiply,
)

TABS, HORIZONTAL, VERTICAL, GRID = 1, 2, 3, 4  # rerun's ContainerKind


def read_rrd(path):
    """``{entity: {component: (times or None, [row values, ...])}}`` of the recording store."""
    found: dict[str, dict] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        batch = chunk.to_record_batch()
        times = batch.column(TIMELINE).cast("int64").to_numpy() if TIMELINE in batch.schema.names else None
        for name in batch.schema.names:
            if name == TIMELINE or name.startswith("rerun."):
                continue
            entry = found.setdefault(chunk.entity_path, {}).setdefault(name, ([], []))
            if times is not None:
                entry[0].extend(times.tolist())
            entry[1].extend(batch.column(name).to_pylist())
    return found


def series(found, entity, component="Scalars:scalars"):
    """Times [ns] and values ``(k, m)`` of a temporal component, in time order."""
    times, values = found[entity][component]
    order = np.argsort(times, kind="stable")
    return np.array(times)[order], np.array([values[k] for k in order])


def static(found, entity, component):
    """The one static value of a component."""
    return found[entity][component][1][0]


@pytest.fixture(scope="module", params=["rl15", "ur5"])
def recorded(request, tmp_path_factory):
    robot, motion, _, path = record(tmp_path_factory.mktemp(request.param), request.param, mcap=False, rrd=True,
                                    frame="paper")
    return robot, motion, path, read_rrd(path)


def test_every_series_equals_the_computed_arrays(recorded):
    robot, motion, _, found = recorded
    ns = np.rint(motion.t * 1e9).astype(np.int64)
    for name in ("q", "qd", "qdd"):
        times, values = series(found, f"{ENTITY_JOINTS}/{name}")
        np.testing.assert_array_equal(times, ns)
        np.testing.assert_array_equal(values, getattr(motion, name))
    paper = inertia_matrices(robot, motion.q, frame="paper")
    for i in range(robot.n):
        times, values = series(found, f"{ENTITY_MATRIX.format(frame='paper')}/row_{i + 1}")
        np.testing.assert_array_equal(times, ns)
        np.testing.assert_allclose(values, paper[:, i, :], rtol=1e-14, atol=0)
    motor = inertia_matrices(robot, motion.q, frame="motor")
    np.testing.assert_allclose(series(found, ENTITY_EFFECTIVE_INERTIA)[1], np.diagonal(motor, axis1=1, axis2=2), rtol=1e-14)
    rows, cols = coupling_pairs(robot.n)
    k = normalised_coupling(inertia_matrices(robot, motion.q, frame="link"))[:, rows, cols]
    np.testing.assert_allclose(series(found, ENTITY_COUPLING)[1], k, rtol=1e-12, atol=1e-15)


def test_names_and_colours_are_consistent_per_axis(recorded):
    robot, _, _, found = recorded
    colors = [int.from_bytes(bytes([*c, 255]), "big") for c in axis_colors(robot.n)]
    for entity in (*(f"{ENTITY_JOINTS}/{name}" for name in ("q", "qd", "qdd")), ENTITY_EFFECTIVE_INERTIA):
        assert static(found, entity, "SeriesLines:names") == list(robot.joint_names)
        assert static(found, entity, "SeriesLines:colors") == colors
    for i in range(robot.n):
        entity = f"{ENTITY_MATRIX.format(frame='paper')}/row_{i + 1}"
        assert static(found, entity, "SeriesLines:names") == [f"h_{i + 1}_{j + 1}" for j in range(robot.n)]
        assert static(found, entity, "SeriesLines:colors") == colors  # column j in axis j's colour
    assert static(found, ENTITY_COUPLING, "SeriesLines:names") == element_names(*coupling_pairs(robot.n), prefix="k")


def test_heatmap_is_the_matrix_at_the_display_rate(recorded):
    robot, motion, _, found = recorded
    keep = display_samples(motion.t, motion.t[0], -np.inf)
    assert len(keep) == int(np.ceil(motion.duration * DISPLAY_RATE))
    times, tensors = series(found, f"{ENTITY_MATRIX.format(frame='paper')}/heatmap", "Tensor:data")
    np.testing.assert_array_equal(times, np.rint(motion.t[keep] * 1e9))
    paper = inertia_matrices(robot, motion.q[keep], frame="paper")
    for tensor, expected in zip(tensors, paper, strict=True):
        (data,) = tensor
        assert data["shape"] == [robot.n, robot.n]
        np.testing.assert_array_equal(np.array(data["buffer"]).reshape(robot.n, robot.n), expected)


def blueprint_tree(path):
    """``{id: (kind, name, children)}`` of containers and views, and the root container id."""
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    items, root = {}, None
    for chunk in reader.stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        columns = {name: batch.column(name).to_pylist()[-1] for name in batch.schema.names if ":" in name}
        key = chunk.entity_path.strip("/")
        if "ViewportBlueprint:root_container" in columns:
            root = "container/" + _uuid(columns["ViewportBlueprint:root_container"][0])
        if "ContainerBlueprint:container_kind" in columns:
            items[key] = (columns["ContainerBlueprint:container_kind"][0],
                          (columns.get("ContainerBlueprint:display_name") or [None])[0],
                          columns.get("ContainerBlueprint:contents") or [])
        if "ViewBlueprint:class_identifier" in columns:
            items[key] = (columns["ViewBlueprint:class_identifier"][0], columns["ViewBlueprint:display_name"][0],
                          columns["ViewBlueprint:space_origin"][0])
    return items, root


def visible_series(path):
    """``{(view id, entity): visible_series}`` of the blueprint's series-lines overrides."""
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    found = {}
    for chunk in reader.stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        if "SeriesLines:visible_series" in batch.schema.names:
            view, _, rest = chunk.entity_path.strip("/").partition("/ViewContents/overrides/")
            found[view, "/" + rest.split("/visualizers/")[0]] = batch.column("SeriesLines:visible_series").to_pylist()[-1]
    return found


def test_largest_couplings_panel_shows_the_four_largest_of_the_coupling_series(recorded):
    """Only the four largest max |k_ij| of the recorded /coupling series are visible in its panel (nothing sent twice)."""
    robot, _, path, found = recorded
    _, values = series(found, ENTITY_COUPLING)
    largest = np.argsort(-np.abs(values).max(axis=0), kind="stable")[:4]
    masks = [mask for (_, entity), mask in visible_series(path).items() if entity == ENTITY_COUPLING]
    assert masks == [[k in largest for k in range(robot.n * (robot.n - 1) // 2)]]
    assert not [entity for entity in found if entity.startswith("/largest_couplings")]


def _uuid(raw) -> str:
    h = bytes(raw).hex()
    return f"{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:]}"


def views_below(items, key):
    kind, _, children = items[key]
    if isinstance(kind, str):
        return [items[key]]
    return [view for child in children for view in views_below(items, child)]


def test_blueprint_has_the_four_tabs(recorded):
    robot, _, path, _ = recorded
    items, root = blueprint_tree(path)
    kind, _, tabs = items[root]
    assert kind == TABS
    assert [items[tab][1] for tab in tabs] == list(TAB_NAMES) == ["Overview", "Matrix", "Joints", "Robot"]
    overview, matrix, joints, robot_tab = (views_below(items, tab) for tab in tabs)
    # issue 12: the effective inertia of small (wrist) axes in a panel of its own, then the largest couplings
    assert [(v[0], v[2]) for v in overview[:-1]] == [("TimeSeries", ENTITY_EFFECTIVE_INERTIA)] * (len(overview) - 1)
    assert len(overview) in (2, 3) and overview[-1][:1] == ("TimeSeries",) and overview[-1][2] == ENTITY_COUPLING
    rows = [f"{ENTITY_MATRIX.format(frame='paper')}/row_{i + 1}" for i in range(robot.n)]
    # issue 12: the matrix heatmap and |k_ij| on a fixed 0..1 scale, each beside its colour scale
    assert [(v[0], v[2]) for v in matrix] == [("TimeSeries", row) for row in rows] + [
        ("Tensor", f"{ENTITY_MATRIX.format(frame='paper')}/heatmap"), ("Tensor", "/colour_scale/paper"),
        ("Tensor", "/coupling_matrix"), ("Tensor", "/colour_scale/coupling")]
    assert [v[2] for v in joints] == [f"{ENTITY_JOINTS}/{name}" for name in ("q", "qd", "qdd")]
    assert [v[0] for v in robot_tab] == ["3D", "TimeSeries"] and robot_tab[0][2] == ENTITY_ROBOT
    assert "kg m^2" in overview[0][1]


def test_urdf_robot_has_its_meshes_and_moves_as_rerun_computes(tmp_path):
    import rerun.urdf as rru

    robot, motion, _, path = record(tmp_path, "ur5", mcap=False, rrd=True)
    found = read_rrd(path)
    meshes = [e for e, c in found.items() if "/visual_geometries/" in e and "Asset3D:blob" in c]
    assert len(meshes) == 7  # base, shoulder, upper arm, forearm, three wrists
    assert all(len(static(found, e, "Asset3D:blob")[0]) > 1000 for e in meshes)  # package:// resolved: mesh bytes
    keep = display_samples(motion.t, motion.t[0], -np.inf)
    tree = rru.UrdfTree.from_file_path(robot.source)
    for axis, name in enumerate(robot.joint_names):
        entity = f"{ENTITY_ROBOT}/{TRANSFORMS}/{name}"
        _, translation = series(found, entity, "Transform3D:translation")
        _, quaternion = series(found, entity, "Transform3D:quaternion")
        reference = {c.descriptor.component: c.as_arrow_array() for c in
                     tree.get_joint_by_name(name).compute_transform_columns(motion.q[keep, axis].tolist(), clamp=False)}
        ref_t = np.array(reference["Transform3D:translation"].flatten().to_pylist()).reshape(-1, 3)
        ref_q = np.array(reference["Transform3D:quaternion"].flatten().to_pylist()).reshape(-1, 4)
        np.testing.assert_allclose(translation.reshape(-1, 3), ref_t, atol=1e-6)
        same = np.sign(np.sum(ref_q * quaternion.reshape(-1, 4), axis=1))[:, None]  # q and -q: one rotation
        np.testing.assert_allclose(quaternion.reshape(-1, 4) * same, ref_q, atol=1e-6)
        assert static(found, entity, "Transform3D:child_frame") == [tree.get_joint_by_name(name).child_link]


@pytest.mark.parametrize("name", ["rl15", "puma560"])
def test_dh_robot_is_drawn_along_its_forward_kinematics(tmp_path, name):
    robot, motion, _, path = record(tmp_path, name, mcap=False, rrd=True)
    found = read_rrd(path)
    keep = display_samples(motion.t, motion.t[0], -np.inf)
    model, data = robot.model, robot.model.createData()
    path = f"{ENTITY_ROBOT}/base"
    lengths = [length for e in found if e.endswith("/link") for length in static(found, e, "Capsules3D:lengths")]
    offsets = [np.linalg.norm(model.jointPlacements[j].translation) for j in range(1, model.njoints)]
    np.testing.assert_allclose(sorted(lengths)[-len([o for o in offsets if o > 1e-6]):],
                               sorted(o for o in offsets if o > 1e-6), rtol=1e-6)  # a capsule per joint offset
    chain = []
    for jid in range(1, model.njoints):
        path += f"/{model.names[jid]}"
        chain.append((series(found, path, "Transform3D:translation")[1], series(found, path, "Transform3D:quaternion")[1]))
    for sample in (0, len(keep) // 2, len(keep) - 1):
        pin.forwardKinematics(model, data, motion.q[keep[sample]])
        rotation, position = np.eye(3), np.zeros(3)
        for jid, (translations, quaternions) in enumerate(chain, start=1):
            x, y, z, w = np.array(quaternions[sample], dtype=float).ravel()
            position = position + rotation @ np.array(translations[sample], dtype=float).ravel()
            rotation = rotation @ pin.Quaternion(w, x, y, z).toRotationMatrix()
            np.testing.assert_allclose(position, data.oMi[jid].translation, atol=2e-6)
            np.testing.assert_allclose(rotation, data.oMi[jid].rotation, atol=2e-6)


def test_joint_transforms_by_hand():
    # a quarter turn about z of a frame rotated a quarter turn about x: compose by hand
    rotation = pin.utils.rotate("x", np.pi / 2)
    translation, quaternion = joint_transforms(rotation, np.array([1.0, 2.0, 3.0]), "revolute", np.array([0.0, 0.0, 1.0]),
                                               np.array([np.pi / 2]))
    x, y, z, w = quaternion[0]
    np.testing.assert_allclose(pin.Quaternion(w, x, y, z).toRotationMatrix(), rotation @ pin.utils.rotate("z", np.pi / 2),
                               atol=1e-15)
    np.testing.assert_array_equal(translation[0], [1.0, 2.0, 3.0])
    slid, turned = joint_transforms(rotation, np.zeros(3), "prismatic", np.array([0.0, 0.0, 1.0]), np.array([0.5]))
    np.testing.assert_allclose(slid[0], rotation @ [0.0, 0.0, 0.5], atol=1e-15)
    identity = quaternion_multiply(np.array([0.0, 0.0, 0.0, 1.0]), turned[0])
    np.testing.assert_allclose(identity, turned[0])


def test_run_properties_are_stored(recorded):
    robot, _, _, found = recorded
    assert static(found, "/__properties/inertia_study", "case") == [robot.name]
    assert static(found, "/__properties/inertia_study", "tool_version") == ["0.1.0"]





@pytest.fixture
def launched(monkeypatch):
    calls = []

    monkeypatch.setenv("DISPLAY", ":0")  # a display to open on (the viewer itself is not started)
    monkeypatch.setattr(viewer, "launch", lambda command, **options: calls.append(command))
    return calls


def test_analyze_writes_both_and_spawns_the_viewer(tmp_path, launched):
    mcap, rrd = tmp_path / "run.mcap", tmp_path / "run.rrd"
    result = run("analyze", "--mcap", str(mcap), "--rrd", str(rrd), "--spawn")
    assert result.exit_code == 0, result.output
    assert mcap.stat().st_size > 0 and rrd.stat().st_size > 0
    assert launched == [[sys.executable, "-m", "rerun", "--bind", "127.0.0.1", str(rrd)]]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.layout.json", "run.mcap", "run.rrd"]
    verify = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stderr


def test_view_opens_a_recording(tmp_path, launched):
    path = tmp_path / "run.rrd"
    path.write_bytes(b"")
    result = run("view", str(path))
    assert result.exit_code == 0, result.output
    assert launched == [[sys.executable, "-m", "rerun", "--bind", "127.0.0.1", str(path)]]
    assert_one_line_error(run("view", str(tmp_path / "missing.mcap")), "missing.mcap", "no such file")
    (tmp_path / "table.txt").write_text("x")
    assert_one_line_error(run("view", str(tmp_path / "table.txt")), ".rrd", ".mcap")
    assert len(launched) == 1


@pytest.mark.parametrize("budget", [10, 300_000])
def test_disk_full(tmp_path, monkeypatch, budget):
    fill_disk_after(monkeypatch, budget)
    out = tmp_path / "run.rrd"
    assert_one_line_error(run("analyze", "--rrd", str(out)), str(out), "disk full")
    assert list(tmp_path.iterdir()) == []


def test_existing_rrd_needs_force(tmp_path):
    out = tmp_path / "run.rrd"
    out.write_bytes(b"keep me")
    assert_one_line_error(run("analyze", "--rrd", str(out)), "already exists")
    assert out.read_bytes() == b"keep me"


def test_rrd_directory_that_is_a_file(tmp_path):
    (tmp_path / "no").write_text("a file, not a folder")
    out = tmp_path / "no" / "run.rrd"
    assert_one_line_error(run("analyze", "--rrd", str(out)), "no is a file")


def test_joint_axes_of_every_pinocchio_joint_kind():
    model = pin.Model()
    axis = np.array([0.0, 0.6, 0.8])
    first = model.addJoint(0, pin.JointModelRevoluteUnaligned(axis), pin.SE3.Identity(), "a")
    second = model.addJoint(first, pin.JointModelPY(), pin.SE3.Identity(), "b")
    model.addJoint(second, pin.JointModelRUBZ(), pin.SE3.Identity(), "c")
    kinds = [joint_motion(model, jid) for jid in (1, 2, 3)]
    assert [kind for kind, _ in kinds] == ["revolute", "prismatic", "revolute"]
    np.testing.assert_array_equal(np.array([u for _, u in kinds]), [axis, [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
