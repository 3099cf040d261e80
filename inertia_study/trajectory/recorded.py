"""Recorded joint states as a trajectory: names, time base, order, gaps, derivatives.

Pure computation on the arrays decoded from a log (:mod:`inertia_study.io.readers.jointstate_mcap`
reads rosbag2 MCAP files into a :class:`Recording`). The steps, each reported in the
trajectory's notes when it changes something:

1. time: the header stamp, or the log time (``time="auto"`` takes the header stamp
   unless some stamps are zero);
2. names: the message's joints are matched to the model's by name (any order; joints the
   model lacks are ignored; a model joint the messages lack needs ``fix``);
3. order: messages are sorted by time (stable), repeated stamps keep the first message;
4. ``t = 0`` at the first message; ``start``/``end`` cut a window [s];
5. gaps longer than ``GAP_FACTOR`` median periods are reported;
6. ``resample``: linear interpolation onto a uniform grid of that period [s];
7. velocities: the messages' when every message has them and they agree with the
   positions (:func:`velocity_consistency`), else derived with
   :func:`~inertia_study.trajectory.trajectory.local_polynomial_derivatives`; accelerations are
   always derived (JointState has none), from the velocities.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from inertia_study.errors import JointNotFound, TrajectoryError
from inertia_study.model.limits import MAX_SAMPLES
from inertia_study.model.pinocchio_model import BASE_AXES
from inertia_study.trajectory.trajectory import (
    DERIVATIVE_HALF_WIDTH,
    GAP_FACTOR,
    MAX_VALUE,
    Trajectory,
    first_beyond,
    make_trajectory,
    run_parts,
    use_compiled,
)

VELOCITY_TOLERANCE = 0.1  # relative disagreement between message velocities and positions
CONSISTENCY_BASELINE = 10  # samples over which integrated velocities are compared
TIME_MODES = ("auto", "header", "log")


@dataclass(frozen=True)
class JointStateSeries:
    """Messages that carry the same joints, in the order they were read.

    Attributes:
        names: the joint names of every message of the series.
        header_ns: header stamps ``(m,)`` [ns].
        log_ns: log (receive) times ``(m,)`` [ns].
        position: ``(m, k)`` in [rad] or [m], columns in ``names`` order.
        velocity: ``(m, k)`` or ``None`` when the messages carry none.

    """

    names: tuple[str, ...]
    header_ns: np.ndarray
    log_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray | None


@dataclass(frozen=True)
class Recording:
    """The JointState messages of one topic of a log, with what reading it noticed."""

    topic: str
    series: tuple[JointStateSeries, ...]
    source: str
    notes: tuple[str, ...] = ()

    @property
    def messages(self) -> int:
        """Number of messages."""
        return sum(len(s.header_ns) for s in self.series)


def choose_time(recording: Recording, mode: str) -> tuple[list[np.ndarray], str | None]:
    """Per-series times [ns] for ``mode`` (auto, header, log), and a note when auto falls back."""
    headers = _joined([s.header_ns for s in recording.series])  # one series: its own array, not a copy
    logs = _joined([s.log_ns for s in recording.series])
    zero_headers = int(np.count_nonzero(headers == 0))
    if zero_headers == len(headers) and not logs.any():
        raise TrajectoryError(f"{recording.source}: timestamps are zero everywhere (header stamps and log times)")
    if mode == "header" and zero_headers:
        raise TrajectoryError(
            f"{recording.source}: {zero_headers} of {len(headers)} messages on {recording.topic} have a zero "
            "header stamp (use {time=log})", parameters=("time",)
        )
    if mode == "log" and not logs.any():
        raise TrajectoryError(f"{recording.source}: the log times are zero everywhere (use {{time=header}})",
                              parameters=("time",))
    if mode == "header" or (mode == "auto" and not zero_headers):
        return [s.header_ns for s in recording.series], None
    note = None
    if mode == "auto":
        which = "all" if zero_headers == len(headers) else f"{zero_headers} of {len(headers)}"
        note = f"header stamps are zero in {which} messages: using the log time"
    return [s.log_ns for s in recording.series], note


def _joined(arrays: list[np.ndarray]) -> np.ndarray:
    return arrays[0] if len(arrays) == 1 else np.concatenate(arrays)


def match_names(recording: Recording, joint_names: tuple[str, ...], fix: dict[str, float]) -> list[str]:
    """Check the joints against the model's; the notes to report (ignored or overridden joints)."""
    for name in fix:
        if name not in joint_names:
            raise JointNotFound(name, joint_names, "{fix}: ", parameters=("fix",))
    seen = {name for s in recording.series for name in s.names}
    for s in recording.series:
        if len(set(s.names)) != len(s.names):
            twice = next(n for n in s.names if s.names.count(n) > 1)
            raise TrajectoryError(f"{recording.source}: messages on {recording.topic} name joint {twice!r} twice")
    missing = [j for j in joint_names if j not in seen and j not in fix]
    if missing:
        base = [j for j in missing if j in BASE_AXES]
        hint = ("the recording has no base axes: analyse the arm fixed-base with {base=fixed}, or give "
                "{fix} JOINT=VALUE for each") if base else "give {fix} JOINT=VALUE for each"
        raise TrajectoryError(
            f"{recording.source}: model joint(s) {', '.join(missing)} never appear on {recording.topic} "
            f"(it has {', '.join(sorted(seen))}); {hint}", parameters=("base", "fix") if base else ("fix",)
        )
    notes = []
    extra = sorted(seen - set(joint_names))
    if extra:
        notes.append(f"ignored joint(s) the model lacks: {', '.join(extra)}")
    overridden = [j for j in fix if j in seen]
    if overridden:
        notes.append(f"--fix overrides recorded joint(s) {', '.join(overridden)}")
    return notes


