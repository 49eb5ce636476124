"""``armlab bus status`` and ``armlab bus clear`` from the command line (in-process through
``main``). A fresh ``sim://`` arm is healthy; the overload runs on a simulated arm served
over TCP in a thread, caused through the command line itself: the shoulder's torque limit
written far below what holding the arm needs, so its physical servo trips and shuts down
(ROBOTIS's e-Manual: the overload bit, the torque limit dropped to 0)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest

from armlab.bus.legacy import LEGACY_NOTICE
from armlab.model import load_model
from armlab_testutils import run_cli
from bus_testutils import Tcp, poll, serve_tcp

PUMA = load_model("puma")
MODELS = {j.servo.bus_id: j.servo.model.model for j in PUMA.joints if j.servo is not None}


@pytest.fixture
def tcp_puma() -> Iterator[Tcp]:
    yield from serve_tcp("puma")


def _json(capsys: pytest.CaptureFixture[str], *argv: str) -> Any:
    code, out, err = run_cli(capsys, *argv, "--json")
    assert (code, err) == (0, ""), err
    return json.loads(out)


def _error(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    code, out, err = run_cli(capsys, *argv)
    assert (code, out) == (2, ""), (code, out, err)
    assert err.startswith("armlab: error: ") and err.count("\n") == 1, err
    return err


def test_status_of_a_robot_lists_every_device_in_one_row(
        capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, "bus", "status", "sim://puma", "--robot", "puma")
    assert (code, err) == (0, "")
    lines = out.splitlines()
    assert lines[0] == f"sim://puma: {len(MODELS) + 1} device(s)"
    assert lines[1].split() == ["ID", "model", "temp", "voltage", "load", "torque", "limit",
                                "errors"]
    rows = {int(line.split()[0]): line.split() for line in lines[2:]}
    assert sorted(rows) == [*sorted(MODELS), 100]
    for sid, model in MODELS.items():
        cells = rows[sid]
        assert cells[1] == model and f"{PUMA.supply_voltage:.1f}" in cells
        assert cells[-1] == "—" and "on" in cells        # no error bit; torque on
    data = _json(capsys, "bus", "status", "sim://puma", "--ids", "2,100")
    assert [(d["id"], d["model"], d["errors"]) for d in data["devices"]] == [
        (2, MODELS[2], []), (100, "armlab-board", [])]
    assert data["devices"][1]["temperature_c"] is None      # the board has no sensor


@pytest.mark.slow
def test_an_overload_is_shown_by_name_and_cleared(capsys: pytest.CaptureFixture[str],
                                                  tcp_puma: Tcp) -> None:
    url = tcp_puma.url
    code, _, _ = run_cli(capsys, "bus", "write", url, "2", "torque_limit", "5")
    assert code == 0

    def shoulder() -> Any:
        return _json(capsys, "bus", "status", url, "--ids", "2")["devices"][0]

    row = poll(shoulder, lambda r: r["errors"] == ["overload"], "no overload shown")
    assert row["torque_limit"] == 0 and row["shut_down"] is True
    code, out, _ = run_cli(capsys, "bus", "status", url, "--ids", "1-3")
    assert code == 0
    assert out.splitlines()[3].endswith("overload (shut down: torque limit 0)")
    code, out, err = run_cli(capsys, "bus", "clear", url, "2")
    assert (code, err) == (0, "")
    assert out.startswith("ID 2: cleared (overload); torque limit 1023, torque on")
    assert tcp_puma.sim.devices[2].value("torque_limit") == 1023
    assert shoulder()["errors"] == []


def test_clear_says_when_there_is_nothing_to_clear(capsys: pytest.CaptureFixture[str]) -> None:
    data = _json(capsys, "bus", "clear", "sim://puma", "1")
    assert (data["cleared"], data["wrote"]) == (True, [])
    assert data["summary"] == "ID 1: no error and not shut down: nothing to clear"


@pytest.mark.parametrize(("argv", "words"), [
    (["status", "sim://puma", "--ids", "1-x"], ["--ids", "'1-x'"]),
    (["status", "sim://puma", "--ids", "300"], ["--ids", "0..253"]),
    (["status", "sim://puma", "--robot", "nosuch"], ["nosuch"]),
    (["clear", "sim://puma", "100"], ["ID 100", "no torque limit"]),
    (["clear", "sim://puma", "42"], ["servo 42", "no reply"]),
    (["status", "legacy+sim://puma"], [LEGACY_NOTICE[:40]]),
])
def test_bad_input_is_one_line(capsys: pytest.CaptureFixture[str], argv: list[str],
                               words: list[str]) -> None:
    err = _error(capsys, "bus", *argv)
    for word in words:
        assert word in err


@pytest.mark.slow
def test_scan_and_ping_name_a_servo_an_overload_shut_down(
        capsys: pytest.CaptureFixture[str], tcp_puma: Tcp) -> None:
    url = tcp_puma.url
    assert run_cli(capsys, "bus", "write", url, "2", "torque_limit", "5")[0] == 0
    poll(lambda: _json(capsys, "bus", "status", url, "--ids", "2")["devices"][0]["errors"],
         lambda errors: errors == ["overload"], "no overload shown")
    found = _json(capsys, "bus", "scan", url, "--ids", "1-3")["found"]
    assert [(f["id"], f["model"]) for f in found] == [(1, "AX-12A"), (2, "RX-64"),
                                                       (3, "RX-28")]
    code, out, err = run_cli(capsys, "bus", "ping", url, "2")
    assert (code, err) == (0, "")
    assert out == "ID 2: model 64 (RX-64), overload error\n"
