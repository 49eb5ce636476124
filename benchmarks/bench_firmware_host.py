"""The firmware's host build in the loop: the prismatic axis' step response, READ
latency over the pty, and the board program's CPU use.

    make -C firmware host
    python benchmarks/bench_firmware_host.py [--board firmware|simavr] [--step MM]

The board program runs in front of the SCARA's simulated servos (armlab's server,
paced at 1 Mbps, without the Python board). The axis starts at 20 mm (home); with
torque on, one WRITE sets the goal to 20 + STEP mm at the maximum speed (50 mm/s), and
the board's present length (its SRF05 reading, 0.1 mm, with 0.3 mm noise) and moving
flag are read back every ~5 ms for 3 s. Settling: the first time after which every
reading stays within ±1 mm of the goal; the error: the readings' mean, spread and worst
after 2 s (the sensor's noise included). Latency: 500 READs of the board's own register
and 500 bridged READs of servo 1, from the write to the last reply byte (wall time: a
busy host's scheduling shows). CPU: the board program's CPU time over 5 s idle, and
while bridging back-to-back READs.
"""

from __future__ import annotations

import argparse
import os
import select
import time
import tty
from pathlib import Path

import numpy as np

from armlab.bus import open_bus
from armlab.bus.protocol import encode_read
from armlab.bus.sim import SimBus
from armlab.bus.sim.firmware import FirmwareBoard
from armlab.model import load_model

BOARD_ID, TORQUE, GOAL, PRESENT, MOVING = 100, 24, 30, 36, 46


def step_response(path: str, step_mm: float) -> str:
    goal = round(200 + step_mm * 10)                        # 0.1 mm units from 20 mm
    with open_bus(path) as bus:
        bus.write_value(BOARD_ID, TORQUE, 1, 1)
        t0 = time.perf_counter()
        bus.write_value(BOARD_ID, GOAL, goal, 2)
        rows = []
        while time.perf_counter() - t0 < 3.0:
            rows.append((time.perf_counter() - t0, bus.read_value(BOARD_ID, PRESENT, 2),
                         bus.read_value(BOARD_ID, MOVING, 1)))
            time.sleep(0.005)
    t, length, moving = (np.array(c, dtype=float) for c in zip(*rows, strict=True))
    outside = np.nonzero(np.abs(length - goal) > 10)[0]
    settled = t[outside[-1] + 1] if outside.size else t[0]
    still = t[np.argmax(moving == 0)] if np.any(moving == 0) else float("nan")
    tail = (length[t > 2.0] - goal) / 10                    # mm
    ramp = step_mm / 50.0
    return (f"step {step_mm:g} mm (a 50 mm/s ramp takes {ramp:.2f} s): within ±1 mm from "
            f"{settled:.3f} s, moving = 0 from {still:.3f} s; after 2 s the reading's error "
            f"{tail.mean():+.2f} mm mean, {tail.std():.2f} mm sd, {np.max(np.abs(tail)):.2f} "
            f"mm worst ({len(rows)} readings)")


def exchange(fd: int, tx: bytes, n: int) -> float | None:
    t = time.perf_counter()
    os.write(fd, tx)
    got = b""
    while len(got) < n:
        if not select.select([fd], [], [], 0.05)[0]:
            return None
        got += os.read(fd, 64)
    return (time.perf_counter() - t) * 1e3


def cpu_seconds(pid: int) -> float:
    text = Path(f"/proc/{pid}/stat").read_text(encoding="ascii")
    fields = text.rsplit(")", 1)[1].split()          # utime, stime: fields 14, 15
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def latency_and_cpu(board: FirmwareBoard) -> list[str]:
    fd = os.open(board.path, os.O_RDWR | os.O_NOCTTY)
    tty.setraw(fd)
    pid = board.process.pid
    lines = []
    c0 = cpu_seconds(pid)
    time.sleep(5.0)
    lines.append(f"idle: {(cpu_seconds(pid) - c0) / 5.0 * 100:.1f} % of a core")
    for name, device in (("the board's own READ", BOARD_ID), ("a bridged READ (servo 1)", 1)):
        c0, t0 = cpu_seconds(pid), time.perf_counter()
        ms = [exchange(fd, encode_read(device, PRESENT, 2), 8) for _ in range(500)]
        cpu = (cpu_seconds(pid) - c0) / (time.perf_counter() - t0) * 100
        done = np.array([m for m in ms if m is not None])
        lines.append(f"{name}: median {np.median(done):.3f} ms, 99th percentile "
                     f"{np.percentile(done, 99):.3f} ms, {500 - done.size} of 500 lost; the "
                     f"board {cpu:.1f} % of a core")
    os.close(fd)
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--board", default="firmware", choices=("firmware", "simavr"))
    parser.add_argument("--step", type=float, default=80.0, metavar="MM")
    args = parser.parse_args()
    servos = SimBus(load_model("scara"), pace=True, board=False)
    with FirmwareBoard(servos, args.board, axis_start=0.020) as board:
        print(step_response(board.path, args.step))
        for line in latency_and_cpu(board):
            print(line)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
