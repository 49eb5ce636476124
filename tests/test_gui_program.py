"""The Programs tab's editing, in-process: a new program, steps added, moved and removed,
saved to the project file (in tmp_path) and read back; a step refused with a message."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from armlab.app.gui.panels import assign
from armlab.app.gui.program import ProgramTab
from armlab.app.gui.session import Session
from armlab.app.gui.view import GuiApp, serve_gui
from armlab.model.project import JointMove, LineMove, Wait, load_project


@pytest.fixture
def tab(tmp_path: Path) -> Iterator[ProgramTab]:
    session = Session("puma", connect=False, project=tmp_path / "puma.project.toml")
    app: GuiApp = serve_gui(session, port=0, open_browser=False)
    try:
        yield next(t for t in app.bench if isinstance(t, ProgramTab))
    finally:
        app.stop()
        session.close()


def _add(tab: ProgramTab, kind: str, values: dict[str, object] | None = None) -> None:
    with tab.app.quiet():
        assign(tab.kind, kind)
        for name, value in (values or {}).items():
            assign(getattr(tab, name), value)
    tab._add()


def test_a_program_is_made_edited_and_saved(tab: ProgramTab, tmp_path: Path) -> None:
    with tab.app.quiet():
        assign(tab.new_name, "pick")
    tab._create()
    assert tab.choose.value == "pick" and "no steps yet" in tab.steps.content
    _add(tab, "move to pose", {"pose": "rest", "period": 1.5})
    _add(tab, "wait", {"wait": 0.25})      # a step's seconds, not the test's
    _add(tab, "line to target", {"target": (300.0, 100.0, 150.0)})
    with tab.app.quiet():
        assign(tab.selected, "2")
    tab._edit("Up")                             # the wait first
    assert "- 1 · wait 0.25 s" in tab.steps.content
    assert tab.selected.value == "1"
    tab._save()
    saved = load_project(tab.session.robot.model, tmp_path / "puma.project.toml")
    steps = saved.programs["pick"].steps
    assert isinstance(steps[0], Wait) and steps[0].seconds == 0.25
    assert isinstance(steps[1], JointMove) and steps[1].pose == "rest"
    assert steps[1].period == 1.5
    assert isinstance(steps[2], LineMove)
    np.testing.assert_allclose(steps[2].xyz, [0.3, 0.1, 0.15])
    with tab.app.quiet():
        assign(tab.selected, "3")
    tab._edit("Remove")
    assert "3 ·" not in tab.steps.content and "(unsaved)" in tab.steps.content


def test_joints_here_needs_the_arm_read(tab: ProgramTab) -> None:
    with tab.app.quiet():
        assign(tab.new_name, "here")
    tab._create()
    _add(tab, "joints here")
    assert tab.session.message.kind == "error"
    assert "open the port first" in tab.session.message.text
    assert "no steps yet" in tab.steps.content
