"""The result of a derivation, :class:`SymbolicDynamics`, and :data:`CODE_VERSION`.

Its methods hand the formulas to the modules that write them out (:mod:`.text`, Markdown
and LaTeX; :mod:`.codegen`, Python and numba). Those modules take a SymbolicDynamics and
import this one, so the methods import them when called.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeAlias

from armlab.dynamics.symbolic._algebra import Expr, FloatArray

__all__ = ["CODE_VERSION", "NumericDynamics", "SymbolicDynamics"]

NumericDynamics: TypeAlias = Callable[..., tuple[FloatArray, FloatArray, FloatArray]]

#: bump when the derivation or the generated code changes (part of the cache key)
CODE_VERSION = 2


@dataclass(frozen=True, eq=False)
class SymbolicDynamics:
    """``τ = D q̈ + H + C`` as formulas in ``q``, ``qd``, ``g`` and the intermediate
    symbols of ``assignments`` (in evaluation order). ``D (n, n)`` symmetric, ``H (n,)``
    homogeneous quadratic in q̇, ``C (n,)`` linear in g. ``armature (n,)``: the constants on D's
    diagonal (the model's armature, or zeros when derived with ``armature=False``)."""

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
    armature: tuple[float, ...] = ()
    _memo: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def n(self) -> int:
        return len(self.q)

    def substituted(self, expr: Expr, max_size: int = 2000) -> Expr | None:
        """``expr`` written out in ``c_i = cos q_i``, ``s_i = sin q_i``, q̇ and g alone,
        expanded (exactly, with ``s_i² = 1 − c_i²``); None when the substituted tree would
        exceed ``max_size`` nodes (the PUMA's run to pages)."""
        from armlab.dynamics.symbolic.text import substitute
        return substitute(self, expr, max_size)

    def to_markdown(self, substituted: bool = True) -> str:
        """The derivation as Markdown: symbols, intermediate assignments, then D, H, C
        (and, with ``substituted``, the entries short enough to write out in full)."""
        from armlab.dynamics.symbolic.text import markdown
        return markdown(self, substituted)

    def to_latex(self, substituted: bool = True) -> str:
        """A standalone LaTeX document (amsmath) with the same content."""
        from armlab.dynamics.symbolic.text import latex
        return latex(self, substituted)

    def to_python_source(self) -> str:
        """A numpy module defining ``dynamics(q, qd, g=9.81) -> (D, H, C)``, batch-first."""
        from armlab.dynamics.symbolic.codegen import python_source
        if "python" not in self._memo:
            self._memo["python"] = python_source(self)
        source: str = self._memo["python"]
        return source

    def compile(self, jit: bool = False) -> NumericDynamics:
        """The generated code as a function ``f(q (..., n), qd (..., n), g=9.81)`` returning
        ``D (..., n, n)``, ``H (..., n)``, ``C (..., n)`` (SI). ``jit=True``: its loop
        kernel compiled by numba (seconds the first time; the machine code is cached
        under :func:`~armlab.dynamics.symbolic.cache_dir`), several times faster on a
        batch and ~1 µs a state."""
        from armlab.dynamics.symbolic.codegen import jit_function, numpy_function
        key = "jit" if jit else "function"
        if key not in self._memo:
            self._memo[key] = jit_function(self) if jit else numpy_function(self)
        function: NumericDynamics = self._memo[key]
        return function
