"""Trajectories as samples, and the CSV layout the trajectory layer writes.

A :class:`SampledTrajectory` is ``t (N,)`` s and ``q, qd, qdd (N, n)`` in SI. The CSV file
has a header ``t,q1..qn,qd1..qdn,qdd1..qddn`` (SI: rad, rad/s, rad/s²; m for prismatic
joints) after optional ``#`` comment lines; a ``_deg`` / ``_mm`` suffix on a column means
degrees (mm) and their rates. Columns may come in any order, names are case-insensitive;
a missing, extra or duplicate column, or a bad cell, is an error naming it. The dynamics
layer reads this (sizing); the trajectory layer writes it with
:func:`write_trajectory_csv`.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab import units
from armlab.errors import InputError
from armlab.model import RobotModel
from armlab.model.robot import frozen_array

__all__ = ["SampledTrajectory", "read_trajectory_csv", "sampled_trajectory",
           "trajectory_columns", "write_trajectory_csv"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SampledTrajectory:
    """A trajectory as samples: ``t (N,)`` s, increasing; ``q, qd, qdd (N, n)`` SI (rad,
    rad/s, rad/s²; m, m/s, m/s² for a prismatic joint). Build it with
    :func:`sampled_trajectory` or :func:`read_trajectory_csv`, which validate."""

    t: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    source: str = "arrays"


def sampled_trajectory(model: RobotModel, t: ArrayLike, q: ArrayLike, qd: ArrayLike,
                       qdd: ArrayLike, source: str = "arrays") -> SampledTrajectory:
    """Validate sampled arrays into a :class:`SampledTrajectory`."""
    tt = np.asarray(t, dtype=float)
    if tt.ndim != 1 or tt.size == 0:
        raise InputError(f"{source}: t must have shape (N,) with N ≥ 1; got {tt.shape}")
    arrays = []
    for name, values in (("q", q), ("qd", qd), ("qdd", qdd)):
        arr = np.asarray(values, dtype=float)
        if arr.shape != (tt.size, model.n):
            raise InputError(f"{source}: {name} must have shape (N, n) = ({tt.size}, "
                             f"{model.n}) to match t and {model.name}; got {arr.shape}")
        arrays.append(arr)
    for name, arr in zip(("t", "q", "qd", "qdd"), (tt, *arrays), strict=True):
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{source}: {name} contains NaN or infinite values")
    steps = np.diff(tt)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        raise InputError(f"{source}: t must increase; sample {k} has t = {tt[k]:g} s after "
                         f"{tt[k - 1]:g} s")
    q_, qd_, qdd_ = (frozen_array(a) for a in arrays)
    return SampledTrajectory(frozen_array(tt), q_, qd_, qdd_, source)


_COLUMN = re.compile(r"(t|qdd|qd|q)(\d*)(?:_(\w+))?")
_REVOLUTE_SUFFIX = {"": "rad", "rad": "rad", "deg": "deg"}
_PRISMATIC_SUFFIX = {"": "m", "m": "m", "mm": "mm"}


def trajectory_columns(model: RobotModel, degrees: bool = False) -> list[str]:
    """The CSV header :func:`write_trajectory_csv` writes and :func:`read_trajectory_csv`
    reads: ``t, q1..qn, qd1..qdn, qdd1..qddn``; with ``degrees`` the joint columns carry
    ``_deg`` (``_mm`` for a prismatic joint)."""
    def suffix(prismatic: bool) -> str:
        return ("_mm" if prismatic else "_deg") if degrees else ""
    return ["t"] + [f"{kind}{i + 1}{suffix(p)}" for kind in ("q", "qd", "qdd")
                    for i, p in enumerate(model.prismatic)]


def read_trajectory_csv(path: str | Path, model: RobotModel) -> SampledTrajectory:
    """A trajectory from a CSV file (the layout ``armlab traj`` writes).

    Layout: lines starting with ``#`` are comments; the first other line is the header;
    then one sample per line. Columns, in any order, each exactly once, nothing else:
    ``t`` (s, may be written ``t_s``), ``q1..qn``, ``qd1..qdn``, ``qdd1..qddn``. Joint
    columns are SI (rad, rad/s, rad/s²; m, m/s, m/s² for a prismatic joint) unless the
    name carries a unit suffix: ``_deg`` (a revolute joint: deg, deg/s, deg/s²) or
    ``_mm`` (a prismatic joint: mm, mm/s, mm/s²); ``_rad`` and ``_m`` state SI. Names are
    case-insensitive. Time is always in seconds, and ``t`` must increase.
    """
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(line for line in fh
                                          if line.strip() and not line.lstrip().startswith("#"))]
    except OSError as exc:
        raise InputError(f"trajectory file {p} cannot be read: {exc.strerror}") from exc
    if not rows:
        raise InputError(f"{p}: no header line (expected {', '.join(trajectory_columns(model))})")
    header = [h.strip().lower() for h in rows[0]]
    slots = [_column_slot(p, name, model) for name in header]
    _check_columns(p, header, slots, model)
    data = np.empty((len(rows) - 1, len(header)))
    for r, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise InputError(f"{p}: sample {r + 1} has {len(row)} values, the header "
                             f"{len(header)}")
        for c, cell in enumerate(row):
            try:
                data[r, c] = float(cell)
            except ValueError:
                raise InputError(f"{p}: sample {r + 1}, column {header[c]}: {cell!r} is "
                                 f"not a number") from None
    out = {"t": np.empty(len(data)), "q": np.empty((len(data), model.n)),
           "qd": np.empty((len(data), model.n)), "qdd": np.empty((len(data), model.n))}
    for c, (kind, joint, scale) in enumerate(slots):
        if kind == "t":
            out["t"][:] = data[:, c]
        else:
            out[kind][:, joint] = data[:, c] * scale
    return sampled_trajectory(model, out["t"], out["q"], out["qd"], out["qdd"], source=str(p))


def _column_slot(path: Path, name: str, model: RobotModel) -> tuple[str, int, float]:
    """(kind, joint index, factor to SI) of one header name."""
    m = _COLUMN.fullmatch(name)
    if m is None:
        raise InputError(f"{path}: unknown column {name!r}; expected "
                         f"{', '.join(trajectory_columns(model))}")
    kind, index, suffix = m.group(1), m.group(2), m.group(3) or ""
    if kind == "t":
        if index or suffix not in ("", "s"):
            raise InputError(f"{path}: unknown column {name!r}; time is 't' (seconds)")
        return "t", -1, 1.0
    if not index or not 1 <= int(index) <= model.n:
        raise InputError(f"{path}: column {name!r} names no joint of {model.name} "
                         f"(joints 1..{model.n})")
    j = int(index) - 1
    prismatic = model.prismatic[j]
    table = _PRISMATIC_SUFFIX if prismatic else _REVOLUTE_SUFFIX
    if suffix not in table:
        allowed = "_m or _mm" if prismatic else "_rad or _deg"
        raise InputError(f"{path}: column {name!r}: joint {j + 1} ({model.joints[j].name}) "
                         f"is {'prismatic' if prismatic else 'revolute'}; its unit suffix "
                         f"is {allowed}")
    unit = table[suffix]
    factors = units.LENGTH_UNITS if prismatic else units.ANGLE_UNITS
    return kind, j, units.to_si(1.0, unit, factors, "length" if prismatic else "angle")


def _check_columns(path: Path, header: list[str], slots: list[tuple[str, int, float]],
                   model: RobotModel) -> None:
    keys = [(kind, j) for kind, j, _ in slots]
    duplicated = sorted({header[i] for i, k in enumerate(keys) if keys.count(k) > 1})
    if duplicated:
        raise InputError(f"{path}: columns given twice: {', '.join(duplicated)}")
    wanted = [("t", -1)] + [(kind, j) for kind in ("q", "qd", "qdd") for j in range(model.n)]
    missing = [name for name, key in zip(trajectory_columns(model), wanted, strict=True)
               if key not in keys]
    if missing:
        raise InputError(f"{path}: missing columns: {', '.join(missing)}")


def write_trajectory_csv(path: str | Path, trajectory: SampledTrajectory, model: RobotModel,
                         *, degrees: bool = False) -> None:
    """Write ``trajectory`` in the layout :func:`read_trajectory_csv` reads (SI, or
    degrees and millimetres with ``degrees=True``)."""
    scale = np.array([units.to_si(1.0, "mm", units.LENGTH_UNITS, "length") if p
                      else units.to_si(1.0, "deg", units.ANGLE_UNITS, "angle")
                      for p in model.prismatic]) if degrees else np.ones(model.n)
    table = np.column_stack([trajectory.t, trajectory.q / scale, trajectory.qd / scale,
                             trajectory.qdd / scale])
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(trajectory_columns(model, degrees))
        writer.writerows([[repr(float(v)) for v in row] for row in table])


