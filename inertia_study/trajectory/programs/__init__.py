"""Motion programs: PTP, LIN and WAIT moves of industrial robot languages, as trajectories.

Pure computation: :mod:`.program` holds the parsed program (SI units), :mod:`.profiles`
the rest-to-rest profiles, :mod:`.ptp` and :mod:`.lin` the moves, :mod:`.generate` the
sampled trajectory. The YAML format is read by :mod:`inertia_study.io.readers.program_yaml`.
"""

from inertia_study.trajectory.programs.generate import GeneratedProgram, MoveReport, generate_program
from inertia_study.trajectory.programs.program import AxisLimits, Lin, Pose, Program, Ptp, Wait

__all__ = ["AxisLimits", "GeneratedProgram", "Lin", "MoveReport", "Pose", "Program", "Ptp", "Wait", "generate_program"]
