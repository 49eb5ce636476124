"""The point-to-point profiles, each a function of the waypoints, the segment periods and
the joint limits that returns a :class:`~armlab.trajectory._piecewise.PiecewisePolynomial`.

Waypoints ``W (P + 1, n)`` (start, via points, goal), periods ``T (P,)`` s, SI inside.

- ``quartic-blend`` (the founding document's point-to-point profile, also accepted by its
  old name ``document``): per segment, with
  ΔT = T/5 and m = ΔQ/(T − 2ΔT) = 5ΔQ/(3T): a quintic blend over [0, 2ΔT] from (Qi, 0, 0)
  to (Qi + mΔT, m, 0) (its τ⁵ coefficient comes out zero), the line
  q = m (t − ΔT) + Qi over [2ΔT, T − 2ΔT], a blend from (Qi + 2mΔT, m, 0) to (Qf, 0, 0).
  Each third covers ΔQ/3; peak speed m, peak acceleration 6.25 ΔQ/T². Stops at every
  via point.
- ``quintic``: one quintic per segment; rest at the ends, and at a via point the speed of
  :func:`via_velocities` and zero acceleration (so q, q̇ and q̈ are continuous).
- ``trapezoid``: linear segments with parabolic blends of one duration shared by every
  joint (point to point: q_j = Qi_j + ΔQ_j s(t), a straight line in joint space). The
  blend fraction is that of the shortest such move under the limits
  (:func:`trapezoid_timing`), so a longer period stretches that move in time. Through
  via points each segment blends from the via speed to its cruise speed and back.
- ``min-time``: every joint its own shortest trapezoid at its speed and acceleration
  limits, each stretched in time to the slowest joint's duration T* = max_j T_j (so all
  start and stop together and none exceeds a limit). Stops at every via point.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from armlab.trajectory._piecewise import PiecewisePolynomial, quintic_coefficients
from armlab.trajectory.limits import MotionLimits

__all__ = ["BUILDERS", "PROFILES", "PROFILE_ALIASES", "document_profile", "min_time_periods",
           "min_time_profile", "proportional_periods", "quintic_profile", "trapezoid_profile",
           "trapezoid_timing", "via_velocities"]

FloatArray = NDArray[np.float64]
Builder = Callable[[FloatArray, FloatArray, MotionLimits], PiecewisePolynomial]


def _assemble(pieces: FloatArray, inner: FloatArray, periods: FloatArray,
              waypoints: FloatArray, end_acceleration: FloatArray | None = None
              ) -> PiecewisePolynomial:
    """``pieces (n, P·k, 6)``, k per segment, the inner breaks of each segment in its own
    time ``inner (K, P, k − 1)`` → knots from t = 0, segment ends exactly at the sums of
    the periods; the goal reached exactly, at rest, with ``end_acceleration`` (the last
    piece's, default zero)."""
    ends = np.concatenate([[0.0], np.cumsum(periods)])
    K, P, _ = inner.shape
    knots = np.concatenate([np.broadcast_to(ends[:-1, None], (K, P, 1)),
                            ends[:-1, None] + inner], axis=2).reshape(K, -1)
    knots = np.concatenate([knots, np.full((K, 1), ends[-1])], axis=1)
    zero = np.zeros_like(waypoints[-1])
    end = np.stack([waypoints[-1], zero, zero if end_acceleration is None
                    else end_acceleration])
    return PiecewisePolynomial.build(knots, pieces, end)


def _interleave(*parts: FloatArray) -> FloatArray:
    """Pieces ``(P, n, 6)`` each, taken in turn per segment → ``(n, len(parts)·P, 6)``."""
    stacked = np.stack(parts, axis=1)                  # (P, k, n, 6)
    p, k, n, c = stacked.shape
    return np.ascontiguousarray(stacked.transpose(2, 0, 1, 3).reshape(n, p * k, c))


def _line(q0: FloatArray, v: FloatArray) -> FloatArray:
    out = np.zeros((*q0.shape, 6))
    out[..., 0], out[..., 1] = q0, v
    return out


def document_profile(waypoints: FloatArray, periods: FloatArray,
                     limits: MotionLimits | None = None) -> PiecewisePolynomial:
    """The document's blend-line-blend profile, segment by segment (see the module)."""
    qi, qf = waypoints[:-1], waypoints[1:]
    T = periods[:, None]
    dT = T / 5.0
    m = (qf - qi) / (T - 2.0 * dT)
    zero = np.zeros_like(m)
    first = quintic_coefficients(qi, zero, zero, qi + m * dT, m, zero, 2.0 * dT)
    line = _line(qi + m * dT, m)
    last = quintic_coefficients(qi + 2.0 * m * dT, m, zero, qf, zero, zero, 2.0 * dT)
    inner = np.stack([2.0 * dT[:, 0], T[:, 0] - 2.0 * dT[:, 0]], axis=1)
    return _assemble(_interleave(first, line, last), inner[None], periods, waypoints)


def via_velocities(waypoints: FloatArray, periods: FloatArray) -> FloatArray:
    """Joint speeds ``(P + 1, n)`` at the waypoints: zero at the start and the goal; at a
    via point the mean of the two neighbouring segments' average slopes when they have
    the same sign, else zero (the joint turns back there). Scales as 1/T, so stretching
    every period by one factor stretches the whole trajectory in time."""
    slopes = np.diff(waypoints, axis=0) / periods[:, None]
    left, right = slopes[:-1], slopes[1:]
    same = np.sign(left) * np.sign(right) > 0
    inner = np.where(same, 0.5 * (left + right), 0.0)
    zero = np.zeros((1, waypoints.shape[1]))
    return np.concatenate([zero, inner, zero])


def quintic_profile(waypoints: FloatArray, periods: FloatArray,
                    limits: MotionLimits | None = None) -> PiecewisePolynomial:
    """One quintic per segment through the waypoints (see the module)."""
    v = via_velocities(waypoints, periods)
    zero = np.zeros_like(waypoints[1:])
    pieces = quintic_coefficients(waypoints[:-1], v[:-1], zero, waypoints[1:], v[1:], zero,
                                  periods[:, None])
    return _assemble(np.ascontiguousarray(pieces.transpose(1, 0, 2)),
                     np.zeros((1, periods.size, 0)), periods, waypoints)


def trapezoid_timing(distance: FloatArray, speed: FloatArray, acceleration: FloatArray
                     ) -> tuple[FloatArray, FloatArray]:
    """Shortest rest-to-rest trapezoid over ``distance`` (≥ 0) under ``speed`` and
    ``acceleration`` limits: ``(T, blend)`` s, arrays broadcast. Cruising when the limit
    speed is reached (distance > v²/a): T = d/v + v/a, blend v/a; else a triangle,
    T = 2√(d/a). Zero distance: zero time."""
    return _lspb(distance / speed, distance / acceleration)


def _lspb(u: FloatArray, w: FloatArray) -> tuple[FloatArray, FloatArray]:
    """:func:`trapezoid_timing` from u = d/v (time at the limit speed) and w = d/a (the
    blend² of the triangle): cruise when w < u², blend w/u, T = u + w/u; else √w, 2√w."""
    cruise = w < u * u
    blend = np.where(cruise, np.divide(w, u, out=np.zeros_like(u), where=cruise), np.sqrt(w))
    return np.where(cruise, u + blend, 2.0 * blend), blend


def _proportional_timing(waypoints: FloatArray, limits: MotionLimits
                         ) -> tuple[FloatArray, FloatArray]:
    """Per segment, the shortest trapezoid with every joint on one shared s(t) ∈ [0, 1]:
    its limits are the tightest of v_j/|ΔQ_j| and a_j/|ΔQ_j|, so u = max_j |ΔQ_j|/v_j and
    w = max_j |ΔQ_j|/a_j in :func:`_lspb`."""
    dist = np.abs(np.diff(waypoints, axis=0))
    return _lspb(np.max(dist / limits.velocity, axis=1),
                 np.max(dist / limits.acceleration, axis=1))


def _trapezoid_pieces(qa: FloatArray, qb: FloatArray, va: FloatArray, vb: FloatArray,
                      T: FloatArray, blend: FloatArray) -> tuple[FloatArray, ...]:
    """Blend, cruise, blend ``(…, 6)`` each, from ``(qa, va)`` to ``(qb, vb)`` in ``T``
    with blends of duration ``blend``: cruise v_c = (ΔQ − (va + vb)·blend/2)/(T − blend)."""
    vc = (qb - qa - 0.5 * (va + vb) * blend) / (T - blend)
    first, cruise, last = (np.zeros((*qa.shape, 6)) for _ in range(3))
    first[..., 0], first[..., 1], first[..., 2] = qa, va, (vc - va) / (2.0 * blend)
    q1 = qa + 0.5 * (va + vc) * blend
    cruise[..., 0], cruise[..., 1] = q1, vc
    last[..., 0], last[..., 1] = q1 + vc * (T - 2.0 * blend), vc
    last[..., 2] = (vb - vc) / (2.0 * blend)
    return first, cruise, last


def _blend_breaks(T: FloatArray, blend: FloatArray) -> FloatArray:
    """Where the blends meet the line, in segment time: ``(..., 2)``."""
    return np.stack([blend, T - blend], axis=-1)


def trapezoid_profile(waypoints: FloatArray, periods: FloatArray, limits: MotionLimits
                      ) -> PiecewisePolynomial:
    """Linear segments with parabolic blends, one blend duration for all joints."""
    natural, natural_blend = _proportional_timing(waypoints, limits)
    fraction = np.divide(natural_blend, natural, out=np.full_like(natural, 0.5),
                         where=natural > 0)
    blend = (fraction * periods)[:, None]
    v = via_velocities(waypoints, periods)
    pieces = _trapezoid_pieces(waypoints[:-1], waypoints[1:], v[:-1], v[1:],
                               periods[:, None], blend)
    inner = _blend_breaks(periods, blend[:, 0])[None]
    return _assemble(_interleave(*pieces), inner, periods, waypoints,
                     2.0 * pieces[2][-1, :, 2])


def min_time_periods(waypoints: FloatArray, limits: MotionLimits
                     ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per segment and joint, the shortest trapezoid alone at the joint's limits:
    ``T_j (P, n)``, ``blend_j (P, n)``; and the synchronised period ``T* = max_j T_j (P,)``."""
    dist = np.abs(np.diff(waypoints, axis=0))
    T_j, blend_j = trapezoid_timing(dist, limits.velocity, limits.acceleration)
    return T_j, blend_j, T_j.max(axis=1)


def min_time_profile(waypoints: FloatArray, periods: FloatArray | None, limits: MotionLimits
                     ) -> PiecewisePolynomial:
    """Each joint's own shortest trapezoid, stretched in time to the slowest joint's;
    ``periods`` is ignored (the profile sets them)."""
    T_j, blend_j, T = min_time_periods(waypoints, limits)
    stretch = np.divide(T[:, None], T_j, out=np.ones_like(T_j), where=T_j > 0)
    blend = np.where(T_j > 0, blend_j * stretch, 0.5 * T[:, None])
    zero = np.zeros_like(blend)
    pieces = _trapezoid_pieces(waypoints[:-1], waypoints[1:], zero, zero, T[:, None], blend)
    inner = _blend_breaks(T[:, None], blend).transpose(1, 0, 2)      # (n, P, 2)
    return _assemble(_interleave(*pieces), inner, T, waypoints, 2.0 * pieces[2][-1, :, 2])


PROFILES = ("quartic-blend", "quintic", "trapezoid", "min-time")
#: other names a profile answers to: the founding document's profile was first named after it
PROFILE_ALIASES = {"document": "quartic-blend"}
BUILDERS: dict[str, Builder] = {
    "quartic-blend": document_profile,
    "quintic": quintic_profile,
    "trapezoid": trapezoid_profile,
    "min-time": min_time_profile,
}


def proportional_periods(waypoints: FloatArray, limits: MotionLimits) -> FloatArray:
    """Per segment ``(P,)``, the shortest ``trapezoid`` period under the limits (s)."""
    return _proportional_timing(waypoints, limits)[0]
