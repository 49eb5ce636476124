"""What a browser tab may choose: the arms the robot selector offers and the bus URLs the
port accepts.

A tab is a web page: whatever it sends is checked here before anything is loaded or
opened. The selector offers the shipped arms and the model files given on the command
line (loaded once, at start), never a path a tab names. The port accepts

- an empty URL: the session's own simulated arm;
- the ``--bus`` URL given on the command line, as it is;
- ``sim://NAME`` of an offered arm (``legacy+`` allowed), and ``loop://``;
- a serial device: ``/dev/…`` (no ``..``) or ``COM3``;
- ``socket://HOST:PORT`` with HOST this machine (``127.0.0.1``, ``::1``, ``localhost``;
  read as text, never resolved), any host with ``allow_remote_bus``.

Refusals are :class:`~armlab.errors.InputError` whose text quotes what the tab sent,
shortened (:func:`armlab.checks.quote`), and says what is accepted.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from armlab.bus.transport import is_loopback_host
from armlab.checks import quote
from armlab.errors import InputError
from armlab.model import SHIPPED_ROBOTS, model_path, shipped_name
from armlab.robot import Robot, load_robot

__all__ = ["ROBOTS", "Offer"]

#: the shipped arms, in the selector's order
ROBOTS = ("puma", "anthropomorphic", "scara")
_SOCKET = re.compile(r"socket://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(\d{1,5})")
_DEVICE = re.compile(r"/dev/[A-Za-z0-9._+/-]+|COM[1-9]\d{0,2}")
_ACCEPTED = ("an empty URL (the simulated arm), sim://ROBOT of an offered arm, a serial "
             "device (/dev/ttyUSB0, COM3) or socket://127.0.0.1:PORT")


class Offer:
    """The arms and ports a tab may choose (see the module docstring).

    ``robots``: the arms beside the shipped ones, model file paths (loaded now: a bad
    file is an error at start, on the command line, not in a tab) or robots. A file's
    arm replaces a shipped arm of the same name. ``bus``: the ``--bus`` URL.
    """

    def __init__(self, robots: Sequence[str | Robot] = (), *, bus: str | None = None,
                 allow_remote_bus: bool = False):
        self.bus = bus
        self.allow_remote_bus = allow_remote_bus
        self._robots: dict[str, Robot | None] = dict.fromkeys(ROBOTS)   # None: not yet
        self._sources: dict[str, str] = {name: name for name in ROBOTS}
        given: set[str] = set()
        for entry in robots:
            if isinstance(entry, str) and shipped_name(entry) is not None:
                continue
            robot = load_robot(entry) if isinstance(entry, str) else entry
            source = robot.name if robot.model.source is None else str(robot.model.source)
            if robot.name in given:
                if self._sources[robot.name] == source:
                    continue                                   # the same file twice
                raise InputError(f"two model files name their arm {robot.name!r}: the "
                                 "robot selector needs one name per arm")
            given.add(robot.name)
            self._robots[robot.name] = robot
            self._sources[robot.name] = source

    @property
    def names(self) -> tuple[str, ...]:
        """The robot selector's options: the shipped arms, then the given ones."""
        return tuple(self._robots)

    def robot(self, name: str) -> Robot:
        """The offered arm ``name`` (a shipped arm's in any case); InputError for any
        other text."""
        name = (shipped_name(name) or name) if isinstance(name, str) else name
        if not isinstance(name, str) or name not in self._robots:
            raise InputError(f"robot {quote(name)} is not offered: choose "
                             f"{', '.join(self._robots)}")
        robot = self._robots[name]
        if robot is None:
            robot = self._robots[name] = load_robot(name)
        return robot

    def sim_url(self, name: str) -> str:
        """The simulated arm of the offered arm ``name``: ``sim://NAME`` for a shipped
        arm, ``sim://PATH`` for a file's."""
        robot = self.robot(name)
        if name in SHIPPED_ROBOTS and robot.model.source == model_path(name):
            return f"sim://{name}"
        return f"sim://{self._sources[name]}"

    def bus_url(self, url: str) -> str | None:
        """The URL to open for what a tab typed (None: the session's simulated arm);
        InputError when it is not accepted."""
        url = url.strip() if isinstance(url, str) else url
        if not isinstance(url, str) or len(url) > 200:
            raise InputError(f"port URL {quote(url)} is not accepted: use {_ACCEPTED}")
        if not url:
            return None
        if url == self.bus:
            return url
        legacy = url.startswith("legacy+")
        inner = url[len("legacy+"):] if legacy else url
        return ("legacy+" if legacy else "") + self._inner_url(url, inner)

    def _inner_url(self, url: str, inner: str) -> str:
        if inner == "loop://" or (_DEVICE.fullmatch(inner) and "/../" not in inner + "/"):
            return inner
        if inner.startswith("sim://"):
            name = inner[len("sim://"):]
            name = shipped_name(name) or name
            if name in self._sources:
                return f"sim://{self._sources[name]}"
            raise InputError(f"port URL {quote(url)}: sim:// takes an offered arm "
                             f"({', '.join(self._robots)}), not a file path")
        socket = _SOCKET.fullmatch(inner)
        if socket is not None and int(socket.group(2)) <= 65535:
            if self.allow_remote_bus or is_loopback_host(socket.group(1)):
                return inner
            raise InputError(f"port URL {quote(url)}: socket:// reaches this machine "
                             "only (127.0.0.1, ::1, localhost); start the GUI with "
                             "--allow-remote-bus for another host")
        raise InputError(f"port URL {quote(url)} is not accepted: use {_ACCEPTED}")
