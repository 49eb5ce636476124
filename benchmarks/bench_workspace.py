"""Workspace sampling benchmark: samples per second for each arm, against its FK alone.

    python benchmarks/bench_workspace.py [--samples N] [--repeat R] [--markdown]

Three figures per arm, each the median of ``--repeat`` runs after a warm-up (numba
compiles once): the batched FK alone on chunks of 65 536 joint vectors into a
preallocated buffer (the bound), the same with the uniform joint draws, and
:func:`armlab.trajectory.workspace.sample_workspace` with every reduction (extremes,
top polar hull, side and volume grids, the volume estimate at the end). Single process.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

import armlab
from armlab.trajectory.workspace import CHUNK, sample_workspace


def _median_seconds(fn: Callable[[], object], repeat: int) -> float:
    fn()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _fk_only(robot: armlab.Robot, samples: int, draw: bool) -> Callable[[], None]:
    rng = np.random.default_rng(0)
    draws = rng.uniform(robot.lower, robot.upper, (CHUNK, robot.n))
    out = np.empty((CHUNK, 4, 4))
    span = robot.upper - robot.lower

    def run() -> None:
        for done in range(0, samples, CHUNK):
            count = min(CHUNK, samples - done)
            q = draws[:count]
            if draw:   # as sample_workspace draws them
                rng.random(out=q)
                q *= span
                q += robot.lower
            robot.fk(q, out=out[:count])
    return run


def run(samples: int, repeat: int) -> list[tuple[str, ...]]:
    rows = []
    for name in armlab.SHIPPED_ROBOTS:
        robot = armlab.load_robot(name)
        fk = _median_seconds(_fk_only(robot, samples, draw=False), repeat)
        fk_draw = _median_seconds(_fk_only(robot, samples, draw=True), repeat)
        ws = _median_seconds(lambda robot=robot: sample_workspace(robot, samples), repeat)
        rows.append((name, str(robot.n), f"{samples:,}", f"{samples / fk / 1e6:.2f}",
                     f"{samples / fk_draw / 1e6:.2f}", f"{samples / ws / 1e6:.2f}",
                     f"{ws:.3f}", f"{ws / fk:.1f}×"))
    return rows


HEADER = ("arm", "n", "samples", "FK alone (M/s)", "draw + FK (M/s)",
          "sample_workspace (M/s)", "workspace (s)", "workspace / FK")


def _table(rows: list[tuple[str, ...]], markdown: bool) -> str:
    if markdown:
        lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
        return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(HEADER)]
    fmt = "  ".join(f"{{:>{w}}}" for w in widths)
    return "\n".join([fmt.format(*HEADER), *(fmt.format(*r) for r in rows)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    print(_table(run(args.samples, args.repeat), args.markdown))


if __name__ == "__main__":
    main()
