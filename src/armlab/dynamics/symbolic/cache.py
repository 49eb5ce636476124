"""The on-disk cache of derivations: :func:`load_or_derive`, :func:`render` and where
and under which key the entries live (:func:`cache_dir`, :func:`cache_key`).

An entry is a JSON file holding the derivation as expression trees (names, numbers,
``[op, args...]``) with the texts written from it. Nothing read from it is executed:
``compile()`` generates its code from the decoded expressions.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp

from armlab.dynamics.inertia import link_inertia
from armlab.dynamics.symbolic._algebra import Expr
from armlab.dynamics.symbolic.derivation import coordinate_tex, coordinates, derive
from armlab.dynamics.symbolic.progress import Progress
from armlab.dynamics.symbolic.result import CODE_VERSION, SymbolicDynamics
from armlab.errors import InputError
from armlab.model import RobotModel

__all__ = ["FORMATS", "cache_dir", "cache_key", "load_or_derive", "render"]

#: the text forms :func:`render` writes
FORMATS = ("markdown", "latex", "python")


def cache_dir() -> Path:
    """``$ARMLAB_CACHE_DIR``, else ``$XDG_CACHE_HOME/armlab``, else ``~/.cache/armlab``."""
    explicit = os.environ.get("ARMLAB_CACHE_DIR")
    if explicit:
        return Path(explicit)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "armlab"


def cache_key(model: RobotModel, payload: float = 0.0, armature: bool = True) -> str:
    """A hash of everything the derivation reads: DH data, base, inertial data (payload
    and armature included) and :data:`CODE_VERSION`."""
    dh = model.dh_table
    links = link_inertia(model, payload)
    arm = model.armature if armature else np.zeros(model.n)
    digest = hashlib.sha256(f"armlab-symbolic {CODE_VERSION} {model.n} {payload!r}".encode())
    for arr in (dh.d, dh.theta, dh.a, dh.cos_alpha, dh.sin_alpha, dh.prismatic, dh.sign,
                dh.offset, model.base, links.mass, links.com, links.inertia, arm):
        digest.update(np.ascontiguousarray(arr, dtype=float).tobytes())
    return digest.hexdigest()[:32]


def load_or_derive(model: RobotModel, *, payload: float = 0.0, armature: bool = True,
                   progress: Progress | None = None, directory: Path | None = None,
                   use_cache: bool = True) -> SymbolicDynamics:
    """:func:`derive`, through the cache: a repeat loads the stored derivation and its
    generated source (and any text :func:`render` wrote out)."""
    if not use_cache:
        return derive(model, payload=payload, armature=armature, progress=progress)
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", model.name)
    key = cache_key(model, payload, armature)
    path = (directory or cache_dir()) / f"symbolic-{stem}-{key}.json"
    try:
        found = _load(path, model)
    except (OSError, ValueError, KeyError, TypeError):
        found = None               # missing, stale or damaged: derive again
    if found is not None:
        if progress is not None:
            progress(1.0, f"loaded from cache {path}")
        return found
    result = replace(derive(model, payload=payload, armature=armature, progress=progress),
                     cache_path=path)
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
            "payload": sd.payload, "armature": list(sd.armature), "seconds": sd.seconds,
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
    q, qd, g = coordinates(model.n)
    symbols: dict[str, Expr] = {str(x): x for x in (*q, *qd, g)}
    tex = coordinate_tex(q, qd)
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
                              cache_path=path,
                              armature=tuple(float(a) for a in data["armature"]))
    renders = {k: str(v) for k, v in data.get("renders", {}).items() if k in FORMATS}
    result._memo["renders"] = renders     # text only: compile() generates its own code
    return result
