"""The one YAML reader: YAML 1.2 numbers, located refusals, merge keys, bounded work."""

from __future__ import annotations

import time
import tracemalloc

import pytest
import yaml
from conftest import ROOT, assert_one_line_error, run, two_link_yaml

from inertia_study.errors import DescriptionError, InertiaStudyError
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.yaml_loader import load_yaml
from inertia_study.model.limits import LimitExceeded


def test_yaml_1_2_numbers_and_plain_words(write):
    data = load_yaml(write("n.yaml", "a: 4e-05\nb: 1e3\nc: 012\nd: 0o17\ne: 0x1F\nf: -.5\ng: .inf\n"
                                     "h: 1:30\ni: yes\nj: on\nk: true\nl: ~\nm: 7\nn: +3\n"))
    assert data["a"] == 4e-05 and isinstance(data["b"], float) and data["b"] == 1000.0
    assert data["c"] == 12 and data["d"] == 15 and data["e"] == 31  # 1.2: no implicit octal
    assert data["f"] == -0.5 and data["g"] == float("inf")
    assert data["h"] == "1:30" and data["i"] == "yes" and data["j"] == "on"  # YAML 1.1 read 90, True, True
    assert data["k"] is True and data["l"] is None
    assert isinstance(data["m"], int) and data["m"] == 7 and data["n"] == 3


def test_every_reader_takes_yaml_1_2_numbers(write, tmp_path):
    robot = write("arm.yaml", two_link_yaml(drives=("{gear_ratio: 1e2, rotor_inertia: 4e-05}", "")))
    loaded = load_robot(str(robot))
    assert loaded.drives.gear_ratio[0] == 100.0 and loaded.drives.rotor_inertia[0] == 4e-05
    drives = write("d.yaml", "drives:\n  elbow: {gear_ratio: 5e1, rotor_inertia: 1e-4}\n")
    assert load_robot(str(robot), drives=drives).drives.rotor_inertia[1] == 1e-4
    program = write("p.yaml", "angle_unit: rad\nperiod: 1e-2\nlimits: {shoulder: {velocity: 1e0}, elbow: {velocity: 2e0}}\n"
                              "start: [0, 0]\nmoves:\n  - ptp: [1e-1, 0]\n")
    result = run("trajectory", "show", program, "--robot", robot)
    assert result.exit_code == 0, result.output
    assert "period      median 10 ms" in result.stdout


def test_tags_never_run_code(write):
    for text in ("a: !!python/object/apply:os.system ['touch pwned']\n", "a: !!python/name:os.system\n"):
        with pytest.raises(DescriptionError, match=r"a.yaml:1: invalid YAML at column 4: could not determine a constructor"):
            load_yaml(write("a.yaml", text))


@pytest.mark.parametrize("data, fragment", [
    (b"a: 1\nname: caf\xe9\n", "x.yaml:2: not UTF-8 text at column 10: byte 0xe9"),
    (b"a: 1\nb: x\x01y\n", "x.yaml:2: invalid YAML at column 5: control character #x0001"),
    (b"a: 1\nb: \x00\n", "x.yaml:2: invalid YAML at column 4: control character #x0000"),
    (b"\xff\xfea\x00:\x001\x00", "x.yaml:1: not UTF-8 text at column 1"),  # UTF-16
])
def test_bytes_that_are_not_text_are_one_located_error(tmp_path, data, fragment):
    path = tmp_path / "x.yaml"
    path.write_bytes(data)
    with pytest.raises(DescriptionError) as err:
        load_yaml(path)
    assert fragment in str(err.value) and "\n" not in str(err.value)


def test_a_byte_order_mark_is_read(tmp_path):
    path = tmp_path / "bom.yaml"
    path.write_bytes(b"\xef\xbb\xbfa: 1\n")
    assert load_yaml(path) == {"a": 1}


def test_duplicate_keys_name_both_lines(write):
    with pytest.raises(DescriptionError, match=r"p.yaml:4: .*key 'moves' is given twice, on lines 2 and 4"):
        load_yaml(write("p.yaml", "start: [0]\nmoves:\n  - wait: 1\nmoves:\n  - wait: 2\n"))
    with pytest.raises(DescriptionError, match="key 'gear_ratio' is given twice, on lines 1 and 1"):
        load_yaml(write("d.yaml", "a: {gear_ratio: 1, gear_ratio: 2}\n"))


def test_merge_keys_are_read_and_own_keys_win(write):
    data = load_yaml(write("m.yaml", "base: &d {gear_ratio: 100, rotor_inertia: 1e-4}\n"
                                     "x:\n  <<: *d\n  gear_ratio: 50\n"
                                     "y:\n  <<: [{max_torque: 3, gear_ratio: 7}, *d]\n"))
    assert data["x"] == {"gear_ratio": 50, "rotor_inertia": 1e-4} and data["x"].lines["gear_ratio"] == 4
    assert data["y"] == {"gear_ratio": 7, "rotor_inertia": 1e-4, "max_torque": 3}  # the first list entry wins
    with pytest.raises(DescriptionError, match="a merge key '<<' takes a mapping"):
        load_yaml(write("bad.yaml", "a: {<<: 1}\n"))


