"""Point-to-point joint trajectories (armlab.trajectory) and the ``armlab traj`` command.

Golden values are derived by hand from the founding document (its point-to-point
profile and servo speeds):

- document profile, ΔT = T/5, m = ΔQ/(T − 2ΔT) = 5ΔQ/(3T). Its first blend, on
  τ ∈ [0, h], h = 2ΔT, from (Qi, 0, 0) to (Qi + mΔT, m, 0): with q = Qi + c3 τ³ + c4 τ⁴ +
  c5 τ⁵ the three end conditions give c5 = 0, c4 = −m/(2h³), c3 = m/h², so
  q̇ = 3mτ²/h² − 2mτ³/h³ (≤ m, = m at τ = h) and q̈ = 6mτ/h² − 6mτ²/h³, largest at τ = h/2:
  1.5 m/h = 6.25 ΔQ/T². Each piece covers a third: q(2ΔT) − Qi = mΔT = ΔQ/3, the line
  m(T − 4ΔT) = mΔT = ΔQ/3, the last blend the rest, ΔQ/3.
- quintic: q = Qi + ΔQ(10s³ − 15s⁴ + 6s⁵), s = t/T: peak speed 15ΔQ/(8T) at s = ½, peak
  acceleration 10ΔQ/(√3 T²) at s = ½ ∓ √3/6.
- trapezoid alone at (v, a): T = d/v + v/a when d > v²/a, else 2√(d/a).
- servo speeds at 12 V: AX-12A 59 rpm (data sheet at 12 V) = 354°/s; RX-64 0.188 s/60° at
  15 V scaled by 12/15 = 255.3°/s.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import polynomial as npoly

import armlab
from armlab.app import cli, cmd_traj
from armlab.errors import ArmlabError, InputError
from armlab.model import Envelope, read_motion_csv, write_motion_csv
from armlab.trajectory import (
    DEFAULT_ACCELERATION_TIME,
    DEFAULT_PRISMATIC_SPEED,
    JointRangeError,
    PeriodTooShortError,
    SpeedLimitError,
    Trajectory,
    TrajectoryError,
    motion_limits,
    point_to_point,
    sample_times,
)

PROFILES = ["quartic-blend", "quintic", "trapezoid", "min-time"]
ARMS = ["scara", "anthropomorphic", "puma"]
DEG = math.pi / 180.0
REL = 1e-9            # limits: a profile planned to touch one may exceed it by rounding


@pytest.fixture(scope="module")
def puma() -> armlab.Robot:
    return armlab.load_robot("puma")


@pytest.fixture(scope="module")
def robots() -> dict[str, armlab.Robot]:
    """The arms in free space, without their safety envelope: these random moves sweep
    each joint's whole range, many of them through the table (tests/test_envelope.py
    checks the envelope); here the rules are the joints' limits and the timing."""
    return {name: armlab.Robot(dataclasses.replace(armlab.load_robot(name).model,
                                                   envelope=Envelope()))
            for name in ARMS}


def random_move(robot: armlab.Robot, rng: np.random.Generator, vias: int = 0,
                margin: float = 0.0) -> np.ndarray:
    """Start, via points and goal ``(2 + vias, n)`` inside the limits, kept ``margin``
    (a fraction of each range) away from them."""
    pad = margin * (robot.upper - robot.lower)
    return rng.uniform(robot.lower + pad, robot.upper - pad, (2 + vias, robot.n))


def piece(curve: Any, joint: int, segment: int, tau: float, derivative: int = 0) -> float:
    """One polynomial piece evaluated the plain way (numpy's polyval): the reference."""
    c = curve.coeffs[joint, segment]
    return float(npoly.polyval(tau, npoly.polyder(c, derivative) if derivative else c))


def piece_length(curve: Any, joint: int, segment: int) -> float:
    row = curve.knots[joint if curve.knots.shape[0] > 1 else 0]
    return float(row[segment + 1] - row[segment])


def joins(curve: Any, joint: int) -> np.ndarray:
    row = curve.knots[joint if curve.knots.shape[0] > 1 else 0]
    return row[1:-1]


# --------------------------------------------------------------------------------------
# The document's profile: golden values from the document's definition
# --------------------------------------------------------------------------------------

