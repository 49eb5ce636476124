"""Kinematics benchmark: armlab beside Pinocchio and the Robotics Toolbox, one process.

    pip install -e ".[bench]"
    python benchmarks/bench_kinematics.py [--fk-batch N] [--ik-batch N] [--markdown]

The PUMA of the founding document, built for the anchors from armlab's own DH table
(same rows, signs and offsets). All calls single-threaded. Every figure is the median of
several runs; the ratios to the anchors are what to compare across machines.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import anchors
import armlab
from armlab.kinematics.targets import solve_automatic
from armlab.model import from_toolbox, model_from_text
from tables import print_table


def _rows(robot: armlab.Robot) -> list[anchors.DHRow]:
    rows = []
    for j in robot.joints:
        rows.append(anchors.DHRow(j.kind.value, j.dh.d, j.dh.theta, j.dh.a, j.dh.alpha,
                                  j.sign, j.offset))
    return rows


def _median(fn: Callable[[], object], repeat: int, number: int) -> float:
    return anchors.median_time(fn, repeat=repeat, number=number)


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def run(fk_batch: int, ik_batch: int) -> list[tuple[str, str, str, str, str]]:
    """Rows: (measure, armlab, anchor, anchor name, ratio)."""
    robot = armlab.load_robot("puma")
    rows = _rows(robot)
    model, data, fid = anchors.pinocchio_model(rows, robot.model.base, robot.model.tool)
    rtb_robot = anchors.rtb_robot(rows, robot.model.base, robot.model.tool,
                                  qlim=np.stack([robot.lower, robot.upper], axis=1))
    ets = anchors.rtb_ets(rtb_robot)
    rng = np.random.default_rng(0)
    Q = rng.uniform(robot.lower, robot.upper, (fk_batch, robot.n))
    q = Q[0].copy()
    out: list[tuple[str, str, str, str, str]] = []

    def us(t: float) -> str:
        return f"{t * 1e6:.2f} µs"

    def rate(n: int, t: float) -> str:
        per_second = n / t
        return f"{per_second / 1e6:.2f} M/s" if per_second >= 1e5 else f"{per_second / 1e3:.1f} k/s"

    # the numbers agree before they are timed
    T_pin = anchors.pinocchio_fk(model, data, fid, q)
    assert np.abs(robot.fk(q) - T_pin).max() < 1e-12, "armlab and Pinocchio FK disagree"

    t_a = _median(lambda: robot.fk(q), 7, 20000)
    t_p = _median(lambda: anchors.pinocchio_fk(model, data, fid, q), 7, 20000)
    t_r = _median(lambda: anchors.rtb_fk(ets, q), 7, 5000)
    out.append(("FK single call", us(t_a), us(t_p), "Pinocchio", f"{t_p / t_a:.2f}×"))
    out.append(("FK single call", us(t_a), us(t_r), "RTB ETS.eval", f"{t_r / t_a:.2f}×"))

    buf = np.empty((fk_batch, 4, 4))
    robot.fk(Q[:100])
    t_b = _median(lambda: robot.fk(Q), 5, 1)
    t_bo = _median(lambda: robot.fk(Q, out=buf), 5, 1)
    n_loop = min(fk_batch, 200_000)
    t_pl = _median(lambda: anchors.pinocchio_fk_many(model, data, fid, Q[:n_loop]), 3, 1)
    t_rb = _median(lambda: anchors.rtb_fk_batch(ets, Q), 3, 1)
    pin_rate = n_loop / t_pl
    out.append((f"FK batch {fk_batch:,} (new result)", rate(fk_batch, t_b),
                rate(n_loop, t_pl), "Pinocchio, Python loop",
                f"{fk_batch / t_b / pin_rate:.2f}×"))
    out.append((f"FK batch {fk_batch:,} (out= buffer)", rate(fk_batch, t_bo),
                rate(n_loop, t_pl), "Pinocchio, Python loop",
                f"{fk_batch / t_bo / pin_rate:.2f}×"))
    out.append((f"FK batch {fk_batch:,} (new result)", rate(fk_batch, t_b),
                rate(fk_batch, t_rb), "RTB ETS.eval(Q)", f"{t_rb / t_b:.2f}×"))

    Qt = rng.uniform(robot.lower, robot.upper, (ik_batch, robot.n))
    targets = robot.fk(Qt)
    T1 = targets[0]
    robot.ik(T1, q_near=Qt[0])
    t_near = _median(lambda: robot.ik(T1, q_near=Qt[0]), 7, 5000)
    t_all = _median(lambda: robot.ik(T1, all=True), 7, 5000)
    n_rtb = 300
    t0 = time.perf_counter()
    for T in targets[:n_rtb]:
        anchors.rtb_ik(ets, T)
    t_rtb_ik = (time.perf_counter() - t0) / n_rtb
    out.append(("IK single, nearest branch (closed form)", us(t_near), us(t_rtb_ik),
                "RTB ik_LM (numeric)", f"{t_rtb_ik / t_near:.1f}×"))
    out.append(("IK single, all 8 branches", us(t_all), "", "", ""))
    robot.ik(targets[:100], all=True)
    t_ib = _median(lambda: robot.ik(targets, all=True), 5, 1)
    out.append((f"IK batch {ik_batch:,}, all 8 branches", rate(ik_batch, t_ib),
                rate(1, t_rtb_ik), "RTB ik_LM, one branch", f"{t_rtb_ik * ik_batch / t_ib:.0f}×"))
    offsets, t_ob = _offset_arm_ik(ik_batch, rng)
    out.append((f"IK batch {ik_batch:,}, all 8 branches, {offsets} (offsets)",
                rate(ik_batch, t_ob), rate(1, t_rtb_ik), "RTB ik_LM, one branch (PUMA)",
                f"{t_rtb_ik * ik_batch / t_ob:.0f}×"))
    t_num = _median(lambda: robot.ik_numeric(T1), 3, 20)
    out.append(("IK numeric (armlab LM), single", us(t_num), us(t_rtb_ik), "RTB ik_LM",
                f"{t_rtb_ik / t_num:.2f}×"))
    xyz = np.array([0.3, 0.1, 0.2])
    t_auto = _median(lambda: solve_automatic(robot.model, xyz), 5, 500)
    out.append(("IK position only (automatic orientation)", us(t_auto), "", "", ""))
    return out


def _offset_arm_ik(n: int, rng: np.random.Generator) -> tuple[str, float]:
    """The Toolbox's Puma 560 (shoulder offset d3, elbow offset a3) through armlab's
    converter: its name and the time of the closed form's every branch for n targets."""
    from roboticstoolbox.models.DH import Puma560

    model = model_from_text(from_toolbox(Puma560()))
    arm = armlab.Robot(model)
    targets = arm.fk(rng.uniform(arm.lower, arm.upper, (n, arm.n)))
    arm.ik(targets[:100], all=True)
    return model.name, _median(lambda: arm.ik(targets, all=True), 5, 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fk-batch", type=int, default=1_000_000)
    parser.add_argument("--ik-batch", type=int, default=200_000)
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    table = run(args.fk_batch, args.ik_batch)
    stamp = datetime.date.today().isoformat()
    head = (f"armlab {armlab.__version__} kinematics benchmark, PUMA, {stamp}, {_cpu()}, "
            f"{os.cpu_count()} cores, Python {platform.python_version()}, numpy "
            f"{np.__version__}, single thread")
    print(head)
    print_table(("measure", "armlab", "anchor", "anchor is", "armlab speed-up"), table,
                args.markdown)


if __name__ == "__main__":
    main()
