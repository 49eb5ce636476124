"""Goal encoding: raw goals on and next to the limits stay inside them (ROBOTIS's
Protocol 1.0 manual: 0..1023 over 300°, centre 512, so +150° is raw 1023.5 and must go out
as 1023)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from armlab.bus.conversions import BOARD_LENGTH_UNIT, JointMap, raw_to_joint
from armlab.bus.goals import Goals
from armlab.model import Envelope, RobotModel, load_model


def free(model_name: str) -> RobotModel:
    """The arm without its safety envelope: these goals sit on every joint's limit at
    once, some through the table (tests/test_envelope.py checks the envelope); here the
    rule is the encoding."""
    return dataclasses.replace(load_model(model_name), envelope=Envelope())


def decode(model_name: str, q: np.ndarray) -> dict[int, int]:
    goals = Goals(free(model_name))
    return {sid: item[0] | item[1] << 8 for sid, item in
            goals.payloads(goals.check(q)[0], np.zeros(len(q))).items()}


def test_plus_150_degrees_goes_out_as_1023() -> None:
    q = np.zeros(6)
    q[0] = math.radians(150)
    assert decode("puma", q)[1] == 1023          # not round(1023.5) = 1024
    q[0] = math.radians(-150)
    assert decode("puma", q)[1] == 1             # raw 0.5 rounds inside, to 1


@pytest.mark.parametrize("name", ["puma", "anthropomorphic", "scara"])
def test_every_limit_maps_inside(name: str) -> None:
    model = load_model(name)
    jm = JointMap.of(model)
    for q in (model.lower, model.upper):
        raw = decode(name, q)
        for sid, b, j in zip(jm.servo_ids, jm.bindings, jm.servo_joints, strict=True):
            value = raw_to_joint(b, raw[sid])
            assert model.lower[j] <= value <= model.upper[j]
            assert abs(value - q[j]) <= b.model.resolution     # and as near as it can be
        if jm.board_joint is not None:
            assert raw[100] * BOARD_LENGTH_UNIT == pytest.approx(q[jm.board_joint])


def test_speeds_are_never_zero() -> None:
    goals = Goals(load_model("scara"))
    data = goals.payloads(load_model("scara").home, np.zeros(4))
    assert all(item[2] | item[3] << 8 == 1 for item in data.values())
