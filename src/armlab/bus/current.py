"""Current (torque) control of a Protocol 2.0 arm: :class:`CurrentControl`.

The servos run in current mode (operating mode 0) and the host closes the loop: each cycle
one group read (FAST_SYNC_READ, else SYNC_READ) of present current, velocity and position
(addresses 126-135), a torque law of :mod:`armlab.control.torque` (gravity compensation,
computed torque along a trajectory), the torque turned into goal current, clipped to each
servo's current limit, and one SYNC_WRITE of the goal currents (address 102).

Goal current from torque: ``round(τ / (direction · current unit · K))`` with K the data
sheet's stall torque over its stall current at the supply voltage (1.78 N·m/A for the
XM430-W350 at 12 V, :meth:`armlab.model.ServoModel.torque_constant`): the figure the
manual measures at the output, gearbox losses included.

Safety: the switch into current mode goes torque off, operating mode 0, goal current
(the gravity torque at the present pose) before torque on, never at power-up's goal
current (the current limit: full torque). The servos' bus watchdog (address 98, 20 ms a
unit) is armed, so a stalled host leaves the arm braked by the servos themselves. On any
error (timeout, alert, the watchdog's expiry, a joint past its limit) the arm falls back
to position mode holding where it is, and a :class:`CurrentControlError` says what
happened and what the arm did.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from armlab.bus import torque as tq
from armlab.bus.control_table import ControlTable
from armlab.bus.conversions import current_torque_unit
from armlab.bus.errors import BusError, CurrentControlError, RecordingStopped, ServoError
from armlab.bus.protocol2 import ErrorStatus
from armlab.bus.scheduler import Deadlines, FollowReport, TickStats
from armlab.control.torque import computed_torque_fast, equal_pd_gains, pd_gravity_fast
from armlab.dynamics import G
from armlab.errors import InputError

if TYPE_CHECKING:
    from armlab.bus.arm import Arm
    from armlab.recording import Recording
    from armlab.trajectory import Trajectory

__all__ = ["WATCHDOG_UNIT", "CurrentControl", "CurrentRun"]

FloatArray = NDArray[np.float64]
#: s per unit of the Bus Watchdog register (address 98)
WATCHDOG_UNIT = 0.02
#: what the Bus Watchdog register reads once it expired (-1 as a signed byte)
WATCHDOG_EXPIRED = 255
#: the state one group read gives: present current (2), velocity (4), position (4)
STATE_ADDRESS, STATE_SIZE = 126, 10
POSITION_MODE = "position"


@dataclass(frozen=True, eq=False)
class CurrentRun:
    """One run of a torque law: times ``t (N,)`` s, the reference ``q_ref (N, n)``, the
    measured joints ``q (N, n)``, ``error = q − q_ref``, the torques asked ``tau (N, n)``
    N·m, the goal currents sent ``current (N, n)`` (register units) and how many cycles
    clipped a goal current to its limit; SI."""

    t: FloatArray
    q_ref: FloatArray
    q: FloatArray
    tau: FloatArray
    current: FloatArray
    clipped: int
    ticks: TickStats

    @property
    def error(self) -> FloatArray:
        e: FloatArray = self.q - self.q_ref
        return e

    @property
    def max_error(self) -> FloatArray:
        """max |error| per joint, ``(n,)`` (rad)."""
        m: FloatArray = np.abs(self.error).max(axis=0)
        return m


class CurrentControl:
    """An :class:`~armlab.bus.arm.Arm` of current-sensing Protocol 2.0 servos driven in
    current mode. ``period``: the cycle (s); ``watchdog``: the servos' bus watchdog (s,
    a multiple of 20 ms up to 2.54 s). Use :meth:`start`, then :meth:`hold` or
    :meth:`track`, then :meth:`stop` (or ``with``)."""

    def __init__(self, arm: Arm, *, period: float = 0.01, watchdog: float = 0.1,
                 kp: float = 400.0, kd: float = 40.0, payload: float = 0.0):
        self.arm = arm
        self.period = _positive("period", period)
        units = round(_positive("watchdog", watchdog) / WATCHDOG_UNIT)
        if not 1 <= units <= 127 or units * WATCHDOG_UNIT < period:
            raise InputError(f"watchdog: {watchdog!r} s; expected 20 ms to 2.54 s, at least "
                             f"one period ({period} s)")
        self.watchdog_units = units
        self.kp, self.kd = np.full(arm.model.n, float(kp)), np.full(arm.model.n, float(kd))
        self.payload = float(payload)
        self.ids = arm.map.servo_ids
        self._check_servos()
        volts = arm.model.supply_voltage or 12.0
        self.unit = np.array([current_torque_unit(b, self._table(s).current_unit or 0.0,
                                                  volts)
                              for s, b in zip(self.ids, arm.map.bindings, strict=True)])
        self.limit = np.zeros(len(self.ids))
        self.active = False
        self._sent = 0.0         # clock time of the last goal currents sent

    def _table(self, sid: int) -> ControlTable:
        return self.arm.regs[sid].table

    def _check_servos(self) -> None:
        if not self.ids or len(self.ids) != self.arm.model.n:
            raise InputError(f"{self.arm.model.name}: current control needs a servo on "
                             f"every joint")
        for sid in self.ids:
            table = self._table(sid)
            if table.protocol != 2 or not table.has_mode("current"):
                raise InputError(f"servo {sid} ({table.model}): no current mode; current "
                                 f"control needs current-sensing Protocol 2.0 servos")

    def __enter__(self) -> CurrentControl:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.active:
            self.stop()

    # --- into and out of current mode ---------------------------------------------------
    def start(self) -> None:
        """Torque off, operating mode 0, goal current = the gravity torque here (within the
        current limit), the bus watchdog armed, torque on; an error falls back."""
        try:
            q = self.arm.joints()
            self._warm(q)
            for sid in self.ids:
                tq.switch(self.arm, sid, False)
            self.arm.torque_on = False
            for sid in self.ids:
                self._write(sid, "operating_mode", self._table(sid).mode("current").value)
            self.limit = np.array([float(self._read(sid, "current_limit")) for sid in self.ids])
            raw, _ = self._currents(self._gravity(q))
            for sid, value in zip(self.ids, raw, strict=True):   # acknowledged, one each
                self._write(sid, "goal_current", int(value))
            for sid in self.ids:
                self._write(sid, "bus_watchdog", 0)          # clears an expired one (255)
                self._write(sid, "bus_watchdog", self.watchdog_units)
            for sid in self.ids:
                tq.switch(self.arm, sid, True)
        except BusError as exc:
            raise self._failed("switching to current mode", exc) from exc
        self.arm.torque_on, self.arm.limp_joints, self.active = True, frozenset(), True
        self._sent = self.arm.clock.now()

    def _warm(self, q: FloatArray) -> None:
        """Evaluate both torque laws once, here, while the servos still hold in position
        mode: their first call compiles them (seconds), which inside the loop would let
        the bus watchdog expire and the arm fall."""
        zero = np.zeros_like(q)
        model = self.arm.model
        pd_gravity_fast(model, q, zero, q, zero, self.kp, self.kd, self.payload, G)
        computed_torque_fast(model, q, zero, q, zero, zero, self.kp, self.kd, self.payload, G)
        equal_pd_gains(model, q, kp=self.kp, kd=self.kd, payload=self.payload)

    def stop(self) -> FloatArray:
        """Back to position mode holding where the arm is (torque off for the EEPROM write
        of the operating mode, watchdog off, goal = present position, torque on); a
        servo that refuses the torque (a latched hardware error) stays limp and the others
        hold: :class:`CurrentControlError` naming it."""
        for sid in self.ids:     # an alerted servo still takes these (alert, not refused)
            _despite_alert(tq.switch, self.arm, sid, False)
        for sid in self.ids:
            _despite_alert(self._write, sid, "bus_watchdog", 0)
            _despite_alert(self._write, sid, "operating_mode",
                           self._table(sid).mode(POSITION_MODE).value)
        self.active = False
        # goal = present (read through any alert), before the torque is on
        held: FloatArray = self.arm._hold_here(alerted=True)
        limp = []
        for sid in self.ids:
            try:
                tq.switch(self.arm, sid, True)
            except ServoError:
                limp.append(sid)
        self.arm.torque_on = not limp
        self.arm.limp_joints = frozenset(self.arm.map.servo_joints[self.ids.index(s)]
                                         for s in limp)
        if limp:
            raise CurrentControlError(
                f"servo {limp[0]} refused the torque (a hardware error is latched: REBOOT "
                f"it); {'servos' if len(limp) > 1 else 'servo'} "
                f"{', '.join(map(str, limp))} limp, the others hold in position mode",
                servo_id=limp[0])
        return held

    def _failed(self, doing: str, exc: BusError) -> CurrentControlError:
        """Fall back to position mode after ``exc``; the error saying what the arm did."""
        try:
            self.stop()
            did = "fell back to position mode: the arm holds where it is"
        except CurrentControlError as limp:
            did = f"fell back to position mode, but {limp}"
        except BusError as again:
            did = (f"the position-mode fallback failed too ({again}): in current mode "
                   f"each servo's bus watchdog stops it")
        sid = exc.servo_id if isinstance(exc, ServoError) else getattr(exc, "servo_id", None)
        return CurrentControlError(f"{self.arm.model.name}: current control stopped "
                                   f"{doing}: {exc}; {did}", servo_id=sid)

    # --- the loop -------------------------------------------------------------------------
    def hold(self, duration: float) -> CurrentRun:
        """Gravity compensation at the present pose for ``duration`` s: τ = C(q) plus the
        PD of :func:`~armlab.control.torque.equal_pd_gains` (kp, kd) pulling back to the
        pose it started at."""
        here = self.arm.joints()
        t = np.arange(0.0, _positive("duration", duration) + 1e-12, self.period)
        zeros = np.zeros((t.size, self.arm.model.n))
        return self._run(t, np.tile(here, (t.size, 1)), zeros, zeros, gravity_only=True)

    def track(self, trajectory: Trajectory) -> CurrentRun:
        """Computed torque along ``trajectory`` (starting where the arm is), a cycle each
        :attr:`period`."""
        t = trajectory.sample_times(self.period)
        q, qd, qdd = trajectory.evaluate(t)
        return self._run(t - t[0], q, qd, qdd, gravity_only=False)

    def _run(self, t: FloatArray, q_ref: FloatArray, qd_ref: FloatArray, qdd_ref: FloatArray,
             *, gravity_only: bool) -> CurrentRun:
        if not self.active:
            raise InputError(f"{self.arm.model.name}: current control is not started "
                             f"(call start() first)")
        n = self.arm.model.n
        # writable C-ordered rows, the arrays the torque laws were compiled for in _warm
        q_ref, qd_ref, qdd_ref = (np.array(a, dtype=np.float64, order="C")
                                  for a in (q_ref, qd_ref, qdd_ref))
        q, tau, cur = (np.zeros((t.size, n)) for _ in range(3))
        kp, kd = self.kp, self.kd
        if gravity_only:
            kp, kd = equal_pd_gains(self.arm.model, q_ref[0], kp=self.kp, kd=self.kd,
                                    payload=self.payload)
        clipped, k = 0, 0
        recording = self.arm.recording
        if recording is not None:
            recording.trajectory(self.arm.clock.now(), t, q_ref, qd_ref)
        ticks = Deadlines(t.tolist(), self.arm.clock)
        try:
            self._check_watchdogs()
            for k in ticks:
                if self.arm.clock.now() - self._sent > self.watchdog_units * WATCHDOG_UNIT:
                    self._check_watchdogs()     # late past the watchdog: they have stopped
                q[k], qd, present = self._state(currents=recording is not None)
                if recording is not None:       # the group read as measured
                    self._check_recording(recording, k, t.size)
                    recording.measured(self.arm.clock.now(), q[k], qd,
                                       self._torques(present))
                self._check_limits(q[k])
                tau[k] = (pd_gravity_fast(self.arm.model, q[k], qd, q_ref[k], qd_ref[k], kp,
                                          kd, self.payload, G) if gravity_only else
                          computed_torque_fast(self.arm.model, q[k], qd, q_ref[k], qd_ref[k],
                                               qdd_ref[k], kp, kd, self.payload, G))
                raw, hit = self._currents(tau[k])
                clipped += hit
                cur[k] = raw
                if recording is not None:       # the reference and the torques as commanded
                    recording.commanded(self.arm.clock.now(), q_ref[k],
                                        effort=self._torques(raw))
                self._send(raw)
        except RecordingStopped:
            raise
        except BusError as exc:
            raise self._failed(f"at cycle {k + 1} of {t.size}", exc) from exc
        return CurrentRun(t=t, q_ref=q_ref, q=q, tau=tau, current=cur, clipped=clipped,
                          ticks=ticks.stats)

    def _check_recording(self, recording: Recording, k: int, cycles: int) -> None:
        """A recording that stopped early stops the run at cycle ``k``, before its goal
        currents go out (the servos then hold in position mode)."""
        if recording.error is not None:
            raise self.arm._recording_stopped(
                f"current control stopped at cycle {k + 1} of {cycles} and the arm holds "
                "in position mode")

    def _torques(self, raw: FloatArray) -> FloatArray:
        """Joint torques ``(n,)`` (N·m; NaN on a joint without a servo) of currents
        ``raw`` (register units, servo order)."""
        tau = np.full(self.arm.model.n, np.nan)
        tau[list(self.arm.map.servo_joints)] = raw * self.unit
        return tau

    def _state(self, currents: bool = False) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Present joints and joint velocities ``(n,)`` from one group read; with
        ``currents``, the present currents too (register units, servo order; else
        zeros: a recording's, not the torque law's)."""
        link = self.arm.link
        read = link.fast_sync_read if self.arm.group_read == "FAST_SYNC_READ" else link.sync_read
        data = read(STATE_ADDRESS, STATE_SIZE, self.ids)
        m = self.arm.map
        q, qd = np.zeros(self.arm.model.n), np.zeros(self.arm.model.n)
        raw = np.zeros(len(self.ids))
        for i, (sid, b, j) in enumerate(zip(self.ids, m.bindings, m.servo_joints,
                                            strict=True)):
            table = self._table(sid)
            pos = table.register("present_position").decode(data[sid][6:10])
            vel = table.register("present_velocity").decode(data[sid][2:6])
            if currents:
                raw[i] = table.register("present_current").decode(data[sid][0:2])
            q[j] = b.joint_value(pos)
            qd[j] = b.direction * vel * table.speed_unit
        return q, qd, raw

    def _check_watchdogs(self) -> None:
        """A servo whose bus watchdog expired (the register reads 255) ignores every goal
        until it is cleared: an error naming it. The SYNC_WRITE of the goals has no reply,
        so the host asks: at the start of a run and after a cycle later than the watchdog."""
        reg = self._table(self.ids[0]).register("bus_watchdog")
        data = self.arm.link.sync_read(reg.address, reg.size, self.ids)
        for sid in self.ids:
            if reg.decode(data[sid]) == WATCHDOG_EXPIRED:
                raise CurrentControlError(
                    f"servo {sid}: its bus watchdog expired (no instruction for "
                    f"{self.watchdog_units * WATCHDOG_UNIT * 1e3:.0f} ms; the servo stopped "
                    f"driving and brakes)", servo_id=sid)
        self._sent = self.arm.clock.now()

    def _check_limits(self, q: FloatArray) -> None:
        model = self.arm.model
        for j, (v, lo, hi) in enumerate(zip(q, model.lower, model.upper, strict=True)):
            if not lo - LIMIT_MARGIN <= v <= hi + LIMIT_MARGIN:
                sid = self.ids[self.arm.map.servo_joints.index(j)]
                raise CurrentControlError(
                    f"servo {sid}: joint {model.joint_names[j]} at "
                    f"{math.degrees(v):.1f}° is past its limits [{math.degrees(lo):.0f}°, "
                    f"{math.degrees(hi):.0f}°]", servo_id=sid)

    def _currents(self, tau: FloatArray) -> tuple[FloatArray, int]:
        """Goal currents (register units, servo order) for joint torques ``tau``, clipped to
        the current limits; 1 when any was clipped, else 0."""
        wanted = np.rint(tau[list(self.arm.map.servo_joints)] / self.unit)
        raw = np.clip(wanted, -self.limit, self.limit)
        return raw, int(bool(np.any(raw != wanted)))

    def _send(self, raw: FloatArray) -> None:
        reg = self._table(self.ids[0]).register("goal_current")
        self.arm.link.sync_write(reg.address, reg.size,
                                 {sid: reg.encode(int(v)) for sid, v in zip(self.ids, raw,
                                                                            strict=True)})
        self._sent = self.arm.clock.now()

    def _gravity(self, q: FloatArray) -> FloatArray:
        zero = np.zeros(self.arm.model.n)
        return pd_gravity_fast(self.arm.model, q, zero, q, zero, zero, zero, self.payload, G)

    def _write(self, sid: int, name: str, value: int) -> None:
        reg = self._table(sid).register(name)
        self.arm.link.write(sid, reg.address, reg.encode(value))

    def _read(self, sid: int, name: str) -> int:
        reg = self._table(sid).register(name)
        return int(reg.decode(self.arm.link.read(sid, reg.address, reg.size)))


