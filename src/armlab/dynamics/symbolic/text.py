"""The derivation written out as text: a Markdown document, a standalone LaTeX document,
and the entries short enough to write out in full in ``c_i, s_i = cos q_i, sin q_i``
(:func:`substitute`, :func:`written_out`)."""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from armlab.dynamics.symbolic._algebra import Expr
from armlab.dynamics.symbolic.result import CODE_VERSION, SymbolicDynamics

__all__ = ["latex", "markdown", "substitute", "written_out"]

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
            f"as a symbol (9.81 m/s² in numbers). D is symmetric: D[k,j] = D[j,k]. D's "
            f"diagonal includes each joint's armature (the drive's inertia reflected onto "
            f"the joint): {', '.join(f'{a:.4g}' for a in sd.armature)}."]


def markdown(sd: SymbolicDynamics, substituted: bool) -> str:
    """``sd`` as Markdown (:meth:`SymbolicDynamics.to_markdown`)."""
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
    full = written_out(sd) if substituted else []
    if full:
        lines += ["", "## Written out in full (the entries short enough; c_i, s_i = cos q_i, "
                  "sin q_i)", "", "```text"]
        lines += [f"{label} = {text(e)}" for label, _, e in full]
        lines += ["```"]
    return "\n".join(lines) + "\n"


def latex(sd: SymbolicDynamics, substituted: bool) -> str:
    """``sd`` as a LaTeX document (:meth:`SymbolicDynamics.to_latex`)."""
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
    full = written_out(sd) if substituted else []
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


def written_out(sd: SymbolicDynamics, max_terms: int = 20) -> list[tuple[str, str, Expr]]:
    """(plain label, LaTeX label, expression in full) of the entries that substitute to
    at most ``max_terms`` terms."""
    out = []
    for label, tex, e in _entries(sd):
        full = substitute(sd, e, 2000)
        if full is not None and full != e and len(sp.Add.make_args(full)) <= max_terms:
            out.append((label, tex, full))
    return out


def substitute(sd: SymbolicDynamics, expr: Expr, max_size: int) -> Expr | None:
    """``expr`` in the c_i, s_i, q̇ and g alone (:meth:`SymbolicDynamics.substituted`);
    the definitions, tree sizes and expansions are memoised on ``sd``."""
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


