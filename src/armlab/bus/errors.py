"""The bus layer's exceptions.

::

    ArmlabError
    └── BusError                         anything on the Dynamixel bus
        ├── TransportError               a URL that cannot be opened, a port that fails
        │   └── FirmwareError            the board's firmware program cannot be found,
        │                                built or started (the missing tool or file)
        ├── PacketError                  bytes that are not a valid packet (checksum, CRC,
        │   │                            length)
        │   └── ProtocolMismatchError    a servo answered in the other protocol (1.0 on a
        │                                2.0 bus): servo ID, both protocols
        ├── BusTimeoutError              no (complete) reply in time: servo ID, instruction
        ├── ServoError                   a status packet with error bits set: servo ID, the
        │                                error by name (1.0's bits, 2.0's result and
        │                                alert), the instruction and address
        ├── UnsupportedError             an operation this link or device cannot do
        │                                (BULK_READ on AX/RX, the prismatic axis on the
        │                                legacy board)
        └── DriverError                  the arm driver refuses or aborts a command
            ├── GoalLimitError           a goal outside a joint's limits (never sent):
            │                            ``.violation``, the shared LimitViolation
            ├── GoalEnvelopeError        a goal or sample outside the safety envelope
            │                            (never sent): ``.violation``, EnvelopeViolation
            ├── NotAtStartError          a trajectory that does not start where the arm
            │                            is (nothing sent): ``.here``, ``.start``
            ├── ServoSetupError          at connect, the devices contradict the model:
            │                            absent, another model, or an EEPROM setting
            │                            (servo, register, value)
            └── RecordingStopped         the move's recording stopped early (a full
                                         disk): the move stopped, the arm holds
    MoveStopped                          the user stopped a move (Arm.request_stop, the
                                         GUI's STOP): no failure, the arm holds

A goal of the wrong shape, or NaN, is an :class:`~armlab.errors.InputError`, as everywhere.
Low-level failures (pyserial's, the OS's) are translated once, at the transport, with
``raise ... from exc``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from armlab.errors import ArmlabError, EnvelopeViolation, LimitViolation
from armlab.units import format_joint

if TYPE_CHECKING:
    from armlab.bus.protocol import ErrorBit
    from armlab.bus.protocol2 import ErrorStatus

__all__ = [
    "BusError",
    "BusTimeoutError",
    "CurrentControlError",
    "DriverError",
    "FirmwareError",
    "GoalEnvelopeError",
    "GoalLimitError",
    "MoveStopped",
    "NotAtStartError",
    "PacketError",
    "ProtocolMismatchError",
    "RecordingStopped",
    "ServoError",
    "ServoSetupError",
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


class FirmwareError(TransportError):
    """The board's firmware program (the host build, the simavr image) cannot be found,
    built or started; the message names the missing tool or file, or the program's own
    one-line complaint."""


class PacketError(BusError):
    """Bytes that do not form a valid packet, or arguments that cannot be encoded as one."""


class ProtocolMismatchError(PacketError):
    """A servo answered in the other Dynamixel protocol (a whole, valid packet of it): the
    bus and the servo disagree, and its bytes are never read as this protocol's values.

    Attributes: ``servo_id``, ``found`` (the protocol it answered in), ``expected``.
    """

    def __init__(self, *, servo_id: int, found: int, expected: int):
        self.servo_id, self.found, self.expected = servo_id, found, expected
        super().__init__(f"servo {servo_id} answered in Protocol {found}.0, but this bus "
                         f"speaks Protocol {expected}.0: set the bus's or the servo's "
                         f"protocol to {found} (one bus speaks one protocol)")


class UnsupportedError(BusError):
    """The link or the device cannot do what was asked."""


class DriverError(BusError):
    """The arm driver refused a command or stopped a move."""


class CurrentControlError(DriverError):
    """Current control stopped: what happened (the servo, ``servo_id``, where one is to
    blame) and what the arm did (fell back to position mode, holding)."""

    def __init__(self, message: str, *, servo_id: int | None = None):
        self.servo_id = servo_id
        super().__init__(message)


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

    Attributes: ``servo_id``, ``protocol`` (1 or 2), ``error`` (the error byte, typed: an
    :class:`armlab.bus.protocol.ErrorBit` for Protocol 1.0, an
    :class:`armlab.bus.protocol2.ErrorStatus` for 2.0: its result code and alert bit),
    ``instruction`` (its name), ``address`` (or None). ``bits``: the 1.0 error bits (a
    Protocol 2.0 error has none: asking raises AttributeError, never a wrong value).
    """

    def __init__(self, *, servo_id: int, bits: int, instruction: str,
                 address: int | None, detail: str = "", protocol: int = 1):
        # the typed error bytes live with their codecs
        from armlab.bus.protocol import ErrorBit
        from armlab.bus.protocol2 import ErrorStatus

        self.servo_id = servo_id
        self.protocol = protocol
        self.error: ErrorBit | ErrorStatus = (ErrorBit(bits) if protocol == 1
                                              else ErrorStatus(bits))
        self.instruction = instruction
        self.address = address
        at = "" if address is None else f" at address {address}"
        extra = f" ({detail})" if detail else ""
        super().__init__(f"servo {servo_id}: {self.error.describe()} after {instruction}"
                         f"{at}{extra}")

    @property
    def bits(self) -> ErrorBit:
        from armlab.bus.protocol import ErrorBit

        if isinstance(self.error, ErrorBit):
            return self.error
        raise AttributeError(f"servo {self.servo_id} speaks Protocol 2.0: its error is "
                             f"{self.error.describe()} (.error), it has no 1.0 bits")


