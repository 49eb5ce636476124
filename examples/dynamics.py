"""Dynamics of the PUMA: the torques that hold it, a move's torques, and a sizing check."""

import numpy as np

import armlab
from armlab.dynamics import lagrange_euler, size_actuators

puma = armlab.load_robot("puma")
horizontal = np.radians([0, 90, 0, 0, 0, 0])          # the document's check pose
C = puma.gravity_torques(horizontal, payload=0.25)
print("holding torques at the check pose, 250 g payload (N·m):", np.round(C, 4))

q = np.radians([10, 30, 45, 0, -30, 0])
qd = np.radians([30, -20, 40, 10, 0, 5])
qdd = np.radians([100, 50, -80, 0, 20, 0])
tau_ne = puma.inverse_dynamics(q, qd, qdd)
tau_le = lagrange_euler(puma.model, q, qd, qdd)       # the document's method
print("Newton-Euler   τ:", np.round(tau_ne, 6))
print("Lagrange-Euler τ:", np.round(tau_le, 6))
assert np.allclose(tau_ne, tau_le, rtol=0, atol=1e-9)

report = size_actuators(puma.model, payload=0.25)
for joint in report.joints:
    print(f"{joint.name}: needs {joint.required:.3f} N·m, {joint.servo.model} gives "
          f"{joint.servo.stall_torque:.3f} N·m at {joint.servo.voltage:g} V (factor "
          f"{joint.holding_factors.stall:.2f}); lightest for factor 2: "
          f"{joint.recommendation.servo.model if joint.recommendation.servo else 'none'}")
