"""Writing a command's text output to a file, with the error a user can act on."""

from __future__ import annotations

from pathlib import Path

from armlab.errors import InputError

__all__ = ["write_output"]


def write_output(path: Path, text: str, what: str) -> str:
    """Write ``text`` to ``path``; a failure is an InputError naming the file and why.
    Returns the path as a string."""
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot write the {what} to {str(path)!r}: "
                         f"{exc.strerror or exc}") from exc
    return str(path)
