"""Dynamics benchmark: armlab's Newton-Euler beside Pinocchio, one process, the PUMA.

    pip install -e ".[bench]"
    python benchmarks/bench_dynamics.py [--batch N] [--markdown]

Pinocchio's model is built from armlab's DH table with the same link inertias (point
masses, as the document) and armatures, and the two are checked equal before anything
is timed.
Single-threaded; medians of several runs.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))

import anchors
import armlab
from armlab.dynamics import link_inertia
from armlab.dynamics.lagrange import lagrange_euler
from tables import print_table


def _median(fn: Callable[[], object], repeat: int, number: int) -> float:
    return anchors.median_time(fn, repeat=repeat, number=number)


def _pinocchio(robot: armlab.Robot) -> tuple[pin.Model, pin.Data]:
    rows = [anchors.DHRow(j.kind.value, j.dh.d, j.dh.theta, j.dh.a, j.dh.alpha, j.sign,
                          j.offset) for j in robot.joints]
    links = link_inertia(robot.model)
    inertias = [pin.Inertia(links.mass[i], links.com[i], links.inertia[i])
                for i in range(robot.n)]
    model, data, _ = anchors.pinocchio_model(rows, robot.model.base, robot.model.tool,
                                             inertias=inertias,
                                             armature=robot.model.armature)
    model.gravity.linear[:] = [0.0, 0.0, -9.81]
    return model, data


def run(batch: int) -> list[tuple[str, str, str, str]]:
    robot = armlab.load_robot("puma")
    model, data = _pinocchio(robot)
    rng = np.random.default_rng(0)
    q = rng.uniform(robot.lower, robot.upper, (batch, robot.n))
    qd = rng.normal(size=(batch, robot.n))
    qdd = rng.normal(size=(batch, robot.n))
    q1, qd1, qdd1 = q[0].copy(), qd[0].copy(), qdd[0].copy()

    tau = robot.inverse_dynamics(q[:200], qd[:200], qdd[:200])
    ref = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(200)])
    assert np.abs(tau - ref).max() < 1e-9 * np.abs(ref).max(), "armlab and Pinocchio differ"

    out = []

    def us(t: float) -> str:
        return f"{t * 1e6:.2f} µs"

    def rate(n: int, t: float) -> str:
        return f"{n / t / 1e6:.2f} M/s"

    t_a = _median(lambda: robot.inverse_dynamics(q1, qd1, qdd1), 7, 20000)
    t_p = _median(lambda: pin.rnea(model, data, q1, qd1, qdd1), 7, 20000)
    out.append(("inverse dynamics, single call", us(t_a), us(t_p), f"{t_p / t_a:.2f}×"))
    t_a = _median(lambda: robot.mass_matrix(q1), 7, 20000)
    t_p = _median(lambda: pin.crba(model, data, q1), 7, 20000)
    out.append(("mass matrix, single call", us(t_a), us(t_p), f"{t_p / t_a:.2f}×"))

    n_loop = min(batch, 100_000)

    def pin_rnea_loop() -> None:
        for k in range(n_loop):
            pin.rnea(model, data, q[k], qd[k], qdd[k])

    def pin_crba_loop() -> None:
        for k in range(n_loop):
            pin.crba(model, data, q[k])

    robot.inverse_dynamics(q[:100], qd[:100], qdd[:100])
    t_a = _median(lambda: robot.inverse_dynamics(q, qd, qdd), 5, 1)
    t_p = _median(pin_rnea_loop, 3, 1)
    out.append((f"inverse dynamics, batch {batch:,}", rate(batch, t_a),
                rate(n_loop, t_p) + " (Python loop)", f"{(batch / t_a) / (n_loop / t_p):.2f}×"))
    robot.mass_matrix(q[:100])
    t_a = _median(lambda: robot.mass_matrix(q[:n_loop]), 3, 1)
    t_p = _median(pin_crba_loop, 3, 1)
    out.append((f"mass matrix, batch {n_loop:,}", rate(n_loop, t_a),
                rate(n_loop, t_p) + " (Python loop)", f"{t_p / t_a:.2f}×"))
    # the plain Lagrange-Euler reference (the document's steps, numpy), for the tests' use
    t_a = _median(lambda: lagrange_euler(robot.model, q[:1000], qd[:1000], qdd[:1000]), 3, 1)
    t_p = _median(lambda: [pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(1000)],
                  3, 1)
    out.append(("Lagrange-Euler reference, batch 1,000", f"{1000 / t_a / 1e3:.1f} k/s",
                f"{1000 / t_p / 1e3:.1f} k/s (rnea, Python loop)", f"{t_p / t_a:.2f}×"))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=500_000)
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    table = run(args.batch)
    print(f"armlab {armlab.__version__} dynamics benchmark, PUMA, "
          f"{datetime.date.today().isoformat()}, {platform.processor() or 'x86_64'}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}, Pinocchio "
          f"{pin.__version__}, single thread")
    print_table(("measure", "armlab", "Pinocchio", "armlab speed-up"), table, args.markdown)


if __name__ == "__main__":
    main()