def test_document_profile_pieces_by_hand(puma: armlab.Robot) -> None:
    q0 = np.array([0.0, 0.1, -0.2, 0.3, -1.0, 0.5])
    q1 = np.array([1.0, -0.5, 0.6, 0.3, 1.2, -2.0])
    T = 2.0
    traj = point_to_point(puma, q0, q1, period=T, profile="document")
    dq, dT = q1 - q0, T / 5
    m = dq / (T - 2 * dT)
    np.testing.assert_allclose(m, 5 * dq / (3 * T), rtol=1e-15)
    q = traj.evaluate([2 * dT, T - 2 * dT])[0]
    np.testing.assert_allclose(q[0] - q0, dq / 3, atol=1e-14)
    np.testing.assert_allclose(q[1] - q[0], dq / 3, atol=1e-14)
    np.testing.assert_allclose(q1 - q[1], dq / 3, atol=1e-14)
    # the straight middle line q(t) = m (t − ΔT) + Qi
    t = np.linspace(2 * dT, T - 2 * dT, 37)
    np.testing.assert_allclose(traj(t)[0], m * (t[:, None] - dT) + q0, atol=1e-14)
    np.testing.assert_allclose(traj(t)[1], np.broadcast_to(m, (37, 6)), atol=1e-14)
    # peaks: speed m = 5ΔQ/(3T) on the line, acceleration 6.25 ΔQ/T² at the blend middle
    vmax, amax = traj.peaks()
    np.testing.assert_allclose(vmax, np.abs(5 * dq / (3 * T)), rtol=1e-12)
    np.testing.assert_allclose(amax, np.abs(6.25 * dq / T**2), rtol=1e-12)
    np.testing.assert_allclose(traj(dT)[2], 6.25 * dq / T**2, rtol=1e-12)
    np.testing.assert_allclose(np.abs(traj.qd).max(axis=0), np.abs(m), rtol=1e-12)


