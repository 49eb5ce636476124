"""Layer 9, the bus: the Dynamixel Protocol 1.0 and 2.0 stacks and the arm driver.

- :mod:`~armlab.bus.protocol` — packets as bytes, a streaming decoder (no I/O)
- :mod:`~armlab.bus.protocol2`, :mod:`~armlab.bus.instructions2` — the same for Protocol
  2.0; :mod:`~armlab.bus.packet` — what both codecs share, and ``codec(1)`` /
  ``codec(2)``; :mod:`~armlab.bus.dialect` — what else the client must know of each
- :mod:`~armlab.bus.control_table` — the AX-12A, RX-28, RX-64 and board tables and the
  Protocol 2.0 X-series and MX(2.0) tables as data
- :mod:`~armlab.bus.conversions` — raw units ↔ SI
- :mod:`~armlab.bus.transport` — transports by URL (serial, ``socket://``, ``loop://``,
  ``sim://ROBOT``, ``legacy+``)
- :mod:`~armlab.bus.clock` — :class:`Clock`, the real clock
- :mod:`~armlab.bus.link` — :class:`Link`, what the driver asks of a bus, and the
  :class:`Capabilities` each link declares
- :mod:`~armlab.bus.client` — :class:`Bus`, transactions with timeouts and retries, in
  either protocol (one bus speaks one); :mod:`~armlab.bus.opening` — :func:`open_bus`,
  the protocol the URL or the model says
- :mod:`~armlab.bus.sim` — the simulated arm on a virtual bus, fault injection, servers
- :mod:`~armlab.bus.legacy` — the original PIC board's byte protocol
- :mod:`~armlab.bus.diagnostics` — each servo's condition (temperature, voltage, load,
  torque, error bits) in one READ, and what clears a shutdown
- :mod:`~armlab.bus.arm` — :class:`Arm`, the driver (with :mod:`~armlab.bus.goals`,
  :mod:`~armlab.bus.registers`, :mod:`~armlab.bus.scheduler`)
- :mod:`~armlab.bus.current` — :class:`CurrentControl`, an arm of X-series servos in
  current mode under a torque law (gravity compensation, computed torque)
"""

from armlab.bus.arm import Arm, FollowReport
from armlab.bus.client import Bus, Found
from armlab.bus.clock import Clock, RealClock
from armlab.bus.control_table import ControlTable, Register, board_table, control_table
from armlab.bus.current import CurrentControl, CurrentRun
from armlab.bus.errors import (
    BusError,
    BusTimeoutError,
    CurrentControlError,
    DriverError,
    GoalEnvelopeError,
    GoalLimitError,
    MoveStopped,
    PacketError,
    RecordingStopped,
    ServoError,
    TransportError,
    UnsupportedError,
)
from armlab.bus.link import BusStats, Capabilities, Feature, Link
from armlab.bus.opening import open_bus
from armlab.bus.protocol import Decoder, ErrorBit, Instruction, Packet
from armlab.bus.transport import open_transport

__all__ = [
    "Arm",
    "Bus",
    "BusError",
    "BusStats",
    "BusTimeoutError",
    "Capabilities",
    "Clock",
    "ControlTable",
    "CurrentControl",
    "CurrentControlError",
    "CurrentRun",
    "Decoder",
    "DriverError",
    "ErrorBit",
    "Feature",
    "FollowReport",
    "Found",
    "GoalEnvelopeError",
    "GoalLimitError",
    "Instruction",
    "Link",
    "MoveStopped",
    "Packet",
    "PacketError",
    "RealClock",
    "RecordingStopped",
    "Register",
    "ServoError",
    "TransportError",
    "UnsupportedError",
    "board_table",
    "control_table",
    "open_bus",
    "open_transport",
]
