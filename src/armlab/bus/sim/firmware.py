"""The board's C firmware as the board in front of the simulated servos.

The repository's ``firmware/`` folder builds the board's portable core into two
programs that take one command line (``--bus PATH [--legacy] [--no-axis]
[--axis-start MM]``): each opens a new pty for the PC, talks to the servos on PATH,
prints the PC side's path as its first line and runs until SIGTERM.

- ``firmware``: the host build, ``build/host/armlab-board`` (``make host``);
- ``simavr``: the ATmega2560 image run by simavr, ``build/sim/armlab-board-simavr
  --image build/avr/armlab-board-m2560.elf`` (``make avr harness``).

:func:`firmware_dir` finds the sources (``$ARMLAB_FIRMWARE``, else beside the package
in a source checkout), :func:`board_command` builds a program with make when it is
missing, and :class:`FirmwareBoard` serves the servos (a bus without the Python board)
on an internal pty, starts the program with ``--bus`` that pty and gives the PC side's
path; closing it stops both. What cannot be found, built or started is a
:class:`~armlab.bus.errors.FirmwareError` naming the missing tool or file.
"""

from __future__ import annotations

import collections
import contextlib
import os
import select
import shutil
import signal
import subprocess
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from armlab.bus.errors import FirmwareError
from armlab.bus.sim.server import RunningServer, start_pty
from armlab.bus.sim.serving import Transactor

__all__ = ["BOARDS", "FIRMWARE_ENV", "PROGRAMS", "FirmwareBoard", "Program", "board_command",
           "firmware_dir"]

FIRMWARE_ENV = "ARMLAB_FIRMWARE"     # where the firmware sources are, if not beside armlab
STARTUP = 10.0         # s for a board program to print its pty's path
STOP = 5.0             # s for it to end after SIGTERM, before it is killed
_TAIL = 20             # lines of the program's stderr kept for an error message


@dataclass(frozen=True)
class Program:
    """A board program: its path and image under the firmware folder, the make targets
    that build them, the tools those need."""

    name: str
    path: str
    targets: tuple[str, ...]
    tools: tuple[str, ...]
    image: str | None = None


PROGRAMS = {
    "firmware": Program("the firmware's host build", "build/host/armlab-board", ("host",),
                        ("make", "gcc")),
    "simavr": Program("the firmware's simavr ATmega2560 image",
                      "build/sim/armlab-board-simavr", ("avr", "harness"),
                      ("make", "gcc", "avr-gcc", "pkg-config"),
                      image="build/avr/armlab-board-m2560.elf"),
}
#: the boards sim-bus can put in front of the servos: armlab's own, and the programs
#: (the CLI spells them out: registering it loads no bus module)
BOARDS = ("python", *PROGRAMS)


def firmware_dir() -> Path:
    """The firmware's folder (the one with its Makefile): ``$ARMLAB_FIRMWARE``, else
    ``firmware/`` in the source checkout armlab runs from."""
    given = os.environ.get(FIRMWARE_ENV)
    # src/armlab/bus/sim/firmware.py → the checkout's root
    where = Path(given) if given else Path(__file__).resolve().parents[4] / "firmware"
    if not (where / "Makefile").is_file():
        source = f"${FIRMWARE_ENV}" if given else "beside the armlab package"
        raise FirmwareError(f"no firmware sources at {where} ({source}): set "
                            f"{FIRMWARE_ENV} to the repository's firmware folder")
    return where


def _build(program: Program, directory: Path) -> None:
    """``make -C directory TARGETS``, or the reason it cannot be done, in one line."""
    for tool in program.tools:
        if shutil.which(tool) is None:
            raise FirmwareError(f"cannot build {program.name}: {tool} is not installed "
                                f"(not on PATH)")
    command = ["make", "-C", str(directory), *program.targets]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        lines = [line for line in (done.stderr + done.stdout).splitlines() if line.strip()]
        errors = [line for line in lines if "error" in line.lower()] or lines or ["?"]
        raise FirmwareError(f"cannot build {program.name}: {' '.join(command)} failed: "
                            f"{errors[0].strip()}")


