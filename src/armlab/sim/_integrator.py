"""The plant's compiled loop: fixed-step RK4 of the servos on the rigid-body dynamics."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armlab.dynamics.compiled import forward_dynamics_one
from armlab.kinematics.kernels import kernel
from armlab.sim.servo_laws import add_input, servo_control, servo_torque

__all__ = ["FAILED_NOT_FINITE", "FAILED_SINGULAR", "RUNNING_OK", "integrate"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: ``integrate``'s status: finished, stopped on a singular mass matrix (at ``joint``), or
#: on a NaN or infinite state (first at ``joint``)
RUNNING_OK, FAILED_SINGULAR, FAILED_NOT_FINITE = 0, 1, 2
# rows of the scratch ``stage (6, n)``
_QS, _QDS, _TAU, _ACC, _SQ, _SV = range(6)


@kernel(cache=True)
def integrate(steps: int, dt: float, t: float, q: FloatArray, qd: FloatArray,
              tau_in: FloatArray, P: FloatArray, base: FloatArray, mass: FloatArray,
              com: FloatArray, inertia: FloatArray, arm: FloatArray, g: FloatArray,
              kind: IntArray, sparams: FloatArray, regs: FloatArray, sstate: FloatArray,
              noise: FloatArray, stops: FloatArray, use_stops: bool, M: FloatArray,
              work: FloatArray, D: FloatArray, v: FloatArray, stage: FloatArray,
              tau_out: FloatArray) -> tuple[int, int, float]:
    """``steps`` steps of ``dt`` from time ``t``, ``q, qd (n,)`` updated in place.

    Per step: the servos' control tick at its start; classic RK4 with the servos' torque
    (duty held) plus ``tau_in`` (a generic actuator's saturated at its effort) and the
    forward dynamics at each stage; the mechanical
    stops (inelastic: q clamped, the velocity into the stop zeroed); the servos' torque at
    the new state, plus ``tau_in``, into ``tau_out``. Returns (status, joint, t) with the
    time reached (the failing step's start on a failure)."""
    n = q.shape[0]
    qs, qds, tau, acc = stage[_QS], stage[_QDS], stage[_TAU], stage[_ACC]
    sq, sv = stage[_SQ], stage[_SV]
    for _ in range(steps):
        servo_control(kind, sparams, regs, sstate, noise, q, qd, t, dt)
        for i in range(n):
            qs[i], qds[i], sq[i], sv[i] = q[i], qd[i], 0.0, 0.0
        for s in range(4):
            servo_torque(kind, sparams, regs, sstate, qds, tau)
            add_input(kind, sparams, tau_in, tau)
            bad = forward_dynamics_one(qs, qds, tau, P, base, mass, com, inertia, arm, g,
                                       M, work, D, v, acc)
            if bad >= 0:    # a NaN stage state also leaves no positive pivot
                for i in range(n):
                    if not (math.isfinite(qs[i]) and math.isfinite(qds[i])):
                        return FAILED_NOT_FINITE, i, t
                return FAILED_SINGULAR, bad, t
            w = 1.0 if s == 0 or s == 3 else 2.0
            h = 0.5 * dt if s < 2 else dt       # the next stage's offset
            for i in range(n):
                sq[i] += w * qds[i]
                sv[i] += w * acc[i]
                qs[i] = q[i] + h * qds[i]
                qds[i] = qd[i] + h * acc[i]
        for i in range(n):
            q[i] += dt / 6.0 * sq[i]
            qd[i] += dt / 6.0 * sv[i]
            if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
                return FAILED_NOT_FINITE, i, t
        if use_stops:
            _stop(q, qd, stops)
        t += dt
        servo_torque(kind, sparams, regs, sstate, qd, tau_out)
        add_input(kind, sparams, tau_in, tau_out)
    if steps == 0:      # no step: the torque at the present state all the same
        servo_torque(kind, sparams, regs, sstate, qd, tau_out)
        add_input(kind, sparams, tau_in, tau_out)
    return RUNNING_OK, -1, t


@kernel(cache=True, inline="always")
def _stop(q: FloatArray, qd: FloatArray, stops: FloatArray) -> None:
    """Inelastic stops: a joint past one rests on it, its speed into it gone."""
    for i in range(q.shape[0]):
        if q[i] <= stops[i, 0]:
            q[i] = stops[i, 0]
            qd[i] = max(qd[i], 0.0)
        elif q[i] >= stops[i, 1]:
            q[i] = stops[i, 1]
            qd[i] = min(qd[i], 0.0)
