"""Shared test set-up.

- The repository root goes on sys.path so tests can import ``benchmarks.anchors`` (the
  independent Pinocchio / Robotics Toolbox implementations the tests compare against).
- Under CI (``CI=true``) every dependency is installed by ``.ci/run``, so a skipped test
  is a failure: the session exits non-zero and names the skips.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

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
