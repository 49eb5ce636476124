"""Piecewise polynomials of degree ≤ 5 per joint: the form every profile takes (internal:
the curve inside a :class:`~armlab.trajectory.Trajectory`, which is the motion users see).

A :class:`PiecewisePolynomial` holds, for ``n`` joints and ``S`` segments, the breakpoints
``knots (K, S + 1)`` (``K = 1``: shared by every joint; ``K = n``: one row per joint, as
the min-time profile needs) and the coefficients ``coeffs (n, S, 6)`` of
``q(t) = Σ_i c_i τ^i`` in the local time ``τ = t − knots[s]`` of segment ``s``. It is
evaluated for any array of times at once (Horner's scheme, no per-sample loop), its exact
peak speeds and accelerations come from :meth:`peaks`, and :func:`quintic_coefficients`
builds the Hermite quintic between two states.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from armlab.errors import InputError
from armlab.model.robot import frozen_array

__all__ = ["PiecewisePolynomial", "quintic_coefficients"]

FloatArray = NDArray[np.float64]

DEGREE = 5
_GRID = 17          # points per segment where peak search starts (then Newton)
_NEWTON_STEPS = 3


def quintic_coefficients(q0: FloatArray, v0: FloatArray, a0: FloatArray, q1: FloatArray,
                         v1: FloatArray, a1: FloatArray, h: FloatArray | float) -> FloatArray:
    """Coefficients ``(..., 6)`` (ascending powers of τ) of the quintic from
    ``(q0, v0, a0)`` at τ = 0 to ``(q1, v1, a1)`` at τ = h; inputs broadcast together.

    The standard Hermite conditions solved in closed form; with ``v0 = a0 = a1 = 0`` and
    ``v1 = m``, ``q1 − q0 = m h / 2`` (the document's blend) the τ⁵ term is exactly zero.
    """
    d = q1 - q0
    h = np.asarray(h, dtype=float)
    h2 = h * h
    c3 = (20.0 * d - (8.0 * v1 + 12.0 * v0) * h - (3.0 * a0 - a1) * h2) / (2.0 * h2 * h)
    c4 = (-30.0 * d + (14.0 * v1 + 16.0 * v0) * h + (3.0 * a0 - 2.0 * a1) * h2) / (2.0 * h2 * h2)
    c5 = (12.0 * d - 6.0 * (v1 + v0) * h + (a1 - a0) * h2) / (2.0 * h2 * h2 * h)
    parts = np.broadcast_arrays(q0, v0, a0 / 2.0, c3, c4, c5)
    return np.stack(parts, axis=-1).astype(float)


def _derivative(coeffs: FloatArray) -> FloatArray:
    """Coefficients of d/dτ, same trailing length (the top one becomes zero)."""
    powers = np.arange(1, coeffs.shape[-1], dtype=float)
    out = np.zeros_like(coeffs)
    out[..., :-1] = coeffs[..., 1:] * powers
    return out


def _horner(coeffs: FloatArray, tau: FloatArray) -> FloatArray:
    """Σ c_i τ^i; ``coeffs (..., 6)`` and ``tau (...)`` broadcast."""
    out = coeffs[..., DEGREE]
    for i in range(DEGREE - 1, -1, -1):
        out = out * tau + coeffs[..., i]
    return out


_S_GRID = np.linspace(0.0, 1.0, _GRID)
_VANDERMONDE = _S_GRID[None, :] ** np.arange(DEGREE + 1)[:, None]      # (6, G)
_POWERS = np.arange(DEGREE + 1, dtype=float)


def _peak_abs(f: FloatArray, h: FloatArray) -> FloatArray:
    """max over τ ∈ [0, h] of |f(τ)| per segment, ``f (..., S, 6)``, ``h (K, S)`` →
    ``(..., S)``: the best point of a grid in s = τ/h, refined by Newton on f' = 0 from
    there (kept inside the segment), so extrema between grid points are found exactly."""
    fs = f * h[..., None] ** _POWERS                  # the same polynomial in s = τ/h
    grid = np.abs(fs @ _VANDERMONDE)                   # (..., S, G)
    s = _S_GRID[np.argmax(grid, axis=-1)]
    d1 = _derivative(fs)
    d2 = _derivative(d1)
    for _ in range(_NEWTON_STEPS):
        slope = _horner(d2, s)
        step = np.divide(_horner(d1, s), slope, out=np.zeros_like(s), where=slope != 0.0)
        s = np.clip(s - step, 0.0, 1.0)
    peak: FloatArray = np.maximum(grid.max(axis=-1), np.abs(_horner(fs, s)))
    return peak


@dataclass(frozen=True, eq=False)
class PiecewisePolynomial:
    """``q(t)`` for ``n`` joints in ``S`` segments (see the module docstring), SI.

    ``end (3, n)``: position, velocity and acceleration at the last knot, returned exactly
    there (so a planned goal is reached bit for bit).
    """

    knots: FloatArray
    coeffs: FloatArray
    end: FloatArray

    @classmethod
    def build(cls, knots: FloatArray, coeffs: FloatArray, end: FloatArray
              ) -> PiecewisePolynomial:
        """Validated, read-only; per-joint knots that agree collapse to one shared row."""
        knots = np.atleast_2d(np.asarray(knots, dtype=float))
        if knots.shape[0] > 1 and np.all(knots == knots[:1]):
            knots = knots[:1]
        n, s, _ = coeffs.shape
        if knots.shape[1] != s + 1 or knots.shape[0] not in (1, n):
            raise InputError(f"knots {knots.shape} do not match coefficients {coeffs.shape}")
        return cls(frozen_array(knots), frozen_array(coeffs), frozen_array(end))

    @property
    def n(self) -> int:
        return int(self.coeffs.shape[0])

    @property
    def start_time(self) -> float:
        return float(self.knots[0, 0])

    @property
    def end_time(self) -> float:
        return float(self.knots[0, -1])

    @cached_property
    def _rates(self) -> tuple[FloatArray, FloatArray]:
        d1 = _derivative(self.coeffs)
        return d1, _derivative(d1)

    @cached_property
    def _stacked(self) -> FloatArray:
        """Coefficients of q, q̇, q̈ together, ``(n, S, 3, 6)``."""
        d1, d2 = self._rates
        return np.stack([self.coeffs, d1, d2], axis=2)

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``q, qd, qdd (M, n)`` at times ``t (M,)`` inside ``[start_time, end_time]``."""
        inner = self.knots[:, 1:-1]
        if self.knots.shape[0] == 1:
            seg = np.searchsorted(inner[0], t, side="right")             # (M,)
            c = np.swapaxes(self._stacked[:, seg], 0, 1)                  # (M, n, 3, 6)
            tau = (t - self.knots[0, seg])[:, None, None]
        else:
            seg = np.sum(t[:, None, None] >= inner[None], axis=-1)      # (M, n)
            cols = np.arange(self.n)
            c = self._stacked[cols, seg]
            tau = (t[:, None] - self.knots[cols, seg])[..., None]
        out = _horner(c, tau)                                            # (M, n, 3)
        at_end = t >= self.end_time
        if np.any(at_end):
            out[at_end] = self.end.T
        return out[..., 0], out[..., 1], out[..., 2]

    def peaks(self) -> tuple[FloatArray, FloatArray]:
        """Exact (to rounding) peak ``|q̇|`` and ``|q̈|`` of every joint, ``(n,)`` each."""
        d1, d2 = self._rates
        peaks = _peak_abs(np.stack([d1, d2]), np.diff(self.knots, axis=1)).max(axis=-1)
        return peaks[0], peaks[1]

    def join_times(self) -> FloatArray:
        """The inner knots ``(K, S − 1)``, where one polynomial hands over to the next."""
        inner: FloatArray = self.knots[:, 1:-1]
        return inner
