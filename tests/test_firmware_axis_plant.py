"""The simulated prismatic axis (firmware/sim/axis_plant.c) that the host build and the
simavr harness put behind the board, loaded with ctypes.

Expected values are the plant's stated physics worked by hand: a first-order motor
(50 mm/s at full drive, time constant 30 ms) whose speed from rest at drive d is
v(t) = v_d (1 - e^(-t/τ)), so the length gained is v_d (t - τ (1 - e^(-t/τ))); the
mechanical stops at 10 and 210 mm; an SRF05 echo of 2 L / 343 m/s with Gaussian noise
of 0.3 mm on L.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from firmware_testutils import build

TOP_SPEED, TAU, NOISE, SOUND = 0.050, 0.030, 0.3e-3, 343.0


class Config(ctypes.Structure):
    _fields_ = [("start", ctypes.c_double), ("lower", ctypes.c_double),
                ("upper", ctypes.c_double), ("top_speed", ctypes.c_double),
                ("time_constant", ctypes.c_double), ("noise", ctypes.c_double),
                ("seed", ctypes.c_uint64)]


class Plant(ctypes.Structure):
    _fields_ = [("config", Config), ("length", ctypes.c_double),
                ("speed", ctypes.c_double), ("drive", ctypes.c_int16),
                ("rng", ctypes.c_uint64), ("spare", ctypes.c_double),
                ("has_spare", ctypes.c_int)]


@pytest.fixture(scope="module")
def lib() -> ctypes.CDLL:
    so = ctypes.CDLL(str(build("host") / "build" / "host" / "libaxis_plant.so"))
    for name in ("axis_plant_length", "axis_plant_speed", "axis_plant_echo"):
        getattr(so, name).restype = ctypes.c_double
    so.axis_plant_advance.argtypes = [ctypes.POINTER(Plant), ctypes.c_double]
    so.axis_plant_drive.argtypes = [ctypes.POINTER(Plant), ctypes.c_int16]
    return so


def plant(lib: ctypes.CDLL, **changes: float) -> Plant:
    config = Config()
    lib.axis_plant_defaults(ctypes.byref(config))
    for name, value in changes.items():
        setattr(config, name, value)
    p = Plant()
    lib.axis_plant_init(ctypes.byref(p), ctypes.byref(config))
    return p


def length(lib: ctypes.CDLL, p: Plant) -> float:
    return float(lib.axis_plant_length(ctypes.byref(p)))


def test_the_defaults_are_the_axis_and_its_motor(lib: ctypes.CDLL) -> None:
    c = plant(lib).config
    assert (c.start, c.lower, c.upper) == (0.100, 0.010, 0.210)
    assert (c.top_speed, c.time_constant, c.noise) == (TOP_SPEED, TAU, NOISE)


@pytest.mark.parametrize("drive", [255, -255, 127, -40])
def test_a_step_of_drive_follows_the_first_order_motor_at_any_step(lib: ctypes.CDLL,
                                                                   drive: int) -> None:
    t = 0.1
    v = TOP_SPEED * drive / 255
    expected = 0.100 + v * (t - TAU * (1 - math.exp(-t / TAU)))
    fine, coarse = plant(lib), plant(lib)
    for p in (fine, coarse):
        lib.axis_plant_drive(ctypes.byref(p), drive)
    for _ in range(1000):
        lib.axis_plant_advance(ctypes.byref(fine), t / 1000)
    lib.axis_plant_advance(ctypes.byref(coarse), t)
    assert length(lib, fine) == pytest.approx(expected, abs=1e-12)
    assert length(lib, coarse) == pytest.approx(expected, abs=1e-12)
    speed = lib.axis_plant_speed(ctypes.byref(fine))
    assert speed == pytest.approx(v * (1 - math.exp(-t / TAU)), abs=1e-12)


def test_the_stops_hold_the_axis_and_a_drive_beyond_full_is_full(lib: ctypes.CDLL) -> None:
    p = plant(lib)
    lib.axis_plant_drive(ctypes.byref(p), 1000)
    assert p.drive == 255
    lib.axis_plant_advance(ctypes.byref(p), 10.0)
    assert length(lib, p) == 0.210 and lib.axis_plant_speed(ctypes.byref(p)) == 0.0
    lib.axis_plant_drive(ctypes.byref(p), -255)
    lib.axis_plant_advance(ctypes.byref(p), 0.001)       # leaves the stop at once
    assert length(lib, p) < 0.210
    for _ in range(100):
        lib.axis_plant_advance(ctypes.byref(p), 0.1)
    assert length(lib, p) == 0.010 and lib.axis_plant_speed(ctypes.byref(p)) == 0.0
    assert length(lib, plant(lib, start=0.5)) == 0.210   # a start past a stop: at it


def test_the_echo_is_the_sounds_round_trip(lib: ctypes.CDLL) -> None:
    p = plant(lib, noise=0.0, start=0.020)
    assert lib.axis_plant_echo(ctypes.byref(p)) == pytest.approx(2 * 0.020 / SOUND,
                                                                  rel=1e-15)


def echoes(lib: ctypes.CDLL, seed: int, n: int) -> np.ndarray:
    p = plant(lib, seed=seed)
    return np.array([lib.axis_plant_echo(ctypes.byref(p)) for _ in range(n)])


def test_the_sensor_noise_is_seeded_gaussian_of_0_3_mm(lib: ctypes.CDLL) -> None:
    n = 40_000
    measured = echoes(lib, 7, n) * SOUND / 2              # back to lengths
    error = measured - 0.100
    assert abs(error.mean()) < 4 * NOISE / math.sqrt(n)
    assert error.std() == pytest.approx(NOISE, rel=0.02)
    within = np.mean(np.abs(error) <= NOISE)              # a normal's 68.27 % in ±1σ
    assert within == pytest.approx(0.6827, abs=0.01)
    assert np.array_equal(echoes(lib, 7, 100), echoes(lib, 7, 100))
    assert not np.array_equal(echoes(lib, 7, 100), echoes(lib, 8, 100))
