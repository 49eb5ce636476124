"""A motion's files: one CSV writer and reader, one JSON record writer and reader.

Both take any :class:`~armlab.model.motion.Motion` and give back a
:class:`~armlab.model.motion.SampledMotion`; written and read back, the arrays agree to
the last bit in SI (``repr`` of every float) and to rounding (≤ 1e-13 relative) in
degrees and millimetres.

CSV (:func:`write_motion_csv`, :func:`read_motion_csv`, what ``armlab size --trajectory``
reads): optional ``#`` comment lines, a header ``t,q1..qn,qd1..qdn,qdd1..qddn``, then one
sample per line. Joint columns are SI (rad, rad/s, rad/s²; m, m/s, m/s² for a prismatic
joint) unless the name carries a unit suffix: ``_deg`` (a revolute joint: deg, deg/s,
deg/s²) or ``_mm`` (a prismatic joint: mm, mm/s, mm/s²); ``_rad`` and ``_m`` state SI.
Columns may come in any order, names are case-insensitive, time is ``t`` (or ``t_s``),
seconds; a missing, extra or duplicate column, or a bad cell, is an error naming it. The
file holds no joint names: the reader takes them from the model.

JSON (:func:`motion_record`, :func:`motion_from_record` and the file functions
:func:`write_motion_json`, :func:`read_motion_json`): an object with ``robot``,
``joints`` (names), ``prismatic``, ``units`` (``t``: "s"; ``q``, ``qd``, ``qdd``: one
unit per joint, "rad" or "deg", "m" or "mm", with "/s" and "/s^2"), ``samples`` (N) and
the arrays ``t`` (N) and ``q``, ``qd``, ``qdd`` (N rows of n). Other keys are ignored, so
a trajectory's report (``armlab traj --json``) reads back as its motion.
"""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from armlab import units
from armlab.errors import InputError
from armlab.model.motion import Motion, SampledMotion, sampled_motion
from armlab.model.robot import RobotModel

__all__ = ["motion_columns", "motion_from_record", "motion_record", "read_motion_csv",
           "read_motion_json", "write_motion_csv", "write_motion_json"]

FloatArray = NDArray[np.float64]

_COLUMN = re.compile(r"(t|qdd|qd|q)(\d*)(?:_(\w+))?")
_REVOLUTE_SUFFIX = {"": "rad", "rad": "rad", "deg": "deg"}
_PRISMATIC_SUFFIX = {"": "m", "m": "m", "mm": "mm"}
_RATES = {"q": "", "qd": "/s", "qdd": "/s^2"}


def _unit(prismatic: bool, user: bool) -> str:
    if user:
        return units.USER_LENGTH if prismatic else units.USER_ANGLE
    return "m" if prismatic else "rad"


def _factor(unit: str, prismatic: bool) -> float:
    """SI per ``unit`` (a length unit for a prismatic joint, an angle unit otherwise)."""
    table, quantity = ((units.LENGTH_UNITS, "length") if prismatic
                       else (units.ANGLE_UNITS, "angle"))
    return units.to_si(1.0, unit, table, quantity)


# ------------------------------------------------------------------------------- CSV
def motion_columns(prismatic: Sequence[bool], degrees: bool = False) -> list[str]:
    """The CSV header :func:`write_motion_csv` writes: ``t, q1..qn, qd1..qdn,
    qdd1..qddn``; with ``degrees`` the joint columns carry ``_deg`` (``_mm`` for a
    prismatic joint)."""
    def suffix(p: bool) -> str:
        return ("_mm" if p else "_deg") if degrees else ""
    return ["t"] + [f"{kind}{i + 1}{suffix(p)}" for kind in ("q", "qd", "qdd")
                    for i, p in enumerate(prismatic)]


