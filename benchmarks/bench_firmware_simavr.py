"""Firmware benchmark: the ATmega2560 image on simavr, in front of the simulated SCARA.

    make -C firmware avr harness
    python benchmarks/bench_firmware_simavr.py [--reads N] [--markdown]

Figures, all in simulated cycles of the 16 MHz chip (the harness's trace), so they are
the firmware's and not this machine's:
- flash and RAM of the image (``avr-size -C --mcu=atmega2560``);
- a READ of the board's present length (ID 100, return delay 0), N times: the latency
  from the instruction's last stop bit to the status's first start bit, against the
  return-delay budget armlab's host allows any device (254 × 2 µs = 8128 cycles);
- the prismatic axis' step response in the loop: torque on, l5 from 20 mm to 60 mm at
  the maximum speed (moving speed 0, 50 mm/s), the axis' true length (the plant the
  L293D's pins drive) at every 20 ms measurement: the settling time into ±1 mm (from the
  first sample that moves) and the largest error over the second after it.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from armlab.bus import open_bus
from armlab.bus.client import MAX_RETURN_DELAY
from armlab.bus.sim import SimBus
from armlab.bus.sim.firmware import FirmwareBoard, firmware_dir
from armlab.model import load_model
from tables import print_table

HZ = 16_000_000
BOARD = 100
TORQUE, GOAL, PRESENT = 24, 30, 36
BUDGET = round(MAX_RETURN_DELAY * 1e6) * HZ // 1_000_000


def events(trace: Path, key: str) -> list[dict[str, float]]:
    return [e for e in map(json.loads, trace.read_text().splitlines()) if key in e]


def cycles(n: int) -> str:
    return f"{n} cycles ({n * 1_000_000 / HZ:.0f} µs)"


def size() -> tuple[str, str]:
    elf = firmware_dir() / "build/avr/armlab-board-m2560.elf"
    out = subprocess.run(["avr-size", "-C", "--mcu=atmega2560", str(elf)],
                         capture_output=True, text=True, check=True).stdout
    lines = {line.split(":")[0].strip(): line.split(":")[1].strip()
             for line in out.splitlines() if ":" in line}
    return lines["Program"], lines["Data"]


def step_response(trace: Path, goal_mm: float) -> tuple[float, float]:
    """(settling time s, the largest error mm over the second after it)."""
    samples = [(e["cycle"] / HZ, e["axis_mm"], e["drive"]) for e in events(trace, "axis_mm")]
    start = next(t for t, _, drive in samples if drive != 0)
    outside = [t for t, x, _ in samples if t >= start and abs(x - goal_mm) > 1.0]
    settled = outside[-1] if outside else start
    after = [abs(x - goal_mm) for t, x, _ in samples if settled < t <= settled + 1.0]
    return settled - start, max(after)


def run(reads: int) -> list[tuple[str, str]]:
    rows = [("flash", size()[0]), ("RAM", size()[1])]
    with tempfile.TemporaryDirectory() as tmp:
        trace = Path(tmp) / "trace.jsonl"
        servos = SimBus(load_model("scara"), pace=True, board=False)
        with FirmwareBoard(servos, "simavr", axis_start=0.020,
                           extra=("--trace", str(trace))) as board, open_bus(board.path) as bus:
            for _ in range(reads):
                bus.read(BOARD, PRESENT, 2)
            latency = [e["read_latency_cycles"] for e in events(trace, "read_latency_cycles")]
            bus.write(BOARD, TORQUE, b"\x01")
            bus.write(BOARD, GOAL, (600).to_bytes(2, "little"))     # 60 mm in 0.1 mm
            time.sleep(3.0)                          # simulated time runs in real time
        settle, error = step_response(trace, 60.0)
    ranked = sorted(latency)
    rows += [(f"READ latency, worst of {len(latency)}", cycles(ranked[-1])),
             ("READ latency, 95th percentile", cycles(ranked[len(ranked) * 95 // 100])),
             ("READ latency, median", cycles(ranked[len(ranked) // 2])),
             ("return-delay budget", cycles(BUDGET)),
             ("axis 20 → 60 mm: settling into ±1 mm", f"{settle:.2f} s"),
             ("axis: largest error over the next 1 s", f"{error:.2f} mm")]
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reads", type=int, default=200)
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    print_table(["figure", "value"], run(args.reads), args.markdown)


if __name__ == "__main__":
    main()