def test_document_blend_is_a_quartic_with_the_hand_coefficients(puma: armlab.Robot) -> None:
    q0, q1, T = np.zeros(6), np.linspace(-1.0, 1.5, 6), 1.3
    curve = point_to_point(puma, q0, q1, period=T).curve
    assert curve.knots.shape == (1, 4)
    np.testing.assert_allclose(curve.knots[0], [0, 2 * T / 5, 3 * T / 5, T], rtol=1e-15)
    h, m = 2 * T / 5, 5 * (q1 - q0) / (3 * T)
    first, line, last = curve.coeffs[:, 0], curve.coeffs[:, 1], curve.coeffs[:, 2]
    # fifth-order coefficient: zero (to rounding of c·h⁵ against ΔQ)
    assert np.all(np.abs(first[:, 5] * h**5) <= 1e-14 * np.abs(q1 - q0).max())
    assert np.all(np.abs(last[:, 5] * h**5) <= 1e-14 * np.abs(q1 - q0).max())
    np.testing.assert_array_equal(first[:, :3], np.zeros((6, 3)))
    np.testing.assert_allclose(first[:, 3], m / h**2, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(first[:, 4], -m / (2 * h**3), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(line[:, :2], np.column_stack([q0 + m * T / 5, m]), rtol=1e-15)
    np.testing.assert_array_equal(line[:, 2:], 0.0)


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(st.floats(-2.5, 2.5), st.floats(-2.5, 2.5), st.floats(0.5, 5.0))
def test_document_thirds_and_peak_speed_any_move(a: float, b: float, T: float) -> None:
    robot = armlab.load_robot("puma")
    q0 = np.array([a, 0, 0, 0, 0, 0.0])
    q1 = np.array([b, 0, 0, 0, 0, 0.0])
    try:
        traj = point_to_point(robot, q0, q1, period=T)
    except PeriodTooShortError as exc:
        assert exc.shortest_period[0] > T
        return
    dq = b - a
    q = traj.evaluate([0.0, 2 * T / 5, 3 * T / 5, T])[0][:, 0]
    assert q[0] == a and q[-1] == b
    assert abs(q[1] - a - dq / 3) <= 1e-13 and abs(q[2] - q[1] - dq / 3) <= 1e-13
    assert traj.peaks()[0][0] == pytest.approx(abs(5 * dq / (3 * T)), rel=1e-12, abs=1e-300)


# --------------------------------------------------------------------------------------
# Quintic: golden values, and the Robotics Toolbox as an independent implementation
# --------------------------------------------------------------------------------------

def test_quintic_by_hand(puma: armlab.Robot) -> None:
    q0, q1, T = np.full(6, -0.4), np.array([1.0, 0.5, -0.5, 0.2, 0.0, 2.0]), 1.7
    traj = point_to_point(puma, q0, q1, period=T, profile="quintic")
    dq = q1 - q0
    s = np.linspace(0, 1, 23)
    expect = q0 + dq * (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
    np.testing.assert_allclose(traj(s * T)[0], expect, atol=1e-14)
    vmax, amax = traj.peaks()
    np.testing.assert_allclose(vmax, np.abs(15 * dq / (8 * T)), rtol=1e-12)
    np.testing.assert_allclose(amax, np.abs(10 * dq / (math.sqrt(3) * T**2)), rtol=1e-12)


def test_quintic_matches_the_robotics_toolbox(puma: armlab.Robot) -> None:
    rtb = pytest.importorskip("roboticstoolbox")
    q0, q1 = np.zeros(6), np.array([1.0, 0.5, -0.5, 1.0, -1.0, 0.25])
    traj = point_to_point(puma, q0, q1, period=2.0, profile="quintic", dt=0.01)
    ref = rtb.mtraj(rtb.quintic, q0, q1, traj.t)
    np.testing.assert_allclose(traj.q, ref.q, atol=1e-12)
    np.testing.assert_allclose(traj.qd, ref.qd, atol=1e-12)
    np.testing.assert_allclose(traj.qdd, ref.qdd, atol=1e-12)


# --------------------------------------------------------------------------------------
# Continuity at every join, endpoints, via points
# --------------------------------------------------------------------------------------

def _check_joins(traj: Trajectory, derivatives: int) -> None:
    """q and its first ``derivatives`` derivatives agree across every join: the two
    polynomials evaluated at the join itself, and the fast evaluation just left and
    right of it, to 1e-9 of the quantity's own scale."""
    curve = traj.curve
    dense = traj.samples(traj.duration / 499)
    scales = [1.0 + np.abs(a).max() for a in (dense.q, dense.qd, dense.qdd)]
    for j in range(traj.n):
        for s, t in enumerate(joins(curve, j), start=1):
            h = piece_length(curve, j, s - 1)
            for d in range(derivatives + 1):
                left = piece(curve, j, s - 1, h, d)
                right = piece(curve, j, s, 0.0, d)
                assert abs(left - right) <= 1e-9 * scales[d], (j, s, d)
            eps = 1e-12 * max(1.0, t)
            near = traj.evaluate([max(t - eps, 0.0), t, min(t + eps, traj.end_time)])
            for d, arr in enumerate(near[:derivatives + 1]):
                assert np.ptp(arr[:, j]) <= 1e-9 * scales[d], (j, s, d)


@pytest.mark.parametrize("profile", PROFILES)
def test_continuous_at_every_join(robots: dict[str, armlab.Robot], profile: str) -> None:
    rng = np.random.default_rng(7)
    # the trapezoid's acceleration jumps where a blend meets a line (the document's point)
    derivatives = 2 if profile in ("quartic-blend", "quintic") else 1
    for name, robot in robots.items():
        for vias in (0, 2):
            w = random_move(robot, rng, vias)
            traj = point_to_point(robot, w[0], w[1:], period=[3.0] * (vias + 1),
                                  profile=profile, fit=True)
            _check_joins(traj, derivatives)
            assert traj.curve.coeffs.shape[1] == 3 * (vias + 1) or profile == "quintic", name


@pytest.mark.parametrize("profile", PROFILES)
def test_endpoints_exact(robots: dict[str, armlab.Robot], profile: str) -> None:
    rng = np.random.default_rng(8)
    for robot in robots.values():
        w = random_move(robot, rng)
        traj = point_to_point(robot, w[0], w[1], period=4.0, profile=profile, fit=True)
        for t, q in ((traj.start_time, w[0]), (traj.end_time, w[1])):
            q_t, qd_t, qdd_t = traj(t)
            np.testing.assert_array_equal(q_t, q)
            np.testing.assert_array_equal(qd_t, 0.0)
            if profile in ("quartic-blend", "quintic"):
                np.testing.assert_array_equal(qdd_t, 0.0)
        np.testing.assert_array_equal(traj.q[[0, -1]], w[[0, 1]])
        np.testing.assert_array_equal(traj.qd[[0, -1]], 0.0)
        if profile in ("trapezoid", "min-time"):    # constant acceleration in each blend
            first = traj.curve.coeffs[:, 0, 2] * 2
            np.testing.assert_array_equal(traj(0.0)[2], first)
            np.testing.assert_allclose(traj(traj.end_time)[2], -first, rtol=1e-9,
                                       atol=1e-12)


def test_trapezoid_acceleration_jumps_where_blend_meets_line(puma: armlab.Robot) -> None:
    traj = point_to_point(puma, np.zeros(6), np.full(6, 0.5), period=2.0, profile="trapezoid")
    t = joins(traj.curve, 0)[0]
    left, right = traj.evaluate([t - 1e-9, t + 1e-9])[2][:, 0]
    assert left > 0.1 and right == 0.0


@pytest.mark.parametrize("profile", ["quintic", "trapezoid"])
def test_via_points_pass_through_with_continuous_velocity(
        robots: dict[str, armlab.Robot], profile: str) -> None:
    rng = np.random.default_rng(9)
    for robot in robots.values():
        w = random_move(robot, rng, vias=3, margin=0.2)
        # a via point where every joint keeps its direction, so its speed is not zero
        w[2] = 0.5 * (w[1] + w[3])
        periods = [3.0, 2.0, 4.0, 2.5]
        traj = point_to_point(robot, w[0], w[1:], period=periods, profile=profile, fit=True)
        ends = np.cumsum(traj.periods)
        np.testing.assert_allclose(traj(ends)[0], w[1:], atol=1e-12)
        for t in ends[:-1]:
            left, right = traj.evaluate([t - 1e-9, t + 1e-9])[1]
            np.testing.assert_allclose(left, right, atol=1e-7)
        assert np.any(np.abs(traj(ends[1])[1]) > 1e-3)        # moves through w[2]
        _check_joins(traj, 1)


@pytest.mark.parametrize("profile", ["quartic-blend", "min-time"])
def test_document_and_min_time_stop_at_via_points(puma: armlab.Robot, profile: str) -> None:
    w = np.array([[0, 0, 0, 0, 0, 0], [0.5, 0.2, 0.1, 0, 0, 0], [1.0, 0.4, 0.2, 0, 0, 0]])
    traj = point_to_point(puma, w[0], w[1:], period=[1.0, 1.0], profile=profile)
    q_via, qd_via, _ = traj(traj.periods[0])
    np.testing.assert_allclose(q_via, w[1], atol=1e-14)
    np.testing.assert_allclose(qd_via, 0.0, atol=1e-14)


# --------------------------------------------------------------------------------------
# Sampling and the fast evaluation against the plain one
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize(("T", "dt", "count"), [(1.005, 0.01, 102), (1.0, 0.01, 101),
                                                 (2.0, 0.01, 201), (0.3, 0.1, 4),
                                                 (0.05, 0.1, 2)])
def test_sample_times_each_once(puma: armlab.Robot, T: float, dt: float, count: int) -> None:
    traj = point_to_point(puma, np.zeros(6), np.full(6, 0.01), period=T, dt=dt)
    t = traj.t
    assert t.shape == (count,) and traj.q.shape == (count, 6)
    np.testing.assert_array_equal(t[:-1], np.arange(count - 1) * dt)
    assert t[-1] == T and np.all(np.diff(t) > 0)
    np.testing.assert_array_equal(sample_times(0.0, T, dt), t)
    assert traj.samples(0.05).t[-1] == T


def test_sampling_is_bounded_before_anything_is_allocated(puma: armlab.Robot) -> None:
    """1e6 s every 1e-6 s tried to allocate 7 TiB (MemoryError); a period of 1e300 s made
    numpy's "Maximum allowed size exceeded": both are one InputError saying the limit."""
    from armlab.trajectory.trajectory import MAX_SAMPLES
    message = (r"1e\+06 s sampled every 1e-06 s would be 1e\+12 samples, more than the "
               r"1,000,000 a motion may hold \(each keeps t, q, q̇ and q̈ per joint\): "
               r"choose a larger dt or a shorter motion")
    with pytest.raises(InputError, match=message):
        point_to_point(puma, np.zeros(6), np.full(6, 0.1), period=1e6, dt=1e-6)
    with pytest.raises(InputError, match="samples, more than the 1,000,000"):
        point_to_point(puma, np.zeros(6), np.full(6, 0.1), period=1e300)
    with pytest.raises(InputError, match="a motion's times must be finite"):
        sample_times(0.0, math.inf, 0.01)
    assert sample_times(0.0, (MAX_SAMPLES - 1) * 1e-3, 1e-3).size == MAX_SAMPLES
    with pytest.raises(InputError, match="more than the 1,000,000"):
        sample_times(0.0, MAX_SAMPLES * 1e-3, 1e-3)


@pytest.mark.parametrize("profile", PROFILES)
def test_fast_evaluation_equals_plain_polynomials(puma: armlab.Robot, profile: str) -> None:
    rng = np.random.default_rng(10)
    w = random_move(puma, rng, vias=1)
    traj = point_to_point(puma, w[0], w[1:], period=[2.0, 1.5], profile=profile, fit=True)
    t = np.append(rng.uniform(0, traj.end_time, 50), traj.curve.knots[0, :-1])
    fast = traj(t)
    for k, tk in enumerate(t):
        for j in range(puma.n):
            row = traj.curve.knots[j if traj.curve.knots.shape[0] > 1 else 0]
            s = int(np.searchsorted(row[1:-1], tk, side="right"))
            for d, arr in enumerate(fast):
                ref = piece(traj.curve, j, s, tk - row[s], d)
                assert abs(arr[k, j] - ref) <= 1e-12 * (1 + abs(ref))


def test_evaluate_shapes_and_span(puma: armlab.Robot) -> None:
    traj = point_to_point(puma, np.zeros(6), np.full(6, 0.3), period=1.0)
    assert traj(0.5)[0].shape == (6,)
    assert traj.evaluate(np.zeros((2, 3)))[2].shape == (2, 3, 6)
    assert traj(1.0 + 1e-12)[0].shape == (6,)        # rounding at the end is clamped
    with pytest.raises(InputError, match=r"t = 1\.5 s is outside .*\[0, 1\] s"):
        traj(1.5)


def test_table_layout(robots: dict[str, armlab.Robot]) -> None:
    robot = robots["scara"]
    traj = point_to_point(robot, [0, 0, 0.02, 0], [0.5, -0.5, 0.05, 1.0], period=2.0)
    table = traj.table()
    assert table.shape == (1 + 2 * robot.n, traj.t.size)
    np.testing.assert_array_equal(table[0], traj.t)
    np.testing.assert_array_equal(table[1:5], traj.q.T)
    np.testing.assert_array_equal(table[5:], traj.qd.T)
    user = traj.table(degrees=True)
    np.testing.assert_allclose(user[1], traj.q[:, 0] / DEG)
    np.testing.assert_allclose(user[3], traj.q[:, 2] * 1e3)      # l5 in mm


def test_value_object_is_frozen(puma: armlab.Robot) -> None:
    traj = point_to_point(puma, np.zeros(6), np.full(6, 0.3), period=1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        traj.dt = 0.02  # type: ignore[misc]
    for arr in (traj.curve.coeffs, traj.curve.knots, traj.q, traj.t, traj.waypoints):
        assert arr is not None and not arr.flags.writeable


# --------------------------------------------------------------------------------------
# Limits: never exceeded; period too short; fit; min-time
# --------------------------------------------------------------------------------------

def _assert_within(traj: Trajectory, limits: Any) -> None:
    for s in (traj.samples(), traj.samples(traj.duration / 997)):
        assert np.all(s.q >= limits.lower - 1e-12) and np.all(s.q <= limits.upper + 1e-12)
        assert np.all(np.abs(s.qd) <= limits.velocity * (1 + REL))
        assert np.all(np.abs(s.qdd) <= limits.acceleration * (1 + REL))
    vmax, amax = traj.peaks()
    assert np.all(vmax <= limits.velocity * (1 + REL))
    assert np.all(amax <= limits.acceleration * (1 + REL))


@pytest.mark.slow
@pytest.mark.parametrize("profile", PROFILES)
def test_limits_never_exceeded_on_random_moves(robots: dict[str, armlab.Robot],
                                               profile: str) -> None:
    rng = np.random.default_rng(11)
    for robot in robots.values():
        limits = motion_limits(robot.model)
        for _ in range(40):
            w = random_move(robot, rng)
            period = float(rng.uniform(0.05, 3.0))
            try:
                traj = point_to_point(robot, w[0], w[1], period=period, profile=profile)
            except PeriodTooShortError as exc:
                assert profile in ("quartic-blend", "quintic", "trapezoid")
                assert exc.shortest_period[0] > period
                traj = point_to_point(robot, w[0], w[1], period=period, profile=profile,
                                      fit=True)
                assert traj.periods[0] == pytest.approx(exc.shortest_period[0], rel=1e-12)
                assert traj.fitted
            _assert_within(traj, limits)


@pytest.mark.parametrize("profile", ["quartic-blend", "quintic", "trapezoid"])
def test_shortest_period_touches_a_limit(robots: dict[str, armlab.Robot],
                                         profile: str) -> None:
    rng = np.random.default_rng(12)
    for robot in robots.values():
        limits = motion_limits(robot.model)
        for _ in range(10):
            w = random_move(robot, rng)
            traj = point_to_point(robot, w[0], w[1], profile=profile, fit=True)
            vmax, amax = traj.peaks()
            use = np.maximum(vmax / limits.velocity, np.sqrt(amax / limits.acceleration))
            assert use.max() == pytest.approx(1.0, rel=1e-9)
            with pytest.raises(PeriodTooShortError):
                point_to_point(robot, w[0], w[1], period=traj.periods[0] * 0.99,
                               profile=profile)


def _alone(d: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Each joint's own shortest trapezoid (hand formula of the module docstring)."""
    d = np.abs(d)
    return np.where(d > v**2 / a, d / v + v / a, 2 * np.sqrt(d / a))


@pytest.mark.slow
def test_min_time_is_the_slowest_joint_alone(robots: dict[str, armlab.Robot]) -> None:
    rng = np.random.default_rng(13)
    for robot in robots.values():
        limits = motion_limits(robot.model)
        for _ in range(40):
            w = random_move(robot, rng)
            traj = point_to_point(robot, w[0], w[1], period=123.0, profile="min-time")
            alone = _alone(w[1] - w[0], limits.velocity, limits.acceleration)
            assert traj.duration == pytest.approx(alone.max(), rel=1e-12)
            trapezoid = point_to_point(robot, w[0], w[1], profile="trapezoid")
            assert traj.duration <= trapezoid.duration * (1 + 1e-12)
            vmax, amax = traj.peaks()
            use = np.maximum(vmax / limits.velocity, amax / limits.acceleration)
            assert use.max() == pytest.approx(1.0, rel=1e-9)        # touches a limit
            _assert_within(traj, limits)
            assert traj.requested_periods is None and not traj.fitted


def test_period_too_short_names_joint_speed_limit_and_shortest(puma: armlab.Robot) -> None:
    dq, T = 90 * DEG, 0.3
    q1 = np.array([0, dq, 0, 0, 0, 0])
    with pytest.raises(PeriodTooShortError) as info:
        point_to_point(puma, np.zeros(6), q1, period=T)
    exc = info.value
    needed = 5 * dq / (3 * T)                          # 500°/s
    limit = (60 * DEG / 0.188) * 12 / 15               # RX-64: 0.188 s/60° at 15 V → 12 V
    shortest = T * needed / limit
    assert (exc.joint, exc.index, exc.quantity) == ("theta2", 1, "speed")
    assert exc.needed == pytest.approx(needed) and exc.limit == pytest.approx(limit)
    assert exc.shortest_period[0] == pytest.approx(shortest, rel=1e-12)
    text = str(exc)
    assert text.startswith("puma: period 0.300 s too short for joint theta2")
    assert "a speed of 500.0°/s" in text
    assert "its limit is 255.3°/s (RX-64 no-load speed at 12 V, extrapolated)" in text
    assert f"the shortest period that works: {shortest:.3f} s" in text
    assert "0.588 s" in text
    assert isinstance(exc, SpeedLimitError) and isinstance(exc, TrajectoryError)
    assert isinstance(exc, ArmlabError)
    fitted = point_to_point(puma, np.zeros(6), q1, period=T, fit=True)
    assert fitted.periods[0] == pytest.approx(shortest, rel=1e-12)
    assert fitted.requested_periods == (T,) and fitted.fitted


def test_period_too_short_by_acceleration(puma: armlab.Robot) -> None:
    dq, T = 10 * DEG, 0.1
    with pytest.raises(PeriodTooShortError) as info:
        point_to_point(puma, np.zeros(6), [dq, 0, 0, 0, 0, 0], period=T)
    exc = info.value
    a_limit = 59 * 2 * math.pi / 60 / DEFAULT_ACCELERATION_TIME     # AX-12A 59 rpm in 0.1 s
    assert exc.quantity == "acceleration" and exc.joint == "theta1"
    assert exc.needed == pytest.approx(6.25 * dq / T**2)
    assert exc.shortest_period[0] == pytest.approx(T * math.sqrt(6.25 * dq / T**2 / a_limit))
    assert "it needs an acceleration of 6250.0°/s², its limit is 3540.0°/s²" in str(exc)
    assert "the speed limit reached in 0.1 s" in str(exc)


def test_prismatic_axis_default_speed_and_overrides(robots: dict[str, armlab.Robot]) -> None:
    scara = robots["scara"]
    limits = motion_limits(scara.model)
    assert limits.velocity[2] == DEFAULT_PRISMATIC_SPEED == 0.05
    assert limits.acceleration[2] == pytest.approx(0.5)
    assert "board-driven prismatic" in limits.velocity_source[2]
    q0, q1 = np.array([0, 0, 0.02, 0]), np.array([0, 0, 0.2, 0])
    with pytest.raises(PeriodTooShortError, match=r"joint l5 .*a speed of 300\.0 mm/s, its "
                       r"limit is 50\.0 mm/s \(default for a board-driven prismatic axis\)"):
        point_to_point(scara, q0, q1, period=1.0)
    fast = point_to_point(scara, q0, q1, period=1.0, velocity=[6, 6, 0.3, 6],
                          acceleration=10.0)
    assert fast.limits is not None and fast.limits.velocity_source[2] == "given"
    assert fast.peaks()[0][2] == pytest.approx(0.3)
    with pytest.raises(InputError, match="velocity limits must be one number or 4"):
        point_to_point(scara, q0, q1, period=1.0, velocity=[1, 2])
    with pytest.raises(InputError, match="unknown limit 'speed'"):
        point_to_point(scara, q0, q1, period=1.0, speed=1.0)


def test_joint_range_error(puma: armlab.Robot) -> None:
    source = re.escape(puma.joints[1].limit_source)
    with pytest.raises(JointRangeError, match=r"puma: theta2 = 100\.000° at the goal is "
                       r"10\.000° outside its limits \[-90\.000, 90\.000\]° \(" + source):
        point_to_point(puma, np.zeros(6), [0, 100 * DEG, 0, 0, 0, 0], period=2.0)
    w = np.array([[0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 3, 0], [0, 0, 0, 0, 0, 0]])
    with pytest.raises(JointRangeError, match=r"theta5 = 171\.887° at via point 1 is"):
        point_to_point(puma, w[0], w[1:], period=[1.0, 1.0])
    # a quintic through via points can overshoot between them
    w = np.array([[0, 1.0, 0, 0, 0, 0], [0, 1.5, 0, 0, 0, 0], [0, 1.55, 0, 0, 0, 0]])
    with pytest.raises(JointRangeError, match=r"theta2 = 9\d\.\d{3}° at sample \d+ \(t = "
                       r"\d\.\d{3} s\) is \d\.\d{3}° outside its limits "
                       r"\[-90\.000, 90\.000\]°") as info:
        point_to_point(puma, w[0], w[1:], period=[1.0, 20.0], profile="quintic")
    v = info.value.violation
    assert v.time is not None and v.value > math.pi / 2 and v.joint == "theta2"
    assert v.index == 1 and v.sample is not None and v.waypoint is None


def test_bad_arguments(puma: armlab.Robot) -> None:
    q0, q1 = np.zeros(6), np.full(6, 0.2)
    cases: list[tuple[dict[str, Any], str]] = [
        ({"profile": "cubic", "period": 1.0}, "unknown profile 'cubic'"),
        ({"profile": "quartic-blend"}, "the quartic-blend profile needs a period"),
        ({"profile": "quintic"}, "the quintic profile needs a period"),
        ({"period": -1.0}, "period 1 must be a positive number"),
        ({"period": [1.0, 2.0]}, r"1 segment\(s\) need 1 period"),
        ({"period": 1.0, "dt": 0.0}, "dt must be a positive number"),
    ]
    for kwargs, message in cases:
        with pytest.raises(InputError, match=message):
            point_to_point(puma, q0, q1, **kwargs)
    with pytest.raises(InputError, match=r"q_goal must have shape \(6,\)"):
        point_to_point(puma, q0, [1, 2, 3], period=1.0)
    with pytest.raises(InputError, match="does not move"):
        point_to_point(puma, q0, q0, profile="min-time")
    still = point_to_point(puma, q0, q0, period=1.0)
    np.testing.assert_array_equal(still.q, 0.0)


# --------------------------------------------------------------------------------------
# Samples in, samples out: from_samples, CSV, JSON
# --------------------------------------------------------------------------------------

@pytest.mark.slow
def test_from_samples_keeps_the_samples_and_interpolates(puma: armlab.Robot) -> None:
    ref = point_to_point(puma, np.zeros(6), np.array([1, 0.5, -0.5, 1, 1, 1.0]), period=2.0)
    s = ref.samples()
    traj = Trajectory.from_samples(puma, s.t, s.q, s.qd, s.qdd, profile="line")
    assert traj.samples() is traj.given and traj.profile == "line"
    np.testing.assert_array_equal(traj.q, s.q)
    np.testing.assert_allclose(traj(s.t)[0], s.q, atol=1e-13)
    mid = 0.5 * (s.t[1:] + s.t[:-1])
    # quintic Hermite reproduces the document's pieces (degree ≤ 4) between samples
    for got, want in zip(traj(mid), ref(mid), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-6)
    assert traj.samples(0.05).t.size == 41
    _check_joins(traj, 2)
    traj.check()
    fast = Trajectory.from_samples(puma.model, s.t / 10, s.q, s.qd * 10, s.qdd * 100)
    with pytest.raises(SpeedLimitError, match=r"joint theta1 needs an acceleration of "
                       r"8952\.5°/s² at t = 0\.040 s; its limit is 3540\.0°/s²"):
        fast.check()
    with pytest.raises(SpeedLimitError, match=r"joint theta1 needs a speed of 477\.5°/s at "
                       r"t = 0\.\d+ s; its limit is 354\.0°/s .*by a factor 1\.3488") as info:
        fast.check(acceleration=1e3)
    assert info.value.stretch == pytest.approx(10 * (5 / 6) / (59 * 2 * math.pi / 60))
    with pytest.raises(InputError, match="must increase"):
        Trajectory.from_samples(puma, s.t[::-1], s.q, s.qd, s.qdd)


@pytest.mark.parametrize("degrees", [False, True])
def test_csv_round_trip(robots: dict[str, armlab.Robot], tmp_path: Path,
                        degrees: bool) -> None:
    robot = robots["scara"]
    traj = point_to_point(robot, [0, 0, 0.02, 0], [0.5, -0.5, 0.05, 1.0], period=1.005)
    path = tmp_path / "move.csv"
    write_motion_csv(path, traj, degrees=degrees)
    back = read_motion_csv(path, robot.model)
    np.testing.assert_array_equal(back.t, traj.t)
    for a, b in ((back.q, traj.q), (back.qd, traj.qd), (back.qdd, traj.qdd)):
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-15)


def test_json_export(puma: armlab.Robot, tmp_path: Path) -> None:
    traj = point_to_point(puma, np.zeros(6), np.full(6, 0.5), period=2.0, profile="quintic")
    data = json.loads(json.dumps(traj.to_dict()))
    assert data["profile"] == "quintic" and data["samples"] == 201 == len(data["t"])
    assert np.array(data["q"]).shape == (201, 6)
    assert data["units"]["qd"][0] == "rad/s"
    user = traj.to_dict(degrees=True)
    assert user["q"][-1][0] == pytest.approx(0.5 / DEG)
    assert user["units"]["qdd"][0] == "deg/s^2"
    assert user["limits"]["speed"][0] == pytest.approx(354.0, abs=0.1)


# --------------------------------------------------------------------------------------
# The command line (registered here until armlab.app.cli lists cmd_traj)
# --------------------------------------------------------------------------------------

@pytest.fixture
def run_cli(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> Any:
    original = cli._command_modules

    def modules() -> list[Any]:
        found = original()
        return found if cmd_traj in found else [*found, cmd_traj]

    monkeypatch.setattr(cli, "_command_modules", modules)

    def run(*argv: str) -> tuple[int, str, str]:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            code = cli.main(list(argv))
        out, err = capsys.readouterr()
        return code, out, err
    return run


PUMA_MOVE = ["traj", "puma", "--from", "0", "0", "0", "0", "0", "0",
             "--to", "90", "45", "-30", "0", "20", "10"]


def test_cli_text_and_csv(run_cli: Any, tmp_path: Path) -> None:
    csv_path = tmp_path / "move.csv"
    code, out, err = run_cli(*PUMA_MOVE, "--period", "2", "--csv", str(csv_path))
    assert code == 0, err
    assert out.startswith("puma: quartic-blend profile, 2.000 s, 201 samples every 0.01 s")
    assert "theta1" in out and "75.000" in out            # 5·90°/(3·2 s) = 75°/s
    back = read_motion_csv(csv_path, armlab.load_robot("puma").model)
    assert back.t.size == 201 and back.q[-1, 0] == pytest.approx(90 * DEG)


def test_cli_json_profiles_and_via_points(run_cli: Any) -> None:
    for profile in PROFILES:
        code, out, err = run_cli(*PUMA_MOVE, "--period", "2", "--profile", profile,
                                 "--dt", "0.02", "--json")
        assert code == 0, err
        data = json.loads(out)
        assert data["profile"] == profile and data["q"][-1][1] == pytest.approx(45.0)
        assert data["t"][1] == 0.02
    code, out, err = run_cli(*PUMA_MOVE, "--to", "0", "0", "0", "0", "0", "0",
                             "--period", "2", "2", "--profile", "quintic", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["periods_s"] == [2.0, 2.0] and data["q"][-1] == [0.0] * 6


def test_cli_period_too_short_and_fit(run_cli: Any) -> None:
    code, out, err = run_cli(*PUMA_MOVE, "--period", "0.3")
    assert code == 2 and out == ""
    assert "armlab: error: puma: period 0.300 s too short for joint theta1" in err
    assert "500.0°/s" in err and "354.0°/s" in err and "0.424 s" in err
    code, out, err = run_cli(*PUMA_MOVE, "--period", "0.3", "--fit")
    assert code == 0, err
    assert "0.424 s (asked 0.300 s, stretched to fit)" in out
    code, out, err = run_cli("traj", "scara", "--from", "0", "0", "20", "0", "--to", "0", "0",
                             "200", "0", "--period", "1", "--velocity", "100", "100", "300",
                             "100", "--acceleration", "1000", "1000", "3000", "1000")
    assert code == 0, err                                 # 5·180 mm/(3·1 s) = 300 mm/s
    assert "l5" in out and "300.000" in out and "100%" in out


@pytest.mark.slow
def test_cli_plot(run_cli: Any, tmp_path: Path) -> None:
    path = tmp_path / "p.png"
    code, _, err = run_cli(*PUMA_MOVE, "--period", "2", "--plot", str(path))
    assert code == 0, err
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_cli_bad_input(run_cli: Any) -> None:
    code, _, err = run_cli("traj", "puma", "--from", "0", "0", "--to", "1", "1")
    assert code == 2 and "puma has 6 joints" in err
    code, _, err = run_cli(*PUMA_MOVE)
    assert code == 2 and "the quartic-blend profile needs a period" in err


def test_the_document_profile_is_named_by_its_shape(puma: armlab.Robot) -> None:
    """"quartic-blend" names the founding document's profile; "document" stays an alias."""
    q0, q1 = np.zeros(6), np.array([0.5, -0.3, 0.4, 0.0, 0.7, -0.2])
    by_shape = point_to_point(puma, q0, q1, period=2.0, profile="quartic-blend")
    by_old_name = point_to_point(puma, q0, q1, period=2.0, profile="document")
    assert by_shape.profile == by_old_name.profile == "quartic-blend"
    assert point_to_point(puma, q0, q1, period=2.0).profile == "quartic-blend"   # default
    np.testing.assert_array_equal(by_shape.q, by_old_name.q)
    # the blend is a quartic: its fifth derivative vanishes, so a 5th-order difference does
    dT = 2.0 / 5
    t = np.linspace(0.0, 2 * dT, 11)
    fifth = np.diff(by_shape.evaluate(t)[0], n=5, axis=0)
    np.testing.assert_allclose(fifth, 0.0, atol=1e-12)
