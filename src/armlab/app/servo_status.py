"""The servos' condition in user units, as ``armlab bus status`` prints it and the GUI's
Diagnostics tab shows it: one :class:`StatusRow` per device (°C, V, load in % of the stall
torque, + counter-clockwise), the same cells for both (:func:`status_cells`), and what
Clear error did (:class:`ClearReport`). The readings come from
:mod:`armlab.bus.diagnostics`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from armlab.app.results import OMIT_NONE
from armlab.bus.diagnostics import Cleared, ServoStatus

__all__ = ["STATUS_COLUMNS", "BusStatus", "ClearReport", "StatusRow", "clear_report",
           "status_cells", "status_row", "status_text"]

#: the columns of a status row, in order (text and GUI)
STATUS_COLUMNS = ("ID", "model", "temp", "voltage", "load", "torque", "limit", "errors")
NONE = "—"


@dataclass(frozen=True)
class StatusRow:
    """One device: ``load_percent`` of the stall torque (+ counter-clockwise, −
    clockwise), ``torque_limit`` raw (0..1023; 0 after a shutdown, ``shut_down``),
    ``errors`` the status's error bits by name; None where the device has no such
    register; ``missing``: why nothing was read."""
    id: int
    model: str
    temperature_c: int | None
    voltage_v: float | None
    load_percent: float | None
    torque_on: bool | None
    torque_limit: int | None
    shut_down: bool
    errors: list[str]
    missing: str | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True)
class BusStatus:
    url: str
    devices: list[StatusRow]


@dataclass(frozen=True)
class ClearReport:
    """What Clear error did on ``id``: ``wrote`` (``"torque_limit ← 1023"``), the error
    bits by name before and after, ``cleared`` and the one-line ``summary``."""
    url: str
    id: int
    cleared: bool
    wrote: list[str]
    errors_before: list[str]
    errors_after: list[str]
    torque_limit: int | None
    summary: str


def status_row(status: ServoStatus) -> StatusRow:
    load = status.load
    return StatusRow(status.servo_id, status.model, status.temperature,
                     None if status.voltage is None else round(status.voltage, 1),
                     None if load is None else round(100.0 * load, 1),
                     status.torque_enabled, status.torque_limit, status.shut_down,
                     list(status.errors), status.missing)


def clear_report(url: str, done: Cleared) -> ClearReport:
    return ClearReport(url, done.before.servo_id, done.cleared, list(done.wrote),
                       list(done.before.errors), list(done.after.errors),
                       done.after.torque_limit, done.summary())


def status_cells(row: StatusRow) -> list[str]:
    """The row's cells under :data:`STATUS_COLUMNS`; a device that did not answer has
    its reason in the last."""
    if row.missing is not None:
        return [str(row.id), row.model, *[NONE] * 5, row.missing]
    load = NONE if row.load_percent is None else f"{row.load_percent:+.1f} %"
    torque = NONE if row.torque_on is None else ("on" if row.torque_on else "off")
    errors = ", ".join(row.errors) or NONE
    if row.shut_down:
        errors += " (shut down: torque limit 0)"
    return [str(row.id), row.model,
            NONE if row.temperature_c is None else f"{row.temperature_c} °C",
            NONE if row.voltage_v is None else f"{row.voltage_v:.1f} V", load, torque,
            NONE if row.torque_limit is None else str(row.torque_limit), errors]


def status_text(status: BusStatus) -> str:
    """The rows as aligned columns under a header line naming the URL."""
    cells = [list(STATUS_COLUMNS), *(status_cells(r) for r in status.devices)]
    return "\n".join([f"{status.url}: {len(status.devices)} device(s)",
                      *("  " + _aligned(line, cells) for line in cells)])


def _aligned(line: Sequence[str], cells: list[list[str]]) -> str:
    widths = [max(len(c[k]) for c in cells) for k in range(len(STATUS_COLUMNS) - 1)]
    # numbers right-aligned, names left; the last column (errors) runs free
    right = (True, False, True, True, True, False, True)
    parts = [(cell.rjust(w) if r else cell.ljust(w))
             for cell, w, r in zip(line[:-1], widths, right, strict=True)]
    return "  ".join([*parts, line[-1]]).rstrip()
