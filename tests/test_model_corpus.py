"""A seeded corpus of mutated model files: every mutation of a shipped file either loads
into a model the hardware can follow or is refused with a ModelError naming the file and
the field; never another exception, never a traceback, never a warning but ModelWarning.

Mutations (one to three per file): a number made huge, NaN, infinite, negative, zero,
tiny, a string or a boolean; a line deleted, duplicated or swapped with another; a key
misspelt; a value nested deeply; a string emptied, lengthened or given control
characters; the file truncated, re-encoded (Latin-1, UTF-16, UTF-32), or spliced with
binary junk or a flipped byte. The robot files load through ``armlab.load_robot`` (the
model and its closed-form IK check), the servo catalog through ``load_catalog``.

The hand-written nonsense that must be refused, not merely typed, is in
tests/test_model_files.py.
"""

from __future__ import annotations

import math
import random
import re
import warnings
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import pytest

import armlab
from armlab import ModelError, ModelWarning
from armlab.bus.sim import SimBus, VirtualClock
from armlab.model import RobotModel
from armlab.model.servos import load_catalog

DATA = Path(armlab.model.model_path("puma")).parent
FILES = ("scara.toml", "anthropomorphic.toml", "puma.toml", "servos.toml")
NUMBER = re.compile(r"(?<![\w.\"'-])-?\d+(?:\.\d+)?(?:[eE][+-]?\d+)?(?![\w.\"'])")
STRING = re.compile(r'"[^"\n]*"')

Mutation = Callable[[random.Random, str], str | bytes]


def _replace_one(rng: random.Random, text: str, pattern: re.Pattern[str],
                 make: Callable[[str], str]) -> str:
    found = list(pattern.finditer(text))
    if not found:
        return text
    m = rng.choice(found)
    return text[:m.start()] + make(m.group()) + text[m.end():]


def number(rng: random.Random, text: str) -> str:
    choices = ["1" + "0" * rng.randint(17, 5000), "-1" + "0" * rng.randint(17, 400),
               "0x" + "f" * rng.randint(20, 3000), "nan", "inf", "-inf", "1e308", "-1e308",
               "5e-324", "0", "-0.0", '"12"', "true", "[]", "{}", "1e400"]
    return _replace_one(rng, text, NUMBER,
                        lambda old: rng.choice([*choices, f"-{old}", f"{old}000",
                                                f"{old}e9"]))


def _lines(text: str) -> list[str]:
    return text.split("\n")


def delete_line(rng: random.Random, text: str) -> str:
    lines = _lines(text)
    del lines[rng.randrange(len(lines))]
    return "\n".join(lines)


def duplicate_line(rng: random.Random, text: str) -> str:
    lines = _lines(text)
    k = rng.randrange(len(lines))
    lines.insert(k, lines[k])
    return "\n".join(lines)


def swap_lines(rng: random.Random, text: str) -> str:
    lines = _lines(text)
    a, b = rng.randrange(len(lines)), rng.randrange(len(lines))
    lines[a], lines[b] = lines[b], lines[a]
    return "\n".join(lines)


def misspell_key(rng: random.Random, text: str) -> str:
    return _replace_one(rng, text, re.compile(r"^[a-z_]+(?= =)", re.M),
                        lambda key: rng.choice([key + "s", key[:-1], key.upper(), "",
                                                key + "." + key]))


def nest(rng: random.Random, text: str) -> str:
    depth = rng.choice([3, 15, 17, 100, 2000, 50000])
    opener, closer = rng.choice([("[", "]"), ("{ x = ", " }")])
    return _replace_one(rng, text, NUMBER, lambda old: opener * depth + old + closer * depth)


def dotted(rng: random.Random, text: str) -> str:
    parts = rng.choice([2, 16, 17, 500, 5000])
    return _replace_one(rng, text, re.compile(r"^[a-z_]+(?= =)", re.M),
                        lambda key: ".".join([key] * parts))


def string(rng: random.Random, text: str) -> str:
    return _replace_one(rng, text, STRING, lambda old: rng.choice(
        ['""', '"   "', '"' + "x" * rng.randint(65, 100_000) + '"', '"a\\nb"', '"\\u0000"',
         '"\\t"', old[:-1], old + old, "'" + old + "'"]))


def truncate(rng: random.Random, text: str) -> str:
    return text[:rng.randrange(len(text))]


def reencode(rng: random.Random, text: str) -> bytes:
    text = text.replace("=", "= ", 1).replace('title = "', 'title = "é ', 1)
    return text.encode(rng.choice(["latin-1", "utf-16", "utf-32", "utf-16-be"]),
                       errors="replace")


