"""The arm driver: joint values in SI in, Dynamixel packets out.

``Arm.connect(robot, url)`` opens the bus (default: the simulated arm, ``sim://NAME``),
checks that every servo the model names answers with the right model number and that
its control table (ID, angle limits, wheel mode, status return level) can work with the
model (:mod:`armlab.bus.device_check`), and then:

- :meth:`Arm.joints` reads the joints (rad, m);
- :meth:`Arm.move_to` plans a move (:func:`armlab.trajectory.point_to_point`) and follows it;
- :meth:`Arm.follow` streams a motion (:class:`armlab.model.Motion`: a trajectory, a
  line, samples): one SYNC_WRITE of goal position + moving speed per sample, servos and
  the board's prismatic axis together, on absolute deadlines (late ticks counted),
  reading one device per tick to see servo errors;
- gripper, home, rest, torque on/off, stop;
- :meth:`Arm.limp` and :meth:`Arm.hold`: torque off on chosen joints to teach by hand,
  and back on where the arm is (:mod:`armlab.bus.torque`); no move is streamed while a
  joint is limp.

The driver talks to a :class:`~armlab.bus.link.Link` (the Dynamixel bus or the legacy
board) and asks its capabilities what it can do; register addresses come from the
devices' control tables (:mod:`armlab.bus.registers`).

Every public call checks its arguments first (:mod:`armlab.bus.arguments`: an
:class:`~armlab.errors.InputError` naming the argument, and nothing sent). Every goal is
checked against the joint's limits before anything is sent: a trajectory with one bad
sample raises :class:`~armlab.bus.errors.GoalLimitError` and sends nothing; the encoder
checks each sample again as it makes its bytes, and one refused there stops the move and
holds the arm. A trajectory must start where the arm is, within :attr:`Arm.tolerance`
(:class:`~armlab.bus.errors.NotAtStartError` otherwise).
Raw goals are rounded toward the inside of the limits, so even the half unit of rounding
never crosses one. A servo error stops the move, leaves the arm holding where it is and
raises :class:`~armlab.bus.errors.DriverError` from it; a stop the user asks for
(:meth:`Arm.request_stop`) does the same and raises :class:`~armlab.bus.errors.MoveStopped`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab import checks
from armlab.bus import arguments as args
from armlab.bus import conversions as cv
from armlab.bus import recorder
from armlab.bus import torque as tq
from armlab.bus.clock import Clock
from armlab.bus.control_table import BOARD_ID, ControlTable, Register
from armlab.bus.device_check import check_devices
from armlab.bus.errors import (
    BusError,
    BusTimeoutError,
    DriverError,
    GoalLimitError,
    MoveStopped,
    NotAtStartError,
    PacketError,
    RecordingStopped,
    ServoError,
)
from armlab.bus.goals import Goals, step_speeds
from armlab.bus.link import Feature, Link
from armlab.bus.opening import open_bus
from armlab.bus.protocol2 import ALERT, ErrorStatus
from armlab.bus.registers import device_registers, goal_records
from armlab.bus.scheduler import MAX_MISSED, Deadlines, FollowReport, Watch
from armlab.bus.settling import rest_units
from armlab.errors import InputError
from armlab.model import Motion, RobotModel, SampledMotion
from armlab.robot import Robot, load_robot
from armlab.trajectory import point_to_point
from armlab.units import format_joint

if TYPE_CHECKING:         # the recording layer (rosbags) loads only when one is made
    from armlab.recording import Recording

__all__ = ["SETTLED_READINGS", "SETTLED_TIME", "Arm", "FollowReport"]

FloatArray = NDArray[np.float64]

#: s over which a joint short of its goal must hold still to count as settled, and the
#: settling reads (50 ms apart) that span it
SETTLED_TIME = 0.25
SETTLED_READINGS = 5
#: s between the settling reads, each after the goal is sent again
RESEND_PERIOD = SETTLED_TIME / SETTLED_READINGS


class Arm:
    """A connected arm. Use :meth:`connect`; not thread-safe except :meth:`request_stop`.

    ``clock`` defaults to the link's; ``tables`` (by model name) to the shipped control
    tables.
    """

    def __init__(self, robot: Robot, link: Link, clock: Clock | None = None, *,
                 tables: Mapping[str, ControlTable] | None = None):
        self.robot = robot
        self.model: RobotModel = robot.model
        self.link = link
        self.can = link.capabilities
        self.clock: Clock = link.clock if clock is None else clock
        self.map = cv.JointMap.of(self.model)
        self.regs = device_registers(self.map, tables)
        self.drives_axis = (self.map.board_joint is not None
                            and self.can.supports(Feature.PRISMATIC_AXIS))
        self._stop = threading.Event()
        self.goals = Goals(self.model, board=self.drives_axis)
        self._records = goal_records(self.regs, [*self.map.servo_ids,
                                                 *([BOARD_ID] if self.drives_axis else [])])
        self.last_goal: FloatArray | None = None
        #: the recording the driver writes to (:meth:`record`), or None
        self.recording: Recording | None = None
        self.torque_on = False       # as far as this driver knows
        #: the joints this driver switched limp (:meth:`limp`, :meth:`torque` off)
        self.limp_joints: frozenset[int] = frozenset()
        # the board (ID 100) until :meth:`check` finds it absent
        self.board_present = self.map.board_joint is not None or self.model.gripper is not None
        #: how the present positions are read each cycle: None (a READ each, Protocol
        #: 1.0), "SYNC_READ", or "FAST_SYNC_READ" where :meth:`check` finds it answered
        self.group_read: str | None = (
            "SYNC_READ" if self.can.supports(Feature.SYNC_READ) and self.map.servo_ids
            and all(self.regs[s].table.protocol == 2 for s in self.map.servo_ids)
            and len({self.regs[s].present for s in self.map.servo_ids}) == 1 else None)

    # --- connection -------------------------------------------------------------------
    @classmethod
    def connect(cls, robot: Robot | RobotModel | str, url: str | None = None, *,
                baud: int | None = None, check: bool = True, **sim_options: Any) -> Arm:
        """Open ``url`` (default ``sim://NAME``, the simulated arm) and check the servos.

        ``sim_options`` go to :func:`armlab.bus.open_bus` (clock, pace, faults, seed,
        echo, retries).
        """
        args.connect_arguments(robot, url, baud, check, sim_options)
        if isinstance(robot, str):
            robot = load_robot(robot)
        elif isinstance(robot, RobotModel):
            robot = Robot(robot)
        if url is None:
            source = robot.model.source
            url = f"sim://{robot.name if source is None or _shipped(source) else source}"
        link = open_bus(url, baud, protocol=robot.model.bus_protocol, **sim_options)
        arm = cls(robot, link)
        if check:
            try:
                arm.check()
            except BaseException:
                link.close()
                raise
        return arm

    def check(self) -> None:
        """Every servo of the model answers (with its model number, where the link reads
        it), the board where needed, and their control tables agree with the model (ID,
        angle limits, not wheel mode, status return level: :mod:`armlab.bus.device_check`);
        else :class:`~armlab.bus.errors.ServoSetupError` listing every problem."""
        check_devices(self)
        if self.group_read is not None:
            self.group_read = _fastest_read(self)

    def close(self) -> None:
        """Close the recording, if any, then the bus."""
        if self.recording is not None:
            self.recording.close()
        self.link.close()

    def record(self, path: str | Path, **options: Any) -> Recording:
        """Record this arm to a new rosbag2 directory ``path`` (MCAP storage) until the
        returned :class:`~armlab.recording.Recording` (a context manager) or the arm
        closes: goals sent, joints read and their frames, plans, diagnostics
        (:mod:`armlab.bus.recorder`). ``options``: the recording's ``epoch_ns``,
        ``reserve``, ``free_space``. Reads every device's condition once."""
        return recorder.start(self, path, **options)

    def __enter__(self) -> Arm:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def check_goals(self, q: ArrayLike, *, first_sample: int | None = None) -> FloatArray:
        """``q (n,)`` or ``(N, n)`` checked: real numbers, finite and inside every joint's
        limits (:meth:`armlab.bus.goals.Goals.check`)."""
        if first_sample is not None:
            first_sample = checks.count("first_sample", first_sample)
        return self.goals.check(q, first_sample=first_sample, name="q")

    def check_axis(self, q: ArrayLike) -> None:
        """Samples ``q (N, n)`` (checked as :meth:`check_goals` does) that move the board's
        prismatic axis need a link that drives it (not the legacy board): else
        :class:`~armlab.bus.errors.UnsupportedError` naming the joint, and nothing sent.
        :meth:`follow` checks this itself."""
        self._check_axis(self.goals.check(q, name="q"))

    def _check_axis(self, q: FloatArray) -> None:
        """:meth:`check_axis` of samples already checked (:meth:`follow`'s)."""
        bj = self.map.board_joint
        if bj is not None and not self.drives_axis and np.ptp(q[:, bj]) > 0:
            self.can.require(Feature.PRISMATIC_AXIS, self.model.joints[bj].name)

    def _send(self, q: FloatArray, speed: FloatArray) -> None:
        payloads = self.goals.payloads(q, speed)
        for address, size, ids in self._records:
            self.link.sync_write(address, size, {sid: payloads[sid] for sid in ids})
        self.last_goal = q.copy()
        if self.recording is not None:
            self.recording.commanded(self.clock.now(), q)

    # --- reading ----------------------------------------------------------------------
    def _read_device(self, sid: int, alerted: bool = False) -> int:
        """``sid``'s present position, raw; ``alerted``: through the servo's condition
        bits where the link reads them beside the data (:meth:`_joints`)."""
        present = self.regs[sid].present
        if alerted and self.can.supports(Feature.DIAGNOSTICS):
            data, _ = self.link.read_status(sid, present.address, present.size)
            return present.decode(data)
        return present.decode(self.link.read(sid, present.address, present.size))

    def _read_servos(self, alerted: bool = False) -> dict[int, int]:
        """Every servo's present position, raw: one SYNC_READ (or FAST_SYNC_READ) where
        the link has it, else one READ each; ``alerted``: :meth:`_joints`."""
        if self.group_read is None:
            return {sid: self._read_device(sid, alerted) for sid in self.map.servo_ids}
        present = self.regs[self.map.servo_ids[0]].present
        read = (self.link.fast_sync_read if self.group_read == "FAST_SYNC_READ"
                else self.link.sync_read)
        data = read(present.address, present.size, self.map.servo_ids,
                    ignore=ALERT if alerted else 0)
        return {sid: present.decode(data[sid]) for sid in self.map.servo_ids}

    def joints(self) -> FloatArray:
        """Present joint values ``(n,)`` (rad, m), read from every device (one group read
        on a Protocol 2.0 bus); NaN for the prismatic axis where the link cannot read
        it."""
        return self._joints()

    def _joints(self, alerted: bool = False) -> FloatArray:
        """:meth:`joints`; ``alerted``: a servo's condition (Protocol 1.0's overload and
        kin, 2.0's alert) does not raise, its position being valid: the driver holds the
        arm where it is after one."""
        raw = self._read_servos(alerted)
        length = None
        if self.drives_axis:
            length = self._read_device(BOARD_ID, alerted) * cv.BOARD_LENGTH_UNIT
        q = self.map.joints_from_raw(raw, length)
        if self.recording is not None:
            self.recording.measured(self.clock.now(), q)
        return q

    def _read_joints(self) -> None:
        self._joints()

    def _joints_retrying(self) -> FloatArray:
        """:meth:`joints`, tried again (up to :data:`MAX_MISSED` times) when a read fails
        even after the client's retries: on a noisy line one bad read is no reason to stop."""
        for attempt in range(1, MAX_MISSED + 1):
            try:
                return self.joints()
            except (BusTimeoutError, PacketError):
                if attempt == MAX_MISSED:
                    raise
        raise AssertionError("unreachable")  # pragma: no cover

    def holding(self) -> FloatArray:
        """Where a motion planned now starts ``(n,)`` (rad, m), inside the joints' limits:
        per joint, the last goal sent while the joint rests within :attr:`sag_tolerance` of
        it (a loaded servo rests short of its goal: a step planned from the reading would
        let the arm creep down by its sag at every step), else the joint read now (an
        unread axis: its last goal, or its home before any). :meth:`follow` accepts a
        motion starting there."""
        here = self._joints_retrying()
        if self.last_goal is not None:
            resting = ~(np.abs(here - self.last_goal) > self.sag_tolerance)   # NaN: resting
            here = np.where(resting, self.last_goal, here)
        here = np.where(np.isnan(here), self.model.home, here)
        return np.asarray(np.clip(here, self.model.lower, self.model.upper))

    def moving(self) -> bool:
        """Whether any servo (or the board's axis) still moves."""
        if not self.can.supports(Feature.MOVING_FLAG):   # compare with the goal instead
            if self.last_goal is None:
                return False
            return bool(np.any(np.abs(self.joints() - self.last_goal) > self.tolerance))
        ids = [*self.map.servo_ids, *([BOARD_ID] if self.drives_axis else [])]
        return any(self._read_moving(sid) for sid in ids)

    def _read_moving(self, sid: int) -> bool:
        moving = self.regs[sid].moving
        return any(self.link.read(sid, moving.address, moving.size))

    # --- motion -----------------------------------------------------------------------
    def request_stop(self) -> None:
        """Ask a running :meth:`follow` to stop at its next tick (safe from any thread)."""
        self._stop.set()

    def follow(self, trajectory: Motion, *, settle: float = 1.0,
               tolerance: float | None = None,
               on_measure: Callable[[FloatArray], None] | None = None,
               measure_period: float = 0.04) -> FollowReport:
        """Stream ``trajectory`` at its samples' times; then wait up to ``settle`` s for
        the arm to arrive within ``tolerance`` (default: the servos' own rule, ``_settle``:
        within :attr:`tolerance`, or settled within :attr:`sag_tolerance`).

        The trajectory must start where the arm is: a first sample farther from the
        measured joints than that tolerance raises :class:`~armlab.bus.errors.NotAtStartError`
        and sends nothing (:meth:`move_to` its first sample first). Each tick reads one
        device (its status carries any error bits). With ``on_measure``, every
        ``measure_period`` s all joints are read instead and passed to it (a GUI's
        measured arm).
        """
        return self._follow(trajectory, settle=settle, tolerance=tolerance,
                            on_measure=on_measure, measure_period=measure_period)

    def _follow(self, trajectory: Motion, *, settle: float = 1.0,
                tolerance: float | None = None,
                on_measure: Callable[[FloatArray], None] | None = None,
                measure_period: float = 0.04, from_here: bool = False) -> FollowReport:
        """:meth:`follow`; ``from_here``: the trajectory was planned from the measured
        joints (:meth:`move_to`), so its start needs no check."""
        settle = checks.real("settle", settle, lo=0.0, hi=args.MAX_SETTLE, unit="s")
        if tolerance is not None:
            tolerance = checks.real("tolerance", tolerance, positive=True, hi=1.0)
        if on_measure is not None:
            on_measure = checks.callback("on_measure", on_measure)
        measure_period = checks.real("measure_period", measure_period, positive=True, hi=60.0,
                                   unit="s")
        samples = SampledMotion.of(trajectory, self.model)
        refusal = tq.limp_refusal(self)
        if refusal is not None:
            raise refusal
        q = self.goals.check(samples.q, first_sample=0, name="the trajectory")
        self._check_axis(q)               # checked once above, not again
        tol = None if tolerance is None else np.full(self.model.n, tolerance)
        if self.recording is not None and self.recording.error is not None:
            raise self._recording_stopped("the move was not started")
        if not from_here:
            self._check_start(q[0], tol)
        t = samples.t - samples.t[0]
        speed = step_speeds(samples.t, q)
        measure = None if on_measure is None else (lambda: on_measure(self.joints()))
        if self.recording is not None:
            self.recording.trajectory(self.clock.now(), t, q, samples.qd)
        report = self._stream(t, q, speed, settle, tol, measure, measure_period)
        if on_measure is not None:
            on_measure(report.final)
        return report

    def _check_start(self, first: FloatArray, tol: FloatArray | None) -> None:
        """The arm is at the trajectory's first sample, within ``tol`` (None: within
        :attr:`tolerance`, or holding that sample as its goal within
        :attr:`sag_tolerance`, a loaded servo's rest): else the first goal would be a
        jump nobody planned, at whatever speed the servos can."""
        here = self._joints_retrying()
        near = self.tolerance if tol is None else tol
        off = np.abs(first - here) > near         # an unread axis (NaN) compares False
        if tol is None and self.last_goal is not None:
            holding = np.abs(first - self.last_goal) <= near
            off &= ~(holding & (np.abs(first - here) <= self.sag_tolerance))
        if off.any():
            raise NotAtStartError(robot=self.model.name, here=here, start=first,
                                  joints=tuple(j for j in range(self.model.n) if off[j]),
                                  names=self.model.limits.names,
                                  prismatic=tuple(self.model.prismatic))

    def _stream(self, t: FloatArray, q: FloatArray, speed: FloatArray, settle: float,
                tol: FloatArray | None, measure: Callable[[], None] | None,
                measure_period: float) -> FollowReport:
        """Send ``q[k]`` at ``t[k]``, then settle; a failure holds the arm."""
        stats = self.link.stats
        retries0, timeouts0 = stats.retries, stats.timeouts
        recording = self.recording is not None
        if self.group_read is None:
            if recording and measure is None:     # full readings for the recording
                measure, measure_period = self._read_joints, recorder.MEASURE_PERIOD
            watch = Watch(self.clock, self.map.servo_ids, self._read_device, measure,
                          measure_period)
        else:    # every servo in one transaction a tick (converted when recorded)
            read = (lambda _: self._joints()) if recording else (lambda _: self._read_servos())
            watch = Watch(self.clock, self.map.servo_ids[:1], read, measure, measure_period)
        sent = 0
        try:
            if not self.torque_on and self.can.supports(Feature.TORQUE):
                self.torque(True)    # a move means torque: servos power up limp
            start = self.clock.now()
            ticks = Deadlines(t.tolist(), self.clock, start=start)
            for k in ticks:
                self._raise_if_stopped(k, float(t[k]))
                self._send(q[k], speed[k])
                sent += 1
                watch.tick(k)
            final, arrived = self._settle(q[-1], settle, tol, len(t), start)
        except (InputError, GoalLimitError):     # the encoder refused a sample: hold
            self._hold_after_error()
            raise
        except DriverError:
            raise
        except BusError as exc:    # a servo error, or the bus failing again and again
            held = self._hold_after_error()
            raise DriverError(f"{self.model.name}: move stopped at sample {sent} of "
                              f"{len(t)}: {exc}; {_after(exc, held)}") from exc
        finally:
            self._stop.clear()     # a stop request ends with the move it stopped
            recorder.record_diagnostics(self)
        return FollowReport(
            samples=len(t), sent=sent, ticks=ticks.stats, duration=self.clock.now() - start,
            final=final, goal=q[-1], arrived=arrived,
            retries=stats.retries - retries0, timeouts=stats.timeouts - timeouts0,
            missed_reads=watch.missed)

    def _raise_if_stopped(self, sample: int, t: float) -> None:
        if self._stop.is_set():
            held = self.stop()
            raise MoveStopped(robot=self.model.name, sample=sample, time=t, held=held)
        if self.recording is not None and self.recording.error is not None:
            self.stop()
            raise self._recording_stopped(f"the move stopped at sample {sample} "
                                          f"(t = {t:.3f} s) and the arm holds where it is")

    def _recording_stopped(self, what: str) -> RecordingStopped:
        """The error of a recording that stopped early; the driver lets it go."""
        recording, self.recording = self.recording, None
        assert recording is not None and recording.error is not None
        return RecordingStopped(f"{self.model.name}: {recording.error}; {what}",
                                cause=recording.error)

    @property
    def tolerance(self) -> FloatArray:
        """The servos' arrival tolerance per joint ``(n,)`` (rad, m): the compliance margin
        plus half a unit of the reading's rounding (1.5 raw units at the AX/RX default
        margin of 1; a servo without compliance registers, 1.5 units too), 1 mm on the
        board's axis (its ultrasonic measurement). A joint this close to its goal has
        arrived, and a trajectory starts where the arm is within it."""
        return self._servo_tolerance(slope=False)

    @property
    def sag_tolerance(self) -> FloatArray:
        """How far from its goal a servo may settle while it holds a load ``(n,)`` (rad,
        m): the compliance margin plus the slope (the power of two the servo acts with)
        plus half a unit. Inside the margin the AX/RX drive nothing; beyond it the torque
        ramps up over the slope to the torque limit, so a joint that holds a gravity or
        payload torque rests outside the margin, and one farther than the slope's end is
        at its torque limit without holding (overloaded, or blocked). A Protocol 2.0
        servo's P-only position loop likewise: where it reaches its full output
        (:func:`armlab.bus.settling.rest_units`); the board's axis: 1 mm."""
        return self._servo_tolerance(slope=True)

    def _servo_tolerance(self, *, slope: bool) -> FloatArray:
        tol = np.full(self.model.n, 1e-3)
        for sid, b, j in zip(self.map.servo_ids, self.map.bindings, self.map.servo_joints,
                             strict=True):
            tol[j] = (rest_units(self.regs[sid].table, slope) + 0.5) * b.model.resolution
        return tol

    def _settle(self, goal: FloatArray, settle: float, tol: FloatArray | None, samples: int,
                start: float) -> tuple[FloatArray, bool]:
        """Wait for the arm to arrive at ``goal``; send it again at once and every
        :data:`RESEND_PERIOD` (50 ms) while it has not (a streamed packet may have been
        lost).

        Arrived: every joint within ``tol`` of the goal and still (two readings 50 ms
        apart within a unit: a swinging joint passes through its goal), or, with the
        servos' own tolerances (``tol`` None), every joint within :attr:`tolerance` and
        still, or settled: no longer moving (the readings over the last
        :data:`SETTLED_TIME` within a unit of each other) and within :attr:`sag_tolerance`
        (a loaded compliance servo rests short of its goal). The window is longer than a
        turning point: a heavy joint on the soft compliance ramp swings slowly (the
        SCARA's first joint, 0.3 kg·m² on 9 N·m/rad, at about 0.9 Hz), and two readings
        50 ms apart at the end of a swing agree."""
        deadline = self.clock.now() + settle
        own = self.tolerance
        near, sag = (own, self.sag_tolerance) if tol is None else (tol, tol)
        still = own - 0.5 * self._resolution()
        # The goal goes out again first, however near the arm reads: the stream's last
        # samples carry speeds that round to the slowest (they barely move), and a device
        # behind its own profile (a packet lost or late, the board's clock slower than
        # ours) would crawl the rest at that speed, moving for seconds after "arrived"
        # (0.1 mm/s on the board's axis). So no re-send is slower than its joint's
        # arrival tolerance per period.
        floor = own / RESEND_PERIOD
        final = self._joints_retrying()
        recent = [final]
        while True:
            arrived = _arrived(final, recent, goal, near, sag, still)
            if not arrived or len(recent) == 1:      # the first, however near it reads
                self._raise_if_stopped(samples, self.clock.now() - start)
                # an unread joint (the legacy board's axis: NaN) is re-sent at the floor
                gap = np.nan_to_num(np.abs(goal - final), nan=0.0)
                self._send(goal, np.maximum(gap / RESEND_PERIOD, floor))
            if arrived:
                return final, True
            if self.clock.now() >= deadline:
                return final, False
            self.clock.sleep_until(self.clock.now() + RESEND_PERIOD)
            final = self._joints_retrying()
            recent = [*recent, final][-(SETTLED_READINGS + 1):]

    def _resolution(self) -> FloatArray:
        """One raw unit per servo joint ``(n,)`` (rad); 0 on the board's axis."""
        res = np.zeros(self.model.n)
        for b, j in zip(self.map.bindings, self.map.servo_joints, strict=True):
            res[j] = b.model.resolution
        return res

    def _hold_after_error(self) -> bool:
        """Hold where the arm is; False when that failed too (the error being raised
        says more than a second one would)."""
        try:
            self._hold_here(alerted=True)
        except BusError:
            return False
        return True

    def stop(self) -> FloatArray:
        """Hold where the arm is now: goal = present position, at the servos' top speed
        (a servo whose setpoint runs ahead of a lagging joint goes back to it at once,
        not at the slowest speed a zero would be sent as). Returns that pose."""
        return self._hold_here()

    def _hold_here(self, alerted: bool = False) -> FloatArray:
        """:meth:`stop`; ``alerted``: read through the servos' conditions
        (:meth:`_joints`)."""
        here = self._joints(alerted)
        if np.isnan(here).any() and self.last_goal is not None:
            here = np.where(np.isnan(here), self.last_goal, here)
        here = np.clip(here, self.model.lower, self.model.upper)
        self._send(here, self.goals.top_speeds())
        self._stop.clear()
        return here

    def move_to(self, q_goal: ArrayLike, duration: float | None = None, *,
                profile: str = "quintic", dt: float = 0.01, **options: Any) -> FollowReport:
        """Plan a move from the present pose to ``q_goal`` (SI) and follow it.

        ``duration`` None: the shortest move within the servos' limits ("min-time").
        """
        goal = self.goals.check(q_goal, name="q_goal")
        if goal.shape[0] != 1:
            raise InputError(f"{self.model.name}: q_goal is one pose of {self.model.n} joint "
                             f"values; got shape {np.shape(q_goal)}")
        goal = goal[0]
        duration, dt, fit = args.move_arguments(profile, duration, dt, options)
        self._check_axis_unchanged(goal)
        here = self._joints_retrying()
        here = np.clip(np.where(np.isnan(here), goal, here), self.model.lower, self.model.upper)
        if duration is None and np.array_equal(here, goal):
            duration = dt            # already there: a still move has no shortest period
        if duration is None:
            plan = point_to_point(self.robot, here, goal, profile="min-time", dt=dt)
        else:
            plan = point_to_point(self.robot, here, goal, duration, profile=profile, dt=dt,
                                  fit=fit)
        return self._follow(plan, from_here=True, **options)

    def _check_axis_unchanged(self, goal: FloatArray) -> None:
        """Behind a link that cannot drive the prismatic axis it is neither driven nor
        read: a goal must leave it at the model's home value (a placeholder), or it would
        be ignored."""
        bj = self.map.board_joint
        if bj is None or self.drives_axis:
            return
        if abs(goal[bj] - self.model.home[bj]) > 1e-9:
            home = format_joint(float(self.model.home[bj]), True)
            raise self.can.refusal(Feature.PRISMATIC_AXIS, self.model.joints[bj].name,
                                   hint=f"give it as {home} (unchanged)")

    def home(self, duration: float | None = None) -> FollowReport:
        """The initial position (``home`` pose)."""
        return self.move_to(self.model.home, duration)

    def rest(self, duration: float | None = None) -> FollowReport:
        """The rest position (``rest`` pose: leaning on its support)."""
        return self.move_to(self.model.pose("rest"), duration)

    def torque(self, on: bool) -> None:
        """Torque on or off for every servo (and the board's motor and gripper PWM). On
        also restores each servo's full torque limit, which an overload drops to 0, and
        first holds a joint this driver limped where it is now (:meth:`hold`: its goal
        set to its present position), so none jumps to an old goal; off makes every
        joint limp (no move until it is on again). :meth:`follow` switches it on by
        itself when this driver has not switched it either way."""
        on = checks.flag("on", on)
        self.can.require(Feature.TORQUE)
        if on and self.limp_joints:
            self.hold()
        for sid in self.map.servo_ids:
            tq.switch(self, sid, on)
        if self.board_present:
            tq.switch(self, BOARD_ID, on)
        self.torque_on = on
        driven = [*self.map.servo_joints, *([self.map.board_joint] if self.drives_axis
                                            and self.map.board_joint is not None else [])]
        self.limp_joints = frozenset() if on else frozenset(driven)

    def limp(self, joints: Sequence[int | str]) -> tuple[int, ...]:
        """Torque off on ``joints`` (0-based indices or names), to move them by hand; a
        move is refused (:class:`~armlab.bus.errors.DriverError` naming them) until they
        hold again. The board's axis takes the gripper's PWM with it. Returns their
        indices (:mod:`armlab.bus.torque`)."""
        return tq.limp(self, joints)

    def hold(self, joints: Sequence[int | str] | None = None) -> FloatArray:
        """Torque back on ``joints`` holding where they are: goal = present position
        first, then torque on, so nothing jumps; the driver's last goal follows. None:
        the joints this driver limped, or every joint when it has limped none and never
        switched the torque on. Returns the pose held ``(n,)`` (rad, m)."""
        return tq.hold(self, joints)

    def teach_pose(self) -> FloatArray:
        """The pose to save while teaching ``(n,)`` (rad, m): a limp joint where it is, a
        holding joint at its goal (a loaded servo rests short of it by its sag, and the
        same goal brings it back to the same rest); NaN for an axis the link cannot read
        (:mod:`armlab.bus.torque`)."""
        return tq.teach_pose(self)

    def _write(self, sid: int, register: Register, value: int) -> None:
        self.link.write(sid, register.address, register.encode(value))

    def gripper(self, aperture: float) -> None:
        """Open the gripper to ``aperture`` (m; 0 = closed)."""
        degrees = cv.gripper_degrees(self.model, checks.real("aperture", aperture, unit="m"))
        gripper = self.regs[BOARD_ID].gripper
        assert gripper is not None       # the board's registers always name it
        self._write(BOARD_ID, gripper, degrees)


def _arrived(final: FloatArray, recent: list[FloatArray], goal: FloatArray,
             near: FloatArray, sag: FloatArray, still: FloatArray) -> bool:
    """Every joint within ``near`` of ``goal`` and no more than ``still`` from the reading
    before (not swinging through it; the first reading after the stream has none), or
    within ``sag`` with the ``recent`` readings (a full window of them) spanning no more
    than ``still`` (settled); an unread joint (NaN) counts."""
    off = np.abs(final - goal)
    ok = np.isnan(final) | (off <= near)
    if len(recent) > 1:
        ok &= np.isnan(final) | (np.abs(recent[-1] - recent[-2]) <= still)
    if len(recent) > SETTLED_READINGS:
        ok |= (off <= sag) & (np.ptp(np.array(recent), axis=0) <= still)
    return bool(np.all(ok))


def _after(exc: BusError, held: bool) -> str:
    """What the arm did after ``exc`` stopped a move."""
    if not held:
        return ("holding failed too (the bus did not answer): the servos keep the last "
                "goal they received")
    alert = isinstance(exc, ServoError) and isinstance(exc.error, ErrorStatus) \
        and exc.error.alert
    if alert:
        assert isinstance(exc, ServoError)
        return (f"the arm holds where it is; servo {exc.servo_id}'s hardware_error_status "
                f"(address 70) says what it found, and a servo whose shutdown covers it "
                f"has switched its own torque off (REBOOT it, or switch its power off and "
                f"on)")
    return "the arm holds where it is"


def _fastest_read(arm: Arm) -> str:
    """FAST_SYNC_READ where every servo answers it (X-series firmware 45 and later), else
    SYNC_READ: one try at connect."""
    present = arm.regs[arm.map.servo_ids[0]].present
    try:
        arm.link.fast_sync_read(present.address, present.size, arm.map.servo_ids)
    except BusError:
        return "SYNC_READ"
    return "FAST_SYNC_READ"


def _shipped(source: Any) -> bool:
    from armlab.model import model_path
    from armlab.model.loader import SHIPPED_ROBOTS, SHIPPED_VARIANTS
    return any(model_path(name) == source for name in SHIPPED_ROBOTS + SHIPPED_VARIANTS)
