"""Shared test set-up.

- The repository root goes on sys.path so tests can import ``benchmarks.anchors`` (the
  independent Pinocchio / Robotics Toolbox implementations the tests compare against).
- Every test runs with the bus client's allowance for the operating system on a real
  port (pty, TCP) made a hang guard (``bus_testutils.REPLY_MARGIN``, scaled with the
  machine), so a reply that a loaded machine delays is not taken for a lost one; a test
  of the library's own margin passes ``margin=`` to the Bus.
- Hypothesis has no deadline: how long an example takes is the machine's business.
- Under CI (``CI=true``) every dependency is installed by ``.ci/run``, so a skipped test
  is a failure: the session exits non-zero and names the skips.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from hypothesis import settings

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

settings.register_profile("armlab", deadline=None)
settings.load_profile("armlab")


@pytest.fixture(autouse=True)
def _bus_replies_wait_as_hang_guards(monkeypatch: pytest.MonkeyPatch) -> None:
    from bus_testutils import REPLY_MARGIN
    monkeypatch.setattr("armlab.bus.client.OS_MARGIN", REPLY_MARGIN)


_UNDER_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")
_skipped: list[str] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.skipped and not hasattr(report, "wasxfail"):
        _skipped.append(report.nodeid)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if _UNDER_CI and _skipped and exitstatus == 0:
        session.exitstatus = 1


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if _UNDER_CI and _skipped:
        terminalreporter.write_line(
            f"CI=true: {len(_skipped)} test(s) skipped, which counts as a failure under CI "
            f"(.ci/run installs every dependency): " + ", ".join(_skipped[:10]), red=True)
