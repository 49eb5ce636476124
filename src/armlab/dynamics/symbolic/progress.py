"""Progress reports of a derivation: the :data:`Progress` callback type,
``progress(fraction, message)``, and :class:`TextProgress`, a text progress bar."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TextIO, TypeAlias

__all__ = ["Progress", "TextProgress"]

Progress: TypeAlias = Callable[[float, str], None]


class TextProgress:
    """A one-line text progress bar, ``progress(fraction, message)``; on a stream that is
    not a terminal it writes a line per tenth instead of redrawing."""

    def __init__(self, stream: TextIO | None = None, width: int = 30) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.width = width
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -1
        self._shown = 0

    def __call__(self, fraction: float, message: str) -> None:
        fraction = min(max(fraction, 0.0), 1.0)
        filled = round(self.width * fraction)
        line = f"[{'#' * filled}{'.' * (self.width - filled)}] {100 * fraction:5.1f}% {message}"
        if self._tty:
            self.stream.write("\r" + line.ljust(self._shown))
            self._shown = len(line)
            if fraction >= 1.0:
                self.stream.write("\n")
        elif int(10 * fraction) != self._last:
            self._last = int(10 * fraction)
            self.stream.write(line + "\n")
        self.stream.flush()
