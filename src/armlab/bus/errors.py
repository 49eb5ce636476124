"""The bus layer's exceptions.

::

    ArmlabError
    └── BusError                         anything on the Dynamixel bus
        ├── TransportError               a URL that cannot be opened, a port that fails
        ├── PacketError                  bytes that are not a valid packet (checksum, length)
        ├── BusTimeoutError              no (complete) reply in time: servo ID, instruction
        ├── ServoError                   a status packet with error bits set: servo ID, the
        │                                bits by name, the instruction and address
        ├── UnsupportedError             an operation this link or device cannot do
        │                                (BULK_READ on AX/RX, the prismatic axis on the
        │                                legacy board)
        └── DriverError                  the arm driver refuses or aborts a command
            └── GoalLimitError           a goal outside a joint's limits (never sent):
                                         ``.violation``, the shared LimitViolation
    MoveStopped                          the user stopped a move (Arm.request_stop, the
                                         GUI's STOP): no failure, the arm holds

A goal of the wrong shape, or NaN, is an :class:`~armlab.errors.InputError`, as everywhere.
Low-level failures (pyserial's, the OS's) are translated once, at the transport, with
``raise ... from exc``.
"""

from __future__ import annotations

from armlab.errors import ArmlabError, LimitViolation

__all__ = [
    "BusError",
    "BusTimeoutError",
    "DriverError",
    "GoalLimitError",
    "MoveStopped",
    "PacketError",
    "ServoError",
    "TransportError",
    "UnsupportedError",
]


class BusError(ArmlabError):
    """Base of every bus-layer error."""


class TransportError(BusError):
    """A transport cannot be opened or has failed (``url`` says which)."""

    def __init__(self, message: str, *, url: str | None = None):
        self.url = url
        super().__init__(message if url is None else f"{url}: {message}")


class PacketError(BusError):
    """Bytes that do not form a valid Protocol 1.0 packet."""


class UnsupportedError(BusError):
    """The link or the device cannot do what was asked."""


class DriverError(BusError):
    """The arm driver refused a command or stopped a move."""


class BusTimeoutError(BusError):
    """No complete reply arrived in time.

    Attributes: ``servo_id``, ``instruction`` (the instruction's name), ``address``
    (or None), ``timeout`` (s), ``attempts``.
    """

    def __init__(self, *, servo_id: int, instruction: str, address: int | None,
                 timeout: float, attempts: int = 1, received: int = 0):
        self.servo_id = servo_id
        self.instruction = instruction
        self.address = address
        self.timeout = timeout
        self.attempts = attempts
        self.received = received
        at = "" if address is None else f" at address {address}"
        tries = "" if attempts == 1 else f" ({attempts} attempts)"
        got = "no reply" if received == 0 else f"an incomplete reply ({received} bytes)"
        super().__init__(f"servo {servo_id}: {got} to {instruction}{at} within "
                         f"{timeout * 1e3:.1f} ms{tries}")


class ServoError(BusError):
    """A servo answered with error bits set.

    Attributes: ``servo_id``, ``bits`` (an :class:`armlab.bus.protocol.ErrorBit`),
    ``instruction`` (its name), ``address`` (or None).
    """

    def __init__(self, *, servo_id: int, bits: int, instruction: str,
                 address: int | None, detail: str = ""):
        from armlab.bus.protocol import ErrorBit  # the enum lives with the codec

        self.servo_id = servo_id
        self.bits = ErrorBit(bits)
        self.instruction = instruction
        self.address = address
        at = "" if address is None else f" at address {address}"
        extra = f" ({detail})" if detail else ""
        super().__init__(f"servo {servo_id}: {self.bits.describe()} after {instruction}"
                         f"{at}{extra}")


class GoalLimitError(DriverError):
    """A goal outside a joint's limits; the driver raises instead of sending it.

    ``violation``: the :class:`~armlab.errors.LimitViolation` (joint, value, limits and
    their source; ``sample``: the index into the trajectory, or None for one goal).
    """

    def __init__(self, violation: LimitViolation):
        self.violation = violation
        super().__init__(f"{violation.robot}: goal {violation.describe()}; nothing was sent")


class MoveStopped(ArmlabError):  # noqa: N818 (a user's stop is no error, hence no suffix)
    """A streamed move ended because the user asked (:meth:`armlab.bus.Arm.request_stop`);
    the arm holds where it is. Not a failure, so not a :class:`BusError`.

    Attributes: ``robot``, ``sample`` (the first sample not sent), ``time`` (s, its time
    from the start of the move).
    """

    def __init__(self, *, robot: str, sample: int, time: float):
        self.robot, self.sample, self.time = robot, sample, time
        super().__init__(f"{robot}: stopped on request at sample {sample} (t = {time:.3f} s); "
                         f"the arm holds where it is")