def assemble(recording: Recording, times: list[np.ndarray], joint_names: tuple[str, ...], fix: dict[str, float]):
    """``(t_ns, q, qd or None, notes)`` in model order, sorted, one sample per stamp."""
    wanted = [j for j in joint_names if j not in fix]
    if all(set(wanted) <= set(s.names) for s in recording.series):
        return _concatenate(recording, times, joint_names, fix)
    return _merge(recording, times, joint_names, fix)


def _columns(values: list[np.ndarray], names: list[tuple[str, ...]], joint_names, fix) -> np.ndarray:
    """Stack per-series arrays ``(m_s, k_s)`` into one ``(M, n)`` in model order.

    One series whose columns are the model's joints in its order is returned as it is (no copy).
    """
    if len(values) == 1 and not fix and tuple(names[0]) == tuple(joint_names) and values[0].dtype == np.float64:
        return values[0]
    out = np.empty((sum(len(v) for v in values), len(joint_names)))
    for i, joint in enumerate(joint_names):
        if joint in fix:
            out[:, i] = fix[joint]
    row = 0
    for v, n in zip(values, names):
        columns = np.array([-1 if joint in fix else n.index(joint) for joint in joint_names], np.int64)
        if use_compiled(len(v)):
            from inertia_study.trajectory.compiled import copy_columns

            copy_columns(v, columns, out, row)  # row by row: no strided pass per column
        else:
            for i, column in enumerate(columns.tolist()):
                if column >= 0:
                    out[row:row + len(v), i] = v[:, column]
        row += len(v)
    return out


