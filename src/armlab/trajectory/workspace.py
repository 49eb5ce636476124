"""The workspace: where the tool can go, sampled over the joint limits.

:func:`sample_workspace` draws joint vectors uniformly within the limits, in chunks
through the batched FK, and keeps (streaming; memory is set by the grids, not by N):

- **top section** (world x-y): per 1° azimuth bin about the base axis, the smallest and
  largest horizontal radius sampled, a polar hull (exact for regions that meet every
  ray from the axis in one interval, as the three arms' do);
- **side section** (r = distance from the first joint's axis z0, z = height along it
  plus the base's: the world height for the shipped arms): occupancy of square cells
  of side h and its outline, the edges between occupied and empty cells;
- **volume**: DH row 1 (revolute, required) turns the chain about z0, so the tool's
  azimuth in frame 0 is φ1 + ψ(q2..qn). Per (r, z) cell the sampled ψ are kept in Δψ
  bins; the azimuths reached there, Φ(r, z), are that set dilated by φ1's range, and
  the cell holds Φ·r·h² (exact for an annular cell). Cells on the side outline count
  half (``value``), bracketed by the interior alone (``lower``) and every occupied
  cell (``upper``); Φ is biased up by about Δψ (0.17 % of 300°);
- extremes and a subsample of points for plots.

:func:`analytic_radii`: the founding document's radii from the DH lengths. The exact
reach of a point, a pose or a trajectory (through the IK) is in
:mod:`armlab.trajectory.line`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import binary_erosion

from armlab.errors import InputError
from armlab.kinematics.kernels import kernel
from armlab.model import RobotModel
from armlab.robot import Robot
from armlab.spatial import invert_transform

__all__ = ["MAX_SAMPLES", "MIN_ANGLE_RESOLUTION", "MIN_RESOLUTION", "AnalyticRadii", "Extremes",
           "SideSection", "TopSection", "Volume", "Workspace", "analytic_radii",
           "dilated_counts", "sample_workspace"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Progress = Callable[[float, str], None]

CHUNK = 1 << 16
TOP_BINS = 360
_MARGIN = 8   # cells added on each side when a grid grows
_MAX_CELLS = 400_000_000   # 400 MB of booleans
#: the most joint samples one run draws: minutes at the half a million per second a
#: loaded core manages, and the extremes and the volume settle long before
MAX_SAMPLES = 100_000_000
#: the finest cell side, m (1 µm, below any of these arms' repeatability) and azimuth
#: bin, rad (about 0.0006°): finer would only exhaust the grid's cell budget
MIN_RESOLUTION = 1e-6
MIN_ANGLE_RESOLUTION = 1e-5


@dataclass(frozen=True)
class AnalyticRadii:
    """The document's reach. ``kind`` "annulus" (SCARA: horizontal radii about the base
    axis, heights ``z_range``, bounded behind by ``circles``, the (x, y, radius) traced by
    link 2 at the θ1 limits) or "spheres" (about ``centre``, the shoulder). m, rad."""

    kind: str
    r_min: float
    r_max: float
    centre: tuple[float, float, float]
    base_span: float                          # φ1's range, rad (the document's 300°)
    z_range: tuple[float, float] | None
    formula: str
    circles: tuple[tuple[float, float, float], ...] = ()


@dataclass(frozen=True)
class Extremes:
    """Sampled (min, max), m: horizontal radius ``r`` about the base axis, height ``z``,
    distance ``d`` from the analytic centre (the shoulder)."""

    r: tuple[float, float]
    z: tuple[float, float]
    d: tuple[float, float]


@dataclass(frozen=True, eq=False)
class TopSection:
    """Polar hull of the top view: ``edges (B + 1,)`` azimuth bin edges (rad, about the
    base axis ``axis_xy``), ``r_min, r_max (B,)`` m, NaN where no sample fell."""

    axis_xy: tuple[float, float]
    edges: FloatArray
    r_min: FloatArray
    r_max: FloatArray


@dataclass(frozen=True, eq=False)
class SideSection:
    """Side view occupancy: ``occupied (Nr, Nz)`` on cells of side ``resolution`` (m)
    with edges ``r_edges (Nr + 1,)``, ``z_edges (Nz + 1,)``; ``outline (M, 2, 2)`` its
    boundary as segments ((r0, z0), (r1, z1)), m."""

    resolution: float
    r_edges: FloatArray
    z_edges: FloatArray
    occupied: NDArray[np.bool_]
    outline: FloatArray


@dataclass(frozen=True)
class Volume:
    """Volume estimate, m³, with its bracket and how it was obtained (module doc)."""

    value: float
    lower: float
    upper: float
    resolution: float            # h, m
    angle_resolution: float      # Δψ, rad


@dataclass(frozen=True, eq=False)
class Workspace:
    """The result of :func:`sample_workspace`; ``points (M, 3)`` a subsample, m."""

    robot: str
    samples: int
    seed: int
    seconds: float               # sampling and reductions, wall clock
    points: FloatArray
    analytic: AnalyticRadii | None
    extremes: Extremes
    top: TopSection
    side: SideSection
    volume: Volume


class _Grid:
    """Scratch: a boolean occupancy grid over integer cell indices that grows to fit;
    axes with a fixed size (``fixed``) span [0, size) from the start."""

    def __init__(self, fixed: tuple[int | None, ...], lowest: tuple[int, ...]) -> None:
        self.fixed = fixed
        self.lowest = np.array(lowest, dtype=np.int64)   # no cell below these indices
        self.origin = np.zeros(len(fixed), dtype=np.int64)
        self.occ = np.zeros([f or 0 for f in fixed], dtype=bool)

    def ensure(self, lo: IntArray, hi: IntArray) -> None:
        """Grow (with a margin) to hold the cells ``lo`` .. ``hi`` (inclusive)."""
        top = self.origin + self.occ.shape
        if self.occ.size and np.all(lo >= self.origin) and np.all(hi < top):
            return
        empty = self.occ.size == 0
        new_lo = np.maximum(np.where(empty, lo, np.minimum(self.origin, lo)) - _MARGIN,
                            self.lowest)
        new_hi = np.where(empty, hi + 1, np.maximum(top, hi + 1)) + _MARGIN
        for axis, size in enumerate(self.fixed):
            if size is not None:
                new_lo[axis], new_hi[axis] = 0, size
        cells = math.prod(int(v) for v in new_hi - new_lo)   # a Python int: no overflow
        if cells > _MAX_CELLS:
            raise InputError(f"the workspace grid would need {cells:,} cells, more than the "
                             f"{_MAX_CELLS:,} (400 MB) it may use: choose a coarser "
                             f"resolution")
        grown = np.zeros(tuple(new_hi - new_lo), dtype=bool)
        at = self.origin - new_lo
        grown[tuple(slice(a, a + s) for a, s in zip(at, self.occ.shape, strict=True))] = self.occ
        self.occ, self.origin = grown, new_lo


class _Accumulator:
    """Scratch state of one sampling run: every per-chunk reduction."""

    def __init__(self, robot: Robot, resolution: float, angle_resolution: float,
                 keep: int) -> None:
        m = robot.model
        self.h, self.dpsi, self.keep = resolution, angle_resolution, keep
        n_psi = round(2 * math.pi / angle_resolution)
        # axis x, y; centre x, y, z; h, Δψ, Nψ; φ1 = sign·q1 + offset
        self.params = np.array([m.base[0, 3], m.base[1, 3], *_centre(robot), resolution,
                                angle_resolution, n_psi, m.joints[0].sign,
                                m.joints[0].offset])
        self.base_inv = np.ascontiguousarray(invert_transform(m.base))
        self.grid = _Grid((None, None, n_psi), (0, -(1 << 40), 0))
        self.top_min = np.full(TOP_BINS, np.inf)
        self.top_max = np.full(TOP_BINS, -np.inf)
        self.ext = np.array([np.inf, -np.inf] * 3)
        self.cells = np.empty((CHUNK, 3), dtype=np.int64)
        self.bounds = np.empty((2, 3), dtype=np.int64)   # the chunk's lowest, highest cells
        self.points: list[FloatArray] = []
        self.kept = 0

    def add(self, q: FloatArray, T: FloatArray) -> None:
        """One chunk: joint vectors ``q (N, n)`` and tool poses ``T (N, 4, 4)``, m."""
        cells = self.cells[: len(q)]
        _reduce_chunk(T, q[:, 0], self.base_inv, self.params, self.top_min, self.top_max,
                      self.ext, cells, self.bounds)
        self.grid.ensure(self.bounds[0], self.bounds[1])
        _mark(self.grid.occ, self.grid.origin, cells)
        if self.kept < self.keep:
            self.points.append(T[: self.keep - self.kept, :3, 3].copy())
            self.kept += len(self.points[-1])


@kernel(cache=True)
def _reduce_chunk(T: FloatArray, q1: FloatArray, Binv: FloatArray, params: FloatArray,
                  top_min: FloatArray, top_max: FloatArray, ext: FloatArray,
                  cells: IntArray, bounds: IntArray) -> None:
    """Per sample: extremes (r, z, d) into ``ext``, the top polar hull, and the cell
    (ir, iz, iψ) in frame 0, with the per-column ``bounds (2, 3)`` of the cells."""
    h, dpsi, n_psi = params[5], params[6], int(params[7])
    bounds[0, :] = 1 << 62
    bounds[1, :] = -(1 << 62)
    for k in range(T.shape[0]):
        x, y, z = T[k, 0, 3], T[k, 1, 3], T[k, 2, 3]
        dx, dy = x - params[0], y - params[1]
        r = math.sqrt(dx * dx + dy * dy)
        d = math.sqrt((x - params[2]) ** 2 + (y - params[3]) ** 2 + (z - params[4]) ** 2)
        ext[0], ext[1] = min(ext[0], r), max(ext[1], r)
        ext[2], ext[3] = min(ext[2], z), max(ext[3], z)
        ext[4], ext[5] = min(ext[4], d), max(ext[5], d)
        b = min(int((math.atan2(dy, dx) + math.pi) * (TOP_BINS / (2 * math.pi))), TOP_BINS - 1)
        top_min[b] = min(top_min[b], r)
        top_max[b] = max(top_max[b], r)
        x0 = Binv[0, 0] * x + Binv[0, 1] * y + Binv[0, 2] * z + Binv[0, 3]
        y0 = Binv[1, 0] * x + Binv[1, 1] * y + Binv[1, 2] * z + Binv[1, 3]
        z0 = Binv[2, 0] * x + Binv[2, 1] * y + Binv[2, 2] * z + Binv[2, 3]
        psi = math.atan2(y0, x0) - (params[8] * q1[k] + params[9])
        cells[k, 0] = math.floor(math.sqrt(x0 * x0 + y0 * y0) / h)
        cells[k, 1] = math.floor(z0 / h)
        cells[k, 2] = math.floor(psi / dpsi) % n_psi
        for c in range(3):
            bounds[0, c] = min(bounds[0, c], cells[k, c])
            bounds[1, c] = max(bounds[1, c], cells[k, c])


@kernel(cache=True)
def _mark(occ: NDArray[np.bool_], origin: IntArray, cells: IntArray) -> None:
    for k in range(cells.shape[0]):
        occ[cells[k, 0] - origin[0], cells[k, 1] - origin[1], cells[k, 2] - origin[2]] = True


def sample_workspace(robot: Robot, samples: int = 1_000_000, *, seed: int = 0,
                     resolution: float = 0.005, angle_resolution: float = math.pi / 360,
                     keep: int = 100_000, limits: tuple[ArrayLike, ArrayLike] | None = None,
                     progress: Progress | None = None) -> Workspace:
    """Sample ``samples`` joint vectors uniformly within the limits (or ``limits`` =
    (lower, upper), each ``(n,)`` SI) and reduce them (module doc). ``resolution``: h,
    m; ``angle_resolution``: Δψ, rad; ``keep``: points kept for plots;
    ``progress(fraction, message)`` is called after every chunk of 65 536."""
    _check_sampling(samples, seed, resolution, angle_resolution)
    if robot.joints[0].prismatic:
        raise InputError(f"{robot.name}: the workspace sampler needs a revolute first joint")
    lower, upper = _limits(robot, limits)
    acc = _Accumulator(robot, resolution, angle_resolution, keep)
    rng = np.random.default_rng(seed)
    out, draws = np.empty((CHUNK, 4, 4)), np.empty((CHUNK, robot.n))
    start = time.perf_counter()
    for done in range(0, samples, CHUNK):
        count = min(CHUNK, samples - done)
        q = draws[:count]
        rng.random(out=q)
        q *= upper - lower
        q += lower
        acc.add(q, robot.fk(q, out=out[:count]))
        if progress is not None:
            progress((done + count) / samples, f"{done + count:,} samples")
    e = [float(v) for v in acc.ext]
    span = abs(robot.joints[0].sign) * float(upper[0] - lower[0])
    top, side, volume = _top(acc), _side(acc, float(robot.model.base[2, 3])), _volume(acc, span)
    points = np.concatenate(acc.points) if acc.points else np.empty((0, 3))
    return Workspace(robot.name, samples, seed, time.perf_counter() - start, points,
                     analytic_radii(robot, lower, upper),
                     Extremes((e[0], e[1]), (e[2], e[3]), (e[4], e[5])), top, side, volume)


def _check_sampling(samples: int, seed: int, resolution: float, angle_resolution: float
                    ) -> None:
    """The run's size and grid, checked before any work (module constants say why)."""
    if not (_whole(samples) and 1 <= samples <= MAX_SAMPLES):
        raise InputError(f"samples must be a whole number 1 .. {MAX_SAMPLES:,} (more would "
                         f"run for many minutes and change no result); got {samples!r}")
    if not (_whole(seed) and seed >= 0):
        raise InputError(f"seed must be a whole number ≥ 0; got {seed!r}")
    for name, value, least, unit in (("resolution", resolution, MIN_RESOLUTION, "m"),
                                     ("angle_resolution", angle_resolution,
                                      MIN_ANGLE_RESOLUTION, "rad")):
        if not (math.isfinite(value) and value >= least):
            raise InputError(f"{name} must be a finite number ≥ {least:g} {unit} (finer "
                             f"cells would not fit the grid); got {value:g} {unit}")


