"""The derivation: :func:`derive` writes D(q), H(q, q̇) and C(q) of a model as formulas.

Lagrange-Euler in Jacobian form (steps 1-10; see the package docstring):
the kinematics (DH frames, COMs, world inertias) and the link Jacobians give D and C,
the Newton-Euler forward recursion at q̈ = 0 gives the velocity products H as quadratic
forms in q̇. Every nontrivial intermediate is named as it is made (the scratch record
of :mod:`._algebra`); the assignments the outputs do not need are pruned at the end.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np
import sympy as sp

from armlab.dynamics.inertia import link_inertia
from armlab.dynamics.symbolic._algebra import (
    ZERO,
    Expr,
    FloatArray,
    Lin,
    Quad,
    Scratch,
    Vec,
    add,
    cross,
    dot,
    is_zero,
    lin_cross,
    number,
    quad_add,
    right_angle,
    scale,
)
from armlab.dynamics.symbolic.progress import Progress
from armlab.dynamics.symbolic.result import SymbolicDynamics
from armlab.errors import InputError
from armlab.model import RobotModel

__all__ = ["coordinate_tex", "coordinates", "derive"]

_AXES = "xyz"


def coordinates(n: int) -> tuple[tuple[Expr, ...], tuple[Expr, ...], Expr]:
    """The symbols ``q1..qn``, ``qd1..qdn`` and ``g`` of an ``n``-joint model."""
    q = tuple(sp.Symbol(f"q{i + 1}", real=True) for i in range(n))
    qd = tuple(sp.Symbol(f"qd{i + 1}", real=True) for i in range(n))
    return q, qd, sp.Symbol("g", positive=True)


def coordinate_tex(q: Sequence[Expr], qd: Sequence[Expr]) -> dict[Expr, str]:
    """LaTeX names of the joint symbols: ``q_{i}`` and ``\\dot{q}_{i}``."""
    tex = {x: f"q_{{{i + 1}}}" for i, x in enumerate(q)}
    tex.update({x: rf"\dot{{q}}_{{{i + 1}}}" for i, x in enumerate(qd)})
    return tex


def derive(model: RobotModel, *, payload: float = 0.0, armature: bool = True,
           progress: Progress | None = None) -> SymbolicDynamics:
    """D, H and C of ``model`` (with ``payload`` kg at the tool) as formulas; see
    :mod:`armlab.dynamics.symbolic` for the method. D has each joint's armature
    (``model.armature``) on its diagonal, as every dynamics function, unless
    ``armature=False``. ``progress(fraction, message)`` is called as the work advances."""
    if model.n == 0:
        raise InputError(f"{model.name}: a model without joints has no dynamics")
    start = time.perf_counter()
    report: Progress = progress if progress is not None else (lambda f, m: None)
    n = model.n
    q, qd, g = coordinates(n)
    links = link_inertia(model, payload)
    s = Scratch()
    report(0.0, "kinematics")
    origins, axes, com, inertia = _kinematics(model, q, links.com, links.inertia, s)
    report(0.1, "Jacobians")
    Jv, Jw = _jacobians(model, origins, axes, com, s)
    mass = [number(m) for m in links.mass]
    report(0.2, "D (mass matrix)")
    arm = tuple(float(a) for a in (model.armature if armature else np.zeros(n)))
    D = tuple(tuple(_mass_entry(j, k, mass, Jv, Jw, inertia)
                    + (number(arm[j]) if j == k else sp.S.Zero) for k in range(n))
              for j in range(n))
    C = tuple(g * sp.Add(*(mass[i] * Jv[i][j][2] for i in range(j, n))) for j in range(n))
    H = _velocity_products(model, qd, mass, origins, axes, com, inertia, Jv, Jw, s,
                           lambda f, m: report(0.3 + 0.65 * f, m))
    report(0.95, "pruning unused intermediates")
    outputs = [e for row in D for e in row] + list(H) + list(C)
    assignments = _prune(s.assignments, outputs)
    tex = {sym: s.tex[sym] for sym, _ in assignments}
    tex.update(coordinate_tex(q, qd))
    result = SymbolicDynamics(model.name, model.title, model.joint_names, model.prismatic,
                              float(payload), q, qd, g, tuple(assignments), D, H, C, tex,
                              seconds=time.perf_counter() - start, armature=arm)
    report(1.0, f"{len(assignments)} intermediates in {result.seconds:.1f} s")
    return result


def _kinematics(model: RobotModel, q: Sequence[Expr], com_link: FloatArray,
                inertia_link: FloatArray, s: Scratch
                ) -> tuple[list[Vec], list[Vec], list[Vec], list[list[list[Expr]] | None]]:
    """World origins ``o_0..o_n``, joint axes ``z_0..z_{n-1}``, COMs and world inertias
    (None for a point mass), L-E steps 1-2 with every entry named."""
    dh = model.dh_table
    base = model.base
    cols = [tuple(number(base[r, c], 1e-15) for r in range(3)) for c in range(3)]
    o: Vec = tuple(number(base[r, 3]) for r in range(3))
    origins, axes, coms, inertias = [o], [], [], []
    for i in range(model.n):
        x, y, z = cols
        axes.append(z)
        ct, st, d = _joint_trig(model, i, q[i], s)
        ca, sa, a = number(dh.cos_alpha[i]), number(dh.sin_alpha[i]), number(dh.a[i])
        u = add(scale(-st, x), scale(ct, y))
        if ca != 0 and sa != 0:
            u = s.vec(u, "u", i + 1)
        nx = add(scale(ct, x), scale(st, y))
        ny = add(scale(ca, u), scale(sa, z))
        nz = add(scale(-sa, u), scale(ca, z))
        cols = [tuple(s.name(col[r], "R", i + 1, f"{r + 1}{c + 1}") for r in range(3))
                for c, col in enumerate((nx, ny, nz))]
        o = s.vec(add(o, scale(a, cols[0]), scale(d, z)), "o", i + 1)
        origins.append(o)
        c_link = [number(v) for v in com_link[i]]
        offset = s.vec(add(*(scale(c_link[k], cols[k]) for k in range(3))), "rc", i + 1)
        coms.append(s.vec(add(o, offset), "p", i + 1))
        inertias.append(_world_inertia(inertia_link[i], cols, s, i))
    return origins, axes, coms, inertias


def _joint_trig(model: RobotModel, i: int, qi: Expr, s: Scratch) -> tuple[Expr, Expr, Expr]:
    """(cos θ, sin θ, d) of row i; the joint enters as sign·q + offset."""
    dh = model.dh_table
    sign = number(dh.sign[i])
    offset = float(dh.offset[i])
    exact_offset = right_angle(offset)
    value = sign * qi + (exact_offset if exact_offset is not None else number(offset))
    if dh.prismatic[i]:
        theta = float(dh.theta[i])
        exact = right_angle(theta)
        if exact is not None:
            return sp.cos(exact), sp.sin(exact), value
        return number(math.cos(theta)), number(math.sin(theta)), value
    c = s.name(sp.cos(qi), "c", i + 1)
    sn = s.name(sp.sin(qi), "s", i + 1)
    rep = {sp.cos(qi): c, sp.sin(qi): sn}
    ct, st = sp.cos(value).xreplace(rep), sp.sin(value).xreplace(rep)
    if ct.has(qi):        # an offset that is not a right angle
        ct, st = s.name(sp.cos(value), "ct", i + 1), s.name(sp.sin(value), "st", i + 1)
    return ct, st, number(dh.d[i])


def _world_inertia(I_link: FloatArray, cols: Sequence[Vec], s: Scratch, i: int
                   ) -> list[list[Expr]] | None:
    """``R I Rᵀ`` (about the COM, world axes), symmetric entries sharing one symbol."""
    if not np.any(I_link):
        return None
    I = [[number(I_link[a, b]) for b in range(3)] for a in range(3)]
    R = [[cols[c][r] for c in range(3)] for r in range(3)]
    out: list[list[Expr]] = [[sp.S.Zero] * 3 for _ in range(3)]
    for a in range(3):
        for b in range(a, 3):
            e = sp.Add(*(R[a][k] * I[k][m] * R[b][m] for k in range(3) for m in range(3)))
            out[a][b] = out[b][a] = s.name(e, "Iw", i + 1, _AXES[a] + _AXES[b])
    return out


def _jacobians(model: RobotModel, origins: Sequence[Vec], axes: Sequence[Vec],
               coms: Sequence[Vec], s: Scratch) -> tuple[list[list[Vec]], list[list[Vec]]]:
    """``Jv[i][j]``, ``Jω[i][j]`` (j ≤ i): COM velocity and angular velocity of link i
    per unit q̇_j, world axes (zero vectors for j > i)."""
    n = model.n
    dh = model.dh_table
    Jv = [[ZERO] * n for _ in range(n)]
    Jw = [[ZERO] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            w = scale(number(dh.sign[j]), axes[j])
            if dh.prismatic[j]:
                Jv[i][j] = w
            else:
                lever = s.vec(add(coms[i], scale(-1, origins[j])), "e", i + 1, j + 1)
                Jv[i][j] = s.vec(cross(w, lever), "Jv", i + 1, j + 1)
                Jw[i][j] = w
    return Jv, Jw


def _mass_entry(j: int, k: int, mass: Sequence[Expr], Jv: list[list[Vec]],
                Jw: list[list[Vec]], inertia: Sequence[list[list[Expr]] | None]) -> Expr:
    """``D_jk`` (L-E step 6); written the same way for (j, k) and (k, j)."""
    terms = []
    for i in range(max(j, k), len(mass)):
        terms.append(mass[i] * dot(Jv[i][j], Jv[i][k]))
        I = inertia[i]
        if I is not None:
            a, b = Jw[i][j], Jw[i][k]
            terms.append(sp.Add(*(a[r] * I[r][c] * b[c] for r in range(3) for c in range(3))))
    return sp.Add(*terms)


def _velocity_products(model: RobotModel, qd: Sequence[Expr], mass: Sequence[Expr],
                       origins: Sequence[Vec], axes: Sequence[Vec], coms: Sequence[Vec],
                       inertia: Sequence[list[list[Expr]] | None], Jv: list[list[Vec]],
                       Jw: list[list[Vec]], s: Scratch, report: Progress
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
        w = scale(number(dh.sign[i]), axes[i])
        r = add(origins[i + 1], scale(-1, origins[i]))
        if dh.prismatic[i]:
            coriolis = lin_cross(omega, {i: scale(2, w)})
        else:
            alpha = s.quad(quad_add(alpha, lin_cross(omega, {i: w})), "al", i + 1)
            omega = {**omega, i: w}
            coriolis = {}
        acc = s.quad(quad_add(acc, _about(alpha, omega, r, s, i, "r"), coriolis), "a", i + 1)
        lever = add(coms[i], scale(-1, origins[i + 1]))
        a_com = s.quad(quad_add(acc, _about(alpha, omega, lever, s, i, "c")), "ac", i + 1)
        moment = _euler(alpha, omega, inertia[i], s, i)
        for j in range(i + 1):
            for key in a_com.keys() | moment.keys():
                term = mass[i] * dot(Jv[i][j], a_com.get(key, ZERO))
                term += dot(Jw[i][j], moment.get(key, ZERO))
                h[j][key] = h[j].get(key, sp.S.Zero) + term
    report(1.0, "H: coefficients")
    return _quadratic_sums(h, qd, s)


def _quadratic_sums(h: Sequence[dict[tuple[int, int], Expr]], qd: Sequence[Expr],
                    s: Scratch) -> tuple[Expr, ...]:
    """``H_j = Σ_{k≤m} h_j,km q̇_k q̇_m``, each nonzero coefficient a named symbol."""
    H = []
    for j, coefficients in enumerate(h):
        terms = [s.name(coef, "h", j + 1, f"{k + 1}{m + 1}") * qd[k] * qd[m]
                 for (k, m), coef in sorted(coefficients.items()) if coef != 0]
        H.append(sp.Add(*terms))
    return tuple(H)


def _about(alpha: Quad, omega: Lin, lever: Vec, s: Scratch, i: int, tag: str) -> Quad:
    """``α × r + ω × (ω × r)``: the velocity-product acceleration of a point at ``r`` from
    a point of the same link."""
    if is_zero(lever):
        return {}
    spin = {j: s.vec(cross(w, lever), "wr", i + 1, f"{tag}{j + 1}") for j, w in omega.items()}
    return quad_add({key: cross(v, lever) for key, v in alpha.items()},
                     lin_cross(omega, spin))


def _euler(alpha: Quad, omega: Lin, I: list[list[Expr]] | None, s: Scratch, i: int) -> Quad:
    """``I α + ω × (I ω)`` (about the COM, world axes), or nothing for a point mass."""
    if I is None:
        return {}
    rows: list[Vec] = [(I[r][0], I[r][1], I[r][2]) for r in range(3)]

    def apply(v: Vec) -> Vec:
        return (dot(rows[0], v), dot(rows[1], v), dot(rows[2], v))

    spin = {j: s.vec(apply(w), "Iw", i + 1, f"w{j + 1}") for j, w in omega.items()}
    return s.quad(quad_add({key: apply(v) for key, v in alpha.items()},
                            lin_cross(omega, spin)), "N", i + 1)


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

