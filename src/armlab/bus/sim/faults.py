"""Fault injection in front of a simulated bus: lost, corrupted, late and echoed bytes.

:class:`FaultyBus` splits the host's bytes into instruction packets (its own
:class:`~armlab.bus.protocol.Decoder`, with the same 100 ms stall rule as the bus) and
hands each to the bus it wraps, drawing for each, from one seeded generator:

- ``drop``: the instruction is lost (the devices never see it), and, independently, each
  reply is lost, each with probability ``drop``;
- ``corrupt``: one random byte of the instruction is changed (the devices then usually
  see a bad checksum and stay silent; a changed ID or length does what it would on a
  wire), and, independently, one random byte of each reply, each with probability
  ``corrupt``;
- ``delay``: a reply comes ``delay_time`` s later, with probability ``delay``;
- ``echo``: the host's bytes come back first, as a :class:`~.bus.Reply` at the call's
  time (a half-duplex adapter that hears itself).

``Faults.parse("drop=0.05,corrupt=0.01,delay=0.02,echo")`` reads the command-line form.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Protocol

import numpy as np

from armlab.bus.clock import Clock
from armlab.bus.protocol import Decoder
from armlab.bus.sim.bus import STALL_TIMEOUT, Reply
from armlab.errors import InputError

__all__ = ["FaultStats", "Faults", "FaultyBus"]

_PROBABILITIES = ("drop", "corrupt", "delay")
_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


@dataclass(frozen=True)
class Faults:
    """Probabilities (0..1) per packet, the extra delay (s), echo on/off, the seed."""

    drop: float = 0.0
    corrupt: float = 0.0
    delay: float = 0.0
    delay_time: float = 0.005
    echo: bool = False
    seed: int | None = None

    def __post_init__(self) -> None:
        for name in _PROBABILITIES:
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise InputError(f"fault probability {name} = {p!r} is outside 0..1")
        if not self.delay_time >= 0.0:
            raise InputError(f"fault delay_time = {self.delay_time!r} s must not be negative")

    @property
    def active(self) -> bool:
        return bool(self.drop or self.corrupt or self.delay or self.echo)

    @classmethod
    def parse(cls, text: str, *, seed: int | None = None) -> Faults:
        """``"drop=0.05,corrupt=0.01,delay=0.02,delay_time=0.01,echo,seed=3"``; ``seed=``
        given here wins over one in the text. Errors name the item at fault."""
        values: dict[str, object] = {}
        known = [f.name for f in fields(cls)]
        for item in (part.strip() for part in text.split(",")):
            if not item:
                continue
            key, eq, raw = (s.strip() for s in item.partition("="))
            if key not in known:
                raise InputError(f"fault item {item!r}: unknown fault {key!r}; expected "
                                 f"{', '.join(known)}")
            values[key] = _value(item, key, raw if eq else None)
        if seed is not None:
            values["seed"] = seed
        return cls(**values)  # type: ignore[arg-type]

    def with_seed(self, seed: int | None) -> Faults:
        """The same faults drawn from another seed."""
        return replace(self, seed=seed)

    def describe(self) -> str:
        """The text :meth:`parse` reads back."""
        parts = [f"{n}={getattr(self, n):g}" for n in _PROBABILITIES if getattr(self, n)]
        if self.delay:
            parts.append(f"delay_time={self.delay_time:g}")
        if self.echo:
            parts.append("echo")
        return ",".join(parts) or "none"


def _value(item: str, key: str, raw: str | None) -> object:
    if key == "echo":
        if raw is None or raw.lower() in _TRUE:
            return True
        if raw.lower() in _FALSE:
            return False
        raise InputError(f"fault item {item!r}: echo takes no value or one of true/false")
    if raw is None:
        raise InputError(f"fault item {item!r}: {key} needs a value ({key}=...)")
    try:
        return int(raw) if key == "seed" else float(raw)
    except ValueError:
        kind = "an integer" if key == "seed" else "a number"
        raise InputError(f"fault item {item!r}: {raw!r} is not {kind}") from None


@dataclass
class FaultStats:
    """What a :class:`FaultyBus` did so far."""

    instructions: int = 0
    dropped_instructions: int = 0
    corrupted_instructions: int = 0
    replies: int = 0
    dropped_replies: int = 0
    corrupted_replies: int = 0
    delayed_replies: int = 0


class Wire(Protocol):
    """What a :class:`FaultyBus` wraps: a :class:`~.bus.SimBus` or anything alike."""

    @property
    def clock(self) -> Clock: ...

    def transact(self, data: bytes) -> Sequence[Reply]: ...


class FaultyBus:
    """``bus`` behind a faulty wire; the same :meth:`transact` as :class:`~.bus.SimBus`."""

    def __init__(self, bus: Wire, faults: Faults):
        self.bus = bus
        self.faults = faults
        self.clock: Clock = bus.clock
        self.stats = FaultStats()
        self._rng = np.random.default_rng(faults.seed)
        self._decoder = Decoder()
        self._last_rx = float("-inf")

    def keep_up(self) -> None:
        """The wrapped bus's :meth:`~.bus.SimBus.keep_up`, if it has one."""
        keep_up = getattr(self.bus, "keep_up", None)
        if keep_up is not None:
            keep_up()

    def transact(self, data: bytes) -> list[Reply]:
        """Bytes from the host → the replies that survive the faults, in order."""
        now = self.clock.now()
        out = [Reply(now, bytes(data))] if self.faults.echo else []
        if self._decoder.pending and now - self._last_rx > STALL_TIMEOUT:
            self._decoder.reset()
        self._last_rx = now
        skipped = self._decoder.skipped
        packets = self._decoder.feed(data)
        if self._decoder.skipped > skipped:
            # bytes that are no packet still reach the devices, as on a wire (zeros stand
            # in for them: to a device's decoder they are garbage alike, and they complete
            # a bogus long packet that a corrupted LEN left it waiting for)
            self.bus.transact(bytes(self._decoder.skipped - skipped))
        for packet in packets:
            sent = self._instruction(packet.raw())
            if sent is not None:
                out += [r for r in map(self._reply, self.bus.transact(sent)) if r is not None]
        return out

    def _instruction(self, raw: bytes) -> bytes | None:
        f, rng, stats = self.faults, self._rng, self.stats
        stats.instructions += 1
        if f.drop and rng.random() < f.drop:
            stats.dropped_instructions += 1
            return None
        if f.corrupt and rng.random() < f.corrupt:
            stats.corrupted_instructions += 1
            return self._corrupted(raw)
        return raw

    def _reply(self, reply: Reply) -> Reply | None:
        f, rng, stats = self.faults, self._rng, self.stats
        stats.replies += 1
        if f.drop and rng.random() < f.drop:
            stats.dropped_replies += 1
            return None
        if f.corrupt and rng.random() < f.corrupt:
            stats.corrupted_replies += 1
            reply = Reply(reply.at, self._corrupted(reply.data))
        if f.delay and rng.random() < f.delay:
            stats.delayed_replies += 1
            reply = Reply(reply.at + f.delay_time, reply.data)
        return reply

    def _corrupted(self, raw: bytes) -> bytes:
        """``raw`` with one random byte changed (XOR with a random non-zero byte)."""
        out = bytearray(raw)
        i = int(self._rng.integers(len(out)))
        out[i] ^= int(self._rng.integers(1, 256))
        return bytes(out)
