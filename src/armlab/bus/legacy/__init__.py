"""The original PIC board (the founding document): its byte protocol, a host-side link, an emulator.

A lab with the document's board keeps working: the board sits between the PC (115200
baud) and the Dynamixel bus and takes raw commands with no framing or checksum.

- :mod:`~armlab.bus.legacy.commands`: the commands as bytes (host and board side), and
  their translation into Dynamixel instruction packets. No I/O.
- :class:`LegacyLink`: the Link the Arm driver uses, for what the old board can do.
- :class:`LegacyBoardEmulator`: the board's firmware in front of a simulated bus, with its
  8-byte reply forwarding; :func:`emulated_board` builds the lab's set-up in simulation.

What the legacy board cannot do is in :data:`LEGACY_NOTICE`; a CLI shows it when a user
picks the board (a ``legacy+`` URL).
"""

from armlab.bus.legacy.commands import LEGACY_BAUD, SERVO_IDS
from armlab.bus.legacy.emulator import (
    LegacyBoardEmulator,
    emulated_board,
    legacy_servos,
    set_status_return_level,
)
from armlab.bus.legacy.link import LEGACY_NOTICE, LegacyLink

__all__ = [
    "LEGACY_BAUD",
    "LEGACY_NOTICE",
    "SERVO_IDS",
    "LegacyBoardEmulator",
    "LegacyLink",
    "emulated_board",
    "legacy_servos",
    "set_status_return_level",
]
