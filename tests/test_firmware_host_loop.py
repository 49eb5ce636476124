"""The firmware's host build in the loop: the C board program on a pty in front of the
simulated servos (armlab's servers, without the Python board), driven by armlab's CLI,
the Arm driver, the legacy link and ROBOTIS's dynamixel-sdk, as a lab would drive the
real board. The Arm driver's tests (a move that arrives, streamed moves under bus faults)
run on the ATmega2560 image on simavr too (its other tests: test_firmware_simavr.py).

Expected values come from ROBOTIS's manuals (model numbers, addresses), the project's
board (ID 100, model number 2816, lengths in 0.1 mm, the gripper 0..180° onto its pulse
registers 600..2400 µs, the axis' ±1 mm settling) and the model files (which servo sits
at which ID, the SCARA's l5 at 20 mm at home). What the board forwards is checked where
the servos are: a recorder between the board and them keeps every packet it passed on.
"""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from armlab.app import cmd_simbus
from armlab.app.cmd_simbus import build_bus
from armlab.bus import Arm, BusError, DriverError, open_bus
from armlab.bus.errors import FirmwareError
from armlab.bus.protocol import Instruction
from armlab.bus.sim import Faults, FaultyBus, SimBus, firmware
from armlab.bus.sim.firmware import FirmwareBoard, board_command
from armlab.model import load_model
from armlab_testutils import run_cli
from bus_testutils import (
    DEADLINE,
    REPLY_MARGIN,
    STARTUP,
    Recorder,
    poll,
    start_sim_bus,
    stop_sim_bus,
)
from firmware_testutils import build, sdk_pings_the_scara_and_its_board

BOARD_ID, BOARD_MODEL_NUMBER = 100, 2816                    # the project's board
GOAL, PRESENT, MOVING = 30, 36, 46                          # servo and board alike
TORQUE_ENABLE, GRIPPER_GOAL, GRIPPER_PULSE = 24, 34, 44     # board registers
SCARA = load_model("scara")
SCARA_IDS = (1, 2, 3)                                       # scara.toml: three AX-12A
AX_UNIT = np.radians(300 / 1024)                            # rad per AX-12A position unit
# the board's wait for a servo: half the client's (both hang guards on a loaded machine),
# so a late servo reply is still bridged and the client's next packet finds the board free
BRIDGE_WAIT = ("--reply-timeout-us", str(round(REPLY_MARGIN / 2 * 1e6)))


@pytest.fixture(scope="module")
def host_build() -> None:
    build("host")


def syncs(recorder: Recorder) -> list[dict[int, bytes]]:
    """Every SYNC_WRITE that reached the servos, as {ID: its portion}."""
    out = []
    for _, code, params in recorder.packets:
        if code == Instruction.SYNC_WRITE:
            step = params[1] + 1
            out.append({params[k]: params[k + 1:k + step] for k in range(2, len(params), step)})
    return out


def board_options(kind: str) -> tuple[str, ...]:
    """The command-line extras of a board program: the host build's bridge wait (above);
    the simavr harness pauses its simulated time while the servos answer instead."""
    if kind == "simavr":
        build("avr")
        build("harness")
        return ()
    build("host")
    return BRIDGE_WAIT


@pytest.fixture
def scara_board(host_build: None) -> Iterator[tuple[FirmwareBoard, Recorder]]:
    """The host build in front of the SCARA's servos (paced at 1 Mbps), l5 at home."""
    recorder = Recorder(SimBus(SCARA, pace=True, board=False))
    with FirmwareBoard(recorder, "firmware", axis_start=0.020, extra=BRIDGE_WAIT,
                       startup=STARTUP) as board:
        yield board, recorder
        assert board.close() == 0, board.stderr


# --------------------------------------------------------------------------------------
# What cannot be found, built or started: one line naming it
# --------------------------------------------------------------------------------------

def test_the_cli_offers_the_launchers_boards() -> None:
    assert cmd_simbus.BOARDS == firmware.BOARDS == ("python", *firmware.PROGRAMS)


def test_a_board_program_needs_a_pty(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, "sim-bus", "scara", "--tcp", "0", "--board", "firmware")
    assert code == 2 and out == ""
    assert err.strip() == ("armlab: error: --board firmware serves on a pty (the board "
                           "program opens its own): use --pty, not --tcp")


