"""``armlab jog`` on a pseudo-terminal, against the simulated arm: a key press moves the
joint by the step, a step past a limit is refused and nothing moves, q and Ctrl-C end
it with the terminal restored."""

from __future__ import annotations

import contextlib
import os
import re
import select
import signal
import subprocess
import sys
import termios
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from armlab_testutils import DEADLINE, STARTUP, stop_process

pytestmark = pytest.mark.slow   # starts armlab jog in subprocesses

ROOT = Path(__file__).resolve().parents[1]
IDEAL = "sim://puma?servo=ideal"


class Terminal:
    """``armlab jog ...`` with its stdin, stdout and stderr on a pty."""

    def __init__(self, *args: str):
        self.master, slave = os.openpty()
        self.slave = slave
        self.before = termios.tcgetattr(slave)
        env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
        self.proc = subprocess.Popen([sys.executable, "-m", "armlab", "jog", *args],
                                     stdin=slave, stdout=slave, stderr=slave, env=env,
                                     start_new_session=True)
        self.text = ""
        self.cursor = 0         # where the next wait_for starts looking

    def send(self, keys: bytes) -> None:
        os.write(self.master, keys)

    def wait_for(self, pattern: str, timeout: float = DEADLINE) -> re.Match[str]:
        """The first match of ``pattern`` in the output after what was read so far."""
        start = self.cursor
        deadline = time.monotonic() + timeout
        while True:
            found = re.compile(pattern).search(self.text, start)
            if found:
                self.cursor = found.end()
                return found
            left = deadline - time.monotonic()
            assert left > 0, f"no {pattern!r} in:\n{self.text[start:]}"
            ready, _, _ = select.select([self.master], [], [], left)
            if ready:
                with contextlib.suppress(OSError):     # the child closed the pty
                    self.text += os.read(self.master, 4096).decode(errors="replace")

    def close(self) -> None:
        if self.proc.poll() is None:
            stop_process(self.proc)     # type: ignore[arg-type]
        os.close(self.master)
        os.close(self.slave)


@pytest.fixture
def terminal() -> Iterator[type[Terminal]]:
    opened: list[Terminal] = []

    def start(*args: str) -> Terminal:
        t = Terminal(*args)
        opened.append(t)
        return t

    yield start  # type: ignore[misc]
    for t in opened:
        t.close()


def _theta(text: str, name: str) -> float:
    found = re.search(rf"{name} (-?[\d.]+)°", text)
    assert found, text
    return float(found.group(1))


def on_limit_joints(pose: str) -> str:
    """The joints of a printed pose as the final line lists them."""
    return ", ".join(re.findall(r"theta\d (-?[\d.]+)°", pose))


def test_an_arrow_moves_the_chosen_joint_by_the_step_and_q_quits(terminal):
    t = terminal("puma", "--bus", IDEAL, "--step", "4", "--speed", "40")
    t.wait_for(r"keys: ", STARTUP)
    first = t.wait_for(r"theta1 .*\n").group(0)
    assert _theta(first, "theta2") == 0.0
    t.send(b"2")
    t.wait_for(r"jog joint theta2, step 4 ° at 40 °/s")
    t.send(b"\x1b[A")                                   # arrow up: one step up
    after = t.wait_for(r"theta1 .*\n").group(0)
    assert _theta(after, "theta2") == pytest.approx(4.0, abs=0.3)   # the servo's 0.29°
    assert _theta(after, "theta3") == pytest.approx(0.0, abs=0.3)
    t.send(b"\x1b[D")                                   # arrow left: one step down
    back = t.wait_for(r"theta1 .*\n").group(0)
    assert _theta(back, "theta2") == pytest.approx(0.0, abs=0.3)
    t.send(b"q")
    t.wait_for(r"2 step\(s\), 0 refused", DEADLINE)
    assert t.proc.wait(DEADLINE) == 0
    assert termios.tcgetattr(t.slave) == t.before      # the terminal as it was


def test_a_step_past_the_limit_is_refused_with_its_message_and_the_arm_stays(terminal):
    t = terminal("puma", "--bus", IDEAL, "--step", "90", "--speed", "90")
    t.wait_for(r"keys: ", STARTUP)
    t.wait_for(r"theta1 .*\n")
    t.send(b"3+")                        # theta3 0 → 90°: on its limit, allowed
    on_limit = t.wait_for(r"theta1 .*\n", DEADLINE * 2).group(0)
    assert _theta(on_limit, "theta3") == pytest.approx(90.0, abs=0.3)
    t.send(b"+")                         # 90 → 180°: past its limit
    refused = t.wait_for(r"refused: .*\n").group(0)
    assert "theta3 = 180.000° at the goal is 90.000° outside its limits" in refused
    t.send(b"q")
    end = t.wait_for(r"1 step\(s\), 1 refused; final joints: .*\n").group(0)
    assert end.split("final joints: ")[1].strip() == on_limit_joints(on_limit)
    assert t.proc.wait(DEADLINE) == 0


def test_ctrl_c_holds_the_arm_and_quits_with_the_terminal_restored(terminal):
    t = terminal("puma", "--bus", IDEAL)
    t.wait_for(r"keys: ", STARTUP)
    t.wait_for(r"theta1 .*\n")
    os.killpg(t.proc.pid, signal.SIGINT)
    t.wait_for(r"interrupted")
    assert t.proc.wait(DEADLINE) == 130
    assert termios.tcgetattr(t.slave) == t.before


def test_jog_without_a_terminal_says_so(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    done = subprocess.run([sys.executable, "-m", "armlab", "jog", "puma", "--bus", IDEAL],
                          stdin=subprocess.DEVNULL, capture_output=True, text=True, env=env,
                          timeout=STARTUP)
    assert done.returncode == 2
    assert "armlab jog reads keys from a terminal" in done.stderr
