"""The ``armlab`` command line. Millimetres and degrees, like the founding document.

Every command takes ``--json``. An error prints one line on stderr, never a traceback,
and exits with the status :data:`EXIT_STATUS` gives its class: 1 (``armlab: ...``) for a
target or a line that cannot be solved, 2 (``armlab: error: ...``) for bad input and
everything else. A usage error (an unknown option, a missing argument, a number option
given NaN, infinity, a negative or absurdly large value: :class:`Number`, :class:`Count`)
is one line too, ``armlab traj: error: argument --dt: ...``, exit 2; the usage text comes
only with ``--help``. Ctrl-C exits 130 (:data:`INTERRUPTED`) with one line; an exception
armlab did not mean to raise is a bug, reported in one line with exit 70
(:data:`INTERNAL_ERROR`; ``ARMLAB_TRACEBACK=1`` shows the traceback).

Each command lives in a module of its own (:data:`COMMANDS`), imported only when that
command runs: ``armlab fk`` never loads the plotting, symbolic, bus or GUI stacks.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import math
import os
import signal
import sys
import threading
import warnings
from collections.abc import Callable, Collection, Iterator, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Literal, NoReturn, Protocol, TextIO

from armlab import __version__
from armlab.app.results import Report, to_json
from armlab.checks import quote
from armlab.errors import ArmlabError

__all__ = ["COMMANDS", "EXIT_STATUS", "INTERNAL_ERROR", "INTERRUPTED", "MAX_MAGNITUDE",
           "Command", "Count", "Handler", "Number", "Parser", "Subcommands", "add_command",
           "exit_status", "main", "on_ctrl_c"]

#: the exit status of an error, by the first of its classes (most specific first, along
#: its MRO) listed here; named, not imported, so that no command loads another's layer
EXIT_STATUS: dict[str, int] = {
    "armlab.errors.KinematicsError": 1,         # no IK solution: reach, limits, numeric
    "armlab.trajectory.errors.LineError": 1,    # a Cartesian line leaves the workspace
    "armlab.bus.errors.MoveStopped": 130,       # Ctrl-C stopped armlab move (128 + SIGINT)
    "armlab.errors.ArmlabError": 2,             # bad input, files, plans, limits, the bus
}

#: exit status after Ctrl-C (the shell's 128 + SIGINT)
INTERRUPTED = 130
#: exit status of an exception armlab did not mean to raise (sysexits' EX_SOFTWARE)
INTERNAL_ERROR = 70
#: the largest magnitude a real-valued option takes: no length (mm), angle (°), time (s),
#: mass (kg) or rate of a desk-sized arm comes near it, and beyond it the kinematics
#: lose every digit (an angle of 10¹⁷° has no meaningful cosine)
MAX_MAGNITUDE = 1e9


class Parser(argparse.ArgumentParser):
    """argparse with the one line that matters: a usage error prints
    ``armlab traj: error: ...`` and exits 2, without the usage block (``--help`` shows it)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {_one_line(message)} (usage: {self.prog} "
                  f"--help)\n")


def _one_line(text: str, limit: int = 300) -> str:
    """``text`` on one line (its lines joined by "; "), cut to ``limit`` characters."""
    flat = "; ".join(part.strip() for part in text.splitlines() if part.strip())
    return flat if len(flat) <= limit else flat[:limit - 1] + "…"


@dataclass(frozen=True)
class Number:
    """An argparse ``type``: a finite real of magnitude at most :data:`MAX_MAGNITUDE`,
    positive or non-negative when ``sign`` says so; ``unit`` goes into the message
    (argparse adds the option's name: ``argument --dt: expected a positive number (s),
    got 'nan'``)."""
    unit: str = ""
    sign: Literal["any", "positive", "non-negative"] = "any"

    def __call__(self, text: str) -> float:
        kind = "" if self.sign == "any" else f"{self.sign} "
        unit = f" ({self.unit})" if self.unit else ""
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a {kind}number{unit}, got {quote(text)}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite {kind}number{unit}, got "
                                             f"{quote(text)}")
        if abs(value) > MAX_MAGNITUDE:
            raise argparse.ArgumentTypeError(
                f"{quote(text)} is beyond ±{MAX_MAGNITUDE:g}{unit}: no length, angle, "
                f"time or mass of these arms comes near it")
        if (self.sign == "positive" and value <= 0) or (self.sign == "non-negative"
                                                       and value < 0):
            raise argparse.ArgumentTypeError(f"expected a {kind}number{unit}, got {quote(text)}")
        return value


@dataclass(frozen=True)
class Count:
    """An argparse ``type``: a whole number ≥ ``minimum``, given in digits (``1000000``,
    not ``1e6``). An upper bound belongs to the library that does the work."""
    minimum: int = 1

    def __call__(self, text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a whole number ≥ {self.minimum}, got {quote(text)}"
            ) from None
        if value < self.minimum:
            raise argparse.ArgumentTypeError(f"expected a whole number ≥ {self.minimum}, "
                                             f"got {quote(text)}")
        return value


