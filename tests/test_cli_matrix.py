"""The CLI's bad-input matrix: hundreds of invocations, over every command, that must
each end with an exit status ≠ 0, exactly one line on stderr, no traceback and no
"internal error" (an exception armlab did not mean to raise), and nothing on stdout.

Most run in-process through :func:`armlab.app.cli.main`; a handful run as real processes
(slow) to show the same at the process level. No case starts a server or opens an
address: the ``sim-bus``, ``gui``, ``bus`` and ``move`` cases fail on their options, or
on the simulated bus, before anything is served.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path

import pytest

from armlab.app.cli import main
from armlab_testutils import scaled

Z6 = ["0"] * 6
MISSING = "/nonexistent-armlab-dir/out"

#: bad text for a number option that must be finite (and within ±1e9)
NOT_FINITE = ["nan", "NaN", "inf", "-inf", "1e309", "1e300", "-1e300", "abc", "", "1,5"]
#: ... and positive
NOT_POSITIVE = [*NOT_FINITE, "0", "-1", "-0.0", "-1e-300"]
#: bad text for a whole-number option
NOT_COUNT = ["nan", "-1", "1.5", "1e6", "abc", "", "0x10"]


def _replace(template: list[str], option: str, bad: str) -> list[str]:
    """``template`` with the value after ``option`` (or the positional marked ``@``)
    replaced by ``bad``."""
    out = list(template)
    i = out.index(option) + (0 if option == "@" else 1)
    out[i] = bad
    return out


#: (a valid command line, the number options in it, the bad values each gets); "@" marks
#: a positional number. These templates are never run as they stand.
TEMPLATES: list[tuple[list[str], list[str], list[str]]] = [
    (["traj", "puma", "--from", *Z6, "--to", "10", *Z6[1:], "--period", "1", "--dt", "0.01"],
     ["--period", "--dt"], NOT_POSITIVE),
    (["traj", "puma", "--from", *Z6, "--to", "10", *Z6[1:], "--period", "1"],
     ["--from", "--to"], NOT_FINITE),
    (["traj", "puma", "--from", *Z6, "--to", "10", *Z6[1:], "--velocity", "9", "--acceleration",
      "9"], ["--velocity", "--acceleration"], ["nan", "inf", "0", "-5", "1e300", "x"]),
    (["line", "scara", "--from-xyz", "300", "150", "150", "--to-xyz", "300", "100", "150",
      "--rpy", "180", "0", "0", "--duration", "2", "--dt", "0.01"],
     ["--duration", "--dt"], NOT_POSITIVE),
    (["line", "scara", "--from-xyz", "300", "150", "150", "--to-xyz", "300", "100", "150",
      "--rpy", "180", "0", "0"], ["--from-xyz", "--to-xyz", "--rpy"], NOT_FINITE),
    (["workspace", "scara", "--samples", "1000", "--seed", "0"], ["--samples"],
     [*NOT_COUNT, "0"]),
    (["workspace", "scara", "--samples", "1000", "--seed", "0"], ["--seed"], NOT_COUNT),
    (["workspace", "scara", "--samples", "1000", "--resolution", "5"], ["--resolution"],
     NOT_POSITIVE),
    (["fk", "puma", "@", *Z6[1:]], ["@"], NOT_FINITE),
    (["ik", "puma", "@", "100", "200"], ["@"], NOT_FINITE),
    (["ik", "puma", "300", "100", "200", "--rpy", "180", "0", "0", "--near", *Z6],
     ["--rpy", "--near"], ["nan", "inf", "1e309", "1e300", "x"]),
    (["reach", "puma", "@", "100", "200"], ["@"], ["nan", "inf", "1e300", "x"]),
    (["reach", "puma", "300", "100", "200", "--rpy", "180", "0", "0"], ["--rpy"],
     ["nan", "-inf", "1e309", "x"]),
    (["dynamics", "puma", "--q", *Z6, "--qd", *Z6, "--qdd", *Z6],
     ["--q", "--qd", "--qdd"], ["nan", "inf", "1e309", "1e300", "x"]),
    (["dynamics", "puma", "--q", *Z6, "--gravity", "9.81"], ["--gravity"],
     ["nan", "inf", "1e300", "x"]),
    (["dynamics", "puma", "--q", *Z6, "--payload", "0"], ["--payload"],
     [*NOT_FINITE, "-1", "-1e-9"]),
    (["size", "puma", "--payload", "0", "--supply", "12", "--factor", "2"],
     ["--payload"], ["nan", "inf", "-1", "1e300", "x"]),
    (["size", "puma", "--payload", "0", "--supply", "12", "--factor", "2"],
     ["--supply", "--factor"], ["nan", "inf", "0", "-12", "1e300", "x"]),
    (["size", "puma", "--samples", "4096"], ["--samples"], [*NOT_COUNT, "0"]),
    (["urdf", "puma", "--payload", "0"], ["--payload"], ["nan", "inf", "-1", "1e300", "x"]),
    (["mjcf", "puma", "--payload", "0"], ["--payload"], ["nan", "inf", "-1", "1e300", "x"]),
    (["mjcf", "puma", "--gravity", "9.81"], ["--gravity"], ["nan", "inf", "1e300", "x"]),
    (["equations", "puma", "--payload", "0"], ["--payload"], ["nan", "inf", "-1", "x"]),
    (["simulate", "puma", "--to", "10", *Z6[1:], "--period", "1", "--dt", "0.001"],
     ["--period", "--dt"], NOT_POSITIVE),
    (["simulate", "puma", "--from", *Z6, "--to", "10", *Z6[1:], "--period", "1"],
     ["--from", "--to"], NOT_FINITE),
    (["simulate", "puma", "--to", "10", *Z6[1:], "--period", "1", "--payload", "0",
      "--settle", "0"], ["--payload", "--settle"], ["nan", "inf", "-1", "1e300", "x"]),
]

TRAJ = ["traj", "puma", "--from", *Z6, "--to", "10", *Z6[1:]]
SIMULATE = ["simulate", "puma", "--to", "30", "20", "-10", "0", "45", "0", "--period", "2"]
LINE = ["line", "scara", "--from-xyz", "300", "150", "150", "--to-xyz", "300", "100", "150"]

#: command lines that parse but ask for the impossible, the unbounded or the unwritable
EXPLICIT: list[list[str]] = [
    # work beyond the bounds (each was a traceback, an allocation of TiB or hours of work)
    [*TRAJ, "--period", "1e6", "--dt", "1e-6"],
    [*TRAJ, "--period", "1e9"],
    [*TRAJ, "--period", "1", "--dt", "1e-9"],
    [*TRAJ, "--profile", "trapezoid", "--dt", "1e-9"],
    [*LINE, "--duration", "1e6", "--dt", "1e-6"],
    [*LINE, "--dt", "1e-9"],
    ["workspace", "scara", "--samples", "3000000000"],
    ["workspace", "puma", "--samples", "100000001"],
    ["workspace", "scara", "--samples", "1000", "--resolution", "1e-9"],
    ["workspace", "scara", "--samples", "1000", "--resolution", "0.0001"],
    ["workspace", "scara", "--samples", "1000", "--resolution", "0.01"],
    ["size", "puma", "--samples", "3000000000"],
    # files that cannot be written, refused before the work
    [*TRAJ, "--period", "1", "--csv", f"{MISSING}/samples.csv"],
    [*TRAJ, "--period", "1", "--plot", f"{MISSING}/plot.png"],
    [*TRAJ, "--period", "1", "--plot", "plot.bmp"],
    [*TRAJ, "--period", "1", "--csv", "/"],
    [*LINE, "--csv", f"{MISSING}/line.csv"],
    [*LINE, "--plot", f"{MISSING}/line.svg"],
    [*LINE, "--plot", "line.txt"],
    ["workspace", "scara", "--samples", "1000", "--plot", f"{MISSING}/ws.png"],
    ["workspace", "scara", "--samples", "1000", "--plot", "ws.jpeg"],
    ["urdf", "puma", "-o", f"{MISSING}/puma.urdf"],
    ["mjcf", "puma", "-o", f"{MISSING}/puma.xml"],
    ["equations", "puma", "-o", f"{MISSING}/puma.md"],
    ["size", "puma", "--trajectory", f"{MISSING}/t.csv"],
    [*SIMULATE, "--plot", f"{MISSING}/track.png"],
    [*SIMULATE, "--plot", "track.gif"],
    [*SIMULATE, "--record", "."],             # a recording never overwrites a directory
    # a simulation beyond the bounds: more plant steps, or held samples, than a motion holds
    [*SIMULATE, "--dt", "1e-7"],
    [*SIMULATE, "--settle", "1e8"],
    # what a simulation cannot be asked for
    [*SIMULATE, "--control", "pid"], [*SIMULATE, "--engine", "bullet"],
    [*SIMULATE, "--period", "0.01"], ["simulate", "puma", "--to", "0", "--period", "1"],
    ["simulate", "puma", "--to", *Z6], ["simulate"],
    ["size", "puma", "--simulate"],
    # plans, targets and lines that cannot be met (exit 1 or 2, one line)
    [*TRAJ, "--period", "0.01"],
    [*TRAJ, "--period", "1", "2"],
    [*TRAJ, "--to", *Z6, "--period", "1"],
    ["traj", "puma", "--from", *Z6, "--to", "500", *Z6[1:], "--period", "10"],
    [*TRAJ, "--profile", "bogus"],
    [*TRAJ, "--velocity", "1", "2"],
    [*TRAJ, "--acceleration", *Z6[:5]],
    ["traj", "puma", "--from", "0", "--to", "0", "--period", "1"],
    ["ik", "puma", "2000", "0", "0"],
    ["ik", "scara", "300", "0", "700"],
    ["ik", "puma", "300", "100", "200", "--near", "0"],
    ["reach", "puma", "2000", "0", "0"],
    ["reach", "scara", "300", "150", "150", "--rpy", "0", "90", "0"],
    ["line", "puma", "--from-xyz", "350", "100", "200", "--to-xyz", "1350", "100", "200"],
    ["fk", "puma", "0", "0", "0"],
    ["fk", "scara", *Z6],
    ["dynamics", "puma", "--q", "0"],
    ["dynamics", "puma", "--q", *Z6, "--qd", "0"],
    ["dynamics", "puma", "--q", *Z6, "--qdd", *Z6, "0"],
    # unknown robots and model files that are not models
    *[[cmd, "robotx", *rest] for cmd, rest in [
        ("info", []), ("fk", ["0"]), ("ik", ["0", "0", "0"]), ("reach", ["0", "0", "0"]),
        ("dynamics", ["--q", "0"]), ("size", []), ("urdf", []), ("mjcf", []), ("equations", []),
        ("traj", ["--from", "0", "--to", "0"]), ("workspace", ["--samples", "10"]),
        ("line", ["--from-xyz", "0", "0", "0", "--to-xyz", "0", "0", "0"])]],
    ["info", "/"],
    ["info", MISSING],
    ["info", "/dev/null"],
    # usage: missing and unknown arguments, unknown commands and choices
    [], ["nosuchcommand"], ["--bogus"], ["--json"],
    ["demo", "extra"], ["demo", "--bogus"],
    ["info"], ["info", "puma", "extra"],
    ["fk"], ["fk", "puma"], ["ik", "puma"], ["ik", "puma", "1", "2"],
    ["ik", "puma", "1", "2", "3", "--rpy", "1", "2"], ["ik", "puma", "1", "2", "3", "--near"],
    ["reach", "puma", "1"], ["dynamics", "puma"], ["dynamics", "puma", "--q"],
    ["traj"], ["traj", "puma"], ["traj", "puma", "--from", *Z6],
    ["traj", "puma", "--to", *Z6], [*TRAJ, "--dt"], [*TRAJ, "--period"],
    ["line", "puma"], ["line", "puma", "--from-xyz", "1", "2"],
    ["workspace"], ["workspace", "puma", "--samples"], ["workspace", "puma", "--bogus"],
    ["size"], ["size", "puma", "--basis", "peak"], ["size", "puma", "--protocol", "3"],
    ["urdf"], ["urdf", "puma", "-o"], ["mjcf"], ["mjcf", "puma", "-o"],
    ["convert"], ["convert", "robotx"], ["convert", "puma", "--to", "pdf"],
    ["convert", "puma", "--to", "armlab"], ["convert", "puma", "-o", f"{MISSING}/p.py"],
    ["convert", "rtb:Puma560", "--prismatic-limits", "0", "nan"],
    ["equations"], ["equations", "puma", "--format", "pdf"],
    ["fk", "puma", *Z6, "--jsn"],
    # other engineers' commands, on options that fail before anything is served or moved
    ["sim-bus"], ["sim-bus", "puma", "--tcp", "abc"], ["sim-bus", "puma", "--tcp", "70000"],
    ["sim-bus", "puma", "--tcp", "-1"], ["sim-bus", "puma", "--host", "127.0.0.1"],
    ["sim-bus", "puma", "--baud", "0"], ["sim-bus", "puma", "--baud", "x"],
    ["sim-bus", "puma", "--seed", "x"], ["sim-bus", "puma", "--faults", "drop=2"],
    ["sim-bus", "puma", "--faults", "nonsense"], ["sim-bus", "puma", "--tcp", "0", "--pty"],
    ["gui", "--http-port", "abc"], ["gui", "--http-port", "70000"],
    ["gui", "--http-port", "-1"], ["gui", "--bogus"], ["gui", "--record-dir", "/dev/null"],
    ["gui", "--foxglove-port", "abc"], ["gui", "--foxglove", "--foxglove-port", "70000"],
    ["foxglove"], ["foxglove", "robotx"], ["foxglove", "puma", "--port", "abc"],
    ["foxglove", "puma", "--port", "70000"], ["foxglove", "puma", "--port", "-1"],
    ["foxglove", "puma", "--rate", "0"], ["foxglove", "puma", "--rate", "nan"],
    ["foxglove", "puma", "--rate", "1000"], ["foxglove", "puma", "--bus", "nosuch://x"],
    ["bus"], ["bus", "nosuch"], ["bus", "scan"], ["bus", "latency"],
    ["bus", "ping", "loop://", "abc"], ["bus", "read", "loop://", "1"],
    ["bus", "write", "loop://", "1", "goal_position", "abc"],
    ["bus", "scan", "loop://", "--baud", "x"], ["bus", "ping", "sim://puma", "300"],
    ["bus", "ping", "sim://puma", "-1"], ["bus", "read", "sim://puma", "1", "nosuchregister"],
    ["bus", "scan", "sim://puma", "--ids", "5-2"], ["bus", "scan", "sim://puma", "--ids", "abc"],
    ["record"], ["record", "bag-never-made"], ["record", ".", "--bus", "sim://puma"],
    ["record", "bag-never-made", "--bus", "/dev/ttyUSB-none"],
    ["record", "bag-never-made", "--bus", "sim://robotx"],
    ["record", "bag-never-made", "--bus", "sim://puma", "--rate", "0"],
    ["record", "bag-never-made", "--bus", "sim://puma", "--duration", "-1"],
    ["record", "bag-never-made", "--bus", "nosuch://x", "--robot", "puma"],
    ["move", "puma", "--to", *Z6, "--record", "."],
    ["replay"], ["replay", "bag-never-made"], ["replay", "."], ["replay", MISSING],
    ["replay", "/etc/hostname"], ["replay", ".", "--robot", "robotx"],
    ["replay", ".", "--baud", "x"], ["replay", ".", "--bus", "nosuch://x"],
    ["replay", ".", "--record"], ["replay", ".", "--bogus"], ["replay", ".", "--speed", "x"],
    ["plot"], ["plot", "bag-never-made"], ["plot", "."], ["plot", ".", "-o", "x.jpg"],
    ["plot", ".", "-o", f"{MISSING}/p.png"], ["plot", ".", "--joints"],
    ["plot", "/etc/hostname"],
    ["move"], ["move", "puma"], ["move", "puma", "--to", "abc"],
    ["move", "puma", "--to", *Z6, "--period", "x"], ["move", "robotx", "--to", "0"],
    ["move", "puma", "--to", "0"], ["move", "puma", "--to", "nan", *Z6[1:]],
    ["move", "puma", "--to", *Z6, "--period", "nan"],
    ["move", "puma", "--to", *Z6, "--period", "-1"],
    ["move", "puma", "--to", *Z6, "--gripper", "-1"],
    ["move", "puma", "--to", *Z6, "--gripper", "200"],
    ["move", "puma", "--to", *Z6, "--gripper", "nan"],
    ["move", "puma", "--to", *Z6, "--baud", "x"],
    ["move", "puma", "--to", *Z6, "--bus", "nosuch://x"],
    ["run"], ["run", MISSING], ["run", MISSING, "demo"], ["run", MISSING, "demo", "--check"],
    ["run", MISSING, "demo", "--baud", "x"], ["run", "/etc/hostname", "demo"],
    ["run", "/nonexistent-armlab-dir", "demo", "--bus", "nosuch://x"],
    ["teach"], ["teach", "robotx"], ["teach", "puma", "--limp"],
    ["teach", "puma", "--limp", "0"], ["teach", "puma", "--limp", "elbow"],
    ["teach", "puma", "--baud", "x"], ["teach", "puma", "--bus", "nosuch://x"],
    ["teach", "puma", "--project", "/etc/hostname"],
    ["jog"], ["jog", "robotx"], ["jog", "puma", "--step", "x"], ["jog", "puma", "--step", "-1"],
    ["jog", "puma", "--speed", "nan"], ["jog", "puma", "--baud", "x"],
    ["jog", "puma", "--bus", "nosuch://x"],
    ["ros2-control"], ["ros2-control", "robotx"], ["ros2-control", "puma", "-o"],
    ["ros2-control", "puma", "-o", f"{MISSING}/p.urdf"],
    ["ros2-control", "puma", "--controllers", f"{MISSING}/c.yaml"],
    ["ros2-control", "puma", "--plugin", "two words"],
    ["ros2"], ["ros2", "robotx"], ["ros2", "puma", "--rate", "0"],
    ["ros2", "puma", "--rate", "nan"], ["ros2", "puma", "--duration", "-1"],
    ["ros2", "puma", "--bus", "nosuch://x"],
]


def _cases() -> Iterator[list[str]]:
    for template, options, values in TEMPLATES:
        for option in options:
            for bad in values:
                yield _replace(template, option, bad)
    yield from EXPLICIT


CASES = list(_cases())


def _id(argv: list[str]) -> str:
    text = " ".join(repr(a) if a == "" or " " in a else a for a in argv) or "(nothing)"
    return text if len(text) <= 90 else text[:89] + "…"


def assert_one_line_failure(code: object, out: str, err: str) -> None:
    """Exit ≠ 0, one line on stderr, no traceback, no internal error, stdout empty."""
    assert isinstance(code, int) and code != 0, (code, err)
    assert "Traceback" not in err and "internal error" not in err, err
    assert err.endswith("\n") and len(err.splitlines()) == 1, err
    assert err.startswith("armlab"), err
    assert out == "", out


def test_the_matrix_is_large_and_covers_every_command() -> None:
    from armlab.app.cli import COMMANDS
    assert len(CASES) >= 200
    assert len({tuple(c) for c in CASES}) == len(CASES)       # no case counted twice
    named = {c[0] for c in CASES if c}
    assert set(COMMANDS) <= named, set(COMMANDS) - named


@pytest.mark.parametrize("argv", CASES, ids=_id)
def test_bad_input_ends_in_one_line(argv: list[str], capsys: pytest.CaptureFixture[str],
                                    monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("ARMLAB_TRACEBACK", raising=False)
    monkeypatch.chdir(tmp_path)        # a relative file a case names lands nowhere shared
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main(list(argv))
    out, err = capsys.readouterr()
    assert_one_line_failure(code, out, err)
    assert not caught, [str(w.message) for w in caught]
    assert list(tmp_path.iterdir()) == []


def test_an_http_port_in_use_is_one_line_naming_it(capsys: pytest.CaptureFixture[str]
                                                    ) -> None:
    """``armlab gui --http-port N`` with N taken fails, never moves to another port."""
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code = main(["gui", "--no-browser", "--http-port", str(port)])
    out, err = capsys.readouterr()
    assert_one_line_failure(code, out, err)
    assert code == 2
    assert err == f"armlab: error: cannot serve on 127.0.0.1:{port}: Address already in use\n"


def test_a_bus_that_cannot_open_is_one_line_naming_it_and_the_reason(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    missing = tmp_path / "nosuchport"
    code = main(["bus", "scan", str(missing)])
    out, err = capsys.readouterr()
    assert_one_line_failure(code, out, err)
    assert err == f"armlab: error: {missing}: cannot open: No such file or directory\n"


#: the issue's own cases, as real processes: the exit status and stderr a shell sees
PROCESS_CASES = [
    [*TRAJ, "--period", "1e6", "--dt", "1e-6"],
    [*LINE, "--rpy", "nan", "0", "0"],
    ["workspace", "scara", "--resolution", "1e-9"],
    ["workspace", "scara", "--seed", "-1"],
    ["workspace", "scara", "--samples", "3000000000"],
    [*TRAJ, "--period", "1", "--csv", f"{MISSING}/samples.csv"],
    [*TRAJ, "--period", "1", "--plot", f"{MISSING}/plot.png"],
    ["traj", "puma", "--from", *Z6],
]


@pytest.mark.slow
@pytest.mark.parametrize("argv", PROCESS_CASES, ids=_id)
def test_bad_input_ends_in_one_line_in_a_process(argv: list[str], tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "armlab", *argv], capture_output=True,
                          text=True, timeout=scaled(300), check=False, cwd=tmp_path,
                          env=_environment())
    assert_one_line_failure(proc.returncode, proc.stdout, proc.stderr)
    assert proc.returncode == 2


def _environment() -> dict[str, str]:
    import os
    return {k: v for k, v in os.environ.items() if k != "ARMLAB_TRACEBACK"}
