"""The board's ATmega2560 image in the loop: simavr runs it (the harness
``build/sim/armlab-board-simavr``) on a pty in front of the simulated SCARA's servos,
driven by armlab's CLI, the Arm driver (and, with the legacy jumper, armlab's legacy
link) and ROBOTIS's dynamixel-sdk, as a lab would drive the real board; the harness's
trace gives what only the simulated chip can show: the gripper's pulse and the reply
latency in clock cycles, the axis' true length.

Expected values come from ROBOTIS's manuals (model numbers, addresses, the return delay
in 2 µs units), the project's board (ID 100, model number 2816, lengths in 0.1 mm, the
gripper 0..180° onto its pulse registers 600..2400 µs, the axis' ±1 mm settling), the
ATmega2560 at 16 MHz (16 cycles a µs) and armlab's host, which allows any device
254 × 2 µs before its status (``MAX_RETURN_DELAY``).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armlab.app.cmd_simbus import build_bus
from armlab.bus import Arm
from armlab.bus.client import MAX_RETURN_DELAY
from armlab.bus.sim import SimBus
from armlab.bus.sim.firmware import FirmwareBoard
from armlab.model import load_model
from armlab_testutils import run_cli
from bus_testutils import DEADLINE, STARTUP, Recorder, poll, start_sim_bus, stop_sim_bus
from firmware_testutils import build, sdk_pings_the_scara_and_its_board

pytestmark = pytest.mark.slow      # simavr and the servos' server on ptys

BOARD_ID, BOARD_MODEL_NUMBER = 100, 2816                    # the project's board
RETURN_DELAY, GOAL, PRESENT = 5, 30, 36                     # servo and board alike
TORQUE_ENABLE, GRIPPER_GOAL, GRIPPER_PULSE = 24, 34, 44     # board registers
SCARA = load_model("scara")
SCARA_IDS = (1, 2, 3)                                       # scara.toml: three AX-12A
CYCLES_PER_US = 16                                          # the Mega's 16 MHz crystal
BUDGET_CYCLES = round(MAX_RETURN_DELAY * 1e6) * CYCLES_PER_US


@pytest.fixture(scope="module")
def simavr_build() -> None:
    build("avr")
    build("harness")


@pytest.fixture
def scara_board(simavr_build: None, tmp_path: Path
                ) -> Iterator[tuple[FirmwareBoard, Recorder, Path]]:
    """The simavr image in front of the SCARA's servos (paced at 1 Mbps), l5 at 20 mm,
    its trace in a file."""
    trace = tmp_path / "trace.jsonl"
    recorder = Recorder(SimBus(SCARA, pace=True, board=False))
    with FirmwareBoard(recorder, "simavr", axis_start=0.020, startup=STARTUP,
                       extra=("--trace", str(trace))) as board:
        yield board, recorder, trace
        assert board.close() == 0, board.stderr


def traced(trace: Path, key: str) -> list[dict[str, Any]]:
    """The trace's events that carry ``key``, in order."""
    lines = trace.read_text().splitlines() if trace.exists() else []
    events = [json.loads(line) for line in lines if line.strip()]
    return [e for e in events if key in e]


def test_sim_bus_with_the_simavr_board_is_scanned_and_stops_cleanly(
        simavr_build: None, capsys: pytest.CaptureFixture[str]) -> None:
    proc, path = start_sim_bus("--pty", "--board", "simavr", robot="scara")
    found = []
    try:
        assert path.startswith("/dev/"), path
        # in process, so with the tests' reply margin (the library's 10 ms is for a host
        # that runs little else: a scan subprocess beside simavr on two loaded cores
        # missed servo 1); every absent ID costs a timeout, so two short ranges
        for ids in ("0-4", "98-102"):
            code, out, err = run_cli(capsys, "bus", "scan", path, "--ids", ids)
            assert code == 0, err
            found += [line.split() for line in out.splitlines()
                      if line.strip().startswith("ID")]
    finally:
        stop_sim_bus(proc)                     # SIGTERM: status 0, nothing on stderr
    assert [(int(f[1]), int(f[3])) for f in found] == [
        (1, 12), (2, 12), (3, 12), (BOARD_ID, BOARD_MODEL_NUMBER)]


def test_move_drives_the_servos_and_the_traced_axis_settles_within_1_mm(
        scara_board: tuple[FirmwareBoard, Recorder, Path],
        capsys: pytest.CaptureFixture[str]) -> None:
    board, recorder, trace = scara_board
    goal = (20.0, -30.0, 60.0, 10.0)          # degrees, and l5 from 20 mm to 60 mm
    code, _, err = run_cli(capsys, "move", "scara", "--to", *map(str, goal),
                           "--bus", board.path, "--period", "2.0", "--gripper", "20")
    assert code == 0, err
    # then the gripper: 20 of 80 mm, linear: 45°, 600 + 1800 · 45 / 180 µs on the pin
    pulses = poll(lambda: traced(trace, "gripper_us"),
                  lambda e: bool(e) and abs(e[-1]["gripper_us"] - 1050) <= 1,
                  "the gripper pulse on the pin")
    assert abs(pulses[-1]["gripper_us"] - 1050) <= 1
    unit = np.radians(300 / 1024)             # an AX-12A's position unit
    q = poll(recorder.sim.joint_positions, lambda q: np.allclose(
        q[[0, 1, 3]], np.radians([20, -30, 10]), atol=1.5 * unit), "the servos")
    assert np.allclose(q[[0, 1, 3]], np.radians([20, -30, 10]), atol=1.5 * unit)
    # the axis as the simulated chip's pins moved it, not as its sensor reports it:
    # the last second of measurements (50, one each 20 ms) all within ±1 mm of 60 mm
    def last_second() -> list[float]:
        return [e["axis_mm"] for e in traced(trace, "axis_mm")[-50:]]
    lengths = poll(last_second, lambda v: len(v) == 50 and max(abs(x - 60.0) for x in v) <= 1.0,
                   "the traced axis length (mm)")
    assert max(abs(x - 60.0) for x in lengths) <= 1.0
    assert traced(trace, "axis_mm")[0]["axis_mm"] == pytest.approx(20.0, abs=0.5)


