"""Fault injection (drop, corrupt, delay, echo) with a seed, its command-line form, and the
clocks the simulator runs on."""

from __future__ import annotations

import time

import pytest

from armlab.bus.protocol import Decoder, encode_ping, encode_read
from armlab.bus.sim import Faults, FaultyBus, RealClock, Reply, SimBus, VirtualClock
from armlab.errors import InputError
from armlab.model import load_model

PUMA = load_model("puma")


def faulty(**kw: object) -> tuple[FaultyBus, VirtualClock]:
    clock = VirtualClock()
    return FaultyBus(SimBus(PUMA, clock=clock), Faults(seed=7, **kw)), clock  # type: ignore


def good(reply: Reply) -> bool:
    """The reply decodes as the status packet of servo 1 with no error."""
    packets = Decoder().feed(reply.data)
    return len(packets) == 1 and packets[0].id == 1 and packets[0].code == 0


def pings(bus: FaultyBus, clock: VirtualClock, n: int) -> list[list[Reply]]:
    out = []
    for _ in range(n):
        out.append(bus.transact(encode_ping(1)))
        clock.advance(0.2)        # past the stall timeout: a corrupted length cannot linger
    return out


# --------------------------------------------------------------------------------------
# Faults.parse
# --------------------------------------------------------------------------------------

def test_parse_the_command_line_form() -> None:
    f = Faults.parse("drop=0.05,corrupt=0.01,delay=0.02,echo")
    assert f == Faults(drop=0.05, corrupt=0.01, delay=0.02, echo=True)
    assert Faults.parse(" delay=0.5 , delay_time=0.01, seed=4 ") == Faults(
        delay=0.5, delay_time=0.01, seed=4)
    assert Faults.parse("", seed=3) == Faults(seed=3)
    assert Faults.parse("seed=1", seed=2).seed == 2
    assert Faults.parse("echo=false") == Faults()
    assert Faults.parse(f.describe()) == f
    assert not Faults().active and f.active


@pytest.mark.parametrize("text, message", [
    ("drop=0.05,lose=0.1", "fault item 'lose=0.1': unknown fault 'lose'; expected drop"),
    ("drop=abc", "fault item 'drop=abc': 'abc' is not a number"),
    ("drop", "fault item 'drop': drop needs a value"),
    ("corrupt=1.5", "fault probability corrupt = 1.5 is outside 0..1"),
    ("echo=maybe", "fault item 'echo=maybe': echo takes no value or one of true/false"),
    ("seed=1.5", "fault item 'seed=1.5': '1.5' is not an integer"),
    ("delay_time=-1", "delay_time = -1.0 s must not be negative"),
])
def test_parse_errors_name_the_item(text: str, message: str) -> None:
    with pytest.raises(InputError, match=message.replace(".", r"\.").replace("(", r"\(")):
        Faults.parse(text)


# --------------------------------------------------------------------------------------
# Statistics with a seed
# --------------------------------------------------------------------------------------

def test_no_faults_is_transparent() -> None:
    bus, clock = faulty()
    assert all(len(r) == 1 and good(r[0]) for r in pings(bus, clock, 50))


def test_drop_loses_instructions_and_replies() -> None:
    n, p = 5000, 0.1
    bus, clock = faulty(drop=p)
    got = sum(len(r) for r in pings(bus, clock, n))
    expected = n * (1 - p) ** 2
    assert abs(got - expected) < 4 * (n * 0.19 * 0.81) ** 0.5
    s = bus.stats
    assert s.instructions == n
    assert s.dropped_instructions == pytest.approx(n * p, rel=0.15)
    assert s.replies == n - s.dropped_instructions
    assert s.dropped_replies == pytest.approx(s.replies * p, rel=0.15)
    assert got == s.replies - s.dropped_replies


def test_corrupt_changes_one_byte() -> None:
    n, p = 5000, 0.2
    bus, clock = faulty(corrupt=p)
    results = pings(bus, clock, n)
    answered = [r for r in results if r]
    # a corrupted instruction always fails its checksum (or loses its header): no reply
    assert len(answered) == n - bus.stats.corrupted_instructions
    assert bus.stats.corrupted_instructions == pytest.approx(n * p, rel=0.1)
    bad = [r[0] for r in answered if not good(r[0])]
    assert len(bad) == bus.stats.corrupted_replies
    assert len(bad) == pytest.approx(len(answered) * p, rel=0.15)
    clean = bytes.fromhex("FF FF 01 02 00 FC")
    for reply in bad:
        assert sum(a != b for a, b in zip(reply.data, clean, strict=True)) == 1


def test_delay_makes_replies_late() -> None:
    n, p = 2000, 0.25
    bus, clock = faulty(delay=p, delay_time=0.01)
    late = 0
    for _ in range(n):
        now = clock.now()
        (reply,) = bus.transact(encode_ping(1))
        assert reply.at in (pytest.approx(now), pytest.approx(now + 0.01))
        late += reply.at > now + 0.005
        clock.advance(0.02)
    assert late == bus.stats.delayed_replies
    assert late == pytest.approx(n * p, rel=0.12)


def test_echo_comes_first_at_now() -> None:
    bus, clock = faulty(echo=True)
    clock.advance(1.5)
    data = encode_read(1, 36, 2)
    echo, reply = bus.transact(data)
    assert echo == Reply(1.5, data)
    assert good(reply)
    assert bus.transact(data[:3]) == [Reply(1.5, data[:3])]    # every chunk is echoed


def test_same_seed_same_faults() -> None:
    def run(seed: int) -> list[int]:
        clock = VirtualClock()
        bus = FaultyBus(SimBus(PUMA, clock=clock), Faults(drop=0.3, corrupt=0.1, seed=seed))
        return [len(r) for r in pings(bus, clock, 200)]
    assert run(1) == run(1)
    assert run(1) != run(2)


def test_faulty_bus_keeps_the_chunking_rules() -> None:
    bus, clock = faulty()
    ping = encode_ping(1)
    assert bus.transact(ping[:2]) == []
    assert len(bus.transact(ping[2:])) == 1
    assert bus.transact(ping[:2]) == []
    clock.advance(0.2)
    assert bus.transact(ping[2:]) == []           # stalled over 100 ms: dropped
    assert bus.clock is clock


# --------------------------------------------------------------------------------------
# Clocks
# --------------------------------------------------------------------------------------

def test_virtual_clock_jumps_and_never_goes_back() -> None:
    clock = VirtualClock()
    assert clock.now() == 0.0
    clock.sleep_until(2.5)
    assert clock.now() == 2.5
    clock.sleep_until(1.0)
    assert clock.now() == 2.5
    clock.advance(0.5)
    assert clock.now() == 3.0


def test_virtual_clock_with_real_time_counts_the_host(monkeypatch: pytest.MonkeyPatch
                                                      ) -> None:
    clock = VirtualClock(real_time=True)
    t0 = clock.now()
    deadline = time.perf_counter() + 0.002
    while time.perf_counter() < deadline:      # burn 2 ms of CPU
        pass
    assert clock.now() - t0 >= 0.002
    def no_real_sleep(seconds: float) -> None:
        raise AssertionError(f"the virtual clock slept {seconds} s of real time")
    monkeypatch.setattr(time, "sleep", no_real_sleep)
    clock.sleep_until(clock.now() + 10.0)      # a 10 s sleep costs no wall time
    assert clock.now() - t0 >= 10.0


def test_real_clock_sleeps_until_the_time() -> None:
    clock = RealClock()
    target = clock.now() + 0.003
    clock.sleep_until(target)
    assert target <= clock.now()               # never early (how late is the host's business)
