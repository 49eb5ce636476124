"""A move on the simulated, physical arm, for ``armlab simulate``, ``armlab size
--simulate`` and the GUI: the plant, the control loop, and the result in user units.

:func:`simulate_motion` runs any motion of a model (a planned trajectory, samples read
from a file) on :func:`armlab.sim.make_plant` under :func:`armlab.control.track`, with the
servos the control mode drives (:func:`servo_bank`: the catalog's position servos, or
torque-only joints for computed torque); :func:`simulation_report` turns the
:class:`~armlab.control.Tracking` into a :class:`Simulation` in degrees and mm (torques
in N·m; N for a prismatic joint). No robotics maths lives here.

:func:`record_simulation` writes a simulated move as a recording (``armlab simulate
--record DIR``) on the simulation's clock (:func:`simulation_recording`: stamps are the
recording's epoch plus simulated seconds): the plan, the goals given to the servos at
their times as commanded, and the simulated joints at the report's samples
(:func:`series_samples`, the very values :class:`Series` has) as measured, with their
``/tf``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from armlab import units
from armlab.app.results import OMIT_NONE, finite
from armlab.control import Tracking, track
from armlab.errors import InputError
from armlab.model import Motion, RobotModel, SampledMotion
from armlab.recording import Recording
from armlab.robot import Robot
from armlab.sim import ServoBank, make_plant
from armlab.sim.engines import ENGINES
from armlab.trajectory import Trajectory
from armlab.trajectory.trajectory import sample_count

__all__ = ["CONTROLS", "DT", "ENGINES", "HOLD_STEP", "SERIES_STEP", "SETTLE", "JointTracking",
           "Series", "Simulation", "record_simulation", "series_samples", "servo_bank",
           "settled", "simulate_motion", "simulation_recording", "simulation_report"]

FloatArray = NDArray[np.float64]

#: the control modes a user chooses: plain position servos, position servos with the
#: model's feed-forward, computed torque on torque-controlled joints
CONTROLS = ("none", "feedforward", "computed-torque")
DT = 1e-3           # s, the plant's step (the servos' 1 kHz control tick)
SETTLE = 0.5        # s the goal is held after the move, so the error at the end is the sag
SERIES_STEP = 0.01  # s between the samples a report keeps (the document's trajectory step)
HOLD_STEP = 0.01    # s between the held goals after a one-sample motion (the driver's)


def _choice(what: str, value: str, options: tuple[str, ...]) -> str:
    if value not in options:
        raise InputError(f"unknown {what} {value!r}; expected one of {', '.join(options)}")
    return value


def servo_bank(model: RobotModel, control: str, supply: float | None = None) -> ServoBank:
    """The actuators ``control`` drives: torque-only joints for computed torque, the
    catalog's servos (at ``supply`` V, default the model's) otherwise."""
    if _choice("control", control, CONTROLS) == "computed-torque":
        return ServoBank.torque_only(model)
    return ServoBank(model, supply_voltage=supply)


def settled(model: RobotModel, motion: Motion, hold: float) -> Trajectory:
    """``motion`` through its own samples (the goals the driver streams, one per sample),
    then its last position held for ``hold`` s at rest, one sample per step of its last
    (what the servos do after a move: settle, and sag)."""
    m = SampledMotion.of(motion, model)
    step = float(m.t[-1] - m.t[-2]) if m.t.size > 1 else HOLD_STEP
    sample_count(0.0, hold, step)           # a hold too long to sample: refused here
    count = round(hold / step)
    rest = np.zeros((count, m.n))
    t = np.concatenate([m.t, m.t[-1] + step * np.arange(1, count + 1)])
    q = np.concatenate([m.q, np.broadcast_to(m.q[-1], rest.shape)])
    return Trajectory.from_samples(model, t, q, np.concatenate([m.qd, rest]),
                                   np.concatenate([m.qdd, rest]), profile=m.source)


def simulate_motion(model: RobotModel, trajectory: Trajectory, *, control: str = "none",
                    engine: str = "own", payload: float = 0.0, dt: float = DT,
                    supply: float | None = None) -> Tracking:
    """``trajectory`` (one of ``model``'s, SI) followed on the simulated arm carrying
    ``payload`` kg at the tool, from rest at its start: the plant of ``engine`` stepping
    every ``dt`` s, the servos of :func:`servo_bank`, the loop of
    :func:`armlab.control.track` in mode ``control`` (the position servos get a goal at
    each of the trajectory's samples, as the driver streams them). Raises the
    simulation's errors (:class:`~armlab.errors.SimulationError`: an unstable step,
    MuJoCo missing)."""
    _choice("engine", engine, ENGINES)
    # one record per plant step: as many as a motion may hold (the simulation's bound)
    sample_count(trajectory.start_time, trajectory.end_time, dt)
    servos = servo_bank(model, control, supply)
    start = trajectory.evaluate(trajectory.start_time)[0]
    plant = make_plant(model, engine=engine, payload=payload, dt=dt, servos=servos, q=start)
    return track(plant, trajectory, control=control)


@dataclass(frozen=True)
class JointTracking:
    """One joint over the simulated move, in its ``unit`` (deg or mm; torques in
    ``torque_unit``, N·m or N): where it started, the goal commanded at the end, where the
    simulated joint ended, the largest |simulated − commanded| and that difference at the
    end (the sag, once the arm has settled), the peak |τ| of its actuator against the
    servo's torque limit (``torque_use`` = peak / limit; None: no limit)."""
    name: str
    unit: str
    start: float
    goal: float
    simulated: float
    max_error: float
    end_error: float
    torque_unit: str
    peak_torque: float
    torque_limit: float | None
    torque_use: float | None


@dataclass(frozen=True)
class Series:
    """The move every :data:`SERIES_STEP` s: ``t`` (s) and, per sample and joint, the
    commanded and simulated joint values, their difference (deg, mm) and the actuator
    torque (N·m, N)."""
    t: list[float]
    commanded: list[list[float]]
    simulated: list[list[float]]
    error: list[list[float]]
    torque: list[list[float]]


@dataclass(frozen=True)
class Simulation:
    """A simulated move: the arm, the ``engine`` (own, mujoco), the ``control`` mode, the
    payload (kg), the plant's step and the move's duration (s), every joint, and the
    largest error and end error over the revolute joints (deg) and over the prismatic
    ones (mm; each left out when the arm has no such joint)."""
    robot: str
    engine: str
    control: str
    payload_kg: float
    dt_s: float
    duration_s: float
    settle_s: float
    joints: list[JointTracking]
    series: Series
    max_error_deg: float | None = field(default=None, metadata=OMIT_NONE)
    sag_deg: float | None = field(default=None, metadata=OMIT_NONE)
    max_error_mm: float | None = field(default=None, metadata=OMIT_NONE)
    sag_mm: float | None = field(default=None, metadata=OMIT_NONE)
    plot: str | None = field(default=None, metadata=OMIT_NONE)
    recording: str | None = field(default=None, metadata=OMIT_NONE)   # its directory


def _user(model: RobotModel, values: FloatArray) -> FloatArray:
    return units.joints_to_user(values, model.prismatic)


def _joint(model: RobotModel, tr: Tracking, j: int) -> JointTracking:
    prismatic = model.prismatic[j]
    q_ref, q = _user(model, tr.q_ref), _user(model, tr.q)
    error = _user(model, tr.error)          # simulated − commanded, q − q_ref
    peak = float(np.max(np.abs(tr.tau[:, j])))
    limit = finite(float(tr.tau_limit[j]))
    use = None if limit is None or limit <= 0 else peak / limit
    return JointTracking(
        model.joints[j].name, units.USER_LENGTH if prismatic else units.USER_ANGLE,
        float(q_ref[0, j]), float(q_ref[-1, j]), float(q[-1, j]),
        float(_user(model, tr.max_error)[j]), float(error[-1, j]),
        "N" if prismatic else "N·m", peak, limit, use)


def _worst(values: list[float], kinds: list[bool], prismatic: bool) -> float | None:
    chosen = [abs(v) for v, p in zip(values, kinds, strict=True) if p == prismatic]
    return max(chosen) if chosen else None


def series_samples(tr: Tracking) -> NDArray[np.intp]:
    """The indices of ``tr``'s steps a report keeps: every :data:`SERIES_STEP` s (steps
    ``tr.dt`` apart), and the last."""
    stride = max(1, round(SERIES_STEP / tr.dt))
    return np.unique(np.r_[np.arange(0, tr.t.size, stride), tr.t.size - 1])


def _series(model: RobotModel, tr: Tracking) -> Series:
    """The report's samples (:func:`series_samples`) in user units."""
    keep = series_samples(tr)

    def rows(values: FloatArray) -> list[list[float]]:
        return [[float(v) for v in row] for row in values[keep]]
    q_ref, q = _user(model, tr.q_ref), _user(model, tr.q)
    return Series([float(v) for v in tr.t[keep]], rows(q_ref), rows(q), rows(q - q_ref),
                  rows(tr.tau))


def simulation_report(model: RobotModel, tr: Tracking, *, engine: str, control: str,
                      payload: float, dt: float, duration: float, settle: float,
                      plot: str | None = None) -> Simulation:
    """The tracking of one simulated move (``duration`` s, then held ``settle`` s) in user
    units (:class:`Simulation`)."""
    joints = [_joint(model, tr, j) for j in range(model.n)]
    kinds = list(model.prismatic)
    worst = [j.max_error for j in joints]
    ends = [j.end_error for j in joints]
    return Simulation(
        model.name, engine, control, float(payload), float(dt), float(duration),
        float(settle), joints, _series(model, tr),
        _worst(worst, kinds, False), _worst(ends, kinds, False),
        _worst(worst, kinds, True), _worst(ends, kinds, True), plot)


def simulation_recording(path: str | Path, robot: Robot, start: float = 0.0,
                         epoch_ns: int | None = None) -> Recording:
    """A new recording in ``path`` on the simulation's clock, whose time ``start`` (s) is
    stamped ``epoch_ns`` (default: the wall clock now); every sample is written at its
    own simulated time. :class:`~armlab.recording.RecordingError` when ``path`` exists
    or the disk is nearly full, before anything is simulated."""
    return Recording(path, robot, clock=lambda: start, epoch_ns=epoch_ns)


def record_simulation(recording: Recording, plan: Motion, goals: Motion,
                      tr: Tracking) -> None:
    """The simulated move into ``recording`` (:func:`simulation_recording`): ``plan`` on
    the planned trajectory, each sample of ``goals`` (what the servos were given: the
    plan, then its goal held) as commanded at its time, and ``tr``'s simulated joints at
    the report's samples as measured (with their frames), in time order."""
    model = tr.model
    p = SampledMotion.of(plan, model)
    recording.trajectory(float(p.t[0]), p.t - p.t[0], p.q, p.qd)
    g = SampledMotion.of(goals, model)
    keep = series_samples(tr)
    # (time, 0: commanded | 1: measured, index): a goal before the reading at its time
    events = sorted([(float(t), 0, k) for k, t in enumerate(g.t)]
                    + [(float(tr.t[k]), 1, int(k)) for k in keep])
    for t, kind, k in events:
        if kind == 0:
            recording.commanded(t, g.q[k])
        else:
            recording.measured(t, tr.q[k])