def test_the_gripper_pulse_measured_in_cycles_is_the_calibrations_width(
        scara_board: tuple[FirmwareBoard, Recorder, Path]) -> None:
    board, _, trace = scara_board
    with Arm.connect("scara", board.path) as arm:
        arm.torque(True)
        arm.gripper(0.020)                      # 20 of 80 mm, linear: 45°
        assert arm.link.read_value(BOARD_ID, GRIPPER_GOAL, 1) == 45
        width_us = 600 + (2400 - 600) * 45 // 180           # the calibration: 1050 µs
        assert arm.link.read_value(BOARD_ID, GRIPPER_PULSE, 2) == width_us
        pulses = poll(lambda: traced(trace, "gripper_cycles"),
                      lambda e: bool(e) and e[-1]["gripper_cycles"] > 0, "a gripper pulse")
        assert abs(pulses[-1]["gripper_cycles"] - width_us * CYCLES_PER_US) <= CYCLES_PER_US
        arm.torque(False)                       # the PWM off: the pulses stop
        assert arm.link.read_value(BOARD_ID, GRIPPER_PULSE, 2) == 0
        off = poll(lambda: traced(trace, "gripper_cycles"),
                   lambda e: e[-1]["gripper_cycles"] == 0, "the pulses stopping")
        assert off[-1]["gripper_us"] == 0


def latencies(trace: Path) -> list[int]:
    """Each READ of the board's latency in cycles, every one of them: those that meet the
    axis' control step after an echo included."""
    return [e["read_latency_cycles"] for e in traced(trace, "read_latency_cycles")]


def test_a_read_of_the_board_is_answered_within_the_return_delay_budget(
        scara_board: tuple[FirmwareBoard, Recorder, Path]) -> None:
    board, _, trace = scara_board
    with Arm.connect("scara", board.path) as arm:
        for _ in range(40):
            arm.link.read_value(BOARD_ID, PRESENT, 2)
        count = len(latencies(trace))
        delay = 150                                   # 300 µs
        arm.link.write_value(BOARD_ID, RETURN_DELAY, delay, 1)
        try:
            for _ in range(20):
                arm.link.read_value(BOARD_ID, PRESENT, 2)
        finally:
            arm.link.write_value(BOARD_ID, RETURN_DELAY, 0, 1)
    fast = latencies(trace)[:count]
    assert len(fast) >= 40
    assert max(fast) <= BUDGET_CYCLES                 # return delay 0: within the budget
    delayed = latencies(trace)[count:count + 20]
    assert len(delayed) == 20
    held = 2 * delay * CYCLES_PER_US
    assert min(delayed) >= held                       # never before the delay ...
    assert max(delayed) <= held + BUDGET_CYCLES       # ... nor later than its budget


def test_the_dynamixel_sdk_pings_the_servos_and_the_board_through_it(
        scara_board: tuple[FirmwareBoard, Recorder, Path]) -> None:
    dx: Any = pytest.importorskip("dynamixel_sdk")
    from sdk_testutils import Port, retried
    from test_bus_sdk_interop import check
    board, _, _ = scara_board
    port = Port(board.path)
    assert port.openPort() and port.setBaudRate(1_000_000)
    ph = dx.PacketHandler(1.0)
    try:
        sdk_pings_the_scara_and_its_board(port, ph)
        value, result, error = retried(ph.read1ByteTxRx, port, BOARD_ID, TORQUE_ENABLE)
        check(result, error)
        assert value == 0
    finally:
        port.closePort()


def test_the_legacy_jumper_runs_the_byte_protocol_and_the_joints_move(simavr_build: None
                                                                     ) -> None:
    servos = build_bus("scara", legacy=True, board=False)     # at status return level 1
    with FirmwareBoard(servos, "simavr", legacy=True, axis_start=0.020,
                       startup=STARTUP) as board:
        with Arm.connect("scara", f"legacy+{board.path}") as arm:   # 115200 baud, 'P'..
            assert not arm.drives_axis
            goal = np.array([0.3, -0.2, 0.020, 0.1])      # l5 stays (the old protocol)
            report = arm.move_to(goal, 0.8, settle=DEADLINE)
            assert report.arrived, report.summary()
        # arrived is a reading within the servos' tolerance and not swinging through it;
        # the first joint (0.3 kg·m² on the soft compliance ramp) may still ring about
        # its goal by 2 units for a second after it (the CI box read it 2 units out), so
        # the servos are looked at once the simulated arm has come to rest
        sim: Any = servos
        rest = poll(lambda: sim.joint_positions() if sim.physics.resting() else None,
                    lambda q: q is not None, "the SCARA coming to rest after its move")
        unit = np.radians(300 / 1024)
        assert np.allclose(rest[[0, 1, 3]], goal[[0, 1, 3]], atol=1.5 * unit)
        assert board.close() == 0, board.stderr
