"""The bench's Diagnostics tab: every device of the arm, live — temperature, voltage, load,
torque on/off, torque limit and the error bits by name (the rows ``armlab bus status``
prints: :mod:`armlab.app.servo_status`) — and Clear error / Reboot for a chosen servo.

While the port is open the tab reads the devices every :data:`REFRESH` s, one READ each
(:func:`armlab.bus.diagnostics.arm_status`), through :meth:`Session.on_arm`: on the bus
thread, between the worker's jobs. A streamed move is one job that holds the bus until it
ends, so a read never lands inside it; none is even asked for while a move runs (the
table keeps its last reading and says so), nor while the last one is still waiting.
A read that fails is said in the tab, not as the session's message, so a refresh never
buries what the user did last.

Clear error (:func:`armlab.bus.diagnostics.clear_error`) restores an AX/RX servo after a
shutdown and says what it did, or what persists (a servo still too hot). Reboot is a
Protocol 2.0 instruction: for these Protocol 1.0 servos the tab says plainly that a power
cycle restarts one.
"""

from __future__ import annotations

import html
import threading
import time
from typing import TYPE_CHECKING, ClassVar

import viser

from armlab.app.gui import widgets
from armlab.app.gui.panels import assign
from armlab.app.servo_status import STATUS_COLUMNS, StatusRow, status_cells, status_row
from armlab.bus import Arm
from armlab.bus.conversions import JointMap
from armlab.bus.diagnostics import Cleared, arm_status, clear_error, reboot
from armlab.bus.registers import device_registers
from armlab.errors import ArmlabError

if TYPE_CHECKING:
    from armlab.app.gui.view import GuiApp

__all__ = ["REFRESH", "DiagnosticsTab", "status_table"]

REFRESH = 0.5            # s between reads while the port is open
STALE = 5.0              # s after which a read never answered counts as dropped


