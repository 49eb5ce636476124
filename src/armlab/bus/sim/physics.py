"""The simulated arm's physics behind the bus: one plant (``armlab.sim``) for every device.

:class:`ArmPhysics` owns the plant of the whole arm, its servo models (a
:class:`armlab.sim.servos.ServoBank`, with the payload at the tool) and advances it
lazily: a device about to handle a packet at clock time ``t`` asks for the state at ``t``
and the plant integrates up to it in one compiled call, so a
:class:`~armlab.bus.sim.clock.VirtualClock` runs a 2 s move in no wall time.

Power-up (``options.power``). ``held``, the default: the arm is as a lab leaves it between
sessions, its servos' torque on at the power-up pose (goal = that pose), and it has
settled into its sag for :data:`POWER_UP_SETTLE` s of plant time before the clock's
first reading (integrated when the physics is made), so the first packet finds it at
rest, short of its goals by what the compliance law leaves under gravity. ``limp``:
torque off, as the servos leave the factory; the arm droops from the first moment (an
RX-64 shoulder falls 75° in 0.6 s).

Plant time is clock time minus an origin. While the arm rests (every joint slower than
:data:`REST_SPEED`, every setpoint on its goal, no overload timer running) nothing can
change until a register is written, so a long quiet gap (a bus left idle for minutes) is
integrated for :data:`CATCH_UP` s at most and the rest is skipped by moving the origin.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from armlab.bus.sim.options import SimOptions
from armlab.model import RobotModel

__all__ = ["CATCH_UP", "POWER_UP_SETTLE", "REST_SPEED", "ArmPhysics"]

CATCH_UP = 1.0            # s integrated in one piece before checking for rest
REST_SPEED = 1e-4         # rad/s (m/s): slower than this a joint is at rest
# s a held arm settles before the first packet: the slowest power-up sag of the shipped
# arms (the PUMA's shoulder under the compliance ramp) rings down well inside it
POWER_UP_SETTLE = 3.0


class ArmPhysics:
    """The plant of ``model`` at pose ``q (n,)`` from clock time ``t`` (module docstring)."""

    def __init__(self, model: RobotModel, q: NDArray[np.float64], t: float,
                 options: SimOptions, seed: int | None = 0):
        from armlab.sim import make_plant
        from armlab.sim import servo_laws as law
        from armlab.sim.servos import ServoBank

        self.model = model
        self.bank = ServoBank(model, supply_voltage=model.supply_voltage, seed=seed)
        self.plant: Any = make_plant(model, engine=options.engine, servos=self.bank,
                                     payload=options.payload, q=q)
        self.held = options.power == "held"
        settle = POWER_UP_SETTLE if self.held else 0.0
        self.origin = t - float(self.plant.t) - settle
        if not self.held:
            self.bank.regs[:, law.R_TORQUE_ENABLE] = 0.0
        self.q = self.plant.q
        self.qd = self.plant.qd
        self.now = t
        # the power-up settle is integrated now, at construction (before a server takes
        # clients), not at the first packet: that reply would be late by its compute time
        self.advance(t)

    def advance(self, t: float) -> None:
        """Bring the plant to clock time ``t`` (whole steps; never backwards)."""
        plant = self.plant
        chunk = max(1, round(CATCH_UP / plant.dt))
        while True:
            steps = round((t - self.origin - plant.t) / plant.dt)
            if steps <= 0:
                break
            plant.step(min(steps, chunk))
            self.q, self.qd = plant.q, plant.qd
            if steps > chunk and self.resting():
                self.origin = t - plant.t          # nothing changes while it rests
        self.now = t

    def resting(self) -> bool:
        """No joint moves, every setpoint is on its goal, no overload timer runs."""
        from armlab.sim import servo_laws as law

        state, regs = self.bank.state, self.bank.regs
        driven = self.bank.kind != law.ACT_NONE
        return bool(np.all(np.abs(self.qd) < REST_SPEED)
                    and np.all(~driven | (state[:, law.S_SETPOINT] == regs[:, law.R_GOAL]))
                    and np.all(~driven | ~np.isfinite(state[:, law.S_OVER_SINCE])))

    def plant_time(self, t: float) -> float:
        """The plant's time at clock time ``t``."""
        return t - self.origin

    def place(self, q: NDArray[np.float64], t: float) -> None:
        """The arm at ``q``, at rest, goals = ``q`` (a power-up pose)."""
        self.advance(t)
        self.plant.set_state(q, np.zeros(self.model.n))
        self.q, self.qd = self.plant.q, self.plant.qd

    def move_joint(self, index: int, value: float, t: float) -> None:
        """A hand puts joint ``index`` at ``value`` (rad, m), still there; the others and
        the servo models' registers and state are left as they are."""
        self.advance(t)
        q, qd = self.plant.q, self.plant.qd
        q[index], qd[index] = value, 0.0
        self.plant.set_state(q, qd, reset_servos=False)
        self.q, self.qd = self.plant.q, self.plant.qd
