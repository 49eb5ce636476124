"""Control tables as data: the registers of the AX-12A, RX-28, RX-64 and the new board.

The tables live in ``data/control_tables.toml`` (ROBOTIS's e-Manual, "Control table";
the new board's register map, a project decision) and load once into frozen values::

    >>> table = control_table("AX-12A")          # or control_table(12)
    >>> table.register("goal_position").address
    30

Units the code computes with (SI after loading):

- ``position_unit``: rad per position unit for a servo (its catalog resolution, 300°/1023
  for the AX/RX, from :func:`armlab.model.get_servo`), m per unit for the board (0.1 mm).
- ``speed_unit``: rad/s per moving-speed unit (0.111 rpm for the AX/RX), m/s for the board
  (0.1 mm/s).
- ``load_unit``: fraction of the stall torque per load or torque unit. ROBOTIS gives
  "≈ 0.1 %"; armlab takes exactly 1/1023, so a load of 1023 is the full stall torque and
  the torque limit's 1023 lets the servo use all of it. 0 for the board (no load).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cache, cached_property
from importlib import resources
from pathlib import Path

from armlab import units
from armlab.errors import InputError
from armlab.model import ServoModel, get_servo
from armlab.model._fields import Fields, read_toml

__all__ = ["BOARD_ID", "BOARD_MODEL_NUMBER", "ControlTable", "Register", "board_table",
           "control_table", "control_tables", "load_control_tables"]

BOARD_ID = 100
BOARD_MODEL_NUMBER = 2816
_FORMAT = 1


@dataclass(frozen=True)
class Register:
    """One control-table entry. ``lo..hi`` is the writable range (None: read-only)."""

    name: str
    address: int
    size: int               # bytes, 1 or 2 (little-endian)
    access: str             # "R" or "RW"
    eeprom: bool            # kept over a power cycle
    lo: int | None
    hi: int | None
    default: int | None     # None: set by the device at power-up
    unit: str
    description: str

    @property
    def writable(self) -> bool:
        return self.access == "RW"

    @property
    def end(self) -> int:
        """First address after the register."""
        return self.address + self.size

    def encode(self, value: int) -> bytes:
        """``value`` as the register's bytes (little-endian)."""
        return value.to_bytes(self.size, "little")


@dataclass(frozen=True)
class ControlTable:
    """A device's registers and the units its values are in (see the module docstring)."""

    model: str
    number: int
    registers: tuple[Register, ...]
    position_unit: float    # rad (servo) or m (board) per position unit
    speed_unit: float       # rad/s (servo) or m/s (board) per speed unit
    load_unit: float        # fraction of the stall torque per load unit; 0 for the board
    servo: ServoModel | None = None   # the catalog entry (position data); None: the board

    @cached_property
    def size(self) -> int:
        """Bytes in the whole table (last address + its size)."""
        return max(r.end for r in self.registers)

    @cached_property
    def _by_name(self) -> dict[str, Register]:
        return {r.name: r for r in self.registers}

    @cached_property
    def by_address(self) -> tuple[Register | None, ...]:
        """The register covering each address 0..size-1 (None: reserved)."""
        cover: list[Register | None] = [None] * self.size
        for r in self.registers:
            for a in range(r.address, r.end):
                cover[a] = r
        return tuple(cover)

    @cached_property
    def write_ranges(self) -> tuple[tuple[int, int, int, int] | None, ...]:
        """Per address 0..size-1: (its register's first address, end, lo, hi) for a
        writable register, None where a write is refused (reserved or read-only)."""
        return tuple(None if r is None or r.lo is None or r.hi is None
                     else (r.address, r.end, r.lo, r.hi) for r in self.by_address)

    def register(self, key: str | int) -> Register:
        """A register by name (``"goal_position"``) or by its first address (30)."""
        if isinstance(key, str):
            found = self._by_name.get(key)
            if found is None:
                raise InputError(f"{self.model} has no register {key!r}; registers: "
                                 f"{', '.join(self._by_name)}")
            return found
        reg = self.by_address[key] if 0 <= key < self.size else None
        if reg is None or reg.address != key:
            what = "reserved" if reg is None else f"inside {reg.name} (at {reg.address})"
            if not 0 <= key < self.size:
                what = f"outside 0..{self.size - 1}"
            raise InputError(f"{self.model} has no register at address {key}: {what}")
        return reg

    def address(self, name: str) -> int:
        return self.register(name).address

    def has(self, name: str) -> bool:
        return name in self._by_name

    def defaults(self) -> bytearray:
        """The whole table at its factory values (0 where a register has no default): a
        new copy each call (every simulated device's power-up and RESET takes one)."""
        return bytearray(self._defaults)

    @cached_property
    def _defaults(self) -> bytes:
        mem = bytearray(self.size)
        for r in self.registers:
            if r.default is not None:
                mem[r.address:r.end] = r.default.to_bytes(r.size, "little")
        return bytes(mem)