def test_robot_files_share_drive_data_through_merge_keys(write):
    text = "defaults: &harmonic {gear_ratio: 100, rotor_inertia: 4e-05, max_torque: 3}\n" + two_link_yaml(
        drives=("*harmonic", "{<<: *harmonic, gear_ratio: 80}"))
    drives = load_robot(str(write("arm.yaml", text))).drives
    assert list(drives.gear_ratio) == [100.0, 80.0] and list(drives.rotor_inertia) == [4e-05, 4e-05]
    overlay = write("d.yaml", "x-drive: &harmonic {gear_ratio: 100, rotor_inertia: 4e-05}\ndrives:\n"
                              "  shoulder: *harmonic\n  elbow: {<<: *harmonic, gear_ratio: 80}\n")
    drives = load_robot(str(write("bare.yaml", two_link_yaml())), drives=overlay).drives
    assert list(drives.gear_ratio) == [100.0, 80.0]
    with pytest.raises(DescriptionError, match="unknown field 'x-drive' in the drive of joint"):  # top level only
        load_robot(str(write("bare.yaml", two_link_yaml())),
                   drives=write("e.yaml", "drives:\n  elbow: {gear_ratio: 8, x-drive: 1}\n"))


@pytest.mark.parametrize("text, fragment", [
    ("? [a, b]\n: 1\n", "a mapping key must be a plain value, found a list"),
    ("{a: 1}: 2\n", "a mapping key must be a plain value, found a mapping"),
    ("a: &a [*a]\n", "an alias refers to a node that contains it"),
    ("a: *nothing\n", "found undefined alias"),
    ("a: !!int 4e5\n", "'4e5' is not an integer"),
    ("a: !!float abc\n", "'abc' is not a number"),
    ("a: !!timestamp nope\n", "cannot read timestamp value"),
    ("a: !!binary 'abcde'\n", "failed to decode base64"),
    ("- 1\n- 2\n", "expected a YAML mapping at the top level"),
])
def test_malformed_structures_are_one_line(write, text, fragment):
    with pytest.raises(DescriptionError) as err:
        load_yaml(write("s.yaml", text))
    assert fragment in str(err.value) and "\n" not in str(err.value)


def test_integers_too_large_for_a_float_are_refused(write):
    robot = write("arm.yaml", two_link_yaml(m1="1" + "0" * 350))
    assert_one_line_error(run("analyze", "--robot", robot, "--trajectory", ROOT / "trajectories" / "rl15-demo.csv"),
                          "arm.yaml:", "'mass' is too large for a number")
    with pytest.raises(DescriptionError, match="an integer of 5001 digits is too large"):
        load_yaml(write("huge.yaml", "mass: 1" + "0" * 5000 + "\n"))


def billion_laughs(levels: int = 9) -> str:
    lines = ["a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for i in range(1, levels):
        name, previous = chr(97 + i), chr(96 + i)
        lines.append(f"{name}: &{name} [" + ", ".join([f"*{previous}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def bounded(function):
    """``function()``'s error, with the seconds and peak megabytes it took."""
    tracemalloc.start()
    start = time.perf_counter()
    try:
        function()
    except InertiaStudyError as err:
        error = err
    else:
        error = None
    seconds = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    return error, seconds, peak


def test_billion_laughs_is_refused_fast_in_bounded_memory(write):
    path = write("lol.yaml", billion_laughs())
    error, seconds, peak = bounded(lambda: load_yaml(path))
    assert isinstance(error, LimitExceeded | DescriptionError)
    assert "YAML nodes once aliases are expanded, more than the limit of 200000" in str(error)
    assert "INERTIA_STUDY_MAX_YAML_NODES" in str(error)
    assert seconds < 2.0 and peak < 20.0
    result = run("analyze", "--robot", path)
    assert_one_line_error(result, "lol.yaml:", "more than the limit")


@pytest.mark.parametrize("text", [
    "a: " + "[" * 50000 + "]" * 50000 + "\n",
    "a: " + "{b: " * 5000 + "1" + "}" * 5000 + "\n",
    "".join(" " * i + f"k{i}:\n" for i in range(300)),
    "a0: &a0 1\n" + "".join(f"a{i}: &a{i} [*a{i - 1}]\n" for i in range(1, 2000)),  # deep only through aliases
])
def test_deep_nesting_is_refused_without_recursion_error(write, text):
    error, seconds, _ = bounded(lambda: load_yaml(write("deep.yaml", text)))
    assert "levels of nesting, more than the limit of 64" in str(error) and "INERTIA_STUDY_MAX_YAML_DEPTH" in str(error)
    assert seconds < 2.0


def test_limits_come_from_the_environment(write, monkeypatch):
    path = write("a.yaml", "a: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n")
    monkeypatch.setenv("INERTIA_STUDY_MAX_YAML_NODES", "5")
    with pytest.raises(DescriptionError, match="more than the limit of 5"):
        load_yaml(path)
    monkeypatch.setenv("INERTIA_STUDY_MAX_YAML_NODES", "many")
    with pytest.raises(InertiaStudyError, match="INERTIA_STUDY_MAX_YAML_NODES='many': must be a positive integer"):
        load_yaml(path)
    monkeypatch.delenv("INERTIA_STUDY_MAX_YAML_NODES")
    monkeypatch.setenv("INERTIA_STUDY_MAX_YAML_BYTES", "20")
    with pytest.raises(LimitExceeded, match=r"a.yaml: a YAML file of 35 bytes, more than the limit of 20"):
        load_yaml(path)


def test_the_shipped_files_read_as_pyyaml_reads_them():
    def plain(value):
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        return [plain(v) for v in value] if isinstance(value, list) else value

    files = sorted((ROOT / "robots").glob("*.yaml")) + sorted((ROOT / "trajectories").glob("*.yaml"))
    assert len(files) >= 8
    for path in files:
        assert plain(load_yaml(path)) == yaml.safe_load(path.read_text(encoding="utf-8")), path
