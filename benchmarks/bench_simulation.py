"""Speed of the closed-loop simulator on the RL15 demo (6 axes, 1 kHz control), against plain Python over pin.aba.

    .venv/bin/python benchmarks/bench_simulation.py [--period 0.001] [--python-periods 2000]

Both routes run the same loop (sampled PD with Tustin and one period of delay, feedforward of
the full model, saturation, RK4 with four forward dynamics per period) on the same reference:
the compiled loop (:func:`inertia_study.control.simulation.closed_loop.simulate`, ABA compiled
with numba) over the whole demo, and the plain Python loop over ``pin.aba``
(:func:`inertia_study.control.simulation.python_loop.simulate_python`) over its first
``--python-periods`` periods. Prints control steps per second of each (per second of wall
clock and per second of this process' CPU time, which a machine shared with other jobs
distorts less), their ratio measured in this run, and the time of the whole five-model study.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from inertia_study.analysis.coupling.study import study_coupling
from inertia_study.control.discrete import discrete_controller
from inertia_study.control.simulation.closed_loop import robot_plant, simulate
from inertia_study.control.simulation.python_loop import simulate_python
from inertia_study.control.simulation.study import SimulationOptions, link_gains, simulate_study
from inertia_study.io.readers.robots import load_robot
from inertia_study.io.readers.trajectory_csv import read_csv_trajectory
from inertia_study.io.resources import ROOT


def best_of(repeats: int, func):
    """``((wall, cpu), result)``: the fastest of ``repeats`` runs, in seconds."""
    times = []
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.process_time()
        result = func()
        times.append((time.perf_counter() - start, time.process_time() - cpu))
    return min(times), result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--period", type=float, default=1e-3)
    parser.add_argument("--python-periods", type=int, default=2000)
    args = parser.parse_args()
    robot = load_robot("rl15")
    trajectory = read_csv_trajectory(ROOT / "trajectories" / "rl15-demo.csv", robot.joint_names)
    study = study_coupling(robot, trajectory)
    options = SimulationOptions(control_period=args.period)
    simulate_study(study, options)  # load (or compile) the kernels
    elapsed_study, cl = best_of(3, lambda: simulate_study(study, options))
    plant = robot_plant(robot)
    controller = discrete_controller(link_gains(robot, cl.frame, cl.spec.gains), cl.spec.kind, args.period)
    feedforward = cl.run("full").run.tau  # a torque sequence that tracks the motion
    inertia = np.diag(study.elements.min).copy()
    K = cl.reference.periods
    elapsed, compiled = best_of(5, lambda: simulate(plant, controller, cl.reference, feedforward, inertia=inertia))
    P = min(args.python_periods, K)
    elapsed_python, plain = best_of(1, lambda: simulate_python(robot, plant, controller, cl.reference, feedforward,
                                                               periods=P, inertia=inertia))
    gap = np.abs(compiled.q[:P + 1] - plain.q).max()
    fast = [K / x for x in elapsed]
    slow = [P / x for x in elapsed_python]
    print(f"RL15 demo, {trajectory.duration:.4g} s, control period {1e3 * args.period:g} ms: {K} periods, 6 axes, RK4")
    print(f"{'':32} {'wall':>15} {'CPU':>15}")
    print(f"compiled loop (numba ABA)        {fast[0] / 1e3:9.1f} k/s    {fast[1] / 1e3:9.1f} k/s   "
          f"({elapsed[0] * 1e3:.1f} ms for the demo)")
    print(f"plain Python loop over pin.aba   {slow[0] / 1e3:9.1f} k/s    {slow[1] / 1e3:9.1f} k/s   "
          f"({P} periods; same result to {gap:.1e} rad)")
    print(f"ratio compiled / Python          {fast[0] / slow[0]:9.1f} x      {fast[1] / slow[1]:9.1f} x")
    print(f"five-model closed-loop study     {elapsed_study[0]:9.3f} s      {elapsed_study[1]:9.3f} s   "
          "(reference, feedforward, 5 runs, errors)")


if __name__ == "__main__":
    main()
