"""The simulated arm on a virtual Dynamixel bus: servos and the board that speak the exact
bytes, a clock that can run virtual time, and fault injection.

    >>> from armlab.model import load_model
    >>> from armlab.bus.sim import SimBus, VirtualClock
    >>> bus = SimBus(load_model("puma"), clock=VirtualClock())
    >>> bus.transact(bytes.fromhex("FF FF 01 02 01 FB"))[0].data.hex(" ")
    'ff ff 01 02 00 fc'
"""

from armlab.bus.clock import Clock, RealClock
from armlab.bus.sim.bus import Reply, SimBus
from armlab.bus.sim.clock import VirtualClock
from armlab.bus.sim.faults import Faults, FaultyBus

__all__ = ["Clock", "Faults", "FaultyBus", "RealClock", "Reply", "SimBus", "VirtualClock"]
