"""Start-up benchmark: how long a CLI answer takes, beside ``python3 -c "import numpy"``.

    python benchmarks/bench_startup.py [--repeat N] [--markdown]

Each row is a fresh interpreter (a subprocess), timed by wall clock from start to exit;
the figure is the median of ``--repeat`` runs (default 9), the rows' runs interleaved so
that a busy moment of the machine spreads over all of them. One untimed run of each row
comes first, so numba's on-disk cache is warm. The ratio divides each median by the
anchor's, which makes the figure comparable across machines. Goals: ``armlab fk``,
``armlab ik`` and ``armlab info`` each ≤ 3 × the anchor, ``import armlab`` ≤ 2 ×.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from tables import print_table

#: (label, argv after the interpreter, goal as a multiple of the anchor); the anchor first
ROWS: tuple[tuple[str, tuple[str, ...], float | None], ...] = (
    ('python3 -c "import numpy"', ("-c", "import numpy"), None),
    ("import armlab", ("-c", "import armlab"), 2.0),
    ("armlab fk puma 0 30 45 0 -30 0", ("-m", "armlab", "fk", "puma", "0", "30", "45", "0",
                                        "-30", "0"), 3.0),
    ("armlab ik puma 300 100 200", ("-m", "armlab", "ik", "puma", "300", "100", "200"), 3.0),
    ("armlab info puma", ("-m", "armlab", "info", "puma"), 3.0),
)


def run_once(argv: tuple[str, ...]) -> float:
    """Wall time (s) of one fresh interpreter running ``argv``; it must succeed."""
    start = time.perf_counter()
    subprocess.run([sys.executable, *argv], check=True, stdout=subprocess.DEVNULL,
                   env=os.environ.copy())
    return time.perf_counter() - start


def measure(repeat: int) -> list[float]:
    """The median wall time of every row, in :data:`ROWS` order."""
    for _, argv, _ in ROWS:
        run_once(argv)                               # warm the caches (numba, the OS)
    times: list[list[float]] = [[] for _ in ROWS]
    for _ in range(repeat):
        for i, (_, argv, _) in enumerate(ROWS):
            times[i].append(run_once(argv))
    return [statistics.median(t) for t in times]


def table(medians: list[float]) -> list[list[str]]:
    anchor = medians[0]
    rows = []
    for (label, _, goal), median in zip(ROWS, medians, strict=True):
        ratio = median / anchor
        met = "anchor" if goal is None else "met" if ratio <= goal else "NOT met"
        verdict = met if goal is None else f"≤ {goal:g} × ({met})"
        rows.append([label, f"{median * 1e3:.0f} ms", f"{ratio:.2f} ×", verdict])
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--repeat", type=int, default=9, help="timed runs per row (default 9)")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    print_table(("command", "median wall time", "ratio to the anchor", "goal"),
                table(measure(args.repeat)), args.markdown)


if __name__ == "__main__":
    main()