def status_table(rows: list[StatusRow]) -> str:
    """The rows as an HTML table under :data:`STATUS_COLUMNS`, compact enough for the
    bench panel; error bits in bold red."""
    cell = "padding:2px 5px;white-space:nowrap"
    head = "".join(f'<th style="{cell};text-align:{_ALIGN[c]}">{c}</th>'
                   for c in STATUS_COLUMNS)
    body = []
    for row in rows:
        cells = [html.escape(c) for c in status_cells(row)]
        bad = bool(row.errors or row.missing)
        tds = [f'<td style="{cell};text-align:{_ALIGN[c]}">{v}</td>'
               for c, v in zip(STATUS_COLUMNS[:-1], cells[:-1], strict=True)]
        last = "color:#c92a2a;font-weight:600" if bad else ""
        tds.append(f'<td style="padding:2px 5px;{last}">{cells[-1]}</td>')
        body.append(f"<tr>{''.join(tds)}</tr>")
    return (f'<table class="armlab-diagnostics" style="width:100%;font-size:0.8em;'
            f'border-collapse:collapse"><thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(body)}</tbody></table>")


_ALIGN = {c: "right" if c in ("ID", "temp", "voltage", "load", "limit") else "left"
          for c in STATUS_COLUMNS}


class DiagnosticsTab:
    """The Diagnostics tab (module docstring)."""

    TITLE: ClassVar[str] = "Diagnostics"
    ICON: ClassVar[viser.IconName] = viser.Icon.STETHOSCOPE

    def __init__(self, app: GuiApp, tab: viser.GuiTabHandle) -> None:
        self.app, self.tab, self.session = app, tab, app.session
        self.rows: list[StatusRow] = []
        self._error = ""                     # why the last reading failed
        self._asked: float | None = None     # monotonic time of the read awaited
        self._lock = threading.Lock()
        self._wake = threading.Event()
        gui = app.server.gui
        with tab:
            self.note = gui.add_markdown("")
            self.table = gui.add_html("")
            self.servo = gui.add_dropdown("Servo", ("—",))
            self.clear = gui.add_button("Clear error", icon=viser.Icon.ERASER)
            self.reboot = gui.add_button("Reboot", icon=viser.Icon.REFRESH)
        self._options: tuple[str, ...] = ()  # the view's own record, never the control's
        app.accepts(self.servo, widgets.choice(self.servo.label, lambda: self._options))
        self.servo.on_update(app.guard(lambda _: None))     # read by the buttons
        self.clear.on_click(app.guard(lambda _: self.clear_chosen()))
        self.reboot.on_click(app.guard(lambda _: self.reboot_chosen()))
        self.rebuild()
        threading.Thread(target=self._refresh_loop, name="armlab-diagnostics",
                         daemon=True).start()

    # --- the app's hooks ----------------------------------------------------------------
    def rebuild(self) -> None:
        """The servo choice of the session's (new) robot; no readings yet."""
        regs = device_registers(JointMap.of(self.session.robot.model))
        self._tables = {sid: regs[sid].table for sid in sorted(regs)}
        options = tuple(f"{sid} ({table.model})" for sid, table in self._tables.items())
        self._options = options
        with self.app.quiet():
            self.servo.options = options
            assign(self.servo, options[0])
        with self._lock:
            self.rows, self._asked = [], None
        self._show()

    def on_session(self, what: str) -> None:
        if what in ("connection", "moving", "robot"):
            self._show()
            self._wake.set()          # read at once when the port opens or a move ends

    # --- reading ------------------------------------------------------------------------
    def _refresh_loop(self) -> None:
        while not self.app.stopped:
            self._wake.wait(REFRESH)
            self._wake.clear()
            if not self.app.stopped:
                self.refresh()

    def refresh(self) -> bool:
        """Ask for one reading of every device (False: the port is closed, a move runs,
        or a reading is still awaited)."""
        s = self.session
        now = time.monotonic()
        with self._lock:
            if not s.connected or s.moving or (
                    self._asked is not None and now - self._asked < STALE):
                return False
            self._asked = now
        asked = s.on_arm("diagnostics", _read, self._shown)
        if not asked:
            with self._lock:
                self._asked = None
        return asked

    def _shown(self, result: object) -> None:
        """On the bus thread: the reading (or why there is none) into the table."""
        with self._lock:
            self._asked = None
            if isinstance(result, list):
                self.rows = result
                self._error = ""
            else:
                self._error = str(result)
        self._show()

    def _show(self) -> None:
        s = self.session
        if self.app.stopped:
            return                    # a reading that arrives after the server stopped
        with self._lock:
            rows, error = list(self.rows), self._error
        if not s.connected:
            note = "*Open the port to read the servos.*"
            rows = []
        elif s.moving:
            note = f"*A move runs: the last reading stands; read again every {REFRESH:g} s " \
                   "after it ends.*"
        else:
            note = f"*Read every {REFRESH:g} s from the bus, one READ per device.*"
        if error:
            note += f"\n\n**not read:** {error}"
        self.note.content = note
        self.table.content = status_table(rows) if rows else ""

    # --- actions ------------------------------------------------------------------------
    def _chosen(self) -> int:
        return int(str(self.servo.value).split()[0])

    def clear_chosen(self) -> bool:
        """Clear error on the chosen servo (on the bus thread); what it did is the
        session's message."""
        sid = self._chosen()
        table = self._tables[sid]

        def clear(arm: Arm) -> Cleared:
            return clear_error(arm.link, sid, table)

        def said(result: object) -> None:
            if isinstance(result, Cleared):
                self.session.say(result.summary(), "info" if result.cleared else "warning")
            self._wake.set()

        return self.session.on_arm("clear error", clear, said)

    def reboot_chosen(self) -> None:
        """Reboot: these servos speak Protocol 1.0, which has none (said plainly)."""
        sid = self._chosen()
        try:
            reboot(sid, self._tables[sid])
        except ArmlabError as exc:
            self.session.say(str(exc), "warning")


def _read(arm: Arm) -> list[StatusRow] | str:
    """Every device's row, or why they cannot be read (the legacy board cannot)."""
    try:
        return [status_row(r) for r in arm_status(arm)]
    except ArmlabError as exc:
        return str(exc)