def board_command(kind: str) -> list[str]:
    """The command that starts board program ``kind`` ("firmware" or "simavr"), built
    with make first when its files are missing."""
    if kind not in PROGRAMS:
        raise FirmwareError(f"unknown board program {kind!r}; the firmware builds "
                            f"{', '.join(PROGRAMS)}")
    program = PROGRAMS[kind]
    directory = firmware_dir()
    files = [directory / program.path]
    if program.image is not None:
        files.append(directory / program.image)
    if not all(f.is_file() for f in files):
        _build(program, directory)
    for f in files:
        if not f.is_file():
            raise FirmwareError(f"{program.name}: make ran but {f} is still missing")
    command = [str(files[0])]
    if program.image is not None:
        command += ["--image", str(files[1])]
    return command


def _options(legacy: bool, axis_start: float | None, extra: Sequence[str]) -> list[str]:
    options = ["--legacy"] if legacy else []
    if axis_start is None:
        options.append("--no-axis")
    else:
        options += ["--axis-start", f"{axis_start * 1e3:.3f}"]
    return [*options, *extra]


class FirmwareBoard:
    """Board program ``kind`` in front of ``bus`` (the servos, without the Python board):
    the bus on an internal pty, the program on ``--bus`` that pty, :attr:`path` the PC
    side's pty. ``axis_start``: the simulated axis' power-up length (m; None: the board
    has no axis, ``--no-axis``); ``legacy``: the byte protocol mode; ``extra``: more of
    the program's options (``--nv FILE``, ``--trace FILE``). :meth:`close` (or leaving
    the ``with``) ends the program with SIGTERM, then the servos' server."""

    def __init__(self, bus: Transactor, kind: str, *, legacy: bool = False,
                 axis_start: float | None = None, extra: Sequence[str] = (),
                 startup: float = STARTUP):
        command = board_command(kind)
        self.kind = kind
        self.server: RunningServer = start_pty(bus)
        assert self.server.path is not None
        self.command = [*command, "--bus", self.server.path,
                        *_options(legacy, axis_start, extra)]
        self._stderr: collections.deque[str] = collections.deque(maxlen=_TAIL)
        try:
            self.process = subprocess.Popen(self.command, stdout=subprocess.PIPE,
                                            stderr=subprocess.PIPE, text=True)
        except OSError as exc:
            self.server.close()
            raise FirmwareError(f"cannot start {command[0]}: {exc.strerror or exc}") from exc
        self._drain = threading.Thread(target=self._keep_stderr, daemon=True,
                                       name=f"{kind} stderr")
        self._drain.start()
        try:
            self.path = self._first_line(startup)
        except BaseException:
            self.close()
            raise

    def _keep_stderr(self) -> None:
        stream: IO[str] | None = self.process.stderr
        assert stream is not None
        for line in stream:
            self._stderr.append(line.rstrip("\n"))

    def _first_line(self, startup: float) -> str:
        stdout = self.process.stdout
        assert stdout is not None
        if select.select([stdout], [], [], startup)[0]:
            line = stdout.readline().strip()
            if line:
                return line
            # End of file: the program is exiting, but the kernel may not have reaped it
            # yet, and a poll this instant would report it still running.
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.process.wait(timeout=startup)
        self.process.poll()
        how = (f"exited with status {self.process.returncode}"
               if self.process.returncode is not None else f"printed nothing in {startup:g} s")
        self._drain.join(timeout=1.0)
        said = f": {self._stderr[-1]}" if self._stderr else ""
        raise FirmwareError(f"{Path(self.command[0]).name} {how}{said}")

    @property
    def url(self) -> str:
        return self.path

    @property
    def stderr(self) -> list[str]:
        """The last lines the program wrote on stderr."""
        return list(self._stderr)

    def running(self) -> bool:
        return self.process.poll() is None

    def close(self) -> int:
        """Stop the program (SIGTERM; killed if it has not ended within :data:`STOP` s)
        and the servos' server; returns the program's exit status."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=STOP)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._drain.join(timeout=STOP)       # its stderr ends with it
        for stream in (self.process.stdout, self.process.stderr):
            if stream is not None:
                stream.close()
        self.server.close()
        return self.process.returncode

    def __enter__(self) -> FirmwareBoard:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