# --------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------

_REGISTER_KEYS = ("address", "size", "name", "access", "lo", "hi", "default", "unit",
                  "description")


def _register(f: Fields, eeprom_end: int) -> Register:
    f.reject_unknown(_REGISTER_KEYS)
    size = f.integer("size", lo=1, hi=2)
    top = (1 << (8 * size)) - 1
    access = f.string("access", choices=["R", "RW"])
    lo = f.integer("lo", lo=0, hi=top) if f.has("lo") else None
    hi = f.integer("hi", lo=0, hi=top) if f.has("hi") else None
    if (access == "RW") != (lo is not None and hi is not None):
        raise f.error("access", access, "a RW register needs lo and hi, a R one has neither")
    address = f.integer("address", lo=0, hi=0xFF)
    return Register(
        name=f.string("name"), address=address, size=size, access=access,
        eeprom=address < eeprom_end, lo=lo, hi=hi,
        default=f.integer("default", lo=0, hi=top) if f.has("default") else None,
        unit=f.string("unit", default=""), description=f.string("description"))


def _layout(f: Fields) -> tuple[Register, ...]:
    eeprom_end = f.integer("eeprom_end", lo=0, hi=0xFF)
    regs = tuple(_register(r, eeprom_end) for r in f.tables("registers"))
    used: dict[int, str] = {}
    for r in regs:
        for a in range(r.address, r.end):
            if a in used:
                raise f.error("registers", r.name, f"address {a} is also {used[a]}")
            used[a] = r.name
    return regs


def _with_defaults(f: Fields, regs: tuple[Register, ...]) -> tuple[Register, ...]:
    overrides = f.table("defaults", required=False)
    names = {r.name for r in regs}
    overrides.reject_unknown(sorted(names))
    out = []
    for r in regs:
        if overrides.has(r.name):
            top = (1 << (8 * r.size)) - 1
            r = replace(r, default=overrides.integer(r.name, lo=0, hi=top))
        out.append(r)
    return tuple(out)


def _si(f: Fields, key: str) -> float:
    """``{ value, unit }`` to SI: an angular speed (rpm, deg/s, rad/s), a length or a
    length per second."""
    q = f.table(key)
    value = q.number("value", positive=True)
    unit = q.string("unit")
    base = unit.removesuffix("/s")
    if base in units.LENGTH_UNITS:
        return units.to_si(value, base, units.LENGTH_UNITS, "length")
    if unit in units.SPEED_UNITS:
        return units.speed_to_si(value, unit)
    raise q.error("unit", unit, "expected a length, a length/s or an angular speed unit")


def _model(f: Fields, layouts: dict[str, tuple[Register, ...]]) -> ControlTable:
    layout = f.string("layout", choices=sorted(layouts))
    servo = get_servo(f.string("servo")) if f.has("servo") else None
    # a servo's position unit is its catalog resolution; the board states its own
    position_unit = servo.resolution if servo is not None else _si(f, "position_unit")
    full_scale = f.integer("load_full_scale", lo=1) if f.has("load_full_scale") else None
    return ControlTable(
        model=f.string("name"), number=f.integer("number", lo=0, hi=0xFFFF),
        registers=_with_defaults(f, layouts[layout]), position_unit=position_unit,
        speed_unit=_si(f, "speed_unit"),
        load_unit=0.0 if full_scale is None else 1.0 / full_scale, servo=servo)


def load_control_tables(path: Path) -> dict[str, ControlTable]:
    """Read a control-table file into ``{model name: ControlTable}``."""
    root = Fields(read_toml(path), path)
    root.integer("format", lo=_FORMAT, hi=_FORMAT)
    layout_root = root.table("layout")
    layouts = {name: _layout(layout_root.table(name)) for name in layout_root.data}
    tables = [_model(f, layouts) for f in root.tables("model")]
    return {t.model: t for t in tables}


@cache
def control_tables() -> dict[str, ControlTable]:
    """Every shipped control table, by model name."""
    data = resources.files("armlab.bus") / "data" / "control_tables.toml"
    with resources.as_file(data) as p:
        return load_control_tables(p)


def control_table(model: str | int, tables: Mapping[str, ControlTable] | None = None
                  ) -> ControlTable:
    """A control table by model name (``"AX-12A"``, case-insensitive) or model number,
    from ``tables`` (default: the shipped ones, :func:`control_tables`)."""
    tables = control_tables() if tables is None else tables
    for t in tables.values():
        if (t.number == model if isinstance(model, int)
                else t.model.casefold() == str(model).casefold()):
            return t
    known = ", ".join(f"{t.model} ({t.number})" for t in tables.values())
    raise InputError(f"no control table for model {model!r}; known: {known}")


def board_table(tables: Mapping[str, ControlTable] | None = None) -> ControlTable:
    """The new controller board's table (ID 100, model number 2816, a project decision)."""
    return control_table(BOARD_MODEL_NUMBER, tables)
