"""Model files as a careless user or an attacker writes them: every one is refused with a
ModelError naming the file, the field and the value (cut short), or loads into a model the
hardware can follow. Expected raw positions are worked by hand from the servos' data:
an AX-12A spans 300° over 0..1023, centre 512, so one unit is 300/1023°."""

from __future__ import annotations

import math
import os
import threading
import warnings
from pathlib import Path

import pytest

import armlab
from armlab import ModelError, ModelWarning
from armlab.bus.control_table import board_table
from armlab.bus.sim import SimBus, VirtualClock
from armlab.model import load_model
from armlab.model.hardware import BOARD_AXIS_RANGE, SUPPLY_VOLTAGE_RANGE
from armlab.model.servos import load_catalog
from armlab_testutils import shipped_model_text
from bus_testutils import scaled

DATA = Path(armlab.model.model_path("puma")).parent
SCARA_LIMITS = "limits = [20, 200]"
SCARA_THETA1 = 'servo = { model = "AX-12A", id = 1 }'


def edited(tmp_path: Path, arm: str, old: str, new: str, name: str = "edited.toml") -> Path:
    text = shipped_model_text(arm)
    assert text.count(old) == 1, f"{old!r} must occur once in {arm}.toml"
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def refused(path: Path, field: str, *shown: str) -> ModelError:
    """The file is refused naming itself and ``field``; the one-line message shows each of
    ``shown`` and stays short whatever the file held."""
    with pytest.raises(ModelError) as info:
        armlab.load_robot(path)
    err = info.value
    text = str(err)
    assert err.path == path and path.name in text
    assert err.field == field and field in text
    for s in shown:
        assert s in text
    assert "\n" not in text and len(text) < 600, text[:800]
    return err


# ------------------------------------------------------------------ reading the file

def test_an_integer_beyond_the_largest_float_is_refused(tmp_path: Path) -> None:
    path = edited(tmp_path, "puma", "mass = 570.16", "mass = 1" + "0" * 400)
    refused(path, "joints[0].link.mass", "finite")


@pytest.mark.parametrize("digits", ["9" * 5000, "0x" + "f" * 5000])
def test_an_integer_too_long_to_print_is_refused_short(tmp_path: Path, digits: str) -> None:
    path = edited(tmp_path, "puma", "mass = 570.16", f"mass = {digits}")
    with pytest.raises(ModelError) as info:
        armlab.load_robot(path)
    assert path.name in str(info.value) and len(str(info.value)) < 600


@pytest.mark.parametrize("encoding", ["latin-1", "utf-16", "utf-32"])
def test_a_file_not_in_utf8_is_refused(tmp_path: Path, encoding: str) -> None:
    text = shipped_model_text("scara").replace('title = "SCARA', 'title = "Scara à')
    path = tmp_path / f"scara-{encoding}.toml"
    path.write_bytes(text.encode(encoding, errors="replace"))
    refused(path, "<file>", "not UTF-8 text", "byte 0x")


def test_binary_junk_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "junk.toml"
    path.write_bytes(bytes(range(256)) * 8)
    refused(path, "<file>", "not UTF-8 text")


def test_a_utf8_byte_order_mark_is_allowed(tmp_path: Path) -> None:
    path = tmp_path / "bom.toml"
    path.write_bytes(shipped_model_text("scara").encode("utf-8-sig"))
    assert armlab.load_robot(path).name == "scara"


@pytest.mark.parametrize("nesting", [
    "x = " + "[" * 20000 + "]" * 20000,
    "x = " + "{ a = " * 5000 + "1" + " }" * 5000,
    "x" + ".x" * 3000 + " = 1",               # costs the parser time quadratic in length
    '"x"' + '."x"' * 3000 + " = 1",
    "[" + ".".join(["t"] * 3000) + "]",
])
def test_deep_nesting_is_refused_before_parsing(tmp_path: Path, nesting: str) -> None:
    path = tmp_path / "deep.toml"
    path.write_text(nesting + "\n" + shipped_model_text("scara"), encoding="utf-8")
    refused(path, "<file>", "nested", "at most 16")


def test_a_large_file_is_refused_after_reading_its_bound(tmp_path: Path) -> None:
    path = tmp_path / "large.toml"
    path.write_text(shipped_model_text("scara") + "# padding\n" * 30_000, encoding="utf-8")
    refused(path, "<file>", "larger than 262144 bytes")


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_a_device_is_refused_unread() -> None:
    with pytest.raises(ModelError, match="not a regular file") as info:
        armlab.load_robot("/dev/zero")
    assert info.value.field == "<file>"


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path: Path) -> None:
    fifo = tmp_path / "model.toml"
    os.mkfifo(fifo)
    outcome: list[BaseException | None] = []

    def load() -> None:
        try:
            armlab.load_robot(fifo)
            outcome.append(None)
        except BaseException as exc:
            outcome.append(exc)

    worker = threading.Thread(target=load, daemon=True)
    worker.start()
    worker.join(scaled(10.0))
    if worker.is_alive():                # unblock the reader, then fail
        with open(fifo, "wb"):
            pass
        worker.join(scaled(10.0))
        pytest.fail("loading a FIFO waited for a writer")
    assert isinstance(outcome[0], ModelError) and "not a regular file" in str(outcome[0])