#: a command's handler takes the parsed arguments and returns (its result, its text)
Handler = Callable[[argparse.Namespace], tuple[Report, str]]


class Subcommands(Protocol):
    """What ``ArgumentParser.add_subparsers()`` returns, as the commands use it."""

    def add_parser(self, name: str, *, help: str, description: str
                   ) -> argparse.ArgumentParser: ...


@dataclass(frozen=True)
class Command:
    """A top-level command: the module (in :mod:`armlab.app`) whose ``register(sub)``
    adds it, and its one-line help. ``single``: it answers one configuration or target,
    so it runs the kernels interpreted (``armlab.kinematics.kernels``' ``"python"``
    backend): compiling or loading them would cost more than the answer."""
    module: str
    help: str
    single: bool = False


#: every command, in the order ``armlab --help`` lists them
COMMANDS: dict[str, Command] = {
    "demo": Command("cmd_kinematics", "print the three arms and solve one IK for each",
                    single=True),
    "info": Command("cmd_kinematics", "describe an arm: joints, limits, servos, poses",
                    single=True),
    "fk": Command("cmd_kinematics", "forward kinematics: joint values (deg; mm for "
                  "prismatic) to tool pose", single=True),
    "ik": Command("cmd_kinematics", "inverse kinematics: target x y z (mm) to joint values",
                  single=True),
    "dynamics": Command("cmd_dynamics", "inverse dynamics τ = D·q̈ + H + C at one state "
                        "(deg, deg/s, deg/s²; N·m out)", single=True),
    "equations": Command("cmd_equations", "the dynamics τ = D·q̈ + H + C as formulas (g kept "
                         "as a symbol): Markdown, LaTeX or generated numpy code"),
    "size": Command("cmd_size", "actuator sizing: holding, check-pose and trajectory "
                    "torques against each servo, safety factors, lightest servo that fits"),
    "traj": Command("cmd_traj", "point-to-point joint trajectory (deg; mm for prismatic "
                    "joints) checked against every servo's speed"),
    "simulate": Command("cmd_simulate", "a point-to-point move on the simulated, physical "
                        "arm: commanded against simulated joints, tracking error and sag, "
                        "torques against each servo's limit"),
    "line": Command("cmd_workspace", "Cartesian straight line (mm, deg) solved by IK at "
                    "every sample, timed by a quintic"),
    "workspace": Command("cmd_workspace", "sample the workspace over the joint limits; the "
                         "document's radii beside the sampled extremes, and the volume"),
    "reach": Command("cmd_workspace", "exact reachability of a target through the IK: exit "
                     "0 when reachable, 1 with the reason when not", single=True),
    "urdf": Command("cmd_urdf", "export an arm as URDF (links, joints, limits, inertials; "
                    "SI units)"),
    "mjcf": Command("cmd_mjcf", "export an arm as a MuJoCo model (MJCF: links, shapes, "
                    "inertials, DC-motor actuators, table; needs armlab[mujoco])"),
    "ros2-control": Command("cmd_ros2", "export an arm for ros2_control: the URDF with a "
                            "<ros2_control> block, and the controllers' YAML"),
    "convert": Command("cmd_convert", "convert a Robotics Toolbox DH robot (rtb:Puma560) "
                       "to an armlab model file, or a model file to the Toolbox's Python"),
    "bus": Command("cmd_bus", "talk to the devices on a Dynamixel bus (Protocol 1.0)"),
    "move": Command("cmd_bus", "move an arm to joint values (default: the simulated arm)"),
    "record": Command("cmd_record", "record an arm that something else moves: joints, /tf, "
                      "the URDF and diagnostics into a new rosbag2 directory (MCAP)"),
    "run": Command("cmd_run", "run a program of a project file on an arm, planned and "
                   "checked whole before anything is sent (default: the simulated arm)"),
    "replay": Command("cmd_replay", "drive an arm with a recording's commanded joints, "
                      "checked against its limits first (default: the simulated arm)"),
    "plot": Command("cmd_replay", "plot a recording: each joint commanded against measured "
                    "(deg; mm for prismatic joints)"),
    "teach": Command("cmd_teach", "teach poses by hand: limp joints, move the arm, save "
                     "named poses into the project file; the arm holds at the end"),
    "jog": Command("cmd_jog", "jog an arm from the keyboard: a joint, or the tool in the "
                   "base or tool frame, step by step (default: the simulated arm)"),
    "sim-bus": Command("cmd_simbus", "serve a simulated arm's Dynamixel bus on a pty or "
                       "TCP; prints the device path or URL on its first line"),
    "gui": Command("cmd_gui", "the lab GUI in the browser: IK, FK, planning, moving the "
                   "arm (the simulated arm unless --bus names a port)"),
    "foxglove": Command("cmd_foxglove", "the live view in Foxglove: serve an arm's measured "
                        "joints, /tf and URDF on a local websocket (needs "
                        "armlab[foxglove])"),
    "ros2": Command("cmd_ros2", "experimental ROS 2 bridge: /joint_states, "
                    "/robot_description, and JointTrajectory goals through the driver's "
                    "checks (needs armlab[ros2])"),
}


