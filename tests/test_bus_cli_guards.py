"""``armlab bus write`` says what an EEPROM or limit write changes, confirms an ID write
by pinging both IDs and refuses a taken ID; ``armlab move`` refuses a servo whose EEPROM
contradicts the model; Ctrl-C during ``armlab move`` holds the arm and says so."""

from __future__ import annotations

import itertools
import json
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import numpy as np
import pytest

from armlab.bus import Arm, Instruction
from armlab.bus.conversions import JointMap
from armlab_testutils import run_cli
from bus_testutils import DEADLINE, STARTUP, Tcp, serve_tcp


@pytest.fixture
def tcp_puma() -> Iterator[Tcp]:
    yield from serve_tcp("puma")


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    return run_cli(capsys, *argv)


def test_an_eeprom_write_warns_with_the_values_before_and_after(
        capsys: pytest.CaptureFixture[str], tcp_puma: Tcp) -> None:
    code, out, err = run(capsys, "bus", "write", tcp_puma.url, "3", "return_delay", "0")
    assert (code, out) == (0, "ID 3 return_delay ← 0\n"), err
    assert err == ("armlab: warning: ID 3 return_delay (address 5, EEPROM, kept over a "
                   "power cycle): 250 → 0\n")


def test_a_limit_write_warns_and_says_what_the_servo_now_accepts(
        capsys: pytest.CaptureFixture[str], tcp_puma: Tcp) -> None:
    sim = tcp_puma.sim.devices[2]
    cw, ccw = sim.value("cw_angle_limit"), sim.value("ccw_angle_limit")
    code, _, err = run(capsys, "bus", "write", tcp_puma.url, "2", "ccw_angle_limit", "1023")
    assert code == 0, err
    lines = err.splitlines()
    assert lines == [
        f"armlab: warning: ID 2 ccw_angle_limit (address 8, EEPROM, kept over a power "
        f"cycle): {ccw} → 1023",
        f"armlab: warning: ID 2 now accepts goal positions {cw}..1023; armlab move refuses "
        f"a servo whose range is narrower than its joint's limits (a wider one is fine: the "
        f"driver keeps the model's)"]
    code, _out, err = run(capsys, "bus", "write", tcp_puma.url, "2", "torque_limit", "500")
    assert err == ("armlab: warning: ID 2 torque_limit (address 34, until a power cycle): "
                   "1023 → 500\n")
    data = json.loads(run(capsys, "bus", "write", tcp_puma.url, "2", "cw_angle_limit", "0",
                          "--json")[1])
    assert data["before"] == cw and data["value"] == 0 and len(data["warnings"]) == 2


def test_wheel_mode_written_then_move_refuses_naming_servo_and_registers(
        capsys: pytest.CaptureFixture[str], tcp_puma: Tcp) -> None:
    url = tcp_puma.url
    run(capsys, "bus", "write", url, "2", "cw_angle_limit", "0")
    code, _, err = run(capsys, "bus", "write", url, "2", "ccw_angle_limit", "0")
    assert code == 0 and "both angle limits 0 is wheel mode" in err
    before = len(tcp_puma.recorder.writes())
    code, out, err = run(capsys, "move", "puma", "--to", "10", "0", "0", "0", "0", "0",
                         "--bus", url)
    assert (code, out) == (2, "") and err.count("\n") == 1, err
    assert "servo 2: cw_angle_limit = 0, ccw_angle_limit = 0 (addresses 6, 8) is wheel " \
           "mode" in err
    assert len(tcp_puma.recorder.writes()) == before          # the move sent nothing


def test_narrowed_limits_then_move_refuses(capsys: pytest.CaptureFixture[str],
                                          tcp_puma: Tcp) -> None:
    run(capsys, "bus", "write", tcp_puma.url, "5", "ccw_angle_limit", "600")
    code, _, err = run(capsys, "move", "puma", "--to", "0", "0", "0", "0", "10", "0",
                       "--bus", tcp_puma.url)
    assert code == 2
    assert "servo 5: ccw_angle_limit (address 8) = 600 is narrower than the joint's " \
           "limits" in err


