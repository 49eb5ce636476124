"""The recording layer's errors (a branch of :class:`armlab.errors.ArmlabError`)::

    ArmlabError
    └── RecordingError            a recording cannot be made or read: the directory, the
        │                         disk, the file; its text names the path
        └── ReplayMismatchError   a recording made on another robot (names, joint count)
"""

from __future__ import annotations

from armlab.errors import ArmlabError

__all__ = ["RecordingError", "ReplayMismatchError"]


class RecordingError(ArmlabError):
    """A recording cannot be started, written or read; the text names the path and why."""


class ReplayMismatchError(RecordingError):
    """A recording's joints are not the robot's (another robot's bag)."""