def _concatenate(recording: Recording, times: list[np.ndarray], joint_names, fix):
    series = recording.series
    names = [s.names for s in series]
    t_ns = _joined(times)
    q = _columns([s.position for s in series], names, joint_names, fix)
    qd = None
    velocities = [s.velocity for s in series if s.velocity is not None]
    if len(velocities) == len(series):
        qd = _columns(velocities, names, joint_names, {j: 0.0 for j in fix})
    notes = []
    backwards = sum(_steps(t)[0] for t in times)  # in reading order
    if backwards:
        notes.append(f"{backwards} message(s) out of time order: sorted")
    if (backwards if len(times) == 1 else _steps(t_ns)[0]):  # out of order, or several layouts to interleave
        order = np.argsort(t_ns, kind="stable")
        t_ns, q = t_ns[order], q[order]
        qd = qd[order] if qd is not None else None
    if _steps(t_ns)[1]:
        keep = np.concatenate([[True], np.diff(t_ns) > 0])
        notes.append(f"dropped {int(np.count_nonzero(~keep))} message(s) with a repeated time stamp (kept the first)")
        t_ns, q = t_ns[keep], q[keep]
        qd = qd[keep] if qd is not None else None
    return t_ns, q, qd, notes


def _steps(t_ns: np.ndarray) -> tuple[int, int]:
    """How many steps of ``t_ns`` go backwards, and how many repeat a stamp."""
    if use_compiled(len(t_ns)):
        from inertia_study.trajectory.compiled import step_counts

        backwards, repeats = step_counts(t_ns)
        return int(backwards), int(repeats)
    steps = np.diff(t_ns)
    return int(np.count_nonzero(steps < 0)), int(np.count_nonzero(steps == 0))


def _merge(recording: Recording, times: list[np.ndarray], joint_names, fix):
    """Joints carried by different messages: each interpolated linearly onto all stamps."""
    t_all = np.unique(np.concatenate(times))
    q = np.zeros((len(t_all), len(joint_names)))
    qd = np.zeros_like(q)
    spans, all_velocities = [], True
    for i, name in enumerate(joint_names):
        if name in fix:
            q[:, i] = fix[name]
            continue
        parts = [(t, s) for t, s in zip(times, recording.series) if name in s.names]
        tj = np.concatenate([t for t, _ in parts])
        qj = np.concatenate([s.position[:, s.names.index(name)] for _, s in parts])
        order = np.argsort(tj, kind="stable")
        keep = np.concatenate([[True], np.diff(tj[order]) > 0])
        tj, qj = tj[order][keep], qj[order][keep]
        q[:, i] = np.interp(t_all, tj, qj)
        spans.append((tj[0], tj[-1]))
        velocities = [s.velocity[:, s.names.index(name)] for _, s in parts if s.velocity is not None]
        if len(velocities) == len(parts):
            vj = np.concatenate(velocities)[order][keep]
            qd[:, i] = np.interp(t_all, tj, vj)
        else:
            all_velocities = False
    lo, hi = max(a for a, _ in spans), min(b for _, b in spans)
    inside = (t_all >= lo) & (t_all <= hi)
    note = (f"the joints arrive in {len(recording.series)} different message layouts: each joint is "
            "interpolated linearly onto the union of the stamps where all are known")
    return t_all[inside], q[inside], (qd[inside] if all_velocities else None), [note]


def check_finite(t: np.ndarray, values: np.ndarray, joint_names: tuple[str, ...], what: str, source: str) -> None:
    """Raise on the first NaN, infinite or absurd (beyond ``MAX_VALUE``) value, naming the joint and time."""
    found = first_beyond(values, MAX_VALUE)
    if found is not None:
        k, i = found
        beyond = f", beyond the limit of {MAX_VALUE:g}" if np.isfinite(values[k, i]) else ""
        raise TrajectoryError(f"{source}: {what} of joint {joint_names[i]!r} is {values[k, i]:.6g} at t = {t[k]:.6g} s{beyond}")


def gap_note(t: np.ndarray) -> str | None:
    """A note on steps longer than ``GAP_FACTOR`` median periods, if any."""
    steps = np.diff(t)
    median = float(np.median(steps))
    gaps = np.flatnonzero(steps > GAP_FACTOR * median)
    if not gaps.size:
        return None
    worst = int(gaps[np.argmax(steps[gaps])])
    return (f"{gaps.size} gap(s) longer than {GAP_FACTOR:g} x the median period ({median * 1e3:.4g} ms); "
            f"the longest {steps[worst]:.4g} s after t = {t[worst]:.6g} s")