def move_in_current_mode(arm: Arm, q_goal: FloatArray, duration: float | None = None, *,
                         dt: float = 0.01) -> FollowReport:
    """Plan a move from the present pose to ``q_goal`` (SI; a quintic of ``duration`` s,
    None: the shortest within the servos' limits), track it under computed torque in
    current mode at a ``dt`` cycle, then hold the end in position mode; arrived: every
    joint within the position servo's :attr:`~armlab.bus.arm.Arm.sag_tolerance` of the
    goal."""
    from armlab.trajectory import point_to_point
    goal = arm.check_goals(q_goal)[0]
    here = arm.holding()
    plan = (point_to_point(arm.robot, here, goal, profile="min-time", dt=dt)
            if duration is None else
            point_to_point(arm.robot, here, goal, duration, profile="quintic", dt=dt))
    start = arm.clock.now()
    with CurrentControl(arm, period=dt) as cc:
        run = cc.track(plan)
    final = arm.joints()
    return FollowReport(samples=run.t.size, sent=run.t.size, ticks=run.ticks,
                        duration=arm.clock.now() - start, final=final, goal=goal,
                        arrived=bool(np.all(np.abs(final - goal) <= arm.sag_tolerance)))


#: rad a joint may read past its limit before current control stops (a servo's resolution
#: and a little overshoot at a limit the plan ends on)
LIMIT_MARGIN = math.radians(2.0)


def _despite_alert(action: Callable[..., None], *args: object) -> None:
    """``action(*args)``, a WRITE; a status with only the alert bit (a hardware error latched,
    the instruction carried out) is no failure."""
    try:
        action(*args)
    except ServoError as exc:
        if not (isinstance(exc.error, ErrorStatus) and exc.error.alert
                and not exc.error.refused):
            raise


def _positive(name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise InputError(f"{name}: expected a positive number of seconds; got {value!r}")
    return float(value)
