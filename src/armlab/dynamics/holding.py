"""The worst holding torque of each joint over the box of joint limits,
max |C_j(q)| (:func:`worst_holding_torques`): sampling finds the basins, a bounded local
search finishes them. Torques N·m (N for a prismatic joint), q SI.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.dynamics.rnea import G, gravity_torques
from armlab.errors import InputError
from armlab.model import RobotModel
from armlab.model.robot import frozen_array

__all__ = ["MAX_SAMPLES", "NEGLIGIBLE_TORQUE", "HoldingTorque", "worst_holding_torques"]

FloatArray = NDArray[np.float64]

#: N·m: a holding torque below this is an axis gravity cannot load (and a required torque
#: below it needs no servo: its safety factors are infinite)
NEGLIGIBLE_TORQUE = 1e-12
#: the most sampled configurations: they are evaluated in one batch (8 MB per million and
#: joint, several arrays of it), and the local refinement, not more samples, finds the max
MAX_SAMPLES = 1 << 20
_STARTS = 3         # local refinements per joint and per sign of C_j
_AGREE = 1e-6       # relative: refinements that agree with the best


@dataclass(frozen=True, eq=False)
class HoldingTorque:
    """max |C_j(q)| over the limits (N·m; N for a prismatic joint), where it is attained
    (``q (n,)``, inside the limits), the best of the ``evaluated`` sampled configurations
    before refinement, and, on the side (sign of C_j) that holds the maximum, how many of
    its ``starts`` local refinements reached the best within 1e-6 (relative)."""

    torque: float
    q: FloatArray
    sampled: float
    evaluated: int
    starts: int
    agreeing: int


def worst_holding_torques(model: RobotModel, *, payload: float = 0.0, gravity: float = G,
                          samples: int = 4096, seed: int = 0,
                          extra: Sequence[ArrayLike] = ()) -> tuple[HoldingTorque, ...]:
    """The worst holding torque of every joint over the box of joint limits.

    How the maximum is found: C_j(q) is smooth, and in any one revolute joint value q_k it
    has the form a + b·cos q_k + c·sin q_k (every link position is of degree one in the
    cosine and sine of each joint angle; linear in a prismatic variable): smooth, with at
    most one maximum per turn along any one coordinate, so sampling finds the basins and a
    bounded local search finishes them (at a stationary point inside or on a face).
    C is evaluated in one batch on every corner of the box (2^n, up to n = 12), on a
    scrambled Sobol sequence of ``samples`` points (rounded up to a power of two; ``seed``
    fixes it), on the model's named poses and on ``extra`` configurations (the check pose).
    Then, for each joint and each sign of C_j, the best distinct sampled points (up to
    3 per sign) are refined with L-BFGS-B inside the limits (gradients by central
    differences). The figure is the best refined value: a lower bound on the true
    maximum, exact to the optimiser's tolerance when several distinct starts agree
    (``agreeing`` of ``starts``); ``sampled`` shows what sampling alone reached. Checked
    against a dense grid and random sampling in tests/test_sizing.py.
    """
    if (isinstance(samples, bool) or not isinstance(samples, int)
            or not 1 <= samples <= MAX_SAMPLES):
        raise InputError(f"samples must be a whole number 1 .. {MAX_SAMPLES:,} (evaluated "
                         f"in one batch; the refinement, not more samples, finds the "
                         f"maximum), got {samples!r}")
    lo, hi = np.asarray(model.lower), np.asarray(model.upper)
    Q = _sample_box(model, samples, seed, extra)
    C = gravity_torques(model, Q, gravity=gravity, payload=payload)
    return tuple(_worst_for_joint(model, j, Q, C[:, j], lo, hi, payload, gravity)
                 for j in range(model.n))


def _sample_box(model: RobotModel, samples: int, seed: int, extra: Sequence[ArrayLike]
                ) -> FloatArray:
    n = model.n
    lo, hi = np.asarray(model.lower), np.asarray(model.upper)
    from scipy.stats import qmc  # ~0.4 s to import: only when sizing runs
    sobol = qmc.Sobol(d=n, scramble=True, seed=seed)
    parts = [lo + np.asarray(sobol.random_base2(max(0, math.ceil(math.log2(samples)))))
             * (hi - lo)]
    if n <= 12:
        parts.append(lo + np.array(list(itertools.product((0.0, 1.0), repeat=n))) * (hi - lo))
    named = [np.asarray(q, dtype=float).reshape(1, n) for q in model.poses.values()]
    named += [np.asarray(q, dtype=float).reshape(1, n) for q in extra]
    parts += [q for q in named if model.within_limits(q)[0]]
    return np.vstack(parts)


def _distinct_best(Q: FloatArray, score: FloatArray, lo: FloatArray, hi: FloatArray,
                   count: int) -> list[int]:
    """Indices of the ``count`` best points, each a quarter of the box away from the rest."""
    picked: list[int] = []
    span = np.where(hi > lo, hi - lo, 1.0)
    for i in np.argsort(score)[::-1][:256]:
        if score[i] <= NEGLIGIBLE_TORQUE:
            break
        u = (Q[i] - lo) / span
        if all(np.linalg.norm(u - (Q[k] - lo) / span) >= 0.25 for k in picked):
            picked.append(int(i))
        if len(picked) == count:
            break
    return picked


def _worst_for_joint(model: RobotModel, j: int, Q: FloatArray, c: FloatArray,
                     lo: FloatArray, hi: FloatArray, payload: float, gravity: float
                     ) -> HoldingTorque:
    a = np.abs(c)
    best_i = int(np.argmax(a))
    sampled = float(a[best_i])
    if sampled <= NEGLIGIBLE_TORQUE:   # an axis gravity cannot load (a vertical revolute axis)
        return HoldingTorque(0.0, frozen_array(Q[best_i]), 0.0, len(Q), 0, 0)
    value, q = sampled, Q[best_i]
    starts = agreeing = 0
    for sign in (1.0, -1.0):
        refined = [_refine(model, j, sign, Q[i], lo, hi, payload, gravity)
                   for i in _distinct_best(Q, sign * c, lo, hi, _STARTS)]
        if refined and max(v for v, _ in refined) > value:
            value, q = max(refined, key=lambda r: r[0])
        if refined and max(v for v, _ in refined) >= value:
            # the side (sign of C_j) that holds the maximum: how many of its starts agree
            starts = len(refined)
            agreeing = sum(1 for v, _ in refined if v >= value * (1.0 - _AGREE))
    return HoldingTorque(float(value), frozen_array(q), sampled, len(Q), starts, agreeing)


def _refine(model: RobotModel, j: int, sign: float, q0: FloatArray, lo: FloatArray,
            hi: FloatArray, payload: float, gravity: float) -> tuple[float, FloatArray]:
    """Maximise sign·C_j from q0 inside the limits; returns (|C_j|, q)."""
    n = model.n
    h = 1e-6
    steps = np.vstack([np.eye(n) * h, -np.eye(n) * h])

    def objective(x: FloatArray) -> tuple[float, FloatArray]:
        pts = np.vstack([x[None, :], x + steps])
        v = sign * gravity_torques(model, pts, gravity=gravity, payload=payload)[:, j]
        return -float(v[0]), -(v[1:n + 1] - v[n + 1:]) / (2.0 * h)

    from scipy.optimize import minimize
    res = minimize(objective, q0, jac=True, method="L-BFGS-B",
                   bounds=list(zip(lo, hi, strict=True)))
    q = np.clip(np.asarray(res.x, dtype=float), lo, hi)
    return abs(float(gravity_torques(model, q, gravity=gravity, payload=payload)[j])), q
