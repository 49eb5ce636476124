"""Validated reading of TOML tables: every failure is a ModelError naming file and field.

A file is read as a bounded, regular, UTF-8 text file (:func:`read_toml`): at most
:data:`MAX_FILE_BYTES`, never a device or a pipe (which could be read for ever), nesting
at most :data:`MAX_NESTING` levels deep (arrays, inline tables and dotted keys; the TOML
parser recurses, and a long dotted key costs it time quadratic in its length). Every
number is finite and within a bound its field names; names are non-empty, printable and
short.
"""

from __future__ import annotations

import math
import os
import re
import stat
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from armlab.errors import ModelError, short_repr

_REQUIRED: Any = object()  # sentinel: the field must be present

#: bytes: the largest model or catalog file read (the shipped ones are under 10 kB)
MAX_FILE_BYTES = 1 << 18
#: levels of arrays, inline tables and dotted-key parts, each counted on its own
MAX_NESTING = 16
#: characters of a name (robot, joint, pose, parameter, servo model)
MAX_NAME = 64
#: characters of a free text (title, limit source)
MAX_TEXT = 200

# What nesting_depth skips: strings of the four kinds and comments. Possessive repeats keep
# an unterminated string linear; its quote then stays in the text, scanned as structure.
_SKIP = re.compile(r'''
    "{3}(?:[^"\\]++|\\.|"(?!""))*+"{3,5} | \'{3}(?:[^\']++|\'(?!\'\'))*+\'{3,5}
  | "(?:[^"\\\n]++|\\.)*+" | \'[^\'\n]*+\' | \#[^\n]*+''', re.VERBOSE)
_FLOAT = re.compile(r"(?<![\w.])[+-]?\d[\d_]*\.\d[\d_]*(?:[eE][+-]?\d[\d_]*)?(?![\w.])")
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]{1,64}")
_BRACKETS = re.compile(r"[\[\]{}]")
_SEPARATORS = re.compile(r"[=,\n\[\]{}]")


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file; every failure (unreadable, too large, not UTF-8, nested too
    deeply, a syntax error with the parser's location) is a ModelError on ``<file>``."""
    return parse_toml(_decode(path, _read_bounded(path)), path)


def parse_toml(text: str, path: Path | None) -> dict[str, Any]:
    """Parse TOML text (read from ``path``, or None for text made in memory); nested too
    deeply or a syntax error is a ModelError on ``<file>``."""
    name = "<text>" if path is None else path.name
    if len(text) > MAX_FILE_BYTES:
        raise ModelError(path, "<file>", name, f"longer than {MAX_FILE_BYTES} characters; "
                         "a model file is a few kilobytes of text")
    depth = nesting_depth(text)
    if depth > MAX_NESTING:
        raise ModelError(path, "<file>", name,
                         f"nested {depth} levels deep; at most {MAX_NESTING} are read")
    try:
        return tomllib.loads(text)
    except ValueError as exc:   # TOMLDecodeError, or an integer too long to convert
        raise ModelError(path, "<file>", name, f"not valid TOML: {exc}") from exc
    except RecursionError as exc:   # a nesting the scan did not see: the parser unwound
        raise ModelError(path, "<file>", name, "nested too deeply to read") from exc


def _read_bounded(path: Path) -> bytes:
    """The file's bytes: a regular file of at most MAX_FILE_BYTES (one byte more is read
    to tell). Opened without blocking, so a FIFO is refused rather than waited on."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise ModelError(path, "<file>", str(path), f"cannot be read: {exc.strerror}") from exc
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = "a directory" if stat.S_ISDIR(mode) else "a device, pipe or socket"
            raise ModelError(path, "<file>", str(path),
                             f"cannot be read: not a regular file ({kind})")
        data = _read_at_most(fd, MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ModelError(path, "<file>", str(path), f"cannot be read: {exc.strerror}") from exc
    finally:
        os.close(fd)
    if len(data) > MAX_FILE_BYTES:
        raise ModelError(path, "<file>", path.name, f"larger than {MAX_FILE_BYTES} bytes; "
                         "a model file is a few kilobytes of text")
    return data


def _read_at_most(fd: int, size: int) -> bytes:
    chunks: list[bytes] = []
    while size > 0:
        chunk = os.read(fd, size)
        if not chunk:
            break
        chunks.append(chunk)
        size -= len(chunk)
    return b"".join(chunks)


def _decode(path: Path, data: bytes) -> str:
    """UTF-8 text (a leading byte-order mark allowed); anything else is refused."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ModelError(path, "<file>", path.name,
                         f"not UTF-8 text: byte 0x{data[exc.start]:02x} at offset "
                         f"{exc.start} (save the file as UTF-8)") from exc