def test_missing_firmware_sources_are_named(tmp_path: Any,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ARMLAB_FIRMWARE", str(tmp_path))
    with pytest.raises(FirmwareError) as info:
        board_command("firmware")
    assert str(info.value) == (f"no firmware sources at {tmp_path} ($ARMLAB_FIRMWARE): set "
                               f"ARMLAB_FIRMWARE to the repository's firmware folder")


def test_a_missing_tool_is_named_in_one_line(tmp_path: Any, monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "Makefile").write_text("host:\n\ttrue\n")      # sources, nothing built
    monkeypatch.setenv("ARMLAB_FIRMWARE", str(tmp_path))
    monkeypatch.setenv("PATH", str(tmp_path))                    # no make, no gcc
    code, out, err = run_cli(capsys, "sim-bus", "scara", "--pty", "--board", "firmware")
    assert code != 0 and out == ""
    assert err.strip() == ("armlab: error: cannot build the firmware's host build: make is not "
                           "installed (not on PATH)")
    assert len(err.strip().splitlines()) == 1


# --------------------------------------------------------------------------------------
# The CLI: sim-bus --board firmware, bus scan, move
# --------------------------------------------------------------------------------------

@pytest.mark.slow    # board programs and servers on ptys
def test_sim_bus_with_the_firmware_board_answers_and_stops_cleanly(
        host_build: None, capsys: pytest.CaptureFixture[str]) -> None:
    proc, path = start_sim_bus("--pty", "--board", "firmware", robot="scara")
    try:
        assert path.startswith("/dev/"), path
        for device, number in ((1, 12), (BOARD_ID, BOARD_MODEL_NUMBER)):
            code, out, err = run_cli(capsys, "bus", "ping", path, str(device))
            assert code == 0, err
            assert f"model {number}" in out
    finally:
        stop_sim_bus(proc)                     # SIGTERM: status 0, nothing on stderr


@pytest.mark.slow    # board programs and servers on ptys
def test_bus_scan_finds_the_servos_and_the_board(
        scara_board: tuple[FirmwareBoard, Recorder], capsys: pytest.CaptureFixture[str]
        ) -> None:
    board, _ = scara_board
    found = []
    for ids in ("0-4", "98-102"):              # every absent ID costs a timeout
        code, out, err = run_cli(capsys, "bus", "scan", board.path, "--ids", ids)
        assert code == 0, err
        found += [line.split() for line in out.splitlines() if line.strip().startswith("ID")]
    assert [(int(f[1]), int(f[3])) for f in found] == [
        (1, 12), (2, 12), (3, 12), (BOARD_ID, BOARD_MODEL_NUMBER)]


@pytest.mark.slow    # board programs and servers on ptys
def test_move_sends_the_servos_and_the_prismatic_axis_in_one_sync_write(
        scara_board: tuple[FirmwareBoard, Recorder], capsys: pytest.CaptureFixture[str]
        ) -> None:
    board, recorder = scara_board
    goal = (20.0, -30.0, 60.0, 10.0)          # degrees, and l5 from 20 mm to 60 mm
    code, out, err = run_cli(capsys, "move", "scara", "--to", *map(str, goal),
                             "--bus", board.path, "--period", "2.0", "--gripper", "20")
    assert code == 0, err
    assert out.endswith("gripper: 20.0 mm\n"), out
    # every streamed sample reached the servos as one packet with all four portions
    assert syncs(recorder) and all(set(s) == {*SCARA_IDS, BOARD_ID} for s in syncs(recorder))
    assert int.from_bytes(syncs(recorder)[-1][BOARD_ID][:2], "little") == 600   # 0.1 mm
    sim = recorder.sim
    q = poll(sim.joint_positions, lambda q: np.allclose(
        q[[0, 1, 3]], np.radians([20, -30, 10]), atol=1.5 * AX_UNIT), "the servos")
    assert np.allclose(q[[0, 1, 3]], np.radians([20, -30, 10]), atol=1.5 * AX_UNIT)
    with Arm.connect("scara", board.path) as arm:     # the board's own sensor, settled
        length = poll(lambda: arm.link.read_value(BOARD_ID, PRESENT, 2),
                      lambda v: abs(v - 600) <= 10, "the board's present length")
        assert abs(length - 600) <= 10                                   # ±1 mm
        assert arm.link.read_value(BOARD_ID, GOAL, 2) == 600
        # then the gripper: 20 of 80 mm, linear: 45°, 600 + 1800 · 45 / 180 µs
        assert arm.link.read_value(BOARD_ID, GRIPPER_GOAL, 1) == 45
        assert arm.link.read_value(BOARD_ID, GRIPPER_PULSE, 2) == 1050


# --------------------------------------------------------------------------------------
# The Arm driver
# --------------------------------------------------------------------------------------

@pytest.mark.slow    # board programs and servers on ptys
@pytest.mark.parametrize("kind", ["firmware", "simavr"])
def test_the_arm_moves_through_the_board_and_arrives(kind: str) -> None:
    # the host build and the ATmega2560 image alike
    recorder = Recorder(SimBus(SCARA, pace=True, board=False))
    with FirmwareBoard(recorder, kind, axis_start=0.020, extra=board_options(kind),
                       startup=STARTUP) as board:
        moves_and_arrives(board, recorder)
        assert board.close() == 0, board.stderr


def moves_and_arrives(board: FirmwareBoard, recorder: Recorder) -> None:
    goal = np.array([-0.3, 0.4, 0.080, -0.2])          # l5 20 → 80 mm
    with Arm.connect("scara", board.path) as arm:
        assert arm.drives_axis and arm.link.model_number(BOARD_ID) == BOARD_MODEL_NUMBER
        assert abs(arm.joints()[2] - 0.020) <= 2e-3      # the sensor, at power-up
        report = arm.move_to(goal, 0.8, fit=True, settle=DEADLINE)
        assert report.arrived, report.summary()
        poll(lambda: arm.link.read_value(BOARD_ID, MOVING, 1), lambda v: v == 0,
             "the board's moving flag")            # the PI loop settles within ±1 mm
        # one SRF05 reading carries 0.3 mm of noise and the loop dithers about its goal:
        # the mean of ten readings, 25 ms apart (the sensor's period is 20 ms)
        lengths: list[float] = []
        while len(lengths) < 10:
            lengths.append(arm.joints()[2])
            time.sleep(0.025)
        assert abs(np.mean(lengths) - 0.080) <= 1e-3, lengths
    # on the physics a servo may still swing in to its rest (CI: 2 units past, just then)
    q = poll(recorder.sim.joint_positions, lambda q: np.allclose(
        q[[0, 1, 3]], goal[[0, 1, 3]], atol=1.5 * AX_UNIT), "the servos at rest")
    assert np.allclose(q[[0, 1, 3]], goal[[0, 1, 3]], atol=1.5 * AX_UNIT)


@pytest.mark.slow    # board programs and servers on ptys
def test_the_gripper_pulse_follows_the_goal_angle(
        scara_board: tuple[FirmwareBoard, Recorder]) -> None:
    board, _ = scara_board
    with Arm.connect("scara", board.path) as arm:
        assert arm.link.read_value(BOARD_ID, GRIPPER_PULSE, 2) == 0    # torque off: none
        arm.torque(True)
        arm.gripper(0.020)                      # 20 of 80 mm, linear: 45°
        assert arm.link.read_value(BOARD_ID, GRIPPER_GOAL, 1) == 45
        pulse = poll(lambda: arm.link.read_value(BOARD_ID, GRIPPER_PULSE, 2),
                     lambda v: v == 1050, "gripper pulse")    # 600 + 1800 · 45 / 180
        assert pulse == 1050
        arm.torque(False)
        assert arm.link.read_value(BOARD_ID, GRIPPER_PULSE, 2) == 0


@pytest.mark.slow    # board programs and servers on ptys
@pytest.mark.parametrize("kind", ["firmware", "simavr"])
def test_streamed_moves_with_bus_faults_arrive_and_the_board_keeps_bridging(
        kind: str) -> None:
    # 5 % of packets lost and 1 % corrupted each way, 2 % of replies 5 ms late, between
    # the board and the servos (the board's own answers are not touched); the host build
    # and the ATmega2560 image alike
    faults = Faults(drop=0.05, corrupt=0.01, delay=0.02, seed=5)
    servos = FaultyBus(SimBus(load_model("puma"), pace=True, board=False), faults)
    with FirmwareBoard(servos, kind, extra=board_options(kind), startup=STARTUP) as board:
        outcomes = []
        with Arm.connect("puma", board.path) as arm:
            for goal in (np.radians([20, 15, -25, 30, -20, 40]),
                         np.radians([-15, -10, 20, -25, 35, -30])):
                try:
                    report = arm.move_to(goal, 0.8, settle=DEADLINE)
                except (DriverError, BusError) as exc:
                    assert "servo" in str(exc), exc
                    outcomes.append("error")
                    continue
                assert report.arrived, report.summary()
                outcomes.append("arrived")
            assert arm.link.stats.retries > 0           # the faults were met
            assert arm.link.model_number(BOARD_ID) == BOARD_MODEL_NUMBER
            assert arm.link.model_number(1) == 12       # still bridging
        assert "arrived" in outcomes, outcomes
        assert servos.stats.dropped_instructions + servos.stats.dropped_replies > 0
        assert board.close() == 0, board.stderr


# --------------------------------------------------------------------------------------
# The legacy mode, with armlab's legacy link
# --------------------------------------------------------------------------------------

@pytest.mark.slow    # board programs and servers on ptys
def test_the_legacy_mode_moves_the_revolute_joints(host_build: None) -> None:
    servos = build_bus("scara", legacy=True, board=False)
    with FirmwareBoard(servos, "firmware", legacy=True, axis_start=0.020, extra=BRIDGE_WAIT,
                       startup=STARTUP) as board:
        with Arm.connect("scara", f"legacy+{board.path}") as arm:
            assert not arm.drives_axis
            q = arm.joints()
            assert np.isnan(q[2]) and np.allclose(q[[0, 1, 3]], 0.0, atol=AX_UNIT)
            goal = np.array([0.3, -0.2, 0.020, 0.1])      # l5 stays (the old protocol)
            report = arm.move_to(goal, 0.8, settle=DEADLINE)
            assert report.arrived, report.summary()
        sim: Any = servos        # on the physics a servo may still swing in to its rest
        q = poll(sim.joint_positions, lambda q: np.allclose(
            q[[0, 1, 3]], goal[[0, 1, 3]], atol=1.5 * AX_UNIT), "the servos at rest")
        assert np.allclose(q[[0, 1, 3]], goal[[0, 1, 3]], atol=1.5 * AX_UNIT)
        assert board.close() == 0, board.stderr


# --------------------------------------------------------------------------------------
# ROBOTIS's dynamixel-sdk, unmodified, through the board
# --------------------------------------------------------------------------------------

@pytest.mark.slow    # board programs and servers on ptys
def test_the_dynamixel_sdk_pings_reads_and_sync_writes_through_the_board(
        scara_board: tuple[FirmwareBoard, Recorder]) -> None:
    dx: Any = pytest.importorskip("dynamixel_sdk")
    from sdk_testutils import Port, retried
    from test_bus_sdk_interop import check
    board, recorder = scara_board
    port = Port(board.path)
    assert port.openPort() and port.setBaudRate(1_000_000)
    ph = dx.PacketHandler(1.0)
    try:
        sdk_pings_the_scara_and_its_board(port, ph)
        for servo_id in (*SCARA_IDS, BOARD_ID):
            check(*retried(ph.write1ByteTxRx, port, servo_id, TORQUE_ENABLE, 1))
        goals = {1: 562, 2: 462, 3: 542, BOARD_ID: 500}    # the board's: 50 mm
        group = dx.GroupSyncWrite(port, ph, GOAL, 2)
        for servo_id, goal in goals.items():
            assert group.addParam(servo_id, [dx.DXL_LOBYTE(goal), dx.DXL_HIBYTE(goal)])
        assert group.txPacket() == dx.COMM_SUCCESS
        for servo_id, goal in goals.items():
            value, result, error = retried(ph.read2ByteTxRx, port, servo_id, GOAL)
            check(result, error)
            assert value == goal
        assert set(syncs(recorder)[-1]) == set(goals)   # forwarded whole
        length = poll(lambda: retried(ph.read2ByteTxRx, port, BOARD_ID, PRESENT)[0],
                      lambda v: abs(v - 500) <= 10, "the board's present length")
        assert abs(length - 500) <= 10
    finally:
        port.closePort()


# --------------------------------------------------------------------------------------
# The program itself: its EEPROM file, its signals, its bad arguments
# --------------------------------------------------------------------------------------

RETURN_DELAY, LOWER_LIMIT = 5, 6                # board EEPROM registers


@pytest.mark.slow    # board programs and servers on ptys
def test_the_nv_file_keeps_the_eeprom_across_runs(host_build: None, tmp_path: Any) -> None:
    nv = tmp_path / "board.nv"

    def run() -> FirmwareBoard:
        return FirmwareBoard(SimBus(SCARA, board=False), "firmware", axis_start=0.020,
                             extra=("--nv", str(nv)), startup=STARTUP)

    with run() as board, open_bus(board.path) as bus:
        assert bus.read_value(BOARD_ID, LOWER_LIMIT, 2) == 200      # factory: 20 mm
        bus.write_value(BOARD_ID, LOWER_LIMIT, 300, 2)
        bus.write_value(BOARD_ID, RETURN_DELAY, 10, 1)              # 20 µs
    assert nv.stat().st_size == 4096                                     # the Mega's EEPROM
    with run() as board, open_bus(board.path) as bus:
        assert bus.read_value(BOARD_ID, LOWER_LIMIT, 2) == 300
        assert bus.read_value(BOARD_ID, RETURN_DELAY, 1) == 10
    nv.write_bytes(bytes(4096))                  # a corrupt image: factory values
    with run() as board, open_bus(board.path) as bus:
        assert bus.read_value(BOARD_ID, LOWER_LIMIT, 2) == 200


@pytest.mark.slow    # board programs and servers on ptys
def test_sigint_ends_the_program_with_status_0(host_build: None) -> None:
    board = FirmwareBoard(SimBus(SCARA, board=False), "firmware", startup=STARTUP)
    try:
        board.process.send_signal(signal.SIGINT)
        assert board.process.wait(timeout=DEADLINE) == 0
    finally:
        board.close()


@pytest.mark.slow    # starts the program
@pytest.mark.parametrize(("args", "status", "message"), [
    (["--axis-start", "500"], 2, "--axis-start must be a length in 10..210 mm; got: 500"),
    (["--reply-timeout-us", "0"], 2,
     "--reply-timeout-us must be a whole number of us in 1..10000000; got: 0"),
    (["--speed", "3"], 2, "unknown option: --speed"),
    (["--nv"], 2, "a value is missing after: --nv"),
    ([], 2, "--bus PATH is required (the servo bus's device)"),
])
def test_bad_arguments_are_named_in_one_line(host_build: None, args: list[str], status: int,
                                             message: str, tmp_path: Any) -> None:
    (program,) = board_command("firmware")
    bus = [] if not args or args[0] == "--nv" else ["--bus", "/dev/null"]
    done = subprocess.run([program, *bus, *args], capture_output=True, text=True,
                          timeout=DEADLINE, check=False)
    assert done.returncode == status and done.stdout == ""
    assert done.stderr.splitlines()[0] == f"armlab-board: {message}"


@pytest.mark.slow    # starts the program
def test_a_bus_that_cannot_be_opened_is_named(host_build: None, tmp_path: Any) -> None:
    missing = tmp_path / "no-such-tty"
    with pytest.raises(FirmwareError) as info:
        FirmwareBoard(SimBus(SCARA, board=False), "firmware", startup=STARTUP,
                      extra=("--nv", str(tmp_path)))      # a folder is no NV file
    assert str(info.value).startswith("armlab-board exited with status 1: armlab-board: "
                                      f"cannot use the NV file {tmp_path}: ")
    (program,) = board_command("firmware")
    done = subprocess.run([program, "--bus", str(missing)], capture_output=True, text=True,
                          timeout=DEADLINE, check=False)
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr.strip() == (f"armlab-board: cannot open the servo bus {missing}: "
                                   f"No such file or directory")
