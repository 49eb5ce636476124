"""Recording-cost benchmark: what recording adds to the driver's 10 ms streaming tick.

    python benchmarks/bench_recording.py [--markdown] [--repeats N]

Two measures, side by side in one process, each the median of N runs of CPU time (the
machines are shared: CPU time leaves out the time spent waiting for a core):
- the recording's own calls, as the driver makes them each tick: the goals sent
  (``/joint_states/commanded``) every tick and a full reading (``/joint_states`` + its
  ``/tf``) every tick on a Protocol 2.0 bus (the PUMA-X, one group read a tick) or every
  second tick on Protocol 1.0 (the PUMA, a reading every 40 ms); the bag's closing
  (summary, metadata), once after the move, beside it;
- the whole stream: CPU time per tick of ``Arm.follow`` of a 2 s quintic on the simulated
  arm (its physics, the virtual clock: the bus costs what the simulator costs, which a real
  bus does not) with and without a recording; the difference is what recording costs
  there, and it is noisier than the first measure; beside it the bus transactions a tick
  (the full readings a Protocol 1.0 recording adds cost wire time on a real bus).
The budget is the tick, 10 ms: the target is under 5 % (500 µs).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from armlab import load_robot
from armlab.bus import Arm
from armlab.bus.sim import VirtualClock
from armlab.recording import Recording
from armlab.trajectory import point_to_point
from tables import print_table

TICK = 0.01
TICKS = 200


class _Clock:
    t = 0.0

    def __call__(self) -> float:
        return self.t


def calls_per_tick(name: str, every: int, repeats: int) -> tuple[float, float]:
    """Median CPU s per tick of the recording's calls for ``TICKS`` ticks (module
    docstring), and of its closing, once, after the move (opening it, before the move, is
    not counted)."""
    robot = load_robot(name)
    rng = np.random.default_rng(0)
    q = rng.uniform(robot.lower, robot.upper, size=(TICKS, robot.n))
    runs, closing = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as folder:
            clock = _Clock()
            rec = Recording(Path(folder) / "bag", robot, clock=clock)
            start = time.process_time()
            for k in range(TICKS):
                clock.t = k * TICK
                rec.commanded(clock.t, q[k])
                if k % every == 0:
                    rec.measured(clock.t, q[k])
            runs.append((time.process_time() - start) / TICKS)
            start = time.process_time()
            rec.close()
            closing.append(time.process_time() - start)
    return statistics.median(runs), statistics.median(closing)


def _follow_cpu(name: str, recorded: bool) -> tuple[float, float]:
    """CPU s and bus transactions per tick of one follow of a 2 s quintic on a fresh
    simulated ``name``."""
    with (tempfile.TemporaryDirectory() as folder,
          Arm.connect(name, clock=VirtualClock()) as arm):
        goal = arm.model.home + 0.2 * (arm.model.upper - arm.model.home)
        plan = point_to_point(arm.robot, arm.holding(), goal, 2.0, profile="quintic",
                              dt=TICK)
        rec = arm.record(Path(folder) / "bag") if recorded else None
        start, sent = time.process_time(), arm.link.stats.transactions
        report = arm.follow(plan, settle=0.0)
        cpu = (time.process_time() - start) / report.samples
        transactions = (arm.link.stats.transactions - sent) / report.samples
        if rec is not None:
            rec.close()
        return cpu, transactions


def stream_per_tick(name: str, repeats: int) -> tuple[float, float, float, float]:
    """Median CPU s per tick of following a 2 s quintic on the simulated ``name``, not
    recorded and recorded, the two runs alternating (a shared machine's load drifts), and
    the bus transactions per tick of each."""
    _follow_cpu(name, True)                    # compile and warm everything once
    plain, recorded = [], []
    for _ in range(repeats):
        plain.append(_follow_cpu(name, False))
        recorded.append(_follow_cpu(name, True))
    return (statistics.median(c for c, _ in plain), statistics.median(c for c, _ in recorded),
            plain[0][1], recorded[0][1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--repeats", type=int, default=9)
    opts = parser.parse_args()
    rows = []
    for name, every, bus in (("puma", 4, "Protocol 1.0, reading every 40 ms"),
                             ("puma_x", 1, "Protocol 2.0, reading every tick")):
        calls, closing = calls_per_tick(name, every, opts.repeats)
        plain, recorded, bus_plain, bus_recorded = stream_per_tick(name, opts.repeats)
        added = recorded - plain
        rows.append([f"{name} ({bus})", f"{calls * 1e6:.0f} µs", f"{calls / TICK:.1%}",
                     f"{plain * 1e6:.0f} µs", f"{recorded * 1e6:.0f} µs",
                     f"{added * 1e6:.0f} µs ({added / TICK:.1%})",
                     f"{bus_plain:.2f} → {bus_recorded:.2f}", f"{closing * 1e3:.0f} ms"])
    print_table(["arm", "recording calls / tick", "of the 10 ms tick",
                 "stream / tick (CPU)", "recorded stream / tick", "added",
                 "bus transactions / tick", "closing, once"],
                rows,
                opts.markdown)


if __name__ == "__main__":
    main()