def test_an_id_write_is_confirmed_by_pinging_both_ids(
        capsys: pytest.CaptureFixture[str], tcp_puma: Tcp) -> None:
    code, out, err = run(capsys, "bus", "write", tcp_puma.url, "6", "id", "9")
    assert code == 0, err
    assert out == "ID 6 id ← 9: ID 9 answers, ID 6 no longer does\n"
    assert err == ("armlab: warning: ID 6 id (address 3, EEPROM, kept over a power cycle): "
                   "6 → 9\n")
    assert tcp_puma.sim.devices[6].value("id") == 9          # the servo built as ID 6
    pings = [p[0] for p in tcp_puma.recorder.packets if p[1] == Instruction.PING]
    # 9 free? then, after the write, 9 (there now) and 6 (gone; retried, no reply)
    assert [sid for sid, _ in itertools.groupby(pings)] == [9, 6]
    data = json.loads(run(capsys, "bus", "write", tcp_puma.url, "9", "id", "6", "--json")[1])
    assert data["id_change"] == {"old": 9, "new": 6, "new_answers": True,
                                 "old_answers": False}


def test_an_id_another_device_has_is_refused_unless_forced(
        capsys: pytest.CaptureFixture[str], tcp_puma: Tcp) -> None:
    code, out, err = run(capsys, "bus", "write", tcp_puma.url, "2", "id", "1")
    assert (code, out) == (2, "")
    assert "ID 1 is taken: a device answers there" in err and "--force" in err
    assert "nothing was sent" in err
    assert tcp_puma.recorder.writes() == []
    assert tcp_puma.sim.devices[2].value("id") == 2


# --------------------------------------------------------------------------------------
# Ctrl-C during armlab move
# --------------------------------------------------------------------------------------

def _wait(predicate: object, what: str) -> None:
    deadline = time.monotonic() + STARTUP
    while not predicate():  # type: ignore[operator]
        assert time.monotonic() < deadline, what
        time.sleep(0.005)       # a poll's pause, not a wait for something: the deadline is


@pytest.mark.slow
def test_ctrl_c_during_move_holds_the_arm_and_says_so_in_one_line(tcp_puma: Tcp) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "armlab", "move", "puma", "--to", "60", "30", "-30", "0", "45",
         "0", "--period", "30", "--bus", tcp_puma.url],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        def streaming() -> bool:
            return sum(p[1] == Instruction.SYNC_WRITE for p in tcp_puma.recorder.packets) >= 5

        _wait(streaming, "the move never started streaming")
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=DEADLINE)
    finally:
        proc.kill()
        proc.wait()
    from armlab.app.cli import EXIT_STATUS
    assert proc.returncode == EXIT_STATUS["armlab.bus.errors.MoveStopped"], err
    assert out == ""
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert re.fullmatch(r"armlab: puma: stopped by the user \(Ctrl-C\) at sample \d+ "
                        r"\(t = [\d.]+ s\); the arm holds at theta1 = -?[\d.]+°, "
                        r"theta2 = .*, theta6 = -?[\d.]+°\n", err), err
    sim = tcp_puma.sim
    held = sim.joint_positions()
    assert np.degrees(held[0]) < 30.0                     # far from the goal: stopped
    # the hold: every servo's goal is the reported hold (not the move's goal), to the
    # message's rounding, and the loaded arm rests on it within the driver's sag tolerance
    joints = JointMap.of(sim.model)
    said = np.radians([float(v) for v in re.findall(r"= (-?[\d.]+)°", err)])
    goals = {sid: sim.devices[sid].value("goal_position") for sid in joints.servo_ids}
    reported = joints.raw_positions(said)
    assert all(abs(goals[sid] - reported[sid]) <= 1 for sid in goals), (goals, reported)
    with Arm.connect("puma", tcp_puma.url) as arm:
        tolerance = arm.sag_tolerance
    goal_q = joints.joints_from_raw(goals)
    assert np.all(np.abs(held - goal_q) <= tolerance), (held, goal_q, tolerance)
