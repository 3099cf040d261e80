"""The coupling study: metrics, flags and validated simplified models along a trajectory.

Two streaming passes over the trajectory, each holding one chunk of H in memory:

1. :func:`inertia_study.analysis.statistics.study_inertia` with a :class:`~inertia_study.analysis.coupling.metrics.CouplingAccumulator`
   sink: element statistics, normalised couplings, coupling torques;
2. the simplified models built from pass 1 (flags, nominal diagonal, blocks) and their
   torque errors, plus the envelope of the plotted elements.

Pass 2 computes H again, unless the caller gives a :class:`KeptInertia` (the CLI gives an
unlinked temporary file, :mod:`inertia_study.io.spill`) that keeps pass 1's chunks for it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from inertia_study.analysis.coupling.metrics import (
    REFERENCES,
    CouplingAccumulator,
    CouplingFlags,
    CouplingStats,
    CouplingThresholds,
    ReferenceTorque,
    ThresholdError,
    VariationThresholds,
    flag_couplings,
    reference_torque,
)
from inertia_study.analysis.coupling.series import Envelope, EnvelopeRecorder
from inertia_study.analysis.coupling.simplify import (
    BUDGET_METRICS,
    NOMINALS,
    ModelErrorAccumulator,
    ModelErrors,
    SimplifiedModel,
    block_model,
    check_budget,
    check_partition,
    choose_blocks,
    constant_model,
    diagonal_model,
    full_model,
    masked_model,
    recommend,
)
from inertia_study.analysis.statistics import ChunkSink, ElementAccumulator, ElementStats, inertia_chunks
from inertia_study.analysis.torques import TorqueSink, TorqueStats
from inertia_study.dynamics.backends import DEFAULT_METHOD
from inertia_study.dynamics.inertia import CHUNK_SIZE, iter_inertia
from inertia_study.dynamics.torque import Loads
from inertia_study.model.robot import Robot
from inertia_study.progress import SILENT, Stages
from inertia_study.trajectory.trajectory import Trajectory


class KeptInertia(Protocol):
    """Keeps pass 1's chunks of H for pass 2, so H is computed once (a chunk sink with a replay).

    ``keep(samples, H)`` is called with each chunk of pass 1, in order; ``replay()`` then
    gives the same ``(samples, H)`` chunks, the same numbers, from the first: all of them, or
    the first ones only (a store of bounded size), or None when it kept none it can give back.
    Pass 2 computes H for the samples after the chunks replayed.
    """

    def __call__(self, samples: slice, H: np.ndarray) -> None:
        """Keep the chunk ``H`` ``(k, n, n)`` of ``samples`` (the samples after the last chunk's)."""

    def replay(self) -> Iterator[tuple[slice, np.ndarray]] | None:
        """The kept ``(samples, H)`` chunks in order from the first, or None."""


@dataclass(frozen=True)
class CouplingOptions:
    """Choices of the coupling study (defaults justified in docs/coupling.md).

    Attributes:
        thresholds: when a pair is droppable.
        variation: wording of the diagonal variation.
        budget: error budget, fraction of each axis' reference torque [-].
        budget_metric: ``max`` (worst sample) or ``rms`` error against the budget.
        nominal: ``mean``, ``max`` or ``min`` of H_ii for the constant model.
        blocks: 0-based partition for the block model; None: from the coupling structure.
        reference: ``rated`` or ``max`` motor torque, or ``inertial`` (see
            :func:`~inertia_study.analysis.coupling.metrics.reference_torque`).
        series: number of largest couplings recorded over time for plots.
        series_points: at most this many points per recorded series.

    """

    thresholds: CouplingThresholds = field(default_factory=CouplingThresholds)
    variation: VariationThresholds = field(default_factory=VariationThresholds)
    budget: float = 0.05
    budget_metric: str = "max"
    nominal: str = "mean"
    blocks: tuple[tuple[int, ...], ...] | None = None
    reference: str = "rated"
    series: int = 4
    series_points: int = 2000

    def __post_init__(self) -> None:
        check_budget(self.budget)
        for name, value, choices in (
            ("nominal", self.nominal, NOMINALS),
            ("budget metric", self.budget_metric, BUDGET_METRICS),
            ("reference", self.reference, REFERENCES),
        ):
            if value not in choices:
                raise ThresholdError(name, value, f"one of {', '.join(choices)}")  # type: ignore[arg-type]


@dataclass(frozen=True)
class CouplingStudy:
    """Everything the coupling study found (link-side arrays unless said otherwise).

    Attributes:
        robot, trajectory: what was studied.
        method: the inertia backend.
        elements: element statistics of H, link frame (``referred()`` gives the others).
        coupling: coupling metrics.
        reference: the reference torque of every axis.
        flags: droppable and significant pairs.
        ratio: ``max/min`` of each diagonal element ``(n,)`` (the same in every frame).
        variation: the paper's wording for each ratio.
        models: the simplified models, (a) full first.
        errors: their torque errors, by model name.
        recommended: the name of the simplest model within the budget.
        options: the options used.
        envelope: the recorded time series (None when ``series`` is 0 and no diagonal kept).
        torques: the joint torques along the trajectory (None for a floating base).

    """

    robot: Robot
    trajectory: Trajectory
    method: str
    elements: ElementStats
    coupling: CouplingStats
    reference: ReferenceTorque
    flags: CouplingFlags
    ratio: np.ndarray
    variation: tuple[str, ...]
    models: tuple[SimplifiedModel, ...]
    errors: dict[str, ModelErrors]
    recommended: str
    options: CouplingOptions
    envelope: Envelope | None
    torques: TorqueStats | None = None

    def model(self, name: str) -> SimplifiedModel:
        """The simplified model called ``name``."""
        return next(m for m in self.models if m.name == name)

    def nominal_diagonal(self, nominal: str | None = None) -> np.ndarray:
        """``mean``, ``max`` or ``min`` over time of each H_ii (link side) ``(n,)``."""
        which = nominal or self.options.nominal
        return np.diag(getattr(self.elements, which)).copy()


def build_models(
    n: int, flags: CouplingFlags, nominal_values: np.ndarray, partition: tuple[tuple[int, ...], ...], nominal: str
) -> tuple[SimplifiedModel, ...]:
    """The five models: full, masked, block, diagonal, constant."""
    return (
        full_model(n),
        masked_model(flags.mask),
        block_model(partition, n),
        diagonal_model(n),
        constant_model(nominal_values, nominal),
    )


def plotted_elements(flags: CouplingFlags, count: int) -> list[tuple[int, int]]:
    """The diagonal and the ``count`` pairs (i < j) with the largest torque share."""
    n = len(flags.share)
    rows, cols = np.triu_indices(n, 1)
    order = np.argsort(-flags.share[rows, cols], kind="stable")[:count]
    return [(i, i) for i in range(n)] + [(int(rows[k]), int(cols[k])) for k in order]


def iter_range(robot: Robot, trajectory: Trajectory, samples: slice, *, method: str,
               chunk_size: int) -> Iterator[tuple[slice, np.ndarray]]:
    """``(samples, H)`` chunks of the sample range ``samples``, with indices into the whole trajectory."""
    start = samples.start or 0
    for chunk, H in iter_inertia(robot, trajectory.q[samples], method=method, chunk_size=chunk_size):
        yield slice(chunk.start + start, chunk.stop + start), H


def kept_then_computed(robot: Robot, trajectory: Trajectory, samples: slice,
                       kept: Iterable[tuple[slice, np.ndarray]] | None, *, method: str,
                       chunk_size: int) -> Iterator[tuple[slice, np.ndarray]]:
    """``(samples, H)`` chunks of ``samples``: those ``kept`` (the first ones, from pass 1), then H computed for the rest.

    The computed chunks start where the kept ones stop, every ``chunk_size`` samples, so the
    chunks are pass 1's, and every per-chunk sum the same, whichever way H came.
    """
    stop = samples.start or 0
    for chunk, H in kept or ():
        yield chunk, H
        stop = chunk.stop
    if stop < samples.stop:
        yield from iter_range(robot, trajectory, slice(stop, samples.stop), method=method, chunk_size=chunk_size)


@dataclass
class FirstPass:
    """Pass 1 over a range of samples: element statistics and coupling metrics, still open.

    ``merge`` folds in the pass over the range that follows, so a long trajectory can be
    cut into ranges studied apart (in other processes) and joined in order.
    """

    elements: ElementAccumulator
    coupling: CouplingAccumulator

    def merge(self, other: FirstPass) -> None:
        """Fold in the pass over the samples that follow."""
        self.elements.merge(other.elements)
        self.coupling.merge(other.coupling)


def first_pass(robot: Robot, trajectory: Trajectory, samples: slice | None = None, *, method: str = DEFAULT_METHOD,
               chunk_size: int = CHUNK_SIZE, sinks: Sequence[ChunkSink] = ()) -> FirstPass:
    """Pass 1 over ``samples`` (default: all) of ``trajectory``; each chunk also goes to ``sinks``."""
    done = FirstPass(ElementAccumulator(robot.n), CouplingAccumulator(trajectory.qdd))
    for chunk, H in inertia_chunks(robot, trajectory, sinks, samples=samples, method=method, chunk_size=chunk_size):
        done.elements.add(chunk, H)
        done.coupling.add(chunk, H)
        for sink in sinks:
            sink(chunk, H)
    return done


@dataclass(frozen=True)
class ModelPlan:
    """What pass 1 decides: the statistics, reference torques, flags and the models to validate."""

    elements: ElementStats
    coupling: CouplingStats
    reference: ReferenceTorque
    flags: CouplingFlags
    models: tuple[SimplifiedModel, ...]
    plotted: tuple[tuple[int, int], ...]


def plan_models(robot: Robot, first: FirstPass, options: CouplingOptions) -> ModelPlan:
    """The flags and simplified models from pass 1 over the whole trajectory."""
    user_blocks = check_partition(options.blocks, robot.n) if options.blocks is not None else None
    elements = first.elements.result()
    coupling = first.coupling.result()
    reference = reference_torque(robot.drives, coupling.inertial_max, kind=options.reference)
    flags = flag_couplings(coupling, reference, options.thresholds)
    nominal_values = np.diag(getattr(elements, options.nominal)).copy()
    share = coupling.share(reference.values)[options.budget_metric]
    strong = flags.k_max > options.thresholds.coupling
    np.fill_diagonal(strong, False)
    partition = user_blocks or choose_blocks(strong, share, options.budget)
    models = build_models(robot.n, flags, nominal_values, partition, options.nominal)
    return ModelPlan(elements=elements, coupling=coupling, reference=reference, flags=flags, models=models,
                     plotted=tuple(plotted_elements(flags, options.series)))


@dataclass
class SecondPass:
    """Pass 2 over a range of samples: the models' torque errors and the plotted envelope."""

    errors: ModelErrorAccumulator
    recorder: EnvelopeRecorder

    def merge(self, other: SecondPass) -> None:
        """Fold in the pass over the samples that follow."""
        self.errors.merge(other.errors)
        self.recorder.merge(other.recorder)


def second_pass(robot: Robot, trajectory: Trajectory, plan: ModelPlan, samples: slice | None = None, *,
                options: CouplingOptions, method: str = DEFAULT_METHOD, chunk_size: int = CHUNK_SIZE,
                advance: Callable[[int], object] | None = None,
                chunks: Iterable[tuple[slice, np.ndarray]] | None = None) -> SecondPass:
    """Pass 2 over ``samples`` (default: all) of ``trajectory``.

    H of the first samples from ``chunks`` when given (kept from pass 1, :class:`KeptInertia`),
    computed for the others (:func:`kept_then_computed`).
    """
    done = SecondPass(ModelErrorAccumulator(plan.models, trajectory.qdd),
                      EnvelopeRecorder(plan.plotted, trajectory.t, points=options.series_points))
    for chunk, H in kept_then_computed(robot, trajectory, samples or slice(0, trajectory.samples), chunks,
                                       method=method, chunk_size=chunk_size):
        done.errors.add(chunk, H)
        done.recorder.add(chunk, H)
        if advance is not None:
            advance(chunk.stop - chunk.start)
    return done


def finish_study(robot: Robot, trajectory: Trajectory, plan: ModelPlan, second: SecondPass, *,
                 options: CouplingOptions, method: str, torques: TorqueStats | None = None) -> CouplingStudy:
    """The study from both passes over the whole trajectory."""
    results = second.errors.result()
    ratio = plan.elements.diagonal()["ratio"]
    reference = plan.reference
    return CouplingStudy(
        robot=robot,
        trajectory=trajectory,
        method=method,
        elements=plan.elements,
        coupling=plan.coupling,
        reference=reference,
        flags=plan.flags,
        ratio=ratio,
        variation=options.variation.classify(ratio),
        models=plan.models,
        errors=results,
        recommended=recommend(plan.models, results, reference.values, options.budget, metric=options.budget_metric),
        options=options,
        envelope=second.recorder.result(),
        torques=torques,
    )


def study_coupling(
    robot: Robot,
    trajectory: Trajectory,
    *,
    options: CouplingOptions | None = None,
    method: str = DEFAULT_METHOD,
    chunk_size: int = CHUNK_SIZE,
    loads: Loads | None = None,
    progress: Stages = SILENT,
    keep: KeptInertia | None = None,
) -> CouplingStudy:
    """Run both passes of the coupling study along ``trajectory`` (torques under ``loads`` too, fixed base only).

    Each pass is a stage of ``progress``. With ``keep``, pass 2 takes pass 1's H from it
    instead of computing H again (the same numbers; :mod:`inertia_study.io.spill`). The
    passes are also available one range of samples at a time (:func:`first_pass`,
    :func:`plan_models`, :func:`second_pass`, :func:`finish_study`), for a trajectory studied
    in pieces by several processes (which compute H again in pass 2).
    """
    options = options or CouplingOptions()
    if options.blocks is not None:
        check_partition(options.blocks, robot.n)
    # a floating base gets torques only when asked for (and TorqueModel refuses them)
    torque_sink = TorqueSink(robot, trajectory, loads) if loads is not None or not robot.base_dofs else None
    with progress.stage("pass 1 of 2: statistics and couplings", total=trajectory.samples) as advance:
        def count(samples: slice, H: np.ndarray) -> None:
            advance(samples.stop - samples.start)

        sinks: list[ChunkSink] = [count] if torque_sink is None else [count, torque_sink]
        first = first_pass(robot, trajectory, method=method, chunk_size=chunk_size,
                           sinks=sinks if keep is None else [*sinks, keep])
    plan = plan_models(robot, first, options)
    with progress.stage("pass 2 of 2: model errors", total=trajectory.samples) as advance:
        second = second_pass(robot, trajectory, plan, options=options, method=method, chunk_size=chunk_size,
                             advance=advance, chunks=None if keep is None else keep.replay())
    return finish_study(robot, trajectory, plan, second, options=options, method=method,
                        torques=None if torque_sink is None else torque_sink.result())
