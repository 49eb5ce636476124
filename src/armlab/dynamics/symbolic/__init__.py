"""Symbolic dynamics: D(q), H(q, q̇) and C(q) as formulas, for any model (sympy).

``derive(model)`` returns a :class:`SymbolicDynamics`: ``τ = D(q)·q̈ + H(q, q̇) + C(q)``
(the founding document) with symbols ``q1..qn``, ``qd1..qdn`` and the gravitational
acceleration ``g`` (along −z of the base), the model's numbers (SI) as constants. It
prints as Markdown or LaTeX and generates numeric, batch-capable Python
(``compile()``: ``f(q (..., n), qd (..., n), g=9.81) -> D (..., n, n), H (..., n),
C (..., n)``).

Method. The document's Lagrange-Euler (steps 1-10) written with the link
Jacobians, which needs no symbolic differentiation: with ``Jv_ij``, ``Jω_ij`` the
velocity of link i's COM and its angular velocity per unit q̇_j (world axes),

- ``D_jk = Σ_i m_i Jv_ij·Jv_ik + Jω_ijᵀ I_i Jω_ik`` (L-E step 6, ``I_i`` in world axes),
  plus joint j's armature on the diagonal (``model.armature``; ``armature=False`` leaves
  it out, as every dynamics function),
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

Modules: :mod:`.derivation` (:func:`derive`), :mod:`.result` (:class:`SymbolicDynamics`,
:data:`CODE_VERSION`), :mod:`.text` (Markdown, LaTeX, entries written out in full),
:mod:`.codegen` (Python source, numpy and numba functions), :mod:`.cache` (the on-disk
cache, :func:`render`), :mod:`.progress` (:class:`TextProgress`) and :mod:`._algebra`
(the vectors, quadratic forms and named intermediates the derivation is built from).
"""

from armlab.dynamics.symbolic.cache import FORMATS, cache_dir, cache_key, load_or_derive, render
from armlab.dynamics.symbolic.derivation import derive
from armlab.dynamics.symbolic.progress import Progress, TextProgress
from armlab.dynamics.symbolic.result import CODE_VERSION, NumericDynamics, SymbolicDynamics
from armlab.dynamics.symbolic.text import written_out as _written_out  # noqa: F401 (tests)

__all__ = ["CODE_VERSION", "FORMATS", "NumericDynamics", "Progress", "SymbolicDynamics",
           "TextProgress", "cache_dir", "cache_key", "derive", "load_or_derive", "render"]
