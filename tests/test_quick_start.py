"""The README's first Quick-start command, as written, on a fresh checkout with a Python
that has no pip of its own: a stand-in for a system Python that is externally managed
(PEP 668, Debian's and Ubuntu's), made with ``venv --without-pip``. It installs armlab into
the ``.venv`` the command makes and starts the GUI, which prints its URL. The second
command (the test suite) is what ``.ci/run`` runs, checked in tests/test_package.py.
"""

from __future__ import annotations

import os
import select
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from armlab_testutils import STARTUP, scaled
from test_package import ROOT, _quick_start

pytestmark = pytest.mark.slow      # installs armlab from the package index, starts the GUI

INSTALL_TIME = scaled(900.0)       # s: pip resolves and installs armlab's dependencies


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def first_line_with(proc: subprocess.Popen[str], text: str, timeout: float) -> str:
    """The first line of ``proc``'s stdout that contains ``text`` (hang guard: timeout)."""
    assert proc.stdout is not None
    seen: list[str] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 0.5)
        if ready:
            line = proc.stdout.readline()
            if text in line:
                return line
            if not line and proc.poll() is not None:
                break
            seen.append(line)
    raise AssertionError(f"no line with {text!r} (exit {proc.poll()}); it said: "
                         + "".join(seen[-20:]))


def test_the_first_command_installs_and_starts_the_gui_without_a_system_pip(
        tmp_path: Path) -> None:
    checkout = tmp_path / "armlab"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(checkout)], check=True,
                   timeout=scaled(120))
    system = tmp_path / "system-python"          # a Python with no pip
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(system)], check=True,
                   timeout=scaled(120))
    env = {**os.environ, "PATH": f"{system / 'bin'}{os.pathsep}{os.environ['PATH']}"}
    env.pop("PYTHONPATH", None)
    env.pop("VIRTUAL_ENV", None)
    old = subprocess.run("python3 -m pip --version", shell=True, cwd=checkout, env=env,
                         capture_output=True, text=True, timeout=scaled(60), check=False)
    assert old.returncode != 0 and "No module named pip" in old.stderr   # as on Debian

    install, gui = _quick_start()[0].rsplit(" && ", 1)
    assert gui == ".venv/bin/python -m armlab gui"
    done = subprocess.run(install, shell=True, cwd=checkout, env=env, capture_output=True,
                          text=True, timeout=INSTALL_TIME, check=False)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    port = free_port()
    proc = subprocess.Popen(f"exec {gui} --no-browser --http-port {port}", shell=True,
                            cwd=checkout, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        line = first_line_with(proc, "http://127.0.0.1:", 3 * STARTUP)   # kernels compile
        assert f"http://127.0.0.1:{port}" in line
    finally:
        proc.terminate()
        proc.wait(timeout=scaled(30))
