"""Typed results at the application edge, and their one JSON form.

Every command returns a frozen dataclass in user units (mm, degrees); the text output,
``--json`` and the GUI all read the same fields. :func:`to_json` turns such a result into
JSON-able data: a dataclass becomes an object whose keys are its field names (in their
order), tuples and lists become arrays, mappings stay objects. Two field options shape it
(``dataclasses.field(metadata=...)``): :data:`OMIT_NONE` leaves a field out while it is
None (a key that only some answers have), :data:`INLINE` merges a mapping field's items
into the enclosing object (a result keyed by arm name).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, TypeAlias

import numpy as np

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

__all__ = ["INLINE", "JSON", "OMIT_NONE", "Report", "finite", "to_json"]

#: JSON-able data, as :func:`json.dumps` takes it
JSON: TypeAlias = dict[str, "JSON"] | list["JSON"] | str | int | float | bool | None

#: what a command hands the CLI: a dataclass instance (see :func:`to_json`)
Report: TypeAlias = "DataclassInstance"

OMIT_NONE = {"json": "omit_none"}
INLINE = {"json": "inline"}


def finite(x: float | None) -> float | None:
    """JSON has no infinity or NaN: an unbounded value (nothing required) is null."""
    return None if x is None or not math.isfinite(x) else float(x)


def to_json(value: object) -> JSON:
    """``value`` (a result dataclass, or what its fields hold) as JSON-able data."""
    if value is None or isinstance(value, str | bool | int):
        return value
    if isinstance(value, float | np.floating):
        return float(value)
    if isinstance(value, np.integer | np.bool_):
        return value.item()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _object(value)
    if isinstance(value, Mapping):
        return {str(k): to_json(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return to_json(value.tolist())
    if isinstance(value, Sequence):
        return [to_json(v) for v in value]
    raise TypeError(f"no JSON form for {type(value).__name__}")


def _object(value: DataclassInstance) -> dict[str, JSON]:
    out: dict[str, JSON] = {}
    for f in dataclasses.fields(value):
        item = getattr(value, f.name)
        how = f.metadata.get("json")
        if how == "omit_none" and item is None:
            continue
        if how == "inline":
            out.update({str(k): to_json(v) for k, v in item.items()})
        else:
            out[f.name] = to_json(item)
    return out