def add_command(sub: Subcommands, name: str, handler: Handler,
                help_text: str | None = None) -> argparse.ArgumentParser:
    """Register a command (every command takes ``--json``); used by the command modules'
    ``register(sub)``. A top-level command's help comes from :data:`COMMANDS`."""
    text = COMMANDS[name].help if help_text is None else help_text
    p = sub.add_parser(name, help=text, description=text)
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(handler=handler)
    return p


def _module(name: str) -> ModuleType:
    return importlib.import_module(f"armlab.app.{name}")


def _command_modules() -> list[ModuleType]:
    """Every command module, in :data:`COMMANDS` order (this imports them all)."""
    names = dict.fromkeys(c.module for c in COMMANDS.values())
    return [_module(name) for name in names]


def _parser(load: Collection[str] | None = None) -> argparse.ArgumentParser:
    """The command line with every command's arguments, or only with those of the
    commands in ``load`` (the others listed by name and help, their modules not
    imported)."""
    parser = Parser(
        prog="armlab", description="Design, analyse and drive small servo-built arms. "
        "ROBOT is scara, anthropomorphic, puma or the path of a model file.")
    parser.add_argument("--version", action="version", version=f"armlab {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    wanted = {COMMANDS[n].module for n in (COMMANDS if load is None else load)
              if n in COMMANDS}
    done: set[str] = set()
    for name, command in COMMANDS.items():
        if command.module not in wanted:
            sub.add_parser(name, help=command.help, description=command.help)
        elif command.module not in done:
            done.add(command.module)
            register: Callable[[Subcommands], None] = _module(command.module).register
            register(sub)
    return parser


def _command_of(argv: Sequence[str]) -> str | None:
    """The command a command line names: its first word that is not an option."""
    return next((a for a in argv if not a.startswith("-")), None)


def exit_status(exc: ArmlabError) -> int:
    """The CLI's exit status for ``exc``, from :data:`EXIT_STATUS`."""
    for cls in type(exc).__mro__:
        status = EXIT_STATUS.get(f"{cls.__module__}.{cls.__qualname__}")
        if status is not None:
            return status
    raise AssertionError("unreachable: ArmlabError is in the table")  # pragma: no cover


def _kernels_for(command: str | None) -> contextlib.AbstractContextManager[None]:
    """Interpreted kernels for a single-configuration command, unless the user chose a
    backend (``ARMLAB_KERNELS``)."""
    if command is None or not COMMANDS[command].single or "ARMLAB_KERNELS" in os.environ:
        return contextlib.nullcontext()
    from armlab.kinematics.kernels import backend
    return backend("python")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (also for ``--help`` and usage errors, which
    argparse ends with ``SystemExit``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = _command_of(argv)
    try:
        args = _parser(() if command is None else (command,)).parse_args(argv)
    except SystemExit as exc:   # --help (0) or a usage error (2), already printed
        return exc.code if isinstance(exc.code, int) else 2
    handler: Handler = args.handler
    try:
        with _kernels_for(command), _warnings_in_one_line(f"armlab {args.command}"):
            data, text = handler(args)
    except ArmlabError as exc:
        status = exit_status(exc)
        print(f"armlab: {'error: ' if status == 2 else ''}{_one_line(str(exc), 2000)}",
              file=sys.stderr, flush=True)
        return status
    except KeyboardInterrupt:
        print(f"armlab {args.command}: interrupted", file=sys.stderr)
        return INTERRUPTED
    except Exception as exc:
        return _internal_error(f"armlab {args.command}", exc)
    try:
        print(json.dumps(to_json(data), indent=2) if args.json else text, flush=True)
    except BrokenPipeError:
        # the reader went away (armlab ... | head): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


@contextlib.contextmanager
def _warnings_in_one_line(prog: str) -> Iterator[None]:
    """A warning (a model's ModelWarning: a supply voltage outside a servo's rating) as
    one line, ``armlab size: warning: ...``, not Python's two (message and source line)."""
    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: TextIO | None = None, line: str | None = None) -> None:
        print(f"{prog}: warning: {_one_line(str(message), 300)}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


def _internal_error(prog: str, exc: Exception) -> int:
    """A bug, not the user's input: one line naming the exception (``ARMLAB_TRACEBACK=1``
    re-raises it, for whoever fixes it)."""
    if os.environ.get("ARMLAB_TRACEBACK"):
        raise exc
    print(f"{prog}: internal error: {type(exc).__name__}: {_one_line(str(exc), 200)} (a "
          f"bug in armlab; ARMLAB_TRACEBACK=1 shows where)", file=sys.stderr)
    return INTERNAL_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())


@contextlib.contextmanager
def on_ctrl_c(handler: Callable[[], None]) -> Iterator[None]:
    """Inside, Ctrl-C (SIGINT) calls ``handler()`` (ask a move to stop at its next tick,
    where the driver holds the arm) instead of raising KeyboardInterrupt wherever the main
    thread is, a bus exchange included; off the main thread, which may not handle
    signals, nothing changes. The previous handler is back on the way out."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: handler())
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
