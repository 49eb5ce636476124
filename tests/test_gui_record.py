"""The GUI's Record toggle (armlab.app.gui.session) on the simulated arm, without a browser:
what it records is read back with armlab.recording.load and, independently, with mcap's
own reader (message counts per topic, the log times of the joint states)."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armlab.app.gui.session import Session
from armlab.app.gui.view import GuiApp, serve_gui
from armlab.bus.sim import VirtualClock
from armlab.errors import InputError
from armlab.recording import messages as msg
from armlab.recording import writer as recording_writer
from bus_testutils import DEADLINE, STARTUP
from recording_testutils import mcap_read, read_back
from test_gui_session import wait_for


def puma_session(tmp_path: Path, **options: Any) -> Session:
    """The simulated PUMA on a virtual clock, its recordings in ``tmp_path/recordings``."""
    return Session("puma", connect_options={"clock": VirtualClock()},
                   record_dir=tmp_path / "recordings", **options)


@contextmanager
def served(tmp_path: Path) -> Iterator[GuiApp]:
    """The GUI on :func:`puma_session` once it is ready; stopped and closed after."""
    session = puma_session(tmp_path)
    app = serve_gui(session, port=0, open_browser=False)
    try:
        assert session.wait_ready(STARTUP), session.starting
        yield app
    finally:
        app.stop()
        session.close()


def started(session: Session) -> Path:
    """Toggle Record on and wait until the worker has attached the recording."""
    assert session.set_recording(True)
    wait_for(lambda: session.recording_started)
    assert session.recording is not None
    return session.recording


def ended(session: Session, before: int) -> str:
    """Wait for the summary of the recording that closes after ``before`` were."""
    wait_for(lambda: len(session.recorded) > before)
    assert session.worker.wait_idle(DEADLINE)
    return session.recorded[-1]


@pytest.fixture
def session(tmp_path: Path) -> Iterator[Session]:
    s = puma_session(tmp_path)
    wait_for(lambda: s.connected, STARTUP)
    yield s
    s.close()


def _move(session: Session, target: list[float]) -> np.ndarray:
    session.set_target(target)
    assert session.calculate()
    assert session.plan is not None
    plan_q = np.array(session.plan.q)
    assert session.move()
    wait_for(lambda: not session.moving)
    assert session.worker.wait_idle(DEADLINE)
    return plan_q


def test_record_on_a_move_then_off_writes_what_the_arm_did(session: Session,
                                                          tmp_path: Path) -> None:
    path = started(session)
    assert path.parent == tmp_path / "recordings" and path.name.startswith("puma-")
    assert session.message.text == f"recording to {path}"
    plan_q = _move(session, [300, -100, 200])
    assert session.message.text.startswith("arrived"), session.message
    assert session.set_recording(False)
    assert session.recording is None
    summary = ended(session, 0)
    assert summary.startswith(f"recorded {path}: ")
    assert session.message.text == summary and session.message.kind == "info"

    rec = read_back(path)
    assert rec.robot == "puma"
    assert rec.joints == tuple(j.name for j in session.robot.joints)
    # every planned sample was sent, then the goal held while the arm settled
    assert len(rec.commanded) >= len(plan_q)
    assert len(rec.trajectories) == 1
    np.testing.assert_array_equal(rec.trajectories[0].q, plan_q)
    np.testing.assert_array_equal(rec.commanded.q[-1], plan_q[-1])
    sent = rec.commanded.q
    assert any(np.array_equal(sent[k:k + len(plan_q)], plan_q)
               for k in range(len(sent) - len(plan_q) + 1))
    # the arm was read while it moved and after: it ends near the goal (its sag)
    assert len(rec.measured) > 10
    during = (rec.measured.stamp_ns >= rec.trajectories[0].stamp_ns)
    assert during.sum() > 10
    tolerance = session.worker.sag_tolerance
    assert tolerance is not None
    assert np.all(np.abs(rec.measured.q[-1] - plan_q[-1]) <= tolerance)
    assert rec.urdf.startswith("<?xml") and 'name="puma"' in rec.urdf

    bag = mcap_read(path)
    counts, times, stated = bag.counts, bag.times, bag.stated
    assert counts == stated
    assert counts[msg.COMMANDED] == len(rec.commanded)
    assert counts[msg.JOINT_STATES] == len(rec.measured)
    assert counts[msg.TF] == len(rec.measured)            # every joint read on the PUMA
    assert counts[msg.TRAJECTORY] == 1 and counts[msg.DESCRIPTION] == 1
    assert counts[msg.DIAGNOSTICS] >= 2                   # at the start and after the move
    assert sorted(times[msg.JOINT_STATES]) == rec.measured.stamp_ns.tolist()
    assert sorted(times[msg.COMMANDED]) == rec.commanded.stamp_ns.tolist()


def test_each_recording_gets_a_new_directory(session: Session) -> None:
    first = started(session)
    session.set_recording(False)
    ended(session, 0)
    second = started(session)
    session.set_recording(False)
    ended(session, 1)
    assert first != second and first.parent == second.parent
    assert read_back(first).robot == read_back(second).robot == "puma"


def _full_after(full: Callable[[], bool]) -> dict[str, Any]:
    """Recording options for a disk that fills once ``full()`` is true: free space asked
    after every write (CHECK_BYTES patched to 1 by the test)."""
    return {"free_space": lambda _: 0 if full() else 10**12}


def test_a_recording_that_stops_a_move_turns_the_toggle_off_and_says_why(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(recording_writer, "CHECK_BYTES", 1)
    holder: dict[str, Any] = {}

    def full() -> bool:          # the disk fills once the move's plan is written
        rec = holder.get("recording")
        return rec is not None and rec.counts[msg.TRAJECTORY] > 0

    s = puma_session(tmp_path, record_options=_full_after(full))
    try:
        wait_for(lambda: s.connected, STARTUP)
        path = started(s)
        holder["recording"] = s.worker._arm.recording  # type: ignore[union-attr]
        s.set_target([300, -100, 200])
        assert s.calculate() and s.move()
        summary = ended(s, 0)
        assert not s.moving and s.recording is None and not s.recording_started
        assert s.message.kind == "error"
        assert s.message.text.startswith(f"recording stopped early: {summary}")
        assert "the disk is nearly full" in s.message.text
        assert s.message.text.endswith("the move stopped and the arm holds where it is")
        rec = read_back(path)                          # closed and readable
        assert len(rec.trajectories) == 1
        bag = mcap_read(path)
        counts, stated = bag.counts, bag.stated
        assert counts == stated and counts[msg.DESCRIPTION] == 1
    finally:
        s.close()


def test_a_recording_that_stops_while_the_arm_is_idle_turns_the_toggle_off(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(recording_writer, "CHECK_BYTES", 1)
    fill = {"now": False}
    s = puma_session(tmp_path, record_options=_full_after(lambda: fill["now"]))
    try:
        wait_for(lambda: s.connected, STARTUP)
        path = started(s)
        fill["now"] = True                        # the worker's next idle read finds it
        ended(s, 0)
        assert s.recording is None and s.message.kind == "error"
        assert s.message.text.startswith("recording stopped early: ")
        assert "the move stopped" not in s.message.text
        assert read_back(path).robot == "puma"
    finally:
        s.close()


def test_closing_the_port_or_the_gui_closes_the_recording(session: Session) -> None:
    path = started(session)
    session.close_port()
    summary = ended(session, 0)
    wait_for(lambda: session.recording is None)
    assert session.message.text == f"the recording closed with the port: {summary}"
    assert read_back(path).measured.q.shape[1] == 6
    session.open_port()
    wait_for(lambda: session.connected, STARTUP)
    second = started(session)
    session.close()                               # as the GUI stopping does
    assert len(session.recorded) == 2
    assert session.recorded[-1].startswith(f"recorded {second}: ")
    assert len(read_back(second).measured) >= 1


def test_record_needs_the_port_open_and_a_folder(tmp_path: Path) -> None:
    s = Session("puma", connect=False, record_dir=tmp_path / "recordings")
    try:
        assert not s.set_recording(True)
        assert s.message.kind == "error" and "open it to record" in s.message.text
        assert s.recording is None and not (tmp_path / "recordings").exists()
    finally:
        s.close()
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match=r"--record-dir .*file: not a directory"):
        Session("puma", connect=False, record_dir=tmp_path / "file")


def test_switching_arms_closes_the_recording_and_says_so(session: Session) -> None:
    path = started(session)
    assert session.set_robot("scara")
    assert session.recording is None
    assert len(session.recorded) == 1
    assert f"the recording closed with the puma's port: recorded {path}" in \
        session.message.text
    assert read_back(path).robot == "puma"


def test_stop_keeps_a_queued_record_toggle(session: Session) -> None:
    """STOP drops the queued moves, not the recording's start or end queued behind them."""
    release = threading.Event()
    assert session.on_arm("test: busy", lambda _: release.wait(DEADLINE))
    assert session.set_recording(True)            # queued behind the busy job
    session.stop()
    release.set()
    wait_for(lambda: session.recording_started)
    path = session.recording
    release.clear()
    assert session.on_arm("test: busy", lambda _: release.wait(DEADLINE))
    assert session.set_recording(False)
    session.stop()
    release.set()
    assert ended(session, 0).startswith(f"recorded {path}: ")
