"""Every reader under seeded mutations: a clean InertiaStudyError (one line) or a valid result, never anything else.

The readers: CSV trajectory, motion program, robot YAML, drives overlay, URDF, MJCF and
JointState MCAP (tests/fuzz_cases.py has the seed files and the mutations). The default run
tries ``INERTIA_STUDY_FUZZ_CASES`` seeds per reader (25: a few seconds in all); a longer
campaign sets it higher, e.g. ``INERTIA_STUDY_FUZZ_CASES=3000``, and starts elsewhere with
``INERTIA_STUDY_FUZZ_START``. Seeds that found a bug stay below as regression cases.
"""

from __future__ import annotations

import os
import time

import pytest
from conftest import assert_one_line_error, run
from fuzz_cases import READERS, mutate

from inertia_study.errors import InertiaStudyError

CASES = int(os.environ.get("INERTIA_STUDY_FUZZ_CASES", "25"))
START = int(os.environ.get("INERTIA_STUDY_FUZZ_START", "0"))
CLI_CASES = 4  # of those, the first few go through the command line as well
SECONDS = 30.0  # no case may take longer (the slowest seen: 3 s, a LIN move sampled finely)
BY_NAME = {reader.name: reader for reader in READERS}

# (reader, seed): what the seed found, fixed since
REGRESSIONS = [
    ("mjcf", 262, "a thousand <joint>s named alike in one body: Pinocchio built them for 41 s"),
    ("mjcf", 314, "a centre of mass at 1e308: numpy's eigvalsh raised LinAlgError"),
    ("urdf", 804, "an inertia product of -1e308: LinAlgError"),
    ("program", 1978, "a LIN translation of 1e308: RuntimeWarning overflow in numpy's norm"),
    ("robot", 1978, "a centre of mass of 1e308: RuntimeWarning overflow in the parallel-axis theorem"),
]

# (reader, seed): bugs of the CSV and MCAP readers, which another line of work owns; kept failing-allowed
KNOWN = [
    ("csv", 52, "UnicodeDecodeError from find_bad_cell (io/readers/trajectory_csv.py) for a non-UTF-8 byte past "
                "the header"),
    ("csv", 141, "the same UnicodeDecodeError, another byte"),
    ("mcap", 442, "RuntimeWarning: overflow in velocity_consistency (trajectory/recorded.py) for a position of 1e308"),
    ("mcap", 520, "the same overflow warning, on another line of velocity_consistency"),
]


def read_one(reader, seed: int, folder) -> None:
    """Read the mutation ``seed`` of ``reader``'s seed file; fail on anything but a result or a one-line error."""
    path = folder / f"fuzz-{reader.name}-{seed}{reader.suffix}"
    path.write_bytes(mutate(reader.seed(), seed))
    start = time.perf_counter()
    try:
        reader.read(path)
    except InertiaStudyError as err:
        assert "\n" not in str(err), f"{reader.name} seed {seed}: a message of several lines: {err!s:.300}"
    except Exception as err:
        raise AssertionError(f"{reader.name} seed {seed}: {type(err).__name__}: {err!s:.300}") from err
    seconds = time.perf_counter() - start
    assert seconds < SECONDS, f"{reader.name} seed {seed}: {seconds:.1f} s"
    path.unlink()


def command_for(reader, path) -> list:
    if reader.name in ("robot", "urdf", "mjcf"):
        return ["robot", path]
    if reader.name == "drives":
        return ["robot", "rl15", "--drives", path]
    return ["trajectory", "show", path, "--robot", "rl15"]


@pytest.mark.parametrize("reader", READERS, ids=lambda r: r.name)
def test_mutations_give_a_result_or_one_clean_line(reader, tmp_path, capfd):
    known = {seed for name, seed, _ in KNOWN if name == reader.name}
    for seed in range(START, START + CASES):
        if seed in known:
            continue
        read_one(reader, seed, tmp_path)
        if seed < START + CLI_CASES:
            path = tmp_path / f"cli{reader.suffix}"
            path.write_bytes(mutate(reader.seed(), seed))
            result = run(*command_for(reader, path))
            if result.exit_code != 0:
                assert_one_line_error(result)
            assert "Error:" not in capfd.readouterr().err  # nothing of Pinocchio's own on fd 2


@pytest.mark.parametrize("name, seed, found", REGRESSIONS, ids=[f"{n}-{s}" for n, s, _ in REGRESSIONS])
def test_seeds_that_found_bugs(name, seed, found, tmp_path):
    read_one(BY_NAME[name], seed, tmp_path)


@pytest.mark.parametrize("name, seed, bug", KNOWN, ids=[f"{n}-{s}" for n, s, _ in KNOWN])
def test_seeds_that_found_bugs_in_the_csv_and_mcap_readers(name, seed, bug, tmp_path):
    read_one(BY_NAME[name], seed, tmp_path)  # each was a traceback or a leaked warning before the readers' fixes


def test_the_mutations_are_reproducible_and_varied():
    seed = READERS[0].seed()
    assert mutate(seed, 7) == mutate(seed, 7) and mutate(seed, 7) != mutate(seed, 8)
    assert len({mutate(seed, s) for s in range(50)}) == 50