def nesting_depth(text: str) -> int:
    """How deeply ``text`` nests: the deepest bracket and brace level, or the most parts
    of one dotted key (dots outside strings, comments and floats), whichever is larger."""
    bare = _FLOAT.sub("0", _SKIP.sub(" ", text))
    deepest = level = 0
    for bracket in _BRACKETS.findall(bare):
        level = level + 1 if bracket in "[{" else max(level - 1, 0)
        deepest = max(deepest, level)
    parts = max(run.count(".") + 1 for run in _SEPARATORS.split(bare))
    return max(deepest, parts)


class Fields:
    """A view of one TOML table that knows where it is (file and dotted field path)."""

    def __init__(self, data: Mapping[str, Any], path: Path | None, where: str = ""):
        self.data = data
        self.path = path
        self.where = where

    def name(self, key: str) -> str:
        """The dotted field path of ``key``; a key that is not a plain word is quoted and
        cut short (keys come from the file)."""
        if not _BARE_KEY.fullmatch(key):
            key = short_repr(key)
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

    def tables(self, key: str, most: int | None = None) -> list[Fields]:
        value = self._get(key, _REQUIRED)
        if not isinstance(value, list) or not value:
            raise self.error(key, value, "expected a non-empty array of tables")
        if most is not None and len(value) > most:
            raise self.error(key, f"{len(value)} tables", f"at most {most} are read")
        out = []
        for i, item in enumerate(value):
            if not isinstance(item, Mapping):
                raise ModelError(self.path, f"{self.name(key)}[{i}]", item, "expected a table")
            out.append(Fields(item, self.path, f"{self.name(key)}[{i}]"))
        return out

    def string(self, key: str, default: str | None = None,
               choices: Sequence[str] | None = None, max_length: int = MAX_TEXT) -> str:
        value = self._get(key, _REQUIRED if default is None else default)
        if not isinstance(value, str):
            raise self.error(key, value, "expected a string")
        if choices is not None and value not in choices:
            raise self.error(key, value, f"expected one of {', '.join(map(repr, choices))}")
        if len(value) > max_length:
            raise self.error(key, value, f"longer than {max_length} characters")
        return value

    def label(self, key: str, default: str | None = None) -> str:
        """A name: non-empty, printable (no control characters), at most MAX_NAME long."""
        value = self.string(key, default, max_length=MAX_NAME)
        self.check_label(key, value)
        return value

    def check_label(self, key: str, value: str) -> None:
        if not value.strip():
            raise self.error(key, value, "must not be empty")
        if not value.isprintable():
            raise self.error(key, value, "must not contain control characters")

    def number(self, key: str, default: float | None = None, *, positive: bool = False,
               nonnegative: bool = False, at_most: float | None = None) -> float:
        value = self._get(key, _REQUIRED if default is None else default)
        return self.check_number(key, value, positive=positive, nonnegative=nonnegative,
                                 at_most=at_most)

    def check_number(self, key: str, value: object, *, positive: bool = False,
                     nonnegative: bool = False, at_most: float | None = None) -> float:
        """``value`` as a finite float: a number (not a boolean), no larger in magnitude
        than ``at_most`` (the file's units) when given, and positive or non-negative when
        asked."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, value, "expected a number")
        try:
            x = float(value)
        except OverflowError:      # an integer beyond the largest float
            x = math.inf
        if not math.isfinite(x):
            raise self.error(key, value, "expected a finite number")
        if at_most is not None and abs(x) > at_most:
            raise self.error(key, value, f"expected a magnitude of at most {at_most:g}")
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
            span = (f"in {lo}..{hi}" if lo is not None and hi is not None
                    else f"of at least {lo}" if lo is not None else f"of at most {hi}")
            raise self.error(key, value, f"expected an integer {span}")
        return value

    def boolean(self, key: str, default: bool) -> bool:
        value = self._get(key, default)
        if not isinstance(value, bool):
            raise self.error(key, value, "expected true or false")
        return value

    def numbers(self, key: str, length: int | None = None,
                default: Sequence[float] | None = None, *,
                at_most: float | None = None) -> list[float]:
        value = self._get(key, _REQUIRED if default is None else list(default))
        if not isinstance(value, list):
            raise self.error(key, value, "expected an array of numbers")
        if length is not None and len(value) != length:
            raise self.error(key, value, f"expected {length} numbers, got {len(value)}")
        return [self.check_number(key, v, at_most=at_most) for v in value]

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