def seconds_since(t_ns: np.ndarray) -> np.ndarray:
    """``(t_ns - t_ns[0]) * 1e-9`` [s] (one pass when compiled)."""
    if use_compiled(len(t_ns)):
        from inertia_study.trajectory.compiled import seconds_since_first

        return seconds_since_first(t_ns)
    return (t_ns - t_ns[0]) * 1e-9


def resample(t: np.ndarray, q: np.ndarray, qd: np.ndarray | None, period: float, *, context: str = ""):
    """Linear interpolation onto ``t[0] + k period`` up to ``t[-1]`` (at most :data:`MAX_SAMPLES` samples)."""
    if period <= 0:
        raise TrajectoryError(f"{{resample_period}} must be a period > 0 [s], found {period}", parameters=("resample_period",))
    count = (t[-1] - t[0]) / period + 1
    MAX_SAMPLES.check(count if np.isfinite(count) else np.inf,
                      f"{context}resampling {t[-1] - t[0]:.6g} s every {{resample_period={period:.6g}}} s would make ",
                      parameters=("resample_period",))
    if count < 2:
        raise TrajectoryError(f"{context}resampling {t[-1] - t[0]:.6g} s every {{resample_period={period:.6g}}} s "
                              "keeps 1 sample; a trajectory needs at least 2", parameters=("resample_period",))
    grid = t[0] + period * np.arange(int(np.floor((t[-1] - t[0]) / period + 1e-9)) + 1)
    interp = lambda values: np.column_stack([np.interp(grid, t, values[:, i]) for i in range(values.shape[1])])  # noqa: E731
    return grid, interp(q), (interp(qd) if qd is not None else None)


def velocity_consistency(t: np.ndarray, q: np.ndarray, qd: np.ndarray, *, compiled: bool | None = None) -> np.ndarray:
    """Per joint, how far the velocities' integral strays from the positions ``(n,)``.

    Values up to 1 mean consistent.

    Over baselines of ``m = CONSISTENCY_BASELINE`` samples the residual
    ``r = dq - integral qd dt`` (trapezoid rule) is compared with what is allowed:
    ``VELOCITY_TOLERANCE * rms(dq) + 3 sqrt(2) sigma``, with ``sigma`` the position noise
    estimated from second differences (``rms(d2 q) / sqrt(6)`` for white noise). A wrong
    sign gives about ``2 / VELOCITY_TOLERANCE = 20``, wrong units far more; a joint at rest
    with noisy positions and zero velocity about 1/3.

    ``compiled``: the compiled loops (:func:`inertia_study.trajectory.compiled.velocity_spread`,
    one pass per sum over every joint, no temporaries, the three sums on threads), the numpy route (``False``; the same
    numbers bit for bit), or by the number of samples (``None``).
    """
    if compiled if compiled is not None else use_compiled(len(t)):
        from inertia_study.trajectory.compiled import velocity_spread

        return velocity_spread(t, q, qd, CONSISTENCY_BASELINE, VELOCITY_TOLERANCE, run=run_parts)
    m = min(CONSISTENCY_BASELINE, len(t) - 1)
    dt = np.diff(t)
    spread = np.empty(q.shape[1])
    for i in range(q.shape[1]):  # one joint at a time: temporaries of (T,), not (T, n)
        x, v = q[:, i], qd[:, i]
        integral = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
        drift = (x - x[0]) - integral
        sigma = _rms(x[2:] - 2 * x[1:-1] + x[:-2]) / np.sqrt(6.0) if len(t) > 2 else 0.0
        allowed = VELOCITY_TOLERANCE * _rms(x[m:] - x[:-m]) + 3.0 * np.sqrt(2.0) * sigma + 1e-12
        spread[i] = _rms(drift[m:] - drift[:-m]) / allowed
    return spread


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x)))