def _whole(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _limits(robot: Robot, limits: tuple[ArrayLike, ArrayLike] | None
            ) -> tuple[FloatArray, FloatArray]:
    if limits is None:
        return robot.lower, robot.upper
    lower, upper = (np.asarray(v, dtype=float) for v in limits)
    if lower.shape != (robot.n,) or upper.shape != (robot.n,) or np.any(lower > upper):
        raise InputError(f"{robot.name}: limits must be (lower, upper), each ({robot.n},), "
                         f"lower ≤ upper")
    return lower, upper


def _top(acc: _Accumulator) -> TopSection:
    empty = ~np.isfinite(acc.top_min)
    return TopSection((float(acc.params[0]), float(acc.params[1])),
                      np.linspace(-math.pi, math.pi, TOP_BINS + 1),
                      np.where(empty, np.nan, acc.top_min), np.where(empty, np.nan, acc.top_max))


def _side(acc: _Accumulator, height: float) -> SideSection:
    occ, origin, h = np.asarray(acc.grid.occ.any(axis=2)), acc.grid.origin, acc.h
    r_edges = (origin[0] + np.arange(occ.shape[0] + 1)) * h
    z_edges = (origin[1] + np.arange(occ.shape[1] + 1)) * h + height
    return SideSection(h, r_edges, z_edges, occ, _outline(occ, r_edges, z_edges))


def _outline(occ: NDArray[np.bool_], r_edges: FloatArray, z_edges: FloatArray) -> FloatArray:
    """Cell edges between occupied and empty cells, ``(M, 2, 2)``."""
    padded = np.pad(occ, 1)
    i, j = np.nonzero(padded[1:, 1:-1] != padded[:-1, 1:-1])       # edges at r = r_edges[i]
    vertical = np.stack([np.column_stack([r_edges[i], z_edges[j]]),
                         np.column_stack([r_edges[i], z_edges[j + 1]])], axis=1)
    i, j = np.nonzero(padded[1:-1, 1:] != padded[1:-1, :-1])       # edges at z = z_edges[j]
    horizontal = np.stack([np.column_stack([r_edges[i], z_edges[j]]),
                           np.column_stack([r_edges[i + 1], z_edges[j]])], axis=1)
    return np.concatenate([vertical, horizontal])


def _volume(acc: _Accumulator, span: float) -> Volume:
    h, occ = acc.h, acc.grid.occ
    rz = np.asarray(occ.any(axis=2))
    covered = dilated_counts(occ, round(span / acc.dpsi) + 1) * acc.dpsi
    r_centre = (acc.grid.origin[0] + np.arange(rz.shape[0]) + 0.5) * h
    cell = covered * r_centre[:, None] * h * h
    # the axis is no boundary: there the cells at r < 0 mirror the first column
    at_axis = int(acc.grid.origin[0] == 0)
    inner = binary_erosion(np.concatenate([rz[:at_axis], rz]), border_value=0)[at_axis:]
    total, edge = float(cell.sum()), float(cell[rz & ~inner].sum())
    return Volume(total - 0.5 * edge, total - edge, total, h, acc.dpsi)


@kernel(cache=True)
def dilated_counts(occ: NDArray[np.bool_], window: int) -> IntArray:
    """Per cell of ``occ (Nr, Nz, B)`` (B bins on a circle), how many bins lie within
    ``window − 1`` bins after a set one: the count of a circular maximum filter of that
    window (0 for an empty cell), from the gaps between set bins. ``(Nr, Nz)``."""
    n_r, n_z, n_b = occ.shape
    counts = np.zeros((n_r, n_z), dtype=np.int64)
    for i in range(n_r):
        for j in range(n_z):
            first, last, uncovered = -1, -1, 0
            for b in range(n_b):
                if occ[i, j, b]:
                    if first < 0:
                        first = b
                    else:
                        uncovered += max(0, b - last - window)
                    last = b
            if first >= 0:
                uncovered += max(0, first + n_b - last - window)   # around the circle
                counts[i, j] = n_b - uncovered
    return counts


def _centre(robot: Robot) -> FloatArray:
    """The shoulder: frame 0's origin raised by row 1's d (revolute first joint)."""
    m = robot.model
    d1 = 0.0 if m.joints[0].prismatic else m.joints[0].dh.d
    centre: FloatArray = m.base[:3, 3] + d1 * m.base[:3, 2]
    return centre


def _puma_shaped(model: RobotModel) -> bool:
    """The document's PUMA shape: no shoulder (a1, d2, d3), elbow (a3) or wrist (a6, α6)
    offset, the forearm d4 along the wrist's first axis, the tool on the last axis."""
    dh = model.dh_table
    return bool(np.all(np.abs([dh.a[0], dh.d[1], dh.d[2], dh.a[2], dh.a[5], dh.sin_alpha[5],
                               dh.cos_alpha[2], model.tool[0, 3], model.tool[1, 3]]) < 1e-12)
                and dh.cos_alpha[5] > 0)


def analytic_radii(robot: Robot, lower: ArrayLike | None = None,
                   upper: ArrayLike | None = None) -> AnalyticRadii | None:
    """The founding document's radii (its "Workspace" section) from the model's DH
    lengths and limits (default the model's); None where the formula does not hold (a
    model of no family, or a generalised table below).

    SCARA: r_max = l3 + l4; r_min = |OB| = |(l3 + l4 cos θ2*, l4 sin θ2*)| with θ2* the
    θ2 limit farthest from 0 (the document's −150°: OB = (l3 − l4 cos 30°, −l4 sin 30°)).
    The links are rows 0 and 1's a (no other a). Anthropomorphic (5-DOF, no shoulder,
    lateral or pitch offset) and PUMA (upper arm u, forearm f, tool link w): r_max =
    u + f + w, fully stretched; r_min = |(u − w, f)|, elbow and wrist folded to 90°.
    A spherical-wrist PUMA holds it without offsets (the document's); with a shoulder,
    elbow or wrist offset (the Puma 560, IRB 140, KR 5) or the Stanford arm's slide: None.
    """
    m = robot.model
    lo = robot.lower if lower is None else np.asarray(lower, dtype=float)
    hi = robot.upper if upper is None else np.asarray(upper, dtype=float)
    span = abs(m.joints[0].sign) * float(hi[0] - lo[0])
    cx, cy, cz = (float(v) for v in _centre(robot))
    centre = (cx, cy, cz)
    dh = m.dh_table
    if robot.ik_family == "scara":
        return _scara_radii(robot, lo, hi, centre, span)
    tool = float(m.tool[2, 3])
    if robot.ik_family == "anthropomorphic" and not np.any(
            np.abs([dh.a[0], dh.a[3], dh.d[1], dh.d[2], dh.d[3], dh.alpha[4]]) > 1e-12):
        u, f, w = float(dh.a[1]), float(dh.a[2]), float(dh.d[4]) + tool
    elif robot.ik_family == "puma" and _puma_shaped(m):
        u, f, w = float(dh.a[1]), float(dh.d[3]), float(dh.d[5]) + tool
    else:
        return None
    return AnalyticRadii("spheres", math.hypot(u - w, f), u + f + w, centre, span, None,
                         "r_max = l2 + l3 + l4 (stretched); r_min = |(l2 − l4, l3)| "
                         "(elbow and wrist at 90°)")


def _scara_radii(robot: Robot, lo: FloatArray, hi: FloatArray,
                 centre: tuple[float, float, float], span: float) -> AnalyticRadii | None:
    """The SCARA's annulus where the document's formula holds: the arm's two links are
    rows 0 and 1's a (no other row has one); None otherwise."""
    m = robot.model
    dh = m.dh_table
    if m.joints[0].prismatic or m.joints[1].prismatic or np.any(np.abs(dh.a[2:]) > 1e-12):
        return None
    cx, cy, _ = centre
    p = next(i for i, joint in enumerate(m.joints) if joint.prismatic)
    l3, l4 = abs(float(dh.a[0])), abs(float(dh.a[1]))
    theta2 = max((dh.sign[1] * lo[1] + dh.offset[1], dh.sign[1] * hi[1] + dh.offset[1]),
                 key=abs)
    r_min = math.hypot(l3 + l4 * math.cos(theta2), l4 * math.sin(theta2))
    q_top, q_bottom = robot.home.copy(), robot.home.copy()
    q_top[p], q_bottom[p] = lo[p], hi[p]
    z = sorted(float(robot.fk(q)[2, 3]) for q in (q_top, q_bottom))
    phi1 = (dh.sign[0] * lo[0] + dh.offset[0], dh.sign[0] * hi[0] + dh.offset[0])
    circles = tuple((cx + l3 * math.cos(a), cy + l3 * math.sin(a), l4) for a in phi1)
    return AnalyticRadii("annulus", r_min, l3 + l4, centre, span, (z[0], z[1]),
                         "r_max = l3 + l4; r_min = |OB| (θ2 at its limit)", circles)