# ------------------------------------------------------------ the hardware's reach

def test_limits_beyond_the_servo_are_refused(tmp_path: Path) -> None:
    # ±200° about the centre: 512 ± 200·1023/300 = 512 ± 682 → raw -170 and 1194
    path = edited(tmp_path, "puma", 'limits = [-150, 150]\nlimit_source = "AX-12A range"\n'
                  'servo = { model = "AX-12A", id = 1 }',
                  'limits = [-200, 200]\nlimit_source = "AX-12A range"\n'
                  'servo = { model = "AX-12A", id = 1 }')
    refused(path, "joints[0].limits", "[-200, 200]", "raw position -170.0", "AX-12A",
            "0..1023")


def test_a_servo_zero_that_maps_the_limits_below_raw_0_is_refused(tmp_path: Path) -> None:
    # zero 0: -150° → 0 - 150·1023/300 = -511.5
    path = edited(tmp_path, "scara", SCARA_THETA1,
                  'servo = { model = "AX-12A", id = 1, zero = 0 }')
    refused(path, "joints[0].limits", "raw position -511.5", "zero 0")


def test_a_reversed_servo_is_checked_in_its_own_direction(tmp_path: Path) -> None:
    # reversed, zero 1023: raw = 1023 - q·1023/300, so [0, 300]° → 1023..0 fits exactly,
    # and [-150, 150]° → 1534.5..511.5 does not
    fits = edited(tmp_path, "scara", SCARA_THETA1 + "\n", SCARA_THETA1.replace(
        " }", ", zero = 1023, reversed = true }") + "\n", name="fits.toml")
    text = fits.read_text(encoding="utf-8")
    first = text.index("limits = [-150, 150]")
    fits.write_text(text[:first] + "limits = [0, 300]" + text[first + 20:], encoding="utf-8")
    assert armlab.load_robot(fits).model.joints[0].upper == pytest.approx(5 * math.pi / 3)
    bad = edited(tmp_path, "scara", SCARA_THETA1,
                 SCARA_THETA1.replace(" }", ", zero = 1023, reversed = true }"))
    refused(bad, "joints[0].limits", "raw position 1534.5", "reversed")


def test_the_shipped_plus_minus_150_degrees_reach_half_a_unit_past_the_range() -> None:
    # 512 ± 511.5 = 0.5 and 1023.5: within the half unit a goal is rounded by
    binding = armlab.load_robot("puma").model.joints[0].servo
    assert binding is not None
    assert binding.raw_position(armlab.load_robot("puma").lower[0]) == pytest.approx(0.5)


@pytest.mark.parametrize("limits", ["[0, 200]", "[20, 300]", "[-50, 150]"])
def test_prismatic_limits_beyond_the_board_are_refused(tmp_path: Path, limits: str) -> None:
    path = edited(tmp_path, "scara", SCARA_LIMITS, f"limits = {limits}")
    refused(path, "joints[2].limits", "board", "20 mm to 200 mm")


def test_the_board_range_is_the_boards_limit_registers() -> None:
    table = board_table()
    lower, upper = table.register("prismatic_lower_limit"), table.register(
        "prismatic_upper_limit")
    assert (lower.lo, upper.hi) == (200, 2000)                  # 0.1 mm units
    assert pytest.approx((lower.lo * 1e-4, upper.hi * 1e-4)) == BOARD_AXIS_RANGE