def recording_trajectory(
    recording: Recording,
    joint_names: tuple[str, ...],
    *,
    fix: dict[str, float] | None = None,
    time: str = "auto",
    resample_period: float | None = None,
    start: float | None = None,
    end: float | None = None,
    half_width: int = DERIVATIVE_HALF_WIDTH,
) -> Trajectory:
    """The trajectory of the model's joints in ``recording`` (see the module docstring).

    The recording's arrays are released once assembled in model order, so a recording
    passed as a temporary (``recording_trajectory(read_recording(...), ...)``) does not
    stay in memory beside the trajectory.

    Args:
        recording: the decoded messages of one topic.
        joint_names: the model's joints, in its order.
        fix: values [rad or m] for model joints the messages lack.
        time: ``auto``, ``header`` or ``log``.
        resample_period: uniform period [s], or ``None`` to keep the recorded stamps.
        start: start of the window [s] on the time axis that starts at 0 at the first message.
        end: end of the window [s].
        half_width: half width of the derivative filter's window [samples].

    """
    fix = fix or {}
    source = f"{recording.source} ({recording.topic})"
    if time not in TIME_MODES:
        raise TrajectoryError(f"{{time}} must be one of {', '.join(TIME_MODES)}, found {time!r}", parameters=("time",))
    if not recording.messages:
        raise TrajectoryError(f"{recording.source}: no messages on {recording.topic}")
    notes = list(recording.notes) + match_names(recording, joint_names, fix)
    times, time_note = choose_time(recording, time)
    notes += [time_note] if time_note else []
    t_ns, q, qd, assembly_notes = assemble(recording, times, joint_names, fix)
    notes += assembly_notes
    del recording, times  # the decoded messages are no longer needed
    t = seconds_since(t_ns)
    first_ns = int(t_ns[0])
    del t_ns
    if start is not None or end is not None:
        keep = (t >= (start if start is not None else -np.inf)) & (t <= (end if end is not None else np.inf))
        t, q, qd = t[keep], q[keep], (qd[keep] if qd is not None else None)
    if len(t) < 2:
        raise TrajectoryError(f"{source}: {len(t)} sample(s) in the window [{start}, {end}] s; a trajectory needs at least 2")
    check_finite(t, q, joint_names, "position", source)
    if qd is not None:
        check_finite(t, qd, joint_names, "velocity", source)
    notes += [n for n in [gap_note(t)] if n]
    if resample_period is not None:
        t, q, qd = resample(t, q, qd, resample_period, context=f"{source}: ")
        notes.append(f"resampled every {resample_period:g} s by linear interpolation ({len(t)} samples)")
    return replace(_with_derivatives(t, q, qd, joint_names, source, half_width, notes), start_time_ns=first_ns)


def _with_derivatives(t, q, qd, joint_names, source, half_width, notes) -> Trajectory:
    window = f"local cubic least-squares fit over {2 * half_width + 1} samples"
    if qd is not None:
        spread = velocity_consistency(t, q, qd)
        worst = int(np.argmax(spread))
        if spread[worst] <= 1.0:
            trajectory = make_trajectory(t, q, joint_names, qd=qd, source=source, half_width=half_width)
            return replace(trajectory, derivatives=f"qd from the messages (consistent with the positions); qdd derived: {window} of qd",
                           notes=tuple(notes))
        notes.append(f"message velocities disagree with the positions (joint {joint_names[worst]!r}: their integral "
                     f"strays {spread[worst]:.3g} times the allowed {VELOCITY_TOLERANCE:g} of the motion): ignored")
    trajectory = make_trajectory(t, q, joint_names, source=source, half_width=half_width)
    return replace(trajectory, derivatives=f"qd and qdd derived from the positions: {window}", notes=tuple(notes))
