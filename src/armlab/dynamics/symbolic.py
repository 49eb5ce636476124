"""Symbolic dynamics: D(q), H(q, q̇) and C(q) as formulas, for any model (sympy).

``derive(model)`` returns a :class:`SymbolicDynamics`: ``τ = D(q)·q̈ + H(q, q̇) + C(q)``
(spec robots.md) with symbols ``q1..qn``, ``qd1..qdn`` and the gravitational
acceleration ``g`` (along −z of the base), the model's numbers (SI) as constants. It
prints as Markdown or LaTeX and generates numeric, batch-capable Python
(``compile()``: ``f(q (..., n), qd (..., n), g=9.81) -> D (..., n, n), H (..., n),
C (..., n)``).

Method. The document's Lagrange-Euler (methods.md, steps 1-10) written with the link
Jacobians, which needs no symbolic differentiation: with ``Jv_ij``, ``Jω_ij`` the
velocity of link i's COM and its angular velocity per unit q̇_j (world axes),

- ``D_jk = Σ_i m_i Jv_ij·Jv_ik + Jω_ijᵀ I_i Jω_ik`` (L-E step 6, ``I_i`` in world axes),
- ``C_j = g Σ_i m_i Jv_ij,z`` (step 9; C = ∂V/∂q with V = Σ m_i g z_i),
- ``H_j = Σ_i Jv_ij·m_i a_i + Jω_ij·(I_i α_i + ω_i × I_i ω_i)`` (steps 7-8), with the
  velocity-product accelerations ``a_i``, ``α_i`` (q̈ = 0) from the Newton-Euler forward
  recursion, carried as quadratic forms in q̇: ``H_j = Σ_{k≤m} h_j,km q̇_k q̇_m``.

Every nontrivial intermediate becomes a named symbol with a recorded assignment (our
own common-subexpression elimination; identical expressions share one symbol), so no
expression grows and nothing is ever simplified globally; ``sympy.cse`` then runs on the
final entries when generating code. Offsets that are multiples of 90° are kept exact
(``cos(q2 − π/2) = sin(q2)``), right-angle ``cos α``/``sin α`` are exact 0 and ±1.

A cache (:func:`load_or_derive`, :func:`render`) keeps each derivation as JSON expression
trees, with the texts written from it, under ``$ARMLAB_CACHE_DIR`` or ``~/.cache/armlab``,
keyed by the model's numeric data, the payload and :data:`CODE_VERSION`. Nothing read from
it is executed: ``compile()`` generates its code from the decoded expressions.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TextIO, TypeAlias

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from armlab.dynamics.inertia import link_inertia
from armlab.dynamics.rnea import G
from armlab.errors import InputError
from armlab.model import RobotModel

__all__ = ["CODE_VERSION", "FORMATS", "NumericDynamics", "Progress", "SymbolicDynamics",
           "TextProgress", "cache_dir", "cache_key", "derive", "load_or_derive", "render"]

FloatArray = NDArray[np.float64]
Expr: TypeAlias = Any                     # a sympy expression (sympy ships no type hints)
Vec: TypeAlias = tuple[Expr, Expr, Expr]
Lin: TypeAlias = dict[int, Vec]           # Σ_j v_j q̇_j
Quad: TypeAlias = dict[tuple[int, int], Vec]   # Σ_{k≤m} v_km q̇_k q̇_m
Progress: TypeAlias = Callable[[float, str], None]
NumericDynamics: TypeAlias = Callable[..., tuple[FloatArray, FloatArray, FloatArray]]

#: bump when the derivation or the generated code changes (part of the cache key)
CODE_VERSION = 1
#: the text forms :func:`render` writes
FORMATS = ("markdown", "latex", "python")
_AXES = "xyz"
_ZERO: Vec = (sp.S.Zero, sp.S.Zero, sp.S.Zero)
_TEX_STEMS = {"Jv": r"J^{v}", "al": r"\alpha", "ac": r"a^{c}", "wr": r"w^{r}", "ct": r"c_{\theta}",
              "st": r"s_{\theta}", "Iw": r"\mathcal{I}"}


# ------------------------------------------------------------------- progress bar
class TextProgress:
    """A one-line text progress bar, ``progress(fraction, message)``; on a stream that is
    not a terminal it writes a line per tenth instead of redrawing."""

    def __init__(self, stream: TextIO | None = None, width: int = 30) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.width = width
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -1
        self._shown = 0

    def __call__(self, fraction: float, message: str) -> None:
        fraction = min(max(fraction, 0.0), 1.0)
        filled = round(self.width * fraction)
        line = f"[{'#' * filled}{'.' * (self.width - filled)}] {100 * fraction:5.1f}% {message}"
        if self._tty:
            self.stream.write("\r" + line.ljust(self._shown))
            self._shown = len(line)
            if fraction >= 1.0:
                self.stream.write("\n")
        elif int(10 * fraction) != self._last:
            self._last = int(10 * fraction)
            self.stream.write(line + "\n")
        self.stream.flush()


# ------------------------------------------------------------------- numbers and vectors
def _number(x: float, snap: float = 0.0) -> Expr:
    """A model number as a sympy constant: integers (0, ±1 above all) exact, else Float."""
    v = float(x)
    r = round(v)
    return sp.Integer(r) if abs(v - r) <= snap else sp.Float(v)


def _right_angle(v: float) -> Expr | None:
    """``k·π/2`` exactly when ``v`` is one (to 1e-12 rad), else None."""
    k = v / (math.pi / 2)
    return sp.Rational(round(k), 2) * sp.pi if abs(k - round(k)) < 1e-12 else None


def _add(*vs: Vec) -> Vec:
    return (sp.Add(*(v[0] for v in vs)), sp.Add(*(v[1] for v in vs)), sp.Add(*(v[2] for v in vs)))


def _scale(k: Expr, v: Vec) -> Vec:
    return (k * v[0], k * v[1], k * v[2])


def _cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: Vec, b: Vec) -> Expr:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _is_zero(v: Vec) -> bool:
    return all(c == 0 for c in v)


def _lin_cross(a: Lin, b: Lin) -> Quad:
    """``(Σ a_j q̇_j) × (Σ b_m q̇_m)`` as a quadratic form."""
    out: Quad = {}
    for j, aj in a.items():
        for m, bm in b.items():
            key = (min(j, m), max(j, m))
            out[key] = _add(out.get(key, _ZERO), _cross(aj, bm))
    return out


def _quad_add(*qs: Quad) -> Quad:
    out: Quad = {}
    for q in qs:
        for key, v in q.items():
            out[key] = _add(out.get(key, _ZERO), v)
    return out


# ------------------------------------------------------------------- the scratch state
class _Scratch:
    """The assignments made so far; every expression gets one symbol (hash-consed)."""

    def __init__(self) -> None:
        self.assignments: list[tuple[Expr, Expr]] = []
        self.tex: dict[Expr, str] = {}
        self._by_expr: dict[Expr, Expr] = {}
        self._names: set[str] = set()

    def name(self, expr: Expr, stem: str, *parts: object) -> Expr:
        """``expr`` itself when trivial (a number, a symbol, number·symbol), else its
        symbol, named ``stem`` + parts (``R3_12``; LaTeX ``R_{3,12}``)."""
        if expr.is_Atom or (expr.is_Mul and len(expr.args) == 2 and expr.args[0].is_Number
                            and expr.args[1].is_Symbol):
            return expr
        found = self._by_expr.get(expr)
        if found is None:
            text = [str(p) for p in parts]
            label = stem + "_".join(text)
            while label in self._names:
                label += "_"
            self._names.add(label)
            found = sp.Symbol(label, real=True)
            self.tex[found] = f"{_TEX_STEMS.get(stem, stem)}_{{{','.join(text)}}}"
            self.assignments.append((found, expr))
            self._by_expr[expr] = found
        return found

    def vec(self, v: Vec, stem: str, *parts: object) -> Vec:
        return (self.name(v[0], stem, *parts, "x"), self.name(v[1], stem, *parts, "y"),
                self.name(v[2], stem, *parts, "z"))

    def quad(self, q: Quad, stem: str, *parts: object) -> Quad:
        out: Quad = {}
        for (k, m), v in q.items():
            named = self.vec(v, stem, *parts, f"{k + 1}{m + 1}")
            if not _is_zero(named):
                out[(k, m)] = named
        return out


# ------------------------------------------------------------------- the result
@dataclass(frozen=True, eq=False)
class SymbolicDynamics:
    """``τ = D q̈ + H + C`` as formulas in ``q``, ``qd``, ``g`` and the intermediate
    symbols of ``assignments`` (in evaluation order). ``D (n, n)`` symmetric, ``H (n,)``
    homogeneous quadratic in q̇, ``C (n,)`` linear in g."""

    name: str
    title: str
    joint_names: tuple[str, ...]
    prismatic: tuple[bool, ...]
    payload: float
    q: tuple[Expr, ...]
    qd: tuple[Expr, ...]
    g: Expr
    assignments: tuple[tuple[Expr, Expr], ...]
    D: tuple[tuple[Expr, ...], ...]
    H: tuple[Expr, ...]
    C: tuple[Expr, ...]
    tex_names: dict[Expr, str]
    seconds: float = 0.0            # the derivation's wall time (cold)
    from_cache: bool = False
    cache_path: Path | None = None  # the cache entry it was loaded from or stored to
    _memo: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def n(self) -> int:
        return len(self.q)

    def substituted(self, expr: Expr, max_size: int = 2000) -> Expr | None:
        """``expr`` written out in ``c_i = cos q_i``, ``s_i = sin q_i``, q̇ and g alone,
        expanded (exactly, with ``s_i² = 1 − c_i²``); None when the substituted tree would
        exceed ``max_size`` nodes (the PUMA's run to pages)."""
        return _substitute(self, expr, max_size)

    def to_markdown(self, substituted: bool = True) -> str:
        """The derivation as Markdown: symbols, intermediate assignments, then D, H, C
        (and, with ``substituted``, the entries short enough to write out in full)."""
        return _markdown(self, substituted)

    def to_latex(self, substituted: bool = True) -> str:
        """A standalone LaTeX document (amsmath) with the same content."""
        return _latex(self, substituted)

    def to_python_source(self) -> str:
        """A numpy module defining ``dynamics(q, qd, g=9.81) -> (D, H, C)``, batch-first."""
        if "python" not in self._memo:
            self._memo["python"] = _python_source(self)
        source: str = self._memo["python"]
        return source

    def compile(self, jit: bool = False) -> NumericDynamics:
        """The generated code as a function ``f(q (..., n), qd (..., n), g=9.81)`` returning
        ``D (..., n, n)``, ``H (..., n)``, ``C (..., n)`` (SI). ``jit=True``: its loop
        kernel compiled by numba (seconds the first time; the machine code is cached
        under :func:`cache_dir`), several times faster on a batch and ~1 µs a state."""
        key = "jit" if jit else "function"
        if key not in self._memo:
            if jit:
                self._memo[key] = _jit(self)
            else:
                namespace: dict[str, Any] = {}
                code = compile(self.to_python_source(), f"<armlab symbolic {self.name}>",
                               "exec")
                exec(code, namespace)   # our own generated source, never a file's
                self._memo[key] = namespace["dynamics"]
        function: NumericDynamics = self._memo[key]
        return function


# ------------------------------------------------------------------- the derivation
def derive(model: RobotModel, *, payload: float = 0.0, progress: Progress | None = None
           ) -> SymbolicDynamics:
    """D, H and C of ``model`` (with ``payload`` kg at the tool) as formulas; see the
    module docstring. ``progress(fraction, message)`` is called as the work advances."""
    if model.n == 0:
        raise InputError(f"{model.name}: a model without joints has no dynamics")
    start = time.perf_counter()
    report: Progress = progress if progress is not None else (lambda f, m: None)
    n = model.n
    q = tuple(sp.Symbol(f"q{i + 1}", real=True) for i in range(n))
    qd = tuple(sp.Symbol(f"qd{i + 1}", real=True) for i in range(n))
    g = sp.Symbol("g", positive=True)
    links = link_inertia(model, payload)
    s = _Scratch()
    report(0.0, "kinematics")
    origins, axes, com, inertia = _kinematics(model, q, links.com, links.inertia, s)
    report(0.1, "Jacobians")
    Jv, Jw = _jacobians(model, origins, axes, com, s)
    mass = [_number(m) for m in links.mass]
    report(0.2, "D (mass matrix)")
    D = tuple(tuple(_mass_entry(j, k, mass, Jv, Jw, inertia) for k in range(n))
              for j in range(n))
    C = tuple(g * sp.Add(*(mass[i] * Jv[i][j][2] for i in range(j, n))) for j in range(n))
    H = _velocity_products(model, qd, mass, origins, axes, com, inertia, Jv, Jw, s,
                           lambda f, m: report(0.3 + 0.65 * f, m))
    report(0.95, "pruning unused intermediates")
    outputs = [e for row in D for e in row] + list(H) + list(C)
    assignments = _prune(s.assignments, outputs)
    tex = {sym: s.tex[sym] for sym, _ in assignments}
    tex.update({x: f"q_{{{i + 1}}}" for i, x in enumerate(q)})
    tex.update({x: rf"\dot{{q}}_{{{i + 1}}}" for i, x in enumerate(qd)})
    result = SymbolicDynamics(model.name, model.title, model.joint_names, model.prismatic,
                              float(payload), q, qd, g, tuple(assignments), D, H, C, tex,
                              seconds=time.perf_counter() - start)
    report(1.0, f"{len(assignments)} intermediates in {result.seconds:.1f} s")
    return result


def _kinematics(model: RobotModel, q: Sequence[Expr], com_link: FloatArray,
                inertia_link: FloatArray, s: _Scratch
                ) -> tuple[list[Vec], list[Vec], list[Vec], list[list[list[Expr]] | None]]:
    """World origins ``o_0..o_n``, joint axes ``z_0..z_{n-1}``, COMs and world inertias
    (None for a point mass), L-E steps 1-2 with every entry named."""
    dh = model.dh_table
    base = model.base
    cols = [tuple(_number(base[r, c], 1e-15) for r in range(3)) for c in range(3)]
    o: Vec = tuple(_number(base[r, 3]) for r in range(3))
    origins, axes, coms, inertias = [o], [], [], []
    for i in range(model.n):
        x, y, z = cols
        axes.append(z)
        ct, st, d = _joint_trig(model, i, q[i], s)
        ca, sa, a = _number(dh.cos_alpha[i]), _number(dh.sin_alpha[i]), _number(dh.a[i])
        u = _add(_scale(-st, x), _scale(ct, y))
        if ca != 0 and sa != 0:
            u = s.vec(u, "u", i + 1)
        nx = _add(_scale(ct, x), _scale(st, y))
        ny = _add(_scale(ca, u), _scale(sa, z))
        nz = _add(_scale(-sa, u), _scale(ca, z))
        cols = [tuple(s.name(col[r], "R", i + 1, f"{r + 1}{c + 1}") for r in range(3))
                for c, col in enumerate((nx, ny, nz))]
        o = s.vec(_add(o, _scale(a, cols[0]), _scale(d, z)), "o", i + 1)
        origins.append(o)
        c_link = [_number(v) for v in com_link[i]]
        offset = s.vec(_add(*(_scale(c_link[k], cols[k]) for k in range(3))), "rc", i + 1)
        coms.append(s.vec(_add(o, offset), "p", i + 1))
        inertias.append(_world_inertia(inertia_link[i], cols, s, i))
    return origins, axes, coms, inertias


def _joint_trig(model: RobotModel, i: int, qi: Expr, s: _Scratch) -> tuple[Expr, Expr, Expr]:
    """(cos θ, sin θ, d) of row i; the joint enters as sign·q + offset."""
    dh = model.dh_table
    sign = _number(dh.sign[i])
    offset = float(dh.offset[i])
    exact_offset = _right_angle(offset)
    value = sign * qi + (exact_offset if exact_offset is not None else _number(offset))
    if dh.prismatic[i]:
        theta = float(dh.theta[i])
        exact = _right_angle(theta)
        if exact is not None:
            return sp.cos(exact), sp.sin(exact), value
        return _number(math.cos(theta)), _number(math.sin(theta)), value
    c = s.name(sp.cos(qi), "c", i + 1)
    sn = s.name(sp.sin(qi), "s", i + 1)
    rep = {sp.cos(qi): c, sp.sin(qi): sn}
    ct, st = sp.cos(value).xreplace(rep), sp.sin(value).xreplace(rep)
    if ct.has(qi):        # an offset that is not a right angle
        ct, st = s.name(sp.cos(value), "ct", i + 1), s.name(sp.sin(value), "st", i + 1)
    return ct, st, _number(dh.d[i])


def _world_inertia(I_link: FloatArray, cols: Sequence[Vec], s: _Scratch, i: int
                   ) -> list[list[Expr]] | None:
    """``R I Rᵀ`` (about the COM, world axes), symmetric entries sharing one symbol."""
    if not np.any(I_link):
        return None
    I = [[_number(I_link[a, b]) for b in range(3)] for a in range(3)]
    R = [[cols[c][r] for c in range(3)] for r in range(3)]
    out: list[list[Expr]] = [[sp.S.Zero] * 3 for _ in range(3)]
    for a in range(3):
        for b in range(a, 3):
            e = sp.Add(*(R[a][k] * I[k][m] * R[b][m] for k in range(3) for m in range(3)))
            out[a][b] = out[b][a] = s.name(e, "Iw", i + 1, _AXES[a] + _AXES[b])
    return out


def _jacobians(model: RobotModel, origins: Sequence[Vec], axes: Sequence[Vec],
               coms: Sequence[Vec], s: _Scratch) -> tuple[list[list[Vec]], list[list[Vec]]]:
    """``Jv[i][j]``, ``Jω[i][j]`` (j ≤ i): COM velocity and angular velocity of link i
    per unit q̇_j, world axes (zero vectors for j > i)."""
    n = model.n
    dh = model.dh_table
    Jv = [[_ZERO] * n for _ in range(n)]
    Jw = [[_ZERO] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            w = _scale(_number(dh.sign[j]), axes[j])
            if dh.prismatic[j]:
                Jv[i][j] = w
            else:
                lever = s.vec(_add(coms[i], _scale(-1, origins[j])), "e", i + 1, j + 1)
                Jv[i][j] = s.vec(_cross(w, lever), "Jv", i + 1, j + 1)
                Jw[i][j] = w
    return Jv, Jw


def _mass_entry(j: int, k: int, mass: Sequence[Expr], Jv: list[list[Vec]],
                Jw: list[list[Vec]], inertia: Sequence[list[list[Expr]] | None]) -> Expr:
    """``D_jk`` (L-E step 6); written the same way for (j, k) and (k, j)."""
    terms = []
    for i in range(max(j, k), len(mass)):
        terms.append(mass[i] * _dot(Jv[i][j], Jv[i][k]))
        I = inertia[i]
        if I is not None:
            a, b = Jw[i][j], Jw[i][k]
            terms.append(sp.Add(*(a[r] * I[r][c] * b[c] for r in range(3) for c in range(3))))
    return sp.Add(*terms)


def _velocity_products(model: RobotModel, qd: Sequence[Expr], mass: Sequence[Expr],
                       origins: Sequence[Vec], axes: Sequence[Vec], coms: Sequence[Vec],
                       inertia: Sequence[list[list[Expr]] | None], Jv: list[list[Vec]],
                       Jw: list[list[Vec]], s: _Scratch, report: Progress
                       ) -> tuple[Expr, ...]:
    """H (L-E steps 7-8): the Newton-Euler forward recursion at q̈ = 0, g = 0, as quadratic
    forms in q̇, projected on the link Jacobians."""
    n = model.n
    dh = model.dh_table
    omega: Lin = {}
    alpha: Quad = {}
    acc: Quad = {}           # acceleration of frame i's origin
    h: list[dict[tuple[int, int], Expr]] = [{} for _ in range(n)]
    for i in range(n):
        report(i / n, f"H: velocity products of link {i + 1}/{n}")
        w = _scale(_number(dh.sign[i]), axes[i])
        r = _add(origins[i + 1], _scale(-1, origins[i]))
        if dh.prismatic[i]:
            coriolis = _lin_cross(omega, {i: _scale(2, w)})
        else:
            alpha = s.quad(_quad_add(alpha, _lin_cross(omega, {i: w})), "al", i + 1)
            omega = {**omega, i: w}
            coriolis = {}
        acc = s.quad(_quad_add(acc, _about(alpha, omega, r, s, i, "r"), coriolis), "a", i + 1)
        lever = _add(coms[i], _scale(-1, origins[i + 1]))
        a_com = s.quad(_quad_add(acc, _about(alpha, omega, lever, s, i, "c")), "ac", i + 1)
        moment = _euler(alpha, omega, inertia[i], s, i)
        for j in range(i + 1):
            for key in a_com.keys() | moment.keys():
                term = mass[i] * _dot(Jv[i][j], a_com.get(key, _ZERO))
                term += _dot(Jw[i][j], moment.get(key, _ZERO))
                h[j][key] = h[j].get(key, sp.S.Zero) + term
    report(1.0, "H: coefficients")
    H = []
    for j in range(n):
        terms = [s.name(coef, "h", j + 1, f"{k + 1}{m + 1}") * qd[k] * qd[m]
                 for (k, m), coef in sorted(h[j].items()) if coef != 0]
        H.append(sp.Add(*terms))
    return tuple(H)


def _about(alpha: Quad, omega: Lin, lever: Vec, s: _Scratch, i: int, tag: str) -> Quad:
    """``α × r + ω × (ω × r)``: the velocity-product acceleration of a point at ``r`` from
    a point of the same link."""
    if _is_zero(lever):
        return {}
    spin = {j: s.vec(_cross(w, lever), "wr", i + 1, f"{tag}{j + 1}") for j, w in omega.items()}
    return _quad_add({key: _cross(v, lever) for key, v in alpha.items()},
                     _lin_cross(omega, spin))


def _euler(alpha: Quad, omega: Lin, I: list[list[Expr]] | None, s: _Scratch, i: int) -> Quad:
    """``I α + ω × (I ω)`` (about the COM, world axes), or nothing for a point mass."""
    if I is None:
        return {}
    rows: list[Vec] = [(I[r][0], I[r][1], I[r][2]) for r in range(3)]

    def apply(v: Vec) -> Vec:
        return (_dot(rows[0], v), _dot(rows[1], v), _dot(rows[2], v))

    spin = {j: s.vec(apply(w), "Iw", i + 1, f"w{j + 1}") for j, w in omega.items()}
    return s.quad(_quad_add({key: apply(v) for key, v in alpha.items()},
                            _lin_cross(omega, spin)), "N", i + 1)


def _prune(assignments: Sequence[tuple[Expr, Expr]], outputs: Sequence[Expr]
           ) -> list[tuple[Expr, Expr]]:
    """The assignments the outputs need, in their order."""
    needed: set[Expr] = set()
    for e in outputs:
        needed |= e.free_symbols
    kept = []
    for sym, expr in reversed(assignments):
        if sym in needed:
            needed |= expr.free_symbols
            kept.append((sym, expr))
    kept.reverse()
    return kept


# ------------------------------------------------------------------- cache
def cache_dir() -> Path:
    """``$ARMLAB_CACHE_DIR``, else ``$XDG_CACHE_HOME/armlab``, else ``~/.cache/armlab``."""
    explicit = os.environ.get("ARMLAB_CACHE_DIR")
    if explicit:
        return Path(explicit)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "armlab"


def cache_key(model: RobotModel, payload: float = 0.0) -> str:
    """A hash of everything the derivation reads: DH data, base, inertial data (payload
    included) and :data:`CODE_VERSION`."""
    dh = model.dh_table
    links = link_inertia(model, payload)
    digest = hashlib.sha256(f"armlab-symbolic {CODE_VERSION} {model.n} {payload!r}".encode())
    for arr in (dh.d, dh.theta, dh.a, dh.cos_alpha, dh.sin_alpha, dh.prismatic, dh.sign,
                dh.offset, model.base, links.mass, links.com, links.inertia):
        digest.update(np.ascontiguousarray(arr, dtype=float).tobytes())
    return digest.hexdigest()[:32]


def load_or_derive(model: RobotModel, *, payload: float = 0.0,
                   progress: Progress | None = None, directory: Path | None = None,
                   use_cache: bool = True) -> SymbolicDynamics:
    """:func:`derive`, through the cache: a repeat loads the stored derivation and its
    generated source (and any text :func:`render` wrote out)."""
    if not use_cache:
        return derive(model, payload=payload, progress=progress)
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", model.name)
    path = (directory or cache_dir()) / f"symbolic-{stem}-{cache_key(model, payload)}.json"
    try:
        found = _load(path, model)
    except (OSError, ValueError, KeyError, TypeError):
        found = None               # missing, stale or damaged: derive again
    if found is not None:
        if progress is not None:
            progress(1.0, f"loaded from cache {path}")
        return found
    result = replace(derive(model, payload=payload, progress=progress), cache_path=path)
    with contextlib.suppress(OSError):   # a read-only cache only costs the next run time
        _store(path, result)
    return result


def render(result: SymbolicDynamics, fmt: str) -> str:
    """``result`` as text, ``fmt`` one of :data:`FORMATS`; remembered in the cache entry
    the result came from, so that a repeat reads the text back."""
    if fmt not in FORMATS:
        raise InputError(f"format must be one of {', '.join(FORMATS)}; got {fmt!r}")
    renders: dict[str, str] = result._memo.setdefault("renders", {})
    if fmt not in renders:
        if fmt == "markdown":
            renders[fmt] = result.to_markdown()
        elif fmt == "latex":
            renders[fmt] = result.to_latex()
        else:
            renders[fmt] = result.to_python_source()
        if result.cache_path is not None:
            with contextlib.suppress(OSError):
                _store(result.cache_path, result)
    return renders[fmt]


# ------------------------------------------------------------------- writing it out
_LEGEND = [
    "`c{i}`, `s{i}`: cos q_i, sin q_i (`ct{i}`, `st{i}`: cos θ_i, sin θ_i when the offset "
    "is not a right angle)",
    "`R{i}_{rc}`, `o{i}_{x}`: rotation entry and origin of DH frame i (world axes)",
    "`p{i}_{x}`: COM of link i; `rc{i}`: COM offset from o_i; `Iw{i}_{xy}`: its inertia "
    "about the COM (world axes)",
    "`e{i}_{j}`: p_i − o_{j−1}; `Jv{i}_{j}`: velocity of link i's COM per unit q̇_j",
    "`al{i}_{km}`, `a{i}_{km}`, `ac{i}_{km}`: angular acceleration, origin and COM "
    "acceleration of link i per unit q̇_k·q̇_m at q̈ = 0 (`N`: the Euler moment; `u`, `wr`: "
    "helpers)",
    "`h{j}_{km}`: the coefficient of q̇_k·q̇_m in H_j (for k ≠ m, twice the document's "
    "h_jkm)",
]


def _entries(sd: SymbolicDynamics) -> list[tuple[str, str, Expr]]:
    """(plain label, LaTeX label, expression) of D's upper triangle, H and C."""
    sep = "" if sd.n < 10 else ","
    out = [(f"D[{j + 1},{k + 1}]", f"D_{{{j + 1}{sep}{k + 1}}}", sd.D[j][k])
           for j in range(sd.n) for k in range(j, sd.n)]
    out += [(f"H[{j + 1}]", f"H_{{{j + 1}}}", e) for j, e in enumerate(sd.H)]
    out += [(f"C[{j + 1}]", f"C_{{{j + 1}}}", e) for j, e in enumerate(sd.C)]
    return out


def _header(sd: SymbolicDynamics) -> list[str]:
    joints = ", ".join(f"q{i + 1} = {name} ({'m' if p else 'rad'})"
                       for i, (name, p) in enumerate(zip(sd.joint_names, sd.prismatic,
                                                         strict=True)))
    return [f"τ = D(q)·q̈ + H(q, q̇) + C(q) for {sd.title} ({sd.name}), payload "
            f"{sd.payload:g} kg at the tool, derived symbolically by armlab (Lagrange-Euler "
            f"in Jacobian form: D and C from the link Jacobians, H from the Newton-Euler "
            f"velocity products; code version {CODE_VERSION}). SI units. Joints: {joints}; "
            f"qd_i = q̇_i. g is the gravitational acceleration along −z of the base, kept "
            f"as a symbol (9.81 m/s² in numbers). D is symmetric: D[k,j] = D[j,k]."]


def _markdown(sd: SymbolicDynamics, substituted: bool) -> str:
    def text(e: Expr) -> str:
        return str(sp.sstr(e, full_prec=False))

    lines = [f"# Dynamics of {sd.title}", "", *_header(sd), "", "## Symbols", ""]
    lines += [f"- {item}" for item in _LEGEND]
    lines += ["", f"## Intermediate quantities ({len(sd.assignments)}, in evaluation order)",
              "", "```text"]
    lines += [f"{sym} = {text(e)}" for sym, e in sd.assignments]
    lines += ["```"]
    groups = {"D": "D (mass matrix)", "H": "H (centrifugal and Coriolis)",
              "C": "C (gravity)"}
    entries = _entries(sd)
    for key, heading in groups.items():
        lines += ["", f"## {heading}", "", "```text"]
        lines += [f"{label} = {text(e)}" for label, _, e in entries if label[0] == key]
        lines += ["```"]
    full = _written_out(sd) if substituted else []
    if full:
        lines += ["", "## Written out in full (the entries short enough; c_i, s_i = cos q_i, "
                  "sin q_i)", "", "```text"]
        lines += [f"{label} = {text(e)}" for label, _, e in full]
        lines += ["```"]
    return "\n".join(lines) + "\n"


def _latex(sd: SymbolicDynamics, substituted: bool) -> str:
    names = {**sd.tex_names, sd.g: "g"}

    def rows(items: Sequence[tuple[str, Expr]]) -> list[str]:
        out = []
        for start in range(0, len(items), 40):       # short blocks break across pages
            out.append(r"\begin{align*}")
            for lhs, e in items[start:start + 40]:
                out.append(_tex_row(lhs, e, names))
            out[-1] = out[-1].removesuffix(r" \\")
            out.append(r"\end{align*}")
        return out

    lines = [r"\documentclass[10pt]{article}", r"\usepackage[a4paper,margin=15mm]{geometry}",
             r"\usepackage{amsmath}", r"\allowdisplaybreaks", r"\begin{document}",
             rf"\section*{{Dynamics of {_tex_text(sd.title)}}}", _tex_text(_header(sd)[0]),
             r"\subsection*{Symbols}", r"\begin{itemize}"]
    lines += [rf"\item {_tex_text(item.replace('`', ''))}" for item in _LEGEND]
    lines += [r"\end{itemize}", r"\subsection*{Intermediate quantities}"]
    lines += rows([(names[sym], e) for sym, e in sd.assignments])
    entries = _entries(sd)
    for key, heading in (("D", "Mass matrix D"), ("H", "Centrifugal and Coriolis torques H"),
                         ("C", "Gravity torques C")):
        lines.append(rf"\subsection*{{{heading}}}")
        lines += rows([(tex, e) for label, tex, e in entries if label[0] == key])
    full = _written_out(sd) if substituted else []
    if full:
        lines.append(r"\subsection*{Written out in full (the entries short enough; "
                     r"$c_i, s_i = \cos q_i, \sin q_i$)}")
        lines += rows([(tex, e) for _, tex, e in full])
    lines.append(r"\end{document}")
    return "\n".join(lines) + "\n"


def _tex_row(lhs: str, e: Expr, names: dict[Expr, str], per_line: int = 4) -> str:
    """``lhs &= t1 + t2 ...``, long sums broken every ``per_line`` terms."""
    terms = e.as_ordered_terms() if e.is_Add else [e]
    parts = []
    for k, term in enumerate(terms):
        tex = str(sp.latex(term, full_prec=False, symbol_names=names))
        sep = "" if k == 0 else (" " if tex.startswith("-") else " + ")
        if k and k % per_line == 0:
            sep = r" \\ &\quad " + ("" if tex.startswith("-") else "+ ")
        parts.append(sep + tex)
    return f"{lhs} &= {''.join(parts)} \\\\"


_TEX_CHARS = {
    "\\": r"\textbackslash{}", "{": r"\{", "}": r"\}", "_": r"\_", "&": r"\&",
    "%": r"\%", "#": r"\#", "$": r"\$", "^": r"\^{}", "~": r"\~{}", "τ": r"$\tau$",
    "θ": r"$\theta$", "α": r"$\alpha$", "ω": r"$\omega$", "π": r"$\pi$",
    "·": r"$\cdot$", "×": r"$\times$", "−": "-", "²": r"$^2$", "°": r"$^\circ$",
    "≠": r"$\neq$", "≤": r"$\leq$", "≥": r"$\geq$", "\u0307": "", "\u0308": "",
}


def _tex_text(text: str) -> str:
    """Plain text for LaTeX: specials escaped, the usual Greek and signs as math."""
    for plain, tex in (("q̈", r"$\ddot q$"), ("q̇", r"$\dot q$")):
        text = text.replace(plain, "\0" + tex + "\0")
    parts = text.split("\0")
    return "".join(part if k % 2 else "".join(_TEX_CHARS.get(ch, ch) for ch in part)
                   for k, part in enumerate(parts))


def _written_out(sd: SymbolicDynamics, max_terms: int = 20) -> list[tuple[str, str, Expr]]:
    out = []
    for label, tex, e in _entries(sd):
        full = _substitute(sd, e, 2000)
        if full is not None and full != e and len(sp.Add.make_args(full)) <= max_terms:
            out.append((label, tex, full))
    return out


def _substitute(sd: SymbolicDynamics, expr: Expr, max_size: int) -> Expr | None:
    defs: dict[Expr, Expr] = sd._memo.setdefault("defs", dict(sd.assignments))
    sizes: dict[Expr, int] = sd._memo.setdefault("sizes", {})
    full: dict[Expr, Expr] = sd._memo.setdefault("full", {})
    if "trig" not in sd._memo:
        cosines = {e.args[0]: sym for sym, e in sd.assignments if e.func is sp.cos}
        sd._memo["trig"] = {sym: cosines[e.args[0]] for sym, e in sd.assignments
                            if e.func is sp.sin and e.args[0] in cosines}
    sines: dict[Expr, Expr] = sd._memo["trig"]

    def size(e: Expr) -> int:
        if e not in sizes:
            if e.is_Symbol and e in defs and e not in sines and e not in sines.values():
                sizes[e] = size(defs[e])
            else:
                sizes[e] = 1 + sum(size(a) for a in e.args)
        return sizes[e]

    def polynomial(e: Expr) -> Expr:
        """``e`` in the c_i, s_i, q̇ and g alone, exact, expanded, s_i² = 1 − c_i²."""
        reps = {}
        for sym in e.free_symbols & defs.keys():
            if sym in sines or sym in sines.values():
                continue
            if sym not in full:
                full[sym] = polynomial(defs[sym])
            reps[sym] = full[sym]
        e = e.xreplace(reps)
        e = sp.expand(e.xreplace({f: sp.Rational(float(f)) for f in e.atoms(sp.Float)}))
        return sp.expand(e.replace(
            lambda x: x.is_Pow and x.base in sines and x.exp.is_Integer and x.exp >= 2,
            lambda x: x.base ** (x.exp % 2) * (1 - sines[x.base] ** 2) ** (x.exp // 2)))

    if size(expr) > max_size:
        return None
    e = polynomial(expr)
    return e.xreplace({r: sp.Float(r) for r in e.atoms(sp.Rational) if not r.is_Integer})


# ------------------------------------------------------------------- generated code
def _python_source(sd: SymbolicDynamics) -> str:
    n = sd.n
    names = {sym: str(sym) for sym, _ in sd.assignments}
    names.update({x: f"q{i + 1}" for i, x in enumerate(sd.q)})
    names.update({x: f"qd{i + 1}" for i, x in enumerate(sd.qd)})
    names[sd.g] = "g"
    upper = [(j, k) for j in range(n) for k in range(j, n)]
    outputs = [sd.D[j][k] for j, k in upper] + list(sd.H) + list(sd.C)
    common, reduced = sp.cse(outputs, symbols=sp.numbered_symbols("t_", real=True),
                             order="none")
    names.update({sym: str(sym) for sym, _ in common})
    steps = [(names[sym], e) for sym, e in [*sd.assignments, *common]]
    results = []
    for (j, k), e in zip(upper, reduced, strict=False):
        results.append((f"D[@, {j}, {k}]" + ("" if j == k else f" = D[@, {k}, {j}]"), e))
    for j in range(n):
        results.append((f"H[@, {j}]", reduced[len(upper) + j]))
        results.append((f"C[@, {j}]", reduced[len(upper) + n + j]))

    def body(indent: str, index: str, lib: str) -> list[str]:
        lines = [f"{indent}q{i + 1} = q[{index}, {i}]" for i in range(n)]
        lines += [f"{indent}qd{i + 1} = qd[{index}, {i}]" for i in range(n)]
        lines += [f"{indent}{name} = {_py(e, names, lib)}" for name, e in steps]
        lines += [f"{indent}{target.replace('@', index)} = {_py(e, names, lib)}"
                  for target, e in results]
        return lines

    head = [
        f'"""Generated by armlab.dynamics.symbolic (code version {CODE_VERSION}) for '
        f"{sd.name!r}, payload {sd.payload!r} kg. Do not edit.",
        "",
        "tau = D(q) qdd + H(q, qd) + C(q); SI units, g along -z of the base.",
        "dynamics(): numpy, any leading shape. dynamics_kernel(): the same as a plain loop",
        "over states, for numba.njit (armlab's compile(jit=True) does so).",
        '"""',
        "",
        "import math",
        "",
        "import numpy as np",
        "",
        f"N_JOINTS = {n}",
        "",
        "",
        f"def dynamics(q, qd, g={G!r}):",
        '    """D (..., n, n), H (..., n), C (..., n) for q, qd of shape (n,) or (..., n)."""',
        "    q, qd = np.broadcast_arrays(np.asarray(q, dtype=np.float64),",
        "                                np.asarray(qd, dtype=np.float64))",
        f"    if q.ndim == 0 or q.shape[-1] != {n}:",
        f"        raise ValueError(f'q and qd must have shape (..., {n}); got {{q.shape}}')",
        "    lead = q.shape[:-1]",
        f"    D = np.empty(lead + ({n}, {n}))",
        f"    H = np.empty(lead + ({n},))",
        f"    C = np.empty(lead + ({n},))",
        *body("    ", "...", "np"),
        "    return D, H, C",
        "",
        "",
        "def dynamics_kernel(q, qd, g, D, H, C):",
        f'    """Fill D (N, {n}, {n}), H (N, {n}), C (N, {n}) for q, qd of shape (N, {n})."""',
        "    for k in range(q.shape[0]):",
        *body("        ", "k", "math"),
    ]
    return "\n".join(head) + "\n"


def _jit(sd: SymbolicDynamics) -> NumericDynamics:
    """The kernel compiled by numba, behind the numpy function's signature. The source is
    kept in the cache directory by its hash (so numba can cache the machine code beside
    it) and imported only when the file holds exactly the source generated here."""
    import importlib.util

    import numba as nb

    source = sd.to_python_source()
    digest = hashlib.sha256(source.encode()).hexdigest()[:24]
    path = cache_dir() / "kernels" / f"armlab_symbolic_{digest}.py"
    kernel: Callable[..., None]
    try:
        if not path.exists() or path.read_text(encoding="utf-8") != source:
            path.parent.mkdir(parents=True, exist_ok=True)
            partial = path.with_name(f"{path.name}.{os.getpid()}.tmp")
            partial.write_text(source, encoding="utf-8")
            os.replace(partial, path)
        spec = importlib.util.spec_from_file_location(path.stem, path)
        if spec is None or spec.loader is None:
            raise OSError(f"cannot import {path}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[path.stem] = module     # numba's cached code finds its globals by name
        spec.loader.exec_module(module)
        if Path(module.__file__ or "").read_text(encoding="utf-8") != source:
            raise OSError(f"{path} changed while it was imported")
        kernel = nb.njit(cache=True)(module.dynamics_kernel)
    except OSError:                 # no writable cache: compile in memory, uncached
        namespace: dict[str, Any] = {}
        exec(compile(source, f"<armlab symbolic {sd.name}>", "exec"), namespace)
        kernel = nb.njit(namespace["dynamics_kernel"])
    n = sd.n

    def dynamics(q: Any, qd: Any, g: float = G) -> tuple[FloatArray, FloatArray, FloatArray]:
        qa, qda = np.broadcast_arrays(np.asarray(q, dtype=np.float64),
                                      np.asarray(qd, dtype=np.float64))
        if qa.ndim == 0 or qa.shape[-1] != n:
            raise ValueError(f"q and qd must have shape (..., {n}); got {qa.shape}")
        lead = qa.shape[:-1]
        fq = np.ascontiguousarray(qa.reshape(-1, n))
        fqd = np.ascontiguousarray(qda.reshape(-1, n))
        D, H, C = np.empty((len(fq), n, n)), np.empty((len(fq), n)), np.empty((len(fq), n))
        kernel(fq, fqd, float(g), D, H, C)
        return D.reshape(*lead, n, n), H.reshape(*lead, n), C.reshape(*lead, n)

    return dynamics


def _py(e: Expr, names: dict[Expr, str], lib: str = "np") -> str:
    """Python text of an expression built from + · ^ cos sin and numbers, the functions
    from ``lib`` (``np`` or ``math``); floats exactly (repr)."""
    if e.is_Symbol:
        return names[e]
    if e.is_Integer:
        return str(int(e))
    if e.is_Float:
        return repr(float(e))
    if e.is_Rational:
        return f"({int(e.p)}/{int(e.q)})"
    if e is sp.pi:
        return f"{lib}.pi"
    if e.is_Add:
        out = []
        for k, term in enumerate(e.args):
            if term.as_coeff_Mul()[0] < 0:
                out.append((" - " if k else "-") + _py(-term, names, lib))
            else:
                out.append((" + " if k else "") + _py(term, names, lib))
        return "(" + "".join(out) + ")"
    if e.is_Mul:
        coef, rest = e.as_coeff_Mul()
        if coef == -1:
            return "-" + _py(rest, names, lib)
        return "*".join(_py(f, names, lib) for f in e.args)
    if e.is_Pow:
        base = _py(e.base, names, lib)
        if e.exp == 2 and e.base.is_Symbol:
            return f"{base}*{base}"
        return f"{base}**({_py(e.exp, names, lib)})"
    if e.func in (sp.cos, sp.sin):
        return f"{lib}.{e.func.__name__}({_py(e.args[0], names, lib)})"
    raise ValueError(f"cannot write {e!r} as Python")


# ------------------------------------------------------------------- the cache's codec
def _encode(e: Expr) -> Any:
    """An expression as a JSON tree: names, numbers, [op, args...]."""
    if e.is_Symbol:
        return e.name
    if e.is_Integer:
        return int(e)
    if e.is_Float:
        return float(e)
    if e.is_Rational:
        return ["/", int(e.p), int(e.q)]
    if e is sp.pi:
        return ["pi"]
    ops = {sp.Add: "+", sp.Mul: "*", sp.Pow: "^", sp.cos: "cos", sp.sin: "sin"}
    return [ops[e.func], *(_encode(a) for a in e.args)]


_DECODE = {"+": sp.Add, "*": sp.Mul, "^": sp.Pow, "cos": sp.cos, "sin": sp.sin}


def _decode(tree: Any, symbols: dict[str, Expr]) -> Expr:
    if isinstance(tree, str):
        return symbols[tree]
    if isinstance(tree, bool):
        raise TypeError("unexpected boolean in a cached expression")
    if isinstance(tree, int):
        return sp.Integer(tree)
    if isinstance(tree, float):
        return sp.Float(tree)
    op, *args = tree
    if op == "/":
        return sp.Rational(args[0], args[1])
    if op == "pi":
        return sp.pi
    return _DECODE[op](*(_decode(a, symbols) for a in args))


def _store(path: Path, sd: SymbolicDynamics) -> None:
    renders = dict(sd._memo.get("renders", {}))
    if "python" not in renders:
        renders["python"] = sd.to_python_source()
    data = {"code_version": CODE_VERSION, "name": sd.name, "title": sd.title,
            "joint_names": list(sd.joint_names), "prismatic": list(sd.prismatic),
            "payload": sd.payload, "seconds": sd.seconds,
            "assignments": [[str(sym), sd.tex_names[sym], _encode(e)]
                            for sym, e in sd.assignments],
            "D": [[_encode(e) for e in row] for row in sd.D],
            "H": [_encode(e) for e in sd.H], "C": [_encode(e) for e in sd.C],
            "renders": renders}
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    partial.write_text(json.dumps(data, separators=(",", ":")), encoding="utf-8")
    os.replace(partial, path)      # readers never see half a file


def _load(path: Path, model: RobotModel) -> SymbolicDynamics | None:
    data = json.loads(path.read_text(encoding="utf-8"))
    if data["code_version"] != CODE_VERSION or data["joint_names"] != list(model.joint_names):
        return None
    n = model.n
    q = tuple(sp.Symbol(f"q{i + 1}", real=True) for i in range(n))
    qd = tuple(sp.Symbol(f"qd{i + 1}", real=True) for i in range(n))
    g = sp.Symbol("g", positive=True)
    symbols: dict[str, Expr] = {str(x): x for x in (*q, *qd, g)}
    tex = {x: f"q_{{{i + 1}}}" for i, x in enumerate(q)}
    tex.update({x: rf"\dot{{q}}_{{{i + 1}}}" for i, x in enumerate(qd)})
    assignments = []
    for label, tex_name, tree in data["assignments"]:
        expr = _decode(tree, symbols)
        sym = symbols[label] = sp.Symbol(label, real=True)
        tex[sym] = tex_name
        assignments.append((sym, expr))
    D = tuple(tuple(_decode(t, symbols) for t in row) for row in data["D"])
    H = tuple(_decode(t, symbols) for t in data["H"])
    C = tuple(_decode(t, symbols) for t in data["C"])
    result = SymbolicDynamics(model.name, model.title, model.joint_names, model.prismatic,
                              float(data["payload"]), q, qd, g, tuple(assignments), D, H, C,
                              tex, seconds=float(data["seconds"]), from_cache=True,
                              cache_path=path)
    renders = {k: str(v) for k, v in data.get("renders", {}).items() if k in FORMATS}
    result._memo["renders"] = renders     # text only: compile() generates its own code
    return result