@pytest.mark.parametrize(("old", "new", "field"), [
    ('name = "scara"', 'name = ""', "robot.name"),
    ('name = "scara"', 'name = "   "', "robot.name"),
    ('name = "scara"', 'name = "sc\\nara"', "robot.name"),
    ('name = "theta2"', 'name = ""', "joints[1].name"),
    ('name = "theta2"', 'name = "x' + "y" * 80 + '"', "joints[1].name"),
    ("l3 = 250.0", "l3 = -250.0", "parameters.l3"),
    ("l3 = 250.0", "l3 = 0", "parameters.l3"),
    ("l3 = 250.0", "l3 = 1e30", "parameters.l3"),
    ("l3 = 250.0", '"-l3" = 250.0', "parameters.-l3"),
    ("mass = 450.1", "mass = 1e12", "joints[0].link.mass"),
    ("mass = 450.1", "mass = nan", "joints[0].link.mass"),
    ("mass = 450.1", "mass = -inf", "joints[0].link.mass"),
    ("com = [101.85, 0, 0]", "com = [1e300, 0, 0]", "joints[0].link.com"),
    ("home = [0, 0, 20, 0]", 'home = [0, 0, 20, 0]\n"" = [0, 0, 20, 0]', "poses.''"),
    ('servo = "HS-82MG"', 'servo = "AX-12A"', "gripper.servo"),
    (SCARA_THETA1, 'servo = { model = "HS-82MG", id = 1 }', "joints[0].servo.model"),
    ("pulse_range = [600, 2400]", "pulse_range = [600, 1e9]", "gripper.pulse_range"),
    ("max_aperture = 80.0", "max_aperture = 1e20", "gripper.max_aperture"),
])
def test_nonsense_values_are_refused(tmp_path: Path, old: str, new: str, field: str) -> None:
    refused(edited(tmp_path, "scara", old, new), field)


def test_signed_and_zero_dh_lengths_are_legal(tmp_path: Path) -> None:
    path = edited(tmp_path, "scara", 'dh = { d = 0, theta = 0, a = "l4", alpha = 0 }',
                  'dh = { d = -35, theta = 0, a = -20, alpha = 0 }')
    row = load_model(path).joints[1].dh
    assert (row.d, row.a) == pytest.approx((-0.035, -0.020))


# ----------------------------------------------------------------- the supply voltage

@pytest.mark.parametrize("volts", ["1000", "25.6", "0.05", "-12", "inf", "1e400"])
def test_a_supply_the_voltage_register_cannot_report_is_refused(tmp_path: Path,
                                                                volts: str) -> None:
    path = edited(tmp_path, "puma", "supply_voltage = 12.0", f"supply_voltage = {volts}")
    refused(path, "robot.supply_voltage")


def test_the_highest_reportable_supply_loads_warns_and_the_simulator_reports_it(
        tmp_path: Path) -> None:
    # 25.5 V = 255 units of 0.1 V, the byte's top; on main 1000 V loaded and then the
    # simulator failed with "byte must be in range(0, 256)"
    assert SUPPLY_VOLTAGE_RANGE[1] == 25.5
    path = edited(tmp_path, "puma", "supply_voltage = 12.0", "supply_voltage = 25.5")
    with pytest.warns(ModelWarning) as record:
        model = load_model(path)
    texts = [str(w.message) for w in record]
    assert any("AX-12A" in t and "9..12 V" in t for t in texts)
    assert any("RX-64" in t and "12..18.5 V" in t for t in texts)
    bus = SimBus(model, clock=VirtualClock())
    assert {dev.mem[42] for dev in bus.devices.values()} == {255}


def test_a_supply_outside_a_servos_rating_warns_naming_it(tmp_path: Path) -> None:
    path = edited(tmp_path, "puma", "supply_voltage = 12.0", "supply_voltage = 14.0")
    with pytest.warns(ModelWarning, match=r"supply_voltage = 14 V is outside the AX-12A's "
                      r"rated 9\.\.12 V \(joint theta1\)"):
        load_model(path)


def test_the_shipped_arms_load_without_a_warning() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in armlab.SHIPPED_ROBOTS:
            armlab.load_robot(name)


# ---------------------------------------------------------------- the servo catalog

def _catalog_variant(tmp_path: Path, old: str, new: str) -> Path:
    text = (DATA / "servos.toml").read_text(encoding="utf-8")
    assert text.count(old) >= 1
    path = tmp_path / "servos.toml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize(("old", "new", "field"), [
    ('model = "RX-28"', 'model = "AX-12A"', "servo[1].model"),
    ("ratings = [\n  { voltage = 7.0", "ratings = [ 1,\n  { voltage = 7.0", "servo[0].ratings[0]"),
    ("position_max = 1023 ", "position_max = 1" + "0" * 30 + " ", "servo[0].position_max"),
    ("voltage_range = [9, 12]", "voltage_range = [9, 1200]", "servo[0].voltage_range"),
    ("no_load_speed = 0.269", "no_load_speed = 1e-300", "servo[0].ratings[0].no_load_speed"),
    ("gear_ratio = 254", "gear_ratio = 254\ngear_ration = 254", "servo[0].gear_ration"),
])
def test_a_malformed_catalog_is_refused(tmp_path: Path, old: str, new: str,
                                        field: str) -> None:
    path = _catalog_variant(tmp_path, old, new)
    with pytest.raises(ModelError) as info:
        load_catalog(path)
    assert info.value.field == field and path.name in str(info.value)