def write_motion_csv(path: str | Path, motion: Motion, *, degrees: bool = False) -> None:
    """Write ``motion`` in the layout :func:`read_motion_csv` reads (SI, or degrees and
    millimetres with ``degrees=True``)."""
    m = SampledMotion.of(motion)
    scale = (np.array([_factor(_unit(p, True), p) for p in m.prismatic]) if degrees
             else np.ones(m.n))
    table = np.column_stack([m.t, m.q / scale, m.qd / scale, m.qdd / scale])
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(motion_columns(m.prismatic, degrees))
        writer.writerows([[repr(float(v)) for v in row] for row in table])


def read_motion_csv(path: str | Path, model: RobotModel) -> SampledMotion:
    """A motion of ``model`` from a CSV file (module docstring for the layout)."""
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(line for line in fh
                                   if line.strip() and not line.lstrip().startswith("#")))
    except OSError as exc:
        raise InputError(f"motion file {p} cannot be read: {exc.strerror}") from exc
    expected = ", ".join(motion_columns(model.prismatic))
    if not rows:
        raise InputError(f"{p}: no header line (expected {expected})")
    header = [h.strip().lower() for h in rows[0]]
    slots = [_column_slot(p, name, model) for name in header]
    _check_columns(p, header, slots, model)
    data = _cells(p, header, rows[1:])
    out = {"t": np.empty(len(data)), "q": np.empty((len(data), model.n)),
           "qd": np.empty((len(data), model.n)), "qdd": np.empty((len(data), model.n))}
    for c, (kind, joint, scale) in enumerate(slots):
        if kind == "t":
            out["t"][:] = data[:, c]
        else:
            out[kind][:, joint] = data[:, c] * scale
    return sampled_motion(model, out["t"], out["q"], out["qd"], out["qdd"], source=str(p))


def _cells(path: Path, header: list[str], rows: list[list[str]]) -> FloatArray:
    data = np.empty((len(rows), len(header)))
    for r, row in enumerate(rows):
        if len(row) != len(header):
            raise InputError(f"{path}: sample {r + 1} has {len(row)} values, the header "
                             f"{len(header)}")
        for c, cell in enumerate(row):
            try:
                data[r, c] = float(cell)
            except ValueError:
                raise InputError(f"{path}: sample {r + 1}, column {header[c]}: {cell!r} "
                                 f"is not a number") from None
    return data


def _column_slot(path: Path, name: str, model: RobotModel) -> tuple[str, int, float]:
    """(kind, joint index, factor to SI) of one header name."""
    m = _COLUMN.fullmatch(name)
    if m is None:
        raise InputError(f"{path}: unknown column {name!r}; expected "
                         f"{', '.join(motion_columns(model.prismatic))}")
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
    return kind, j, _factor(table[suffix], prismatic)


def _check_columns(path: Path, header: list[str], slots: list[tuple[str, int, float]],
                   model: RobotModel) -> None:
    keys = [(kind, j) for kind, j, _ in slots]
    duplicated = sorted({header[i] for i, k in enumerate(keys) if keys.count(k) > 1})
    if duplicated:
        raise InputError(f"{path}: columns given twice: {', '.join(duplicated)}")
    wanted = [("t", -1)] + [(kind, j) for kind in ("q", "qd", "qdd") for j in range(model.n)]
    missing = [name for name, key in zip(motion_columns(model.prismatic), wanted, strict=True)
               if key not in keys]
    if missing:
        raise InputError(f"{path}: missing columns: {', '.join(missing)}")


# ------------------------------------------------------------------------------ JSON
def motion_record(motion: Motion, *, degrees: bool = False) -> dict[str, Any]:
    """``motion`` as a JSON-able record (module docstring): SI, or degrees and mm (and
    their rates) with ``degrees=True``."""
    m = SampledMotion.of(motion)
    base = [_unit(p, degrees) for p in m.prismatic]
    record: dict[str, Any] = {
        "robot": m.robot, "joints": list(m.joint_names), "prismatic": list(m.prismatic),
        "units": {"t": "s", **{kind: [u + rate for u in base] for kind, rate in _RATES.items()}},
        "samples": int(m.t.size), "t": m.t.tolist()}
    for kind in _RATES:
        values = getattr(m, kind)
        record[kind] = (units.joints_to_user(values, m.prismatic) if degrees
                        else values).tolist()
    return record


