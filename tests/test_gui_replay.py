"""The bench's Replay tab (armlab.app.gui.replaying), in-process on the simulated arm's
virtual clock: a recording the Record toggle made is listed, replayed (the replay, itself
recorded, sends the recorded goals at their times) and refused in one line when it cannot
be (nothing chosen, another robot's, faster than a servo); a name the browser forges is
refused before any file is read. The websocket goes to 127.0.0.1 only."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from armlab import load_robot
from armlab.app.gui import replaying
from armlab.app.gui.panels import assign
from armlab.app.gui.replaying import NO_RECORDINGS, ReplayTab
from armlab.app.replay import replay_plan
from armlab.recording import Recording
from bus_testutils import DEADLINE
from recording_testutils import read_back
from test_gui_record import _move, ended, served, started
from test_gui_security import controlling_tab, wait_for
from test_gui_session import wait_for as wait_until


@pytest.fixture
def tab(tmp_path: Path) -> Iterator[ReplayTab]:
    with served(tmp_path) as app:
        yield next(t for t in app.bench if isinstance(t, ReplayTab))


def _choose(tab: ReplayTab, name: str, speed: float = 1.0) -> None:
    with tab.app.quiet():
        assign(tab.choose, name)
        assign(tab.speed, speed)


def _replayed(tab: ReplayTab) -> None:
    s = tab.session
    tab._on_replay()
    wait_until(lambda: not s.moving)
    assert s.worker.wait_idle(DEADLINE)


def test_a_recording_is_listed_replayed_and_its_goals_sent_again(tab: ReplayTab) -> None:
    s = tab.session
    assert tab.names == () and tab.choose.options == (NO_RECORDINGS,)
    first = started(s)
    _move(s, [300, -100, 200])
    assert s.set_recording(False)
    ended(s, 0)
    assert tab.names == (first.name,)                  # listed once it closed
    _choose(tab, first.name, 0.5)
    again = started(s)                                 # the replay, recorded too
    _replayed(tab)
    assert s.message.text.startswith(f"replayed {first.name}: "), s.message
    assert s.message.kind == "info"
    assert f"**{first.name}**: " in tab.info.content and "0.5× the recorded pace" in \
        tab.info.content
    assert s.set_recording(False)
    ended(s, 1)
    source, replay_of = read_back(first), read_back(again)
    plan = replay_plan(source, s.robot, 0.5)
    start = replay_of.trajectories[-1].stamp_ns        # the replayed stream's plan
    k = int(np.searchsorted(replay_of.commanded.stamp_ns, start))
    n = len(plan.rows)
    kept = source.commanded.stamp_ns[plan.rows]
    np.testing.assert_array_equal(replay_of.commanded.q[k:k + n],
                                  source.commanded.q[plan.rows])
    np.testing.assert_allclose(replay_of.commanded.stamp_ns[k:k + n] - start,
                               2 * (kept - kept[0]), rtol=0, atol=2)    # ns: rounding
    assert tab.names == (again.name, first.name)       # newest first
    measured, sag = s.measured, s.worker.sag_tolerance
    assert measured is not None and sag is not None    # shown while it moved, and after
    assert np.all(np.abs(measured - source.commanded.q[-1]) <= sag)


def test_a_replay_that_cannot_be_is_one_line_and_sends_nothing(
        tab: ReplayTab, monkeypatch: pytest.MonkeyPatch) -> None:
    s = tab.session
    calls: list[str] = []
    real = s.worker.call
    monkeypatch.setattr(s.worker, "call", lambda kind, fn, done=None: (
        calls.append(kind) if kind == "replay" else None, real(kind, fn, done)))
    tab._on_replay()
    assert s.message.kind == "error" and s.message.text.startswith("no recording chosen")
    folder = s.record_dir
    folder.mkdir(parents=True, exist_ok=True)
    scara = load_robot("scara")
    with Recording(folder / "scara-bag", scara, clock=lambda: 0.0) as rec:
        rec.commanded(0.0, scara.home)
    puma = load_robot("puma")
    with Recording(folder / "fast", puma, clock=lambda: 0.0) as rec:
        rec.commanded(0.0, puma.home)
        rec.commanded(1.0, puma.home + np.radians([0, 30, 0, 0, 0, 0]))   # 0.52 rad/s
    tab._show_list()
    assert set(tab.names) == {"scara-bag", "fast"}
    _choose(tab, "scara-bag")
    tab._on_replay()
    assert s.message.kind == "error" and "a recording of another robot" in s.message.text
    _choose(tab, "fast", 10.0)                          # 5.2 rad/s: past the RX-64's 4.5
    tab._on_replay()
    assert s.message.kind == "error" and "theta2" in s.message.text, s.message
    assert calls == [] and not s.moving                # no replay went to the bus thread
    _choose(tab, "fast", 2.0)
    _replayed(tab)
    assert calls == ["replay"] and s.message.text.startswith("replayed fast: "), s.message


def test_a_forged_recording_name_is_refused_before_any_file_is_read(
        tab: ReplayTab, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    read: list[Path] = []
    monkeypatch.setattr(replaying, "load", lambda path: read.append(path))
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "metadata.yaml").write_text("")
    app = tab.app
    browser = controlling_tab(app)
    try:
        for forged in (str(outside), "../elsewhere"):
            browser.set(tab.choose, forged)
            shown = forged[-10:]                # a long value is quoted by its two ends
            wait_for(lambda: "Recording takes one of" in app.panels.message.content
                     and shown in app.panels.message.content, "the refusal")  # noqa: B023
            assert tab.choose.value == NO_RECORDINGS
            tab._on_replay()
            assert read == []
    finally:
        browser.close()