def junk(rng: random.Random, text: str) -> bytes:
    data = bytearray(text.encode("utf-8"))
    k = rng.randrange(len(data))
    blob = bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
    data[k:k + rng.choice([0, len(blob)])] = blob
    return bytes(data)


def flip_byte(rng: random.Random, text: str) -> bytes:
    data = bytearray(text.encode("utf-8"))
    data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
    return bytes(data)


TEXT_MUTATIONS: list[Mutation] = [number, number, number, delete_line, duplicate_line,
                                  swap_lines, misspell_key, nest, dotted, string, truncate]
BYTE_MUTATIONS: list[Mutation] = [reencode, junk, flip_byte]


def mutate(seed: int, tmp_path: Path) -> Path:
    """One mutated copy of a shipped file, the same for the same seed."""
    rng = random.Random(seed)
    name = FILES[seed % len(FILES)]
    text = (DATA / name).read_text(encoding="utf-8")
    data: str | bytes = text
    for _ in range(rng.choice([1, 1, 2, 3])):
        kind = rng.choice(TEXT_MUTATIONS + BYTE_MUTATIONS)
        if isinstance(data, bytes):     # a byte mutation ends the chain
            break
        data = kind(rng, data)
    path = tmp_path / f"m{seed}-{name}"
    if isinstance(data, str):
        path.write_text(data, encoding="utf-8")
    else:
        path.write_bytes(data)
    return path


def check_followable(model: RobotModel) -> None:
    """What a loaded model promises the hardware, worked out independently of the loader:
    raw positions of every servo joint's limits inside 0..position_max (half a unit of
    rounding), the board's axis inside 20..200 mm, finite numbers, a supply the voltage
    byte (0.1 V units) can carry; and the simulator starts on it."""
    assert 0.1 <= model.supply_voltage <= 25.5 and model.name.strip()
    for j in model.joints:
        assert math.isfinite(j.lower) and math.isfinite(j.upper) and j.lower < j.upper
        assert 0 <= j.link.mass <= 1000 and all(math.isfinite(c) for c in j.link.com)
        if j.servo is not None and not j.prismatic:
            s = j.servo
            per_rad = s.model.position_max / s.model.position_range
            zero = s.model.position_centre if s.zero is None else s.zero
            for q in (j.lower, j.upper):
                raw = zero + (-1 if s.reversed else 1) * q * per_rad
                assert -0.5 - 1e-6 <= raw <= s.model.position_max + 0.5 + 1e-6
        if j.servo is None and j.prismatic:
            assert j.lower >= 0.020 - 1e-12 and j.upper <= 0.200 + 1e-12
    if all(j.servo is not None or j.prismatic for j in model.joints):
        bus = SimBus(model, clock=VirtualClock())
        assert {dev.mem[42] for dev in bus.devices.values()} == {
            round(model.supply_voltage * 10)}


def outcome(path: Path) -> str:
    """``"loaded"`` or ``"refused"``; anything else fails the test, naming the file."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            if path.name.endswith("servos.toml"):
                load_catalog(path)
            else:
                check_followable(armlab.load_robot(path).model)
            result = "loaded"
        except ModelError as exc:
            text = str(exc)
            assert exc.path == path and path.name in text, text[:300]
            assert exc.field in text and "\n" not in text, text[:300]
            assert len(text) < 1000, f"{len(text)} characters: {text[:300]}"
            result = "refused"
    others = [w for w in caught if not issubclass(w.category, ModelWarning)]
    assert not others, f"{path.name}: {others[0].category.__name__}: {others[0].message}"
    return result


def run_corpus(seeds: range, tmp_path: Path) -> Counter[str]:
    counts: Counter[str] = Counter()
    for seed in seeds:
        path = mutate(seed, tmp_path)
        try:
            counts[outcome(path)] += 1
        except Exception as exc:
            raise AssertionError(f"seed {seed} ({path.name}): {type(exc).__name__}: "
                                 f"{str(exc)[:300]}") from exc
        path.unlink()
    return counts


def test_mutations_are_deterministic(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    for seed in range(40):
        assert mutate(seed, a).read_bytes() == mutate(seed, b).read_bytes()


def test_a_small_corpus_loads_or_is_refused(tmp_path: Path) -> None:
    counts = run_corpus(range(100_000, 100_060), tmp_path)
    assert counts["loaded"] > 0 and counts["refused"] > 0


@pytest.mark.slow
def test_the_full_corpus_loads_or_is_refused(tmp_path: Path) -> None:
    counts = run_corpus(range(1200), tmp_path)
    assert sum(counts.values()) == 1200
    assert counts["loaded"] > 0 and counts["refused"] > 0
