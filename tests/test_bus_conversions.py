"""Raw control-table units ↔ SI, against values worked out by hand from the manual's
scales (ROBOTIS's Protocol 1.0 manual: 0..1023 over 300°, centre 512; 0.111 rpm per speed unit;
bit 10 = clockwise)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armlab.bus import conversions as cv
from armlab.bus.control_table import control_table
from armlab.model import get_servo, load_model

AX = get_servo("AX-12A")
RPM = 2 * math.pi / 60


def test_position_scale() -> None:
    assert cv.position_to_angle(AX, 512) == 0.0
    assert cv.position_to_angle(AX, 1023) == pytest.approx(math.radians(511 * 300 / 1023))
    assert cv.position_to_angle(AX, 0) == pytest.approx(math.radians(-512 * 300 / 1023))
    assert cv.angle_to_position(AX, math.radians(150)) == pytest.approx(512 + 511.5)
    for raw in (0, 100, 512, 777, 1023):
        assert cv.angle_to_position(AX, cv.position_to_angle(AX, raw)) == pytest.approx(raw)


def test_joint_mapping_zero_and_direction() -> None:
    puma = load_model("puma")
    b = puma.joints[0].servo
    assert b is not None and not b.reversed
    assert cv.joint_to_raw(b, 0.0) == 512
    assert cv.joint_to_raw(b, math.radians(30)) == pytest.approx(512 + 30 * 1023 / 300)
    from dataclasses import replace
    rev = replace(b, reversed=True)
    assert cv.joint_to_raw(rev, math.radians(30)) == pytest.approx(512 - 30 * 1023 / 300)
    assert cv.raw_to_joint(rev, 400) == pytest.approx(math.radians((512 - 400) * 300 / 1023))


def test_speed_units() -> None:
    unit = control_table("AX-12A").speed_unit
    assert unit == pytest.approx(0.111 * RPM)
    assert cv.speed_from_raw(100, unit, 6.0) == pytest.approx(11.1 * RPM)
    assert cv.speed_from_raw(0, unit, 6.0) == 6.0           # 0 = as fast as it can
    assert cv.speed_to_raw(11.1 * RPM, unit) == 100
    assert cv.speed_to_raw(0.0, unit) == 1                   # never 0 = "maximum"
    assert cv.speed_to_raw(1e-6, unit) == 1
    assert cv.speed_to_raw(1e3, unit) == 1023


def test_direction_bit() -> None:
    assert cv.decode_directional(0x400 | 300) == -300
    assert cv.decode_directional(300) == 300
    assert cv.encode_directional(-300) == 0x400 | 300
    assert cv.encode_directional(5000) == 1023
    load = control_table("RX-64").load_unit
    assert cv.signed_from_raw(0x400 | 1023, load) == pytest.approx(-1.0)


def test_joint_map_of_the_scara() -> None:
    scara = load_model("scara")
    jm = cv.JointMap.of(scara)
    assert jm.servo_ids == (1, 2, 3) and jm.servo_joints == (0, 1, 3)
    assert jm.board_joint == 2
    raw = jm.raw_positions(np.radians([30, -30, 0, 90]) + np.array([0, 0, 0.1, 0]))
    assert raw == {1: round(512 + 102.3), 2: round(512 - 102.3), 3: round(512 + 306.9)}
    q = jm.joints_from_raw({1: 512, 2: 512, 3: 512}, 0.05)
    assert np.array_equal(q, [0.0, 0.0, 0.05, 0.0])
