"""The closed loop, one control period at a time, compiled with numba.

Per period ``k`` (``t_k = t_0 + k T``), as a digital joint controller runs it:

1. sample the joint positions ``q(t_k)`` and form the error ``e_k = q_ref(t_k) - q(t_k)``;
2. update the discrete controller ``x_{k+1} = Ad x_k + Bd e_k``, ``v_k = Cd x_k + Dd e_k``
   (per axis, link side: :mod:`inertia_study.control.discrete`);
3. apply, held over ``[t_k, t_{k+1})`` (zero-order hold), the torque
   ``tau_k = sat(ff_k + v_{k-1})``: the feedback computed one period earlier (one period of
   computation delay; ``delay = 0`` applies ``v_k`` at once) plus the feedforward of the
   period, clipped to each motor's peak torque (link side);
4. integrate the robot ``H(q) qdd + C(q, qd) qd + g(q) = tau_k - b qd - f_c`` over the
   period with classical Runge-Kutta (``substeps`` steps per period), forward dynamics by
   the articulated-body algorithm (:func:`~inertia_study.control.simulation.rigid.aba`).

Friction is the drive's, referred to the link side: viscous ``b qd`` inside the integration,
Coulomb ``f_c = c sat(qd / w_c)`` evaluated at ``t_k`` and held over the period, linear
below the speed ``w_c`` that friction alone removes in one period (so the held friction
cannot reverse the motion it brakes).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from inertia_study.control.simulation.rigid import aba


@njit(cache=True)
def run_loop(parent, prismatic, axis, rotation, translation, body, armature, gravity,
             viscous, coulomb, coulomb_speed, torque_limit, Ad, Bd, Cd, Dd, delay,
             reference, feedforward, period, substeps, q0, qd0,
             q_out, qd_out, tau_out, saturated):
    """Run the loop over ``feedforward.shape[0]`` periods; returns the first non-finite period or -1.

    Shapes: ``reference`` ``(K + 1, n)``, ``feedforward`` ``(K, n)``, ``Ad`` ``(n, m, m)``,
    ``Bd``, ``Cd`` ``(n, m)``, ``Dd`` ``(n,)``; outputs ``q_out``, ``qd_out`` ``(K + 1, n)``,
    ``tau_out`` (applied link-side torque), ``saturated`` ``(K, n)``.
    """
    n = q0.shape[0]
    m = Ad.shape[1]
    K = feedforward.shape[0]
    E = np.zeros((n, 3, 3))
    work = (E, np.zeros((n, 3)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)),
            np.zeros((n, 6, 6)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)),
            np.zeros((n, 2)), np.zeros((6, 6)), np.zeros((6, 6)))
    x = np.zeros((n, m))
    xn = np.zeros(m)
    held = np.zeros(n)  # feedback computed in the previous period
    q = q0.copy()
    qd = qd0.copy()
    tau = np.zeros(n)
    drive = np.zeros(n)
    qs = np.zeros(n)
    vs = np.zeros(n)
    k1q, k1v = np.zeros(n), np.zeros(n)
    k2q, k2v = np.zeros(n), np.zeros(n)
    k3q, k3v = np.zeros(n), np.zeros(n)
    k4q, k4v = np.zeros(n), np.zeros(n)
    h = period / substeps
    for i in range(n):
        q_out[0, i] = q[i]
        qd_out[0, i] = qd[i]
    for k in range(K):
        for i in range(n):
            e = reference[k, i] - q[i]
            v = Dd[i] * e
            for a in range(m):
                v += Cd[i, a] * x[i, a]
            for a in range(m):
                acc = Bd[i, a] * e
                for b in range(m):
                    acc += Ad[i, a, b] * x[i, b]
                xn[a] = acc
            for a in range(m):
                x[i, a] = xn[a]
            command = feedforward[k, i] + (held[i] if delay else v)
            held[i] = v
            limit = torque_limit[i]
            sat = 0
            if command > limit:
                command, sat = limit, 1
            elif command < -limit:
                command, sat = -limit, 1
            tau[i] = command
            tau_out[k, i] = command
            saturated[k, i] = sat
            w = qd[i] / coulomb_speed[i] if coulomb_speed[i] > 0.0 else 0.0
            w = 1.0 if w > 1.0 else (-1.0 if w < -1.0 else w)
            drive[i] = command - coulomb[i] * w
        for _ in range(substeps):
            for i in range(n):
                k1q[i] = qd[i]
                vs[i] = drive[i] - viscous[i] * qd[i]
            aba(q, qd, vs, parent, prismatic, axis, rotation, translation, body, armature, gravity, k1v, work)
            for i in range(n):
                qs[i] = q[i] + 0.5 * h * k1q[i]
                k2q[i] = qd[i] + 0.5 * h * k1v[i]
                vs[i] = drive[i] - viscous[i] * k2q[i]
            aba(qs, k2q, vs, parent, prismatic, axis, rotation, translation, body, armature, gravity, k2v, work)
            for i in range(n):
                qs[i] = q[i] + 0.5 * h * k2q[i]
                k3q[i] = qd[i] + 0.5 * h * k2v[i]
                vs[i] = drive[i] - viscous[i] * k3q[i]
            aba(qs, k3q, vs, parent, prismatic, axis, rotation, translation, body, armature, gravity, k3v, work)
            for i in range(n):
                qs[i] = q[i] + h * k3q[i]
                k4q[i] = qd[i] + h * k3v[i]
                vs[i] = drive[i] - viscous[i] * k4q[i]
            aba(qs, k4q, vs, parent, prismatic, axis, rotation, translation, body, armature, gravity, k4v, work)
            for i in range(n):
                q[i] += h / 6.0 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i])
                qd[i] += h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i])
        finite = True
        for i in range(n):
            q_out[k + 1, i] = q[i]
            qd_out[k + 1, i] = qd[i]
            if not (np.isfinite(q[i]) and np.isfinite(qd[i])):
                finite = False
        if not finite:
            return k
    return -1
