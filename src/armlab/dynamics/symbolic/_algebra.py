"""The derivation's building blocks: model numbers as sympy constants, 3-vectors and
quadratic forms in q̇ as tuples and dicts of expressions, and the scratch record that
gives every intermediate expression one named symbol (our own common-subexpression
elimination, so that no expression grows)."""

from __future__ import annotations

import math
from typing import Any, TypeAlias

import numpy as np
import sympy as sp
from numpy.typing import NDArray

__all__ = ["ZERO", "Expr", "FloatArray", "Lin", "Quad", "Scratch", "Vec", "add", "cross",
           "dot", "is_zero", "lin_cross", "number", "quad_add", "right_angle", "scale"]

FloatArray = NDArray[np.float64]
Expr: TypeAlias = Any                     # a sympy expression (sympy ships no type hints)
Vec: TypeAlias = tuple[Expr, Expr, Expr]
Lin: TypeAlias = dict[int, Vec]           # Σ_j v_j q̇_j
Quad: TypeAlias = dict[tuple[int, int], Vec]   # Σ_{k≤m} v_km q̇_k q̇_m

ZERO: Vec = (sp.S.Zero, sp.S.Zero, sp.S.Zero)
_TEX_STEMS = {"Jv": r"J^{v}", "al": r"\alpha", "ac": r"a^{c}", "wr": r"w^{r}", "ct": r"c_{\theta}",
              "st": r"s_{\theta}", "Iw": r"\mathcal{I}"}


# ------------------------------------------------------------------- numbers and vectors
def number(x: float, snap: float = 0.0) -> Expr:
    """A model number as a sympy constant: integers (0, ±1 above all) exact, else Float."""
    v = float(x)
    r = round(v)
    return sp.Integer(r) if abs(v - r) <= snap else sp.Float(v)


def right_angle(v: float) -> Expr | None:
    """``k·π/2`` exactly when ``v`` is one (to 1e-12 rad), else None."""
    k = v / (math.pi / 2)
    return sp.Rational(round(k), 2) * sp.pi if abs(k - round(k)) < 1e-12 else None


def add(*vs: Vec) -> Vec:
    return (sp.Add(*(v[0] for v in vs)), sp.Add(*(v[1] for v in vs)), sp.Add(*(v[2] for v in vs)))


def scale(k: Expr, v: Vec) -> Vec:
    return (k * v[0], k * v[1], k * v[2])


def cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def dot(a: Vec, b: Vec) -> Expr:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def is_zero(v: Vec) -> bool:
    return all(c == 0 for c in v)


def lin_cross(a: Lin, b: Lin) -> Quad:
    """``(Σ a_j q̇_j) × (Σ b_m q̇_m)`` as a quadratic form."""
    out: Quad = {}
    for j, aj in a.items():
        for m, bm in b.items():
            key = (min(j, m), max(j, m))
            out[key] = add(out.get(key, ZERO), cross(aj, bm))
    return out


def quad_add(*qs: Quad) -> Quad:
    out: Quad = {}
    for q in qs:
        for key, v in q.items():
            out[key] = add(out.get(key, ZERO), v)
    return out


# ------------------------------------------------------------------- the scratch state
class Scratch:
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
            if not is_zero(named):
                out[(k, m)] = named
        return out
