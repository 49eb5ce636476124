"""Validated reading of TOML tables: every failure is a ModelError naming file and field."""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from armlab.errors import ModelError

_REQUIRED: Any = object()  # sentinel: the field must be present


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file; syntax errors become ModelError with the parser's location."""
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(path, "<file>", path.name, f"not valid TOML: {exc}") from exc
    except OSError as exc:
        raise ModelError(path, "<file>", str(path), f"cannot be read: {exc.strerror}") from exc


class Fields:
    """A view of one TOML table that knows where it is (file and dotted field path)."""

    def __init__(self, data: Mapping[str, Any], path: Path | None, where: str = ""):
        self.data = data
        self.path = path
        self.where = where

    def name(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def error(self, key: str, value: object, problem: str) -> ModelError:
        return ModelError(self.path, self.name(key), value, problem)

    def has(self, key: str) -> bool:
        return key in self.data

    def _get(self, key: str, default: object) -> object:
        if key in self.data:
            return self.data[key]
        if default is _REQUIRED:
            raise ModelError(self.path, self.name(key), None, "required field is missing")
        return default

    def table(self, key: str, required: bool = True) -> Fields:
        value = self._get(key, _REQUIRED if required else {})
        if not isinstance(value, Mapping):
            raise self.error(key, value, "expected a table")
        return Fields(value, self.path, self.name(key))

    def tables(self, key: str) -> list[Fields]:
        value = self._get(key, _REQUIRED)
        if not isinstance(value, list) or not value:
            raise self.error(key, value, "expected a non-empty array of tables")
        out = []
        for i, item in enumerate(value):
            if not isinstance(item, Mapping):
                raise ModelError(self.path, f"{self.name(key)}[{i}]", item, "expected a table")
            out.append(Fields(item, self.path, f"{self.name(key)}[{i}]"))
        return out

    def string(self, key: str, default: str | None = None,
               choices: Sequence[str] | None = None) -> str:
        value = self._get(key, _REQUIRED if default is None else default)
        if not isinstance(value, str):
            raise self.error(key, value, "expected a string")
        if choices is not None and value not in choices:
            raise self.error(key, value, f"expected one of {', '.join(map(repr, choices))}")
        return value

    def number(self, key: str, default: float | None = None, *, positive: bool = False,
               nonnegative: bool = False) -> float:
        value = self._get(key, _REQUIRED if default is None else default)
        return self.check_number(key, value, positive=positive, nonnegative=nonnegative)

    def check_number(self, key: str, value: object, *, positive: bool = False,
                     nonnegative: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, value, "expected a number")
        x = float(value)
        if not math.isfinite(x):
            raise self.error(key, value, "expected a finite number")
        if positive and x <= 0:
            raise self.error(key, value, "must be positive")
        if nonnegative and x < 0:
            raise self.error(key, value, "must not be negative")
        return x

    def integer(self, key: str, default: int | None = None, *, lo: int | None = None,
                hi: int | None = None) -> int:
        value = self._get(key, _REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, value, "expected an integer")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise self.error(key, value, f"expected an integer in {lo}..{hi}")
        return value

    def boolean(self, key: str, default: bool) -> bool:
        value = self._get(key, default)
        if not isinstance(value, bool):
            raise self.error(key, value, "expected true or false")
        return value

    def numbers(self, key: str, length: int | None = None,
                default: Sequence[float] | None = None) -> list[float]:
        value = self._get(key, _REQUIRED if default is None else list(default))
        if not isinstance(value, list):
            raise self.error(key, value, "expected an array of numbers")
        if length is not None and len(value) != length:
            raise self.error(key, value, f"expected {length} numbers, got {len(value)}")
        return [self.check_number(key, v) for v in value]

    def strings(self, key: str, default: Sequence[str] = ()) -> list[str]:
        value = self._get(key, list(default))
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.error(key, value, "expected an array of strings")
        return list(value)

    def reject_unknown(self, allowed: Sequence[str]) -> None:
        """Misspelt keys are errors, not silently ignored."""
        for key in self.data:
            if key not in allowed:
                raise self.error(key, self.data[key],
                                 f"unknown field; expected one of {', '.join(sorted(allowed))}")