class GoalLimitError(DriverError):
    """A goal outside a joint's limits; the driver raises instead of sending it.

    ``violation``: the :class:`~armlab.errors.LimitViolation` (joint, value, limits and
    their source; ``sample``: the index into the trajectory, or None for one goal).
    """

    def __init__(self, violation: LimitViolation):
        self.violation = violation
        super().__init__(f"{violation.robot}: goal {violation.describe()}; nothing was sent")


class GoalEnvelopeError(DriverError):
    """A motion given to follow takes a link frame or the tool out of the model's safety
    envelope; the driver raises instead of sending any of it. ``violation``: the
    :class:`~armlab.errors.EnvelopeViolation` (point, sample, depth, region)."""

    def __init__(self, violation: EnvelopeViolation):
        self.violation = violation
        super().__init__(f"{violation.robot}: {violation.describe()}; nothing was sent")


class NotAtStartError(DriverError):
    """A trajectory's first sample is farther from the arm's measured joints than the
    servos' arrival tolerance; following it would jump there first. Nothing was sent.

    Attributes: ``robot``, ``here`` and ``start`` (joint values ``(n,)``, SI), ``joints``
    (the indices that differ).
    """

    def __init__(self, *, robot: str, here: NDArray[np.float64], start: NDArray[np.float64],
                 joints: Sequence[int], names: Sequence[str], prismatic: Sequence[bool]):
        self.robot, self.here, self.start, self.joints = robot, here, start, tuple(joints)
        detail = "; ".join(
            f"{names[j]}: the arm is at {format_joint(float(here[j]), prismatic[j])}, the "
            f"trajectory starts at {format_joint(float(start[j]), prismatic[j])}"
            for j in self.joints)
        super().__init__(f"{robot}: the trajectory does not start where the arm is "
                         f"({detail}); nothing was sent: move_to the trajectory's first "
                         f"sample first")


class ServoSetupError(DriverError):
    """The devices on the bus contradict the model (found at connect): a servo that does
    not answer, of another model, or whose control table (ID, angle limits, wheel mode,
    status return level) cannot work with the model.

    Attributes: ``problems``, one text each: the device, the register, its value and
    why it cannot work with the model.
    """

    def __init__(self, url: str, problems: Sequence[str]):
        self.url, self.problems = url, tuple(problems)
        super().__init__(f"{url}: " + "; ".join(self.problems))


class RecordingStopped(DriverError):  # noqa: N818 (named for what happened to the move)
    """The recording attached to the arm stopped early (``.cause``, its
    :class:`~armlab.recording.RecordingError`): a streaming move stops at its next tick
    and the arm holds where it is; a move is not started. The recording is closed and
    readable up to where it stopped."""

    def __init__(self, message: str, *, cause: Exception):
        self.cause = cause
        super().__init__(message)


class MoveStopped(ArmlabError):  # noqa: N818 (a user's stop is no error, hence no suffix)
    """A streamed move ended because the user asked (:meth:`armlab.bus.Arm.request_stop`);
    the arm holds where it is. Not a failure, so not a :class:`BusError`.

    Attributes: ``robot``, ``sample`` (the first sample not sent), ``time`` (s, its time
    from the start of the move), ``held`` (the joint values ``(n,)`` the arm holds at,
    SI; None when not known). ``reason`` and ``holds`` word the message (who stopped it,
    and where the arm holds, e.g. in the user's units).
    """

    def __init__(self, *, robot: str, sample: int, time: float,
                 held: NDArray[np.float64] | None = None, reason: str = "on request",
                 holds: str = "where it is"):
        self.robot, self.sample, self.time, self.held = robot, sample, time, held
        super().__init__(f"{robot}: stopped {reason} at sample {sample} (t = {time:.3f} s); "
                         f"the arm holds {holds}")
