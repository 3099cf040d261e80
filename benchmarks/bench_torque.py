"""Speed and memory of the joint torques along a 1 h, 1 kHz UR5 trajectory.

    .venv/bin/python benchmarks/bench_torque.py [--hours 1.0] [--rate 1000]

Prints samples per second, and ratios measured in this run on the same trajectory:

* torques (H, then the RNEA kernel's Coriolis, gravity and wrench terms, friction and the
  motor side) against H alone (``iter_inertia``); what the torques add to H (the difference)
  against H: the target is at most 1, i.e. the torques at least as fast per sample as H
  itself; and the torques' share on one chunk of H computed once (warm in cache);
* torques against a Python loop over ``pin.rnea`` (one call per sample, on a slice), and
  against ``pin.rneaInParallel`` over the same slice;
* the memory the torques add to the trajectory's own arrays, for the full length and a tenth
  of it (flat: the same few chunks whatever the length).
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np
import pinocchio as pin

from inertia_study.dynamics.inertia import iter_inertia
from inertia_study.dynamics.torque import Loads, TorqueModel, iter_torques
from inertia_study.io.readers.robots import load_robot
from inertia_study.model.pinocchio_model import pinocchio_configuration
from inertia_study.trajectory.trajectory import Trajectory

LOADS = Loads(wrench=np.array([100.0, 100.0, -150.0]))


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def rss_mb() -> float:
    """The resident memory now [MB]."""
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS")) / 1024


def sine_trajectory(n: int, samples: int, rate: float) -> Trajectory:
    """Smooth sinusoids with exact derivatives, built without temporaries beyond its own arrays."""
    t = np.arange(samples) / rate
    w = 2 * np.pi * (0.05 + 0.03 * np.arange(n))
    q = np.multiply(t[:, None], w)  # the phase, turned into q in place
    qd = np.cos(q)
    qd *= 2.0 * w
    np.sin(q, out=q)
    q *= 2.0
    qdd = q * (-(w**2))
    return Trajectory(t=t, q=q, qd=qd, qdd=qdd, joint_names=tuple(map(str, range(n))))


def memory_of_torques(robot, samples: int, rate: float) -> tuple[float, float]:
    """``(trajectory arrays, peak growth while computing its torques)`` [MB]."""
    before = rss_mb()
    trajectory = sine_trajectory(robot.n, samples, rate)
    arrays = rss_mb() - before
    start = rss_mb()
    for _ in iter_torques(robot, trajectory, loads=LOADS):
        pass
    return arrays, peak_rss_mb() - start


def timed(label: str, samples: int, func) -> float:
    """Seconds per sample of ``func`` (best of two runs), printed."""
    best = np.inf
    for _ in range(2):
        start = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - start)
    print(f"{label:<52} {samples / best / 1e6:7.3f} M samples/s  ({best:7.3f} s)  peak RSS {peak_rss_mb():6.0f} MB")
    return best / samples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--reference-samples", type=int, default=100_000, help="slice for the pin.rnea references")
    args = parser.parse_args()
    robot = load_robot("ur5")
    samples = int(args.hours * 3600 * args.rate)
    for _ in iter_torques(robot, sine_trajectory(robot.n, 1000, args.rate), loads=LOADS):  # compiled kernels (cached)
        pass
    memory = [memory_of_torques(robot, k, args.rate) for k in (samples // 10, samples)]  # short first: peaks only grow
    trajectory = sine_trajectory(robot.n, samples, args.rate)
    print(f"UR5, {samples} samples ({args.hours} h at {args.rate:g} Hz); trajectory arrays "
          f"{(3 * trajectory.q.nbytes + trajectory.t.nbytes) / 1e6:.0f} MB")

    def h_alone():
        for _ in iter_inertia(robot, trajectory.q):
            pass

    def torques():
        for _ in iter_torques(robot, trajectory, loads=LOADS):
            pass

    model = TorqueModel(robot, LOADS)
    H = next(iter_inertia(robot, trajectory.q))[1].copy()
    chunk = slice(0, len(H))

    def torque_share():  # the torques' own work on an H computed once, chunk after chunk
        for _ in range(samples // len(H)):
            model.compute(chunk, H, trajectory)

    per_h = timed("H alone (iter_inertia, crba-batched)", samples, h_alone)
    per_tau = timed("torques (H + RNEA kernel + friction + motor side)", samples, torques)
    per_share = timed("torques' own share (H given)", len(H) * (samples // len(H)), torque_share)

    subset = min(samples, args.reference_samples)
    pin_model = pin.Model(robot.model)
    pin_model.armature[:] = robot.drives.reflected_inertia
    data = pin_model.createData()
    Q = pinocchio_configuration(pin_model, trajectory.q[:subset])
    V, A = trajectory.qd[:subset], trajectory.qdd[:subset]

    def pin_loop():
        for k in range(subset):
            pin.rnea(pin_model, data, Q[k], V[k], A[k])

    threads = 2
    pool = pin.ModelPool(pin_model, threads)
    Qf, Vf, Af = (np.asfortranarray(x.T) for x in (Q, V, A))
    out = np.empty((robot.n, subset), order="F")

    def pin_parallel():
        pin.rneaInParallel(threads, pool, Qf, Vf, Af, out)

    per_loop = timed(f"reference: Python loop over pin.rnea ({subset})", subset, pin_loop)
    per_parallel = timed(f"reference: pin.rneaInParallel, {threads} threads ({subset})", subset, pin_parallel)
    print()
    print(f"torques per sample / H per sample:              {per_tau / per_h:6.2f}")
    print(f"(torques - H) per sample / H per sample:        {(per_tau - per_h) / per_h:6.2f}   (target <= 1)")
    print(f"torques' own share, H given / H per sample:     {per_share / per_h:6.2f}   (one H chunk, warm in cache)")
    print(f"Python loop over pin.rnea / torques (H included), per sample:  {per_loop / per_tau:6.2f}")
    print(f"Python loop over pin.rnea / torques beyond H, per sample:      {per_loop / (per_tau - per_h):6.2f}")
    print(f"pin.rneaInParallel / torques beyond H, per sample:             {per_parallel / (per_tau - per_h):6.2f}")
    for count, (arrays, growth) in zip((samples // 10, samples), memory, strict=True):
        print(f"memory: {count} samples: trajectory arrays {arrays:.0f} MB; computing the torques raises the peak "
              f"RSS by {max(growth, 0.0):.0f} MB")


if __name__ == "__main__":
    main()
