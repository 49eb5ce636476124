"""Trajectory benchmark: plan and sample a PUMA move, armlab beside the Robotics Toolbox.

    pip install -e ".[bench]"
    python benchmarks/bench_trajectory.py [--period S] [--dt S] [--markdown]

One process, single thread, medians of several runs (``anchors.median_time``). The move:
all six joints of the PUMA, a 2 s period sampled every 10 ms (201 samples). armlab's
figure covers everything ``point_to_point`` does: validation, limits from the servo
catalog, the profile's polynomials, their exact peak speeds and accelerations (the
period check), sampling at ``k·dt`` and the end, and the check of every sample. The
Toolbox's ``mtraj(quintic, q0, qf, t)`` only evaluates its polynomial, unchecked; the
two quintics are checked equal before anything is timed. Goal: ≤ 1 ms per plan on the
reference machine.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
from pathlib import Path

import numpy as np
import roboticstoolbox as rtb

sys.path.insert(0, str(Path(__file__).resolve().parent))

import anchors
import armlab
from armlab.trajectory import point_to_point
from tables import print_table


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.3f} ms"


def run(period: float, dt: float) -> list[tuple[str, str, str]]:
    robot = armlab.load_robot("puma")
    q0 = np.zeros(robot.n)
    qf = np.array([1.0, 0.5, -0.5, 1.0, -1.0, 0.25])
    quintic = point_to_point(robot, q0, qf, period=period, profile="quintic", dt=dt)
    ref = rtb.mtraj(rtb.quintic, q0, qf, quintic.t)
    assert np.abs(quintic.q - ref.q).max() < 1e-12, "armlab and the Toolbox differ"
    assert np.abs(quintic.qd - ref.qd).max() < 1e-12, "armlab and the Toolbox differ"
    steps = quintic.t.size

    rows = []
    for profile in ("quartic-blend", "quintic", "trapezoid", "min-time"):
        def plan(profile: str = profile) -> object:
            return point_to_point(robot, q0, qf, period=period, profile=profile,
                                  dt=dt).samples()
        rows.append((f"armlab {profile}: plan + sample, {steps} samples",
                     _ms(anchors.median_time(plan, repeat=7, number=300)), ""))
    t = quintic.t
    rows.append((f"armlab quintic: evaluate only, {steps} times",
                 _ms(anchors.median_time(lambda: quintic(t), repeat=7, number=1000)), ""))
    rows.append((f"Toolbox mtraj(quintic), {steps} times", "",
                 _ms(anchors.median_time(lambda: rtb.mtraj(rtb.quintic, q0, qf, t),
                                         repeat=7, number=300))))
    t50 = np.linspace(0.0, period, 50)
    rows.append(("Toolbox mtraj(quintic), 50 times", "",
                 _ms(anchors.median_time(lambda: rtb.mtraj(rtb.quintic, q0, qf, t50),
                                         repeat=7, number=300))))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--period", type=float, default=2.0)
    parser.add_argument("--dt", type=float, default=0.01)
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    table = run(args.period, args.dt)
    print(f"armlab {armlab.__version__} trajectory benchmark, PUMA, {args.period:g} s at "
          f"{args.dt * 1e3:g} ms, {datetime.date.today().isoformat()}, "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, Robotics Toolbox {rtb.__version__}; medians")
    print_table(("measure", "armlab", "Robotics Toolbox"), table, args.markdown)


if __name__ == "__main__":
    main()
