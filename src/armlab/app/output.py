"""Writing a command's output files, with the error a user can act on.

A command checks every file it will write (:func:`check_writable`) before it does the
work, so a missing directory costs nothing and prints one line; the write itself
(:func:`write_output`, :func:`write_with`) turns an ``OSError`` into an
:class:`~armlab.errors.InputError` naming the file and why.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from armlab.errors import InputError

__all__ = ["check_writable", "write_output", "write_with"]


def check_writable(path: Path | str | None, what: str) -> None:
    """Refuse, before any work, a ``path`` whose directory does not exist or cannot be
    written, or that is a directory; None (no file asked for) passes."""
    if path is None:
        return
    target = Path(path)
    folder = target.parent
    problem = None
    if target.is_dir():
        problem = "it is a directory"
    elif not folder.is_dir():
        problem = f"the directory {str(folder)!r} does not exist"
    elif not os.access(folder, os.W_OK):
        problem = f"the directory {str(folder)!r} is not writable"
    if problem is not None:
        raise InputError(f"cannot write the {what} to {str(target)!r}: {problem}")


def write_with(path: Path | str, what: str, action: Callable[[], object]) -> None:
    """Run ``action``, which writes ``path``; a failure is an InputError naming it."""
    try:
        action()
    except OSError as exc:
        raise InputError(f"cannot write the {what} to {str(path)!r}: "
                         f"{exc.strerror or exc}") from exc


def write_output(path: Path, text: str, what: str) -> str:
    """Write ``text`` to ``path``; a failure is an InputError naming the file and why.
    Returns the path as a string."""
    write_with(path, what, lambda: path.write_text(text, encoding="utf-8"))
    return str(path)
