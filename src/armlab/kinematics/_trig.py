"""A branch-free sine/cosine that LLVM can vectorise inside numba loops.

``math.sin``/``math.cos`` are scalar library calls in numba (no SVML in the pip
llvmlite), which caps batched FK near 7 M configurations/s. This version reduces the
argument by a three-part Cody-Waite split of π/2 and evaluates Taylor polynomials on
[-π/4, π/4]; the quadrant is chosen with selects, not branches, so the batch loop
vectorises. Accuracy (tested): within 1 ulp of ``math.sin``/``math.cos`` for |x| ≤ 10
(joint angles), within 2 ulp for |x| ≤ 1e5;
callers fall back to the library for larger arguments (:data:`SINCOS_MAX_ARG`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# π/2 = P1 + P2 + P3: P1 and P2 carry 30 significant bits each, so k·P1 and k·P2 are exact
# for |k| < 2^23; computed with mpmath at 60 digits.
_P1 = 1.570796325802803
_P2 = 9.920935791635221e-10
_P3 = 5.170182981794105e-19
_TWO_OVER_PI = 0.6366197723675814

# Taylor coefficients (-1)^j/(2j+1)! and (-1)^j/(2j)!; on |r| ≤ π/4 the first omitted
# terms are below 1e-16 relative (r^17/17! and r^18/18!).
_S = [(-1) ** j / math.factorial(2 * j + 1) for j in range(1, 8)]
_C = [(-1) ** j / math.factorial(2 * j) for j in range(1, 9)]
_S1, _S2, _S3, _S4, _S5, _S6, _S7 = _S
_C1, _C2, _C3, _C4, _C5, _C6, _C7, _C8 = _C

SINCOS_MAX_ARG = 1e5


@nb.njit(inline="always", fastmath={"contract"}, cache=True)
def sincos(x: float) -> tuple[float, float]:
    """``(sin x, cos x)`` for |x| ≤ :data:`SINCOS_MAX_ARG`."""
    k = math.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - k * _P1) - k * _P2) - k * _P3
    r2 = r * r
    s = r + r * r2 * (_S1 + r2 * (_S2 + r2 * (_S3 + r2 * (_S4 + r2 * (_S5 + r2 * (
        _S6 + r2 * _S7))))))
    c = 1.0 + r2 * (_C1 + r2 * (_C2 + r2 * (_C3 + r2 * (_C4 + r2 * (_C5 + r2 * (
        _C6 + r2 * (_C7 + r2 * _C8)))))))
    quadrant = np.int64(k) & 3
    odd = (quadrant & 1) != 0
    sin_x = c if odd else s
    cos_x = s if odd else c
    if (quadrant & 2) != 0:
        sin_x = -sin_x
    if ((quadrant + 1) & 2) != 0:
        cos_x = -cos_x
    return sin_x, cos_x
