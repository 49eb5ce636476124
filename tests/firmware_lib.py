"""The board's C core on the mock machine (``firmware/build/lib/libarmlab_board.so``,
``make -C firmware lib``), driven from Python with ctypes: power it up with a programmed
EEPROM, write bytes from the PC, let the mock clock run, take what it sent.

Time moves only when :class:`MockBoard` moves it, ``slice_us`` at a time with a
``board_step`` after each slice (a delayed status and a bridged packet's reply timeout
each end within one slice): :meth:`~MockBoard.pc_write` runs the board until nothing is
pending, at most ``max_slices`` slices (40 ms: a partial packet is pending too, and must
not age past the 100 ms a partial survives); :meth:`~MockBoard.pause` runs it through a
silence; :meth:`~MockBoard.drain` until nothing is pending, the partial packet left
dropped after its 100 ms.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

__all__ = ["BOARD_DEVICE", "BOARD_LEGACY", "FIRMWARE", "LIB_PATH", "MockBoard", "nv_image"]

FIRMWARE = Path(__file__).resolve().parent.parent / "firmware"
LIB_PATH = FIRMWARE / "build" / "lib" / "libarmlab_board.so"
BOARD_DEVICE, BOARD_LEGACY = 0, 1
NV_SIGNATURE = b"\xa5\x13"
EEPROM_END = 24
TAKE_CAP = 4096


class BoardConfig(ctypes.Structure):
    """``struct board_config`` of firmware/core/board.h."""

    _fields_ = [("mode", ctypes.c_uint8), ("has_axis", ctypes.c_uint8),
                ("reply_timeout_us", ctypes.c_uint32)]


def nv_image(eeprom: bytes) -> bytes:
    """The 27 NV bytes a host programs: the EEPROM area (addresses 0..23), the signature
    A5 13, and the checksum ~(sum of the 26 bytes before it) & 0xFF."""
    if len(eeprom) != EEPROM_END:
        raise ValueError(f"the EEPROM area is {EEPROM_END} bytes, got {len(eeprom)}")
    body = bytes(eeprom) + NV_SIGNATURE
    return body + bytes((~sum(body) & 0xFF,))


def _bind(lib: ctypes.CDLL, name: str, restype: object, *argtypes: object) -> object:
    fn = getattr(lib, name)
    fn.restype = restype
    fn.argtypes = list(argtypes)
    return fn


class MockBoard:
    """One loaded copy of the library (its state is the C core's globals: one board)."""

    def __init__(self, path: Path = LIB_PATH, *, slice_us: int = 5000, max_slices: int = 8):
        lib = ctypes.CDLL(str(path))
        u8, u16, u32 = ctypes.c_uint8, ctypes.c_uint16, ctypes.c_uint32
        buf = ctypes.c_char_p
        self._reset = _bind(lib, "mock_reset", None)
        self._advance = _bind(lib, "mock_advance_us", None, u32)
        self.now_us = _bind(lib, "mock_now_us", u32)
        self._pc_feed = _bind(lib, "mock_pc_feed", None, buf, u16)
        self._pc_take = _bind(lib, "mock_pc_take", u16, ctypes.c_void_p, u16)
        self._bus_feed = _bind(lib, "mock_bus_feed", None, buf, u16)
        self._bus_take = _bind(lib, "mock_bus_take", u16, ctypes.c_void_p, u16)
        self.pc_baud = _bind(lib, "mock_pc_baud", u32)
        self.bus_baud = _bind(lib, "mock_bus_baud", u32)
        self.set_echo_us = _bind(lib, "mock_set_echo_us", None, ctypes.c_int32)
        self.set_supply = _bind(lib, "mock_set_supply", None, u8)
        self.gripper_us = _bind(lib, "mock_gripper_us", u16)
        self.motor = _bind(lib, "mock_motor", ctypes.c_int16)
        self.nv_peek = _bind(lib, "mock_nv_peek", u8, u16)
        self._nv_poke = _bind(lib, "mock_nv_poke", None, u16, u8)
        self._init = _bind(lib, "board_init", None, ctypes.POINTER(BoardConfig))
        self.step = _bind(lib, "board_step", None)
        self.busy = _bind(lib, "board_busy", ctypes.c_bool)
        self._out = ctypes.create_string_buffer(TAKE_CAP)
        self.slice_us = slice_us
        self.max_slices = max_slices

    def power_up(self, *, axis: bool, nv: bytes | None, supply_dv: int,
                 echo_us: int = 1000, reply_timeout_us: int = 0,
                 mode: int = BOARD_DEVICE) -> None:
        """A fresh machine (clock 0, blank NV), ``nv`` programmed at address 0, then
        board_init."""
        self._reset()
        if nv is not None:
            poke = self._nv_poke
            for address, value in enumerate(nv):
                poke(address, value)
        self.set_supply(supply_dv)
        self.set_echo_us(echo_us)
        self._init(ctypes.byref(BoardConfig(mode, 1 if axis else 0, reply_timeout_us)))

    def advance(self, us: int) -> None:
        self._advance(us)

    def boot(self, us: int) -> None:
        """Let ``us`` pass with the board running (its first sensor reading, say)."""
        self.step()
        self._advance(us)
        self.step()

    def pause(self, us: int) -> None:
        """The PC is silent for ``us`` while the board runs, a step every slice."""
        step, advance, dt = self.step, self._advance, self.slice_us
        for _ in range(us // dt):
            advance(dt)
            step()
        advance(us % dt)
        step()

    def pc_write(self, data: bytes) -> None:
        """Bytes from the PC, then the board runs until idle (module docstring)."""
        self.pc_feed(data)
        self.run()

    def pc_feed(self, data: bytes) -> None:
        """Bytes from the PC into the board's link (it has not run yet)."""
        for k in range(0, len(data), 0xFFFF):      # the feed takes a uint16_t count
            piece = data[k:k + 0xFFFF]
            self._pc_feed(piece, len(piece))

    def bus_write(self, data: bytes) -> None:
        """Bytes from the servos."""
        self._bus_feed(data, len(data))

    def run(self, slices: int | None = None) -> None:
        """A step, then a slice and a step while anything is pending (module docstring)."""
        step, busy, advance, dt = self.step, self.busy, self._advance, self.slice_us
        step()
        for _ in range(self.max_slices if slices is None else slices):
            if not busy():
                return
            advance(dt)
            step()

    def drain(self, slices: int = 40) -> None:
        """The PC has finished: run until nothing is pending, a slice at a time (a partial
        packet left is dropped 100 ms after the board read its last byte)."""
        self.run(slices)

    def pc_take(self) -> bytes:
        """Everything the board has sent the PC since the last take."""
        return self._take(self._pc_take)

    def bus_take(self) -> bytes:
        """Everything the board has sent the servo bus since the last take."""
        return self._take(self._bus_take)

    def _take(self, fn: object) -> bytes:
        out = self._out
        parts = []
        while True:
            n = fn(out, TAKE_CAP)  # type: ignore[operator]
            parts.append(out.raw[:n])
            if n < TAKE_CAP:
                return b"".join(parts)
