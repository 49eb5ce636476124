"""The plant on MuJoCo: the same servo laws, MuJoCo's integrator and contacts.

A :class:`MujocoPlant` has the constructor keywords and members of
:class:`armlab.sim.plant.Plant` (plus ``contacts``), so either runs an arm. The MuJoCo
model is :func:`armlab.sim.mujoco_model.mujoco_spec` of the armlab model at the plant's
payload and gravity, its drives the servo bank's, integrated by MuJoCo's classic RK4 at
the plant's step.

Per step, as in the own plant: the servos' control tick at its start (the same compiled
law on the same bank arrays), its duty held over the step as each ``dcmotor``'s input
voltage (duty × supply), the drive's force range ± the torque limit (0 with torque off
or after an overload trip: the motor open), the input torque as MuJoCo's applied joint
force; MuJoCo evaluates the motor ``(K/R)·v − (K²/R)·q̇``, clipped by that range, at each
RK4 stage as the servo law does; after the step the law's torque at the new state, so
``tau`` and the bank's motor torque (the load register) describe the present.

Where the engines differ: viscous friction is joint damping (the same term), Coulomb
friction is MuJoCo's frictionloss, a soft constraint, where the servo law smooths it with
a tanh; the mechanical stops are MuJoCo's soft joint limits where the own plant clamps
inelastically; with ``contacts`` the links collide with the table plane and with each
other (non-adjacent links), which the own plant does not model. Away from the stops,
with friction off and contacts off, both integrate the same equations.

MuJoCo is optional (``pip install 'armlab[mujoco]'``); without it the constructor raises
:class:`~armlab.errors.SimulationError` naming the extra.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.dynamics import G
from armlab.dynamics.compiled import dynamics_arrays
from armlab.errors import SimulationError
from armlab.kinematics.kernels import kernel
from armlab.model import RobotModel
from armlab.sim import servo_laws as laws
from armlab.sim._plant_checks import (
    check_settings,
    check_stability,
    check_steps,
    joint_array,
    mass_matrix_diagonal,
    new_state,
    steps_until,
)
from armlab.sim.mujoco_model import compile_spec, import_mujoco, mujoco_spec
from armlab.sim.servo_laws import add_input, servo_control, servo_torque
from armlab.sim.servos import ServoBank

__all__ = ["MujocoPlant"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@kernel(cache=True)
def drive_inputs(joint: IntArray, params: FloatArray, regs: FloatArray, state: FloatArray,
                 ctrl: FloatArray, forcerange: FloatArray) -> None:
    """Each actuator's input voltage (duty × V) into ``ctrl (nu,)`` and its force range,
    ± the torque limit or 0 with torque off or tripped, into ``forcerange (nu, 2)``;
    actuator a drives joint ``joint[a]``."""
    for a in range(joint.shape[0]):
        i = joint[a]
        most = 0.0
        if regs[i, laws.R_TORQUE_ENABLE] != 0.0 and state[i, laws.S_TRIPPED] == 0.0:
            most = regs[i, laws.R_TORQUE_LIMIT] * params[i, laws.P_STALL]
        ctrl[a] = state[i, laws.S_DUTY] * params[i, laws.P_VOLTAGE]
        forcerange[a, 0] = -most
        forcerange[a, 1] = most


@kernel(cache=True)
def between_steps(kind: IntArray, params: FloatArray, regs: FloatArray, state: FloatArray,
                  noise: FloatArray, q: FloatArray, qd: FloatArray, t: float, dt: float,
                  joint: IntArray, ctrl: FloatArray, forcerange: FloatArray,
                  tau: FloatArray, settle: bool, tick: bool) -> None:
    """The servos around MuJoCo's steps, in one call: with ``settle`` the drives' torque
    at the state a step reached (into ``tau`` and the bank's motor torque, which the next
    tick's overload timer reads); with ``tick`` the control tick at time ``t`` and the
    actuators' inputs for the step from it."""
    if settle:
        servo_torque(kind, params, regs, state, qd, tau)
    if tick:
        servo_control(kind, params, regs, state, noise, q, qd, t, dt)
        drive_inputs(joint, params, regs, state, ctrl, forcerange)


class MujocoPlant:
    """The state of ``model`` and its ``servos`` on MuJoCo, stepped by ``dt`` seconds.

    The keywords are :class:`~armlab.sim.plant.Plant`'s; ``contacts=False`` drops the
    table and the links' collisions. ``stops=False`` frees the joints of their limits.
    ``mujoco_model`` and ``mujoco_data`` are MuJoCo's ``MjModel`` and ``MjData`` (read
    them; the plant owns them). Refused with a one-line SimulationError as the own plant
    refuses, and when MuJoCo is not installed.
    """

    def __init__(self, model: RobotModel, *, dt: float = 1e-3, payload: float = 0.0,
                 gravity: float = G, servos: ServoBank | None = None,
                 q: ArrayLike | None = None, qd: ArrayLike | None = None, t: float = 0.0,
                 stops: bool = True, contacts: bool = True) -> None:
        self._mujoco = import_mujoco()
        self.model = model
        (self.dt, self.payload, self.gravity, self.t, self.servos,
         self.stops) = check_settings(model, dt, payload, gravity, t, servos, stops)
        self.contacts = bool(contacts)
        self.mujoco_model = self._compile()
        self.mujoco_data = self._mujoco.MjData(self.mujoco_model)
        self._joint = self._actuated_joints()
        d, w = self.mujoco_data, self._mujoco.mjtWarning
        # views on MuJoCo's arrays, fetched once (each attribute access builds one)
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._forcerange = self.mujoco_model.actuator_forcerange
        self._warnings = [d.warning[k] for k in (w.mjWARN_BADQACC, w.mjWARN_BADQPOS,
                                                 w.mjWARN_BADQVEL)]
        self._sensing = bool(np.any(self.servos.kind == laws.ACT_BOARD_AXIS))
        self._input = np.zeros(model.n)
        self._tau = np.zeros(model.n)
        self.set_state(model.poses.get("home", np.zeros(model.n)) if q is None else q, qd)
        # MuJoCo floors each body's inertia, so a chain without mass would still move:
        # armlab's own mass matrix says whether it can; RK4 is RK4 on either engine
        inertia = mass_matrix_diagonal(model, self.q, dynamics_arrays(model, self.payload))
        check_stability(model, self.servos, inertia, self.dt)

    def _compile(self) -> Any:
        mj = self._mujoco
        m = compile_spec(mujoco_spec(self.model, payload=self.payload, gravity=self.gravity,
                                     servos=self.servos, contacts=self.contacts),
                         self.model)
        m.opt.timestep = self.dt
        m.opt.integrator = mj.mjtIntegrator.mjINT_RK4
        m.actuator_forcelimited[:] = 1       # the range is set each step, 0 included
        if not self.stops:
            m.jnt_limited[:] = 0
        for i, joint in enumerate(self.model.joints):
            if m.joint(joint.name).qposadr[0] != i or m.joint(joint.name).dofadr[0] != i:
                raise SimulationError(f"{self.model.name}: MuJoCo placed joint "
                                      f"{joint.name} out of the chain's order")
        return m

    def _actuated_joints(self) -> IntArray:
        """The joint index each MuJoCo actuator drives (actuators are named as joints)."""
        names = [j.name for j in self.model.joints]
        m = self.mujoco_model
        return np.array([names.index(m.actuator(a).name) for a in range(m.nu)],
                        dtype=np.int64)

    @property
    def q(self) -> FloatArray:
        """Joint positions ``(n,)`` (rad; m for a prismatic joint), a copy."""
        return np.array(self.mujoco_data.qpos, dtype=np.float64)

    @property
    def qd(self) -> FloatArray:
        """Joint velocities ``(n,)`` (rad/s; m/s), a copy."""
        return np.array(self.mujoco_data.qvel, dtype=np.float64)

    @property
    def tau(self) -> FloatArray:
        """The actuator torque ``(n,)`` at the present state (N·m; N): the servos' output
        (the drive, which is MuJoCo's dcmotor force there, less the servo law's friction)
        plus the input torque last given."""
        return self._tau.copy()

    def set_state(self, q: ArrayLike, qd: ArrayLike | None = None, *,
                  reset_servos: bool = True) -> None:
        """Put the arm at ``q`` with velocity ``qd`` (rest by default); the servos are reset
        to ``q`` (setpoints and goals there, integrals and timers cleared), or with
        ``reset_servos=False`` keep theirs (a hand moving the arm under them)."""
        new_q, new_qd = new_state(self.model, q, qd, self.stops, self.servos)
        d = self.mujoco_data
        self._mujoco.mj_resetData(self.mujoco_model, d)
        d.qpos[:], d.qvel[:], d.time = new_q, new_qd, self.t
        if reset_servos:
            self.servos.reset(new_q)
        self._run(0, self._input)

    def step(self, steps: int = 1, tau: ArrayLike | None = None) -> None:
        """Advance ``steps`` whole steps with the joint torque ``tau (n,)`` (N·m; N; zero by
        default) held over them, added to the servos' torques."""
        self._run(check_steps(self.model, steps),
                  np.zeros(self.model.n) if tau is None else joint_array(self.model, "tau", tau))

    def advance_to(self, t: float, tau: ArrayLike | None = None) -> None:
        """Advance by whole steps to time ``t`` (s; the last step ending at or before it)."""
        self.step(steps_until(self.model, self.t, self.dt, t), tau)

    def _run(self, steps: int, tau_in: FloatArray) -> None:
        """``steps`` MuJoCo steps with the servo laws between them; on a failure the plant
        is put back as it was."""
        mj, m, d, b = self._mujoco, self.mujoco_model, self.mujoco_data, self.servos
        saved = (d.qpos.copy(), d.qvel.copy(), b.state.copy(), self.t)
        if steps and self._sensing:
            b.prepare(steps * self.dt, self.dt)
        applied = np.zeros(self.model.n)     # a generic actuator's input saturates
        add_input(b.kind, b.params, tau_in, applied)
        d.qfrc_applied[:] = applied
        q, qd, ctrl, tau = self._qpos, self._qvel, self._ctrl, self._tau
        t, warned = self.t, self._warned()
        for k in range(steps):
            between_steps(b.kind, b.params, b.regs, b.state, b.noise, q, qd, t, self.dt,
                          self._joint, ctrl, self._forcerange, tau, k > 0, True)
            mj.mj_step(m, d)
            if self._warned() != warned:       # MuJoCo met a NaN or a huge value
                self._fail(saved, t)
            t += self.dt
        between_steps(b.kind, b.params, b.regs, b.state, b.noise, q, qd, t, self.dt,
                      self._joint, ctrl, self._forcerange, tau, True, False)
        if not (np.isfinite(q).all() and np.isfinite(qd).all()):
            self._fail(saved, t - self.dt)
        tau += applied
        self.t = d.time = t
        self._input = tau_in

    def _warned(self) -> int:
        return sum(w.number for w in self._warnings)

    def _fail(self, saved: tuple[FloatArray, FloatArray, FloatArray, float],
              t: float) -> None:
        d = self.mujoco_data
        d.qpos[:], d.qvel[:], self.servos.state[:], self.t = saved
        d.time = self.t
        raise SimulationError(
            f"{self.model.name}: MuJoCo's state became NaN or infinite in the step from "
            f"t = {t:.6g} s (dt = {self.dt!r} s): the input torque or the dynamics "
            f"diverged")
