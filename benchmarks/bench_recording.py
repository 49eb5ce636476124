"""Recording-cost benchmark: what recording adds to the driver's 10 ms streaming tick.

    python benchmarks/bench_recording.py [--markdown] [--repeats N]

Two measures, side by side in one process, each the median of N runs of CPU time (the
machines are shared: CPU time leaves out the time spent waiting for a core):
- the recording's own calls, as the driver makes them each tick: the goals sent
  (``/joint_states/commanded``) every tick and a full reading (``/joint_states`` + its
  ``/tf``) every tick on a Protocol 2.0 bus (the PUMA-X, one group read a tick) or every
  second tick on Protocol 1.0 (the PUMA, a reading every 20 ms); the bag's closing
  (summary, metadata) is shared out over the ticks;
- the whole stream: CPU time per tick of ``Arm.follow`` of a 2 s quintic on the simulated
  arm (its physics, the virtual clock: the bus costs what the simulator costs, which a real
  bus does not) with and without a recording; the difference is what recording costs
  there, and it is noisier than the first measure.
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


def calls_per_tick(name: str, every: int, repeats: int) -> float:
    """Median CPU s per tick of the recording's calls for ``TICKS`` ticks and its close
    (module docstring); opening it, before the move, is not counted."""
    robot = load_robot(name)
    rng = np.random.default_rng(0)
    q = rng.uniform(robot.lower, robot.upper, size=(TICKS, robot.n))
    runs = []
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
            rec.close()
            runs.append((time.process_time() - start) / TICKS)
    return statistics.median(runs)


def stream_per_tick(name: str, recorded: bool, repeats: int) -> float:
    """Median CPU s per tick of following a 2 s quintic on the simulated ``name``."""
    runs = []
    for _ in range(repeats):
        with (tempfile.TemporaryDirectory() as folder,
              Arm.connect(name, clock=VirtualClock()) as arm):
            goal = arm.model.home + 0.2 * (arm.model.upper - arm.model.home)
            plan = point_to_point(arm.robot, arm.holding(), goal, 2.0, profile="quintic",
                                  dt=TICK)
            rec = arm.record(Path(folder) / "bag") if recorded else None
            start = time.process_time()
            report = arm.follow(plan, settle=0.0)
            if rec is not None:
                rec.close()
            runs.append((time.process_time() - start) / report.samples)
    return statistics.median(runs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--repeats", type=int, default=7)
    opts = parser.parse_args()
    rows = []
    for name, every, bus in (("puma", 2, "Protocol 1.0, reading every 20 ms"),
                             ("puma_x", 1, "Protocol 2.0, reading every tick")):
        calls = calls_per_tick(name, every, opts.repeats)
        plain = stream_per_tick(name, False, opts.repeats)
        recorded = stream_per_tick(name, True, opts.repeats)
        added = recorded - plain
        rows.append([f"{name} ({bus})", f"{calls * 1e6:.0f} µs", f"{calls / TICK:.1%}",
                     f"{plain * 1e6:.0f} µs", f"{recorded * 1e6:.0f} µs",
                     f"{added * 1e6:.0f} µs ({added / TICK:.1%})"])
    print_table(["arm", "recording calls / tick", "of the 10 ms tick",
                 "stream / tick (CPU)", "recorded stream / tick", "added"], rows,
                opts.markdown)


if __name__ == "__main__":
    main()