def motion_from_record(record: Mapping[str, Any], model: RobotModel | None = None, *,
                       source: str = "motion record") -> SampledMotion:
    """The motion a :func:`motion_record` describes, in SI, every unit read from its
    ``units``; with ``model``, it must fit that arm (:meth:`SampledMotion.of`)."""
    def field(name: str) -> Any:
        if name not in record:
            raise InputError(f"{source}: no field {name!r} (a motion record has robot, "
                             f"joints, units, t, q, qd, qdd)")
        return record[name]
    joints = field("joints")
    if not isinstance(joints, list):
        raise InputError(f"{source}: 'joints' must list the joints' names")
    names = [str(name) for name in joints]
    prismatic, factors = _joint_units(source, field("units"), len(names))
    given = record.get("prismatic")
    if given is not None and [bool(p) for p in given] != list(prismatic):
        raise InputError(f"{source}: 'prismatic' {list(given)} disagrees with the units "
                         f"of q {field('units')['q']}")
    arrays = [_numbers(source, "t", field("t"))]
    for kind in _RATES:
        values = _numbers(source, kind, field(kind))
        shaped = values.ndim == 2 and values.shape[1] == len(names)
        arrays.append(values * factors if shaped else values)    # else: build says why
    m = SampledMotion.build(str(field("robot")), names, prismatic, *arrays, source=source)
    return m if model is None else SampledMotion.of(m, model)


def _numbers(source: str, name: str, values: Any) -> FloatArray:
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{source}: field {name!r} must hold numbers only") from None


def _joint_units(source: str, given: Any, n: int) -> tuple[tuple[bool, ...], FloatArray]:
    """Each joint's kind and SI factor from the record's ``units``; the rates must be the
    positions' units per s and per s²."""
    q_units = given.get("q") if isinstance(given, Mapping) else None
    if not (isinstance(q_units, list) and len(q_units) == n):
        raise InputError(f"{source}: 'units' must give q one unit per joint ({n})")
    kinds = []
    for j, unit in enumerate(q_units):
        if unit not in units.ANGLE_UNITS and unit not in units.LENGTH_UNITS:
            raise InputError(f"{source}: unit {unit!r} of joint {j + 1} is neither an angle "
                             f"({', '.join(units.ANGLE_UNITS)}) nor a length "
                             f"({', '.join(units.LENGTH_UNITS)})")
        kinds.append(unit in units.LENGTH_UNITS)
    for kind, rate in _RATES.items():
        expected = [u + rate for u in q_units]
        if given.get(kind) != expected:
            raise InputError(f"{source}: units of {kind} must be {expected}; got "
                             f"{given.get(kind)!r}")
    if given.get("t", "s") != "s":
        raise InputError(f"{source}: t is in seconds; units of t are {given['t']!r}")
    factors = np.array([_factor(u, p) for u, p in zip(q_units, kinds, strict=True)])
    return tuple(kinds), factors


def write_motion_json(path: str | Path, motion: Motion, *, degrees: bool = False) -> None:
    """:func:`motion_record` of ``motion`` written to ``path`` as JSON."""
    text = json.dumps(motion_record(motion, degrees=degrees), indent=2)
    Path(path).write_text(text + "\n", encoding="utf-8")


def read_motion_json(path: str | Path, model: RobotModel | None = None) -> SampledMotion:
    """The motion in a JSON file :func:`write_motion_json` (or ``armlab traj --json``)
    wrote (:func:`motion_from_record`)."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"motion file {p} cannot be read: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}: not JSON: {exc.msg} (line {exc.lineno})") from None
    if not isinstance(data, dict):
        raise InputError(f"{p}: a motion file holds one JSON object")
    return motion_from_record(data, model, source=str(p))
