"""The plant: an arm's joint state integrated on armlab's own dynamics.

A :class:`Plant` holds the state (q, q̇) of any model and its servo bank and advances
them by fixed steps (1 kHz by default) in one compiled, deterministic loop: per step the
servos' control tick at its start, classic fourth-order Runge-Kutta with the servos'
torque (their duty held over the step) plus the input torque at each stage, the forward
dynamics ``q̈ = D⁻¹(τ − H − C)`` with each joint's armature in D at each stage, then the
mechanical stops (inelastic: the joint rests on the stop, its velocity into it zeroed)
and the servos' torque at the new state. The payload (kg) sits at the tool; gravity
(m/s², along −z of the base) is settable, 0 for a free-floating check.

Nothing depends on the wall clock or a random seed outside the bank, so a run repeats
bit for bit, and ``step(10)`` equals ten ``step(1)``. A run that fails (a NaN state, a
mass matrix singular on the way) raises :class:`armlab.errors.SimulationError` and
leaves the plant as it was.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.dynamics import G
from armlab.dynamics.compiled import (
    dynamics_arrays,
    gravity_vector,
    workspace,
)
from armlab.errors import SimulationError
from armlab.model import RobotModel
from armlab.sim._integrator import FAILED_SINGULAR, RUNNING_OK, integrate
from armlab.sim._plant_checks import (
    check_settings,
    check_stability,
    check_steps,
    joint_array,
    mass_matrix_diagonal,
    new_state,
    singular_joint_error,
    steps_until,
)
from armlab.sim.servo_laws import ACT_BOARD_AXIS
from armlab.sim.servos import ServoBank

__all__ = ["Plant"]

FloatArray = NDArray[np.float64]


class Plant:
    """The state of ``model`` and its ``servos``, stepped by ``dt`` seconds.

    ``servos=None`` is a torque-only bank (every joint driven by the input torque alone).
    ``q`` defaults to the model's home pose, ``qd`` to rest; the bank is reset to ``q``
    (its goals there). ``stops=False`` leaves the joints free past the servos' range.
    Refused with a one-line SimulationError: a ``dt`` that is not positive and finite or
    that the servos' motor and controller make unstable for RK4, a NaN or infinite state,
    a state outside the stops, a chain whose mass matrix is singular.
    """

    def __init__(self, model: RobotModel, *, dt: float = 1e-3, payload: float = 0.0,
                 gravity: float = G, servos: ServoBank | None = None,
                 q: ArrayLike | None = None, qd: ArrayLike | None = None, t: float = 0.0,
                 stops: bool = True) -> None:
        self.model = model
        (self.dt, self.payload, self.gravity, self.t, self.servos,
         self.stops) = check_settings(model, dt, payload, gravity, t, servos, stops)
        self._arrays = dynamics_arrays(model, self.payload)
        self._g = gravity_vector(self.gravity)
        self._ws = workspace(model.n)
        self._stage = np.empty((6, model.n))
        self._no_input = np.zeros(model.n)    # never written: the kernel reads tau_in
        self._input = self._no_input
        # only the board's axis draws sensor noise; other banks need no refill per call
        self._sensing = bool(np.any(self.servos.kind == ACT_BOARD_AXIS))
        self._tau = np.zeros(model.n)
        home = model.home
        self._q = np.zeros(model.n)
        self._qd = np.zeros(model.n)
        self.set_state(home if q is None else q, qd)
        check_stability(model, self.servos, mass_matrix_diagonal(model, self._q, self._arrays),
                        self.dt)

    @property
    def q(self) -> FloatArray:
        """Joint positions ``(n,)`` (rad; m for a prismatic joint), a copy."""
        return self._q.copy()

    @property
    def qd(self) -> FloatArray:
        """Joint velocities ``(n,)`` (rad/s; m/s), a copy."""
        return self._qd.copy()

    @property
    def tau(self) -> FloatArray:
        """The actuator torque ``(n,)`` at the present state (N·m; N): the servos' output
        (motor less friction) plus the input torque last given."""
        return self._tau.copy()

    def set_state(self, q: ArrayLike, qd: ArrayLike | None = None, *,
                  reset_servos: bool = True) -> None:
        """Put the arm at ``q`` with velocity ``qd`` (rest by default); the servos are reset
        to ``q`` (setpoints and goals there, integrals and timers cleared), or with
        ``reset_servos=False`` keep theirs (a hand moving the arm under them)."""
        new_q, new_qd = new_state(self.model, q, qd, self.stops, self.servos)
        self._q[:] = new_q
        self._qd[:] = new_qd
        if reset_servos:
            self.servos.reset(new_q)
        self._run(0, self._input)

    def step(self, steps: int = 1, tau: ArrayLike | None = None) -> None:
        """Advance ``steps`` whole steps with the joint torque ``tau (n,)`` (N·m; N; zero by
        default) held over them, added to the servos' torques."""
        self._run(check_steps(self.model, steps), self._no_input if tau is None else
                  joint_array(self.model, "tau", tau))

    def advance_to(self, t: float, tau: ArrayLike | None = None) -> None:
        """Advance by whole steps to time ``t`` (s; the last step ending at or before it)."""
        self.step(steps_until(self.model, self.t, self.dt, t), tau)

    def _run(self, steps: int, tau_in: FloatArray) -> None:
        """The compiled loop on copies, kept only when it finishes."""
        b, a, w = self.servos, self._arrays, self._ws
        if steps and self._sensing:
            b.prepare(steps * self.dt, self.dt)
        q, qd, state, tau = self._q.copy(), self._qd.copy(), b.state.copy(), self._tau.copy()
        status, joint, t = integrate(
            steps, self.dt, self.t, q, qd, tau_in, a.rows, a.base, a.mass, a.com,
            a.inertia, a.armature, self._g, b.kind, b.params, b.regs, state, b.noise,
            b.stops, self.stops, w.M, w.work, w.D, w.v, self._stage, tau)
        if status == FAILED_SINGULAR:
            raise singular_joint_error(self.model, joint, t)
        if status != RUNNING_OK:
            raise SimulationError(
                f"{self.model.name}: the state of joint {self.model.joints[joint].name} "
                f"became NaN or infinite in the step from t = {t:.6g} s (dt = {self.dt!r} "
                f"s): the input torque or the dynamics diverged")
        self._q, self._qd, self._tau, self.t = q, qd, tau, t
        b.state[:] = state
        self._input = tau_in
