"""Current control (point 5 of issue 16): the PUMA-X's servos in current mode under a torque
law of armlab.control, on the simulated Protocol 2.0 bus and its virtual clock."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from armlab.bus import Arm, BusTimeoutError, CurrentControl, CurrentControlError
from armlab.bus.sim import VirtualClock
from armlab.errors import InputError
from armlab.trajectory import point_to_point
from recording_testutils import read_back

POSE = np.radians([0, 30, -30, 0, 20, 0])       # shoulder and elbow loaded
GOAL = np.radians([20, 10, -10, 20, 40, 20])
ADDR_MODE, ADDR_TORQUE, ADDR_WATCHDOG, ADDR_GOAL_CURRENT = 11, 64, 98, 102
#: what gravity compensation must hold: within 2 position units (0.18°) of where it started
HOLD_ERROR = np.radians(0.18)
#: computed torque's tracking error on a 1.5 s quintic move, kp 400/s², kd 40/s, 10 ms cycle
TRACK_ERROR = np.radians(1.5)


@pytest.fixture
def arm() -> Iterator[Arm]:
    with Arm.connect("puma_x", clock=VirtualClock()) as a:
        a.move_to(POSE, 1.0, settle=1.0)
        yield a


def _byte(arm: Arm, sid: int, address: int) -> int:
    """One register byte, read through any alert (a status with the alert bit)."""
    data, _ = arm.link.read_status(sid, address, 1)
    return data[0]


def test_start_writes_the_goal_current_before_torque_on_and_arms_the_watchdog(
        arm: Arm) -> None:
    writes: list[tuple[int, int, bytes]] = []
    write = arm.link.write

    def spy(sid: int, address: int, data: bytes) -> None:
        writes.append((sid, address, bytes(data)))
        write(sid, address, data)
    arm.link.write = spy  # type: ignore[method-assign]
    cc = CurrentControl(arm, watchdog=0.1)
    cc.start()
    for sid in arm.map.servo_ids:
        mine = [(a, d) for s, a, d in writes if s == sid]
        off, on = mine.index((ADDR_TORQUE, b"\x00")), mine.index((ADDR_TORQUE, b"\x01"))
        assert off < mine.index((ADDR_MODE, b"\x00")) < on
        assert any(a == ADDR_GOAL_CURRENT for a, _ in mine[:on])
        assert _byte(arm, sid, ADDR_MODE) == 0 and _byte(arm, sid, ADDR_WATCHDOG) == 5
    # the shoulder's goal current is its gravity torque, far below the current limit
    shoulder = int.from_bytes(arm.link.read(2, ADDR_GOAL_CURRENT, 2), "little", signed=True)
    assert 0 < abs(shoulder) < cc.limit[1] / 2
    cc.stop()


def test_the_torque_laws_run_once_before_the_torque_goes_off_and_see_c_arrays(
        arm: Arm, monkeypatch: pytest.MonkeyPatch) -> None:
    """Their first call compiles them (seconds on a cold cache): inside the loop that
    would let the watchdog expire and the arm fall. So start() evaluates both while the
    servos hold, and the loop hands them the same kind of arrays (writable, C-ordered:
    another layout would compile again mid-move)."""
    from armlab.bus import current
    events: list[str] = []
    layouts: set[tuple[bool, bool]] = set()

    def law(real: object) -> object:
        def spy(model: object, *arrays: object) -> object:
            events.append("law")
            layouts.update((a.flags.c_contiguous, a.flags.writeable) for a in arrays
                           if isinstance(a, np.ndarray))
            return real(model, *arrays)  # type: ignore[operator]
        return spy
    monkeypatch.setattr(current, "computed_torque_fast", law(current.computed_torque_fast))
    monkeypatch.setattr(current, "pd_gravity_fast", law(current.pd_gravity_fast))
    write = arm.link.write

    def spy_write(sid: int, address: int, data: bytes) -> None:
        if address == ADDR_TORQUE:
            events.append("torque")
        write(sid, address, data)
    arm.link.write = spy_write  # type: ignore[method-assign]
    with CurrentControl(arm) as cc:
        plan = point_to_point(arm.robot, arm.joints(), GOAL, 0.5, profile="quintic", dt=0.01)
        cc.track(plan)
    assert events.index("law") < events.index("torque")
    assert events[:2] == ["law", "law"]
    assert layouts == {(True, True)}


def test_gravity_compensation_holds_the_puma_x_still(arm: Arm) -> None:
    with CurrentControl(arm) as cc:
        run = cc.hold(2.0)
    assert run.t.size == 201 and run.clipped == 0
    assert np.all(run.max_error <= HOLD_ERROR), np.degrees(run.max_error)
    assert np.all(np.abs(run.tau[:, 1]) > 0.1)      # the shoulder does carry the arm


def test_computed_torque_tracks_a_planned_move(arm: Arm) -> None:
    with CurrentControl(arm) as cc:
        plan = point_to_point(arm.robot, arm.joints(), GOAL, 1.5, profile="quintic", dt=0.01)
        run = cc.track(plan)
    assert np.all(run.max_error <= TRACK_ERROR), np.degrees(run.max_error)
    assert np.allclose(run.q[-1], GOAL, atol=np.radians(1.0))
    # back in position mode, holding there
    assert all(_byte(arm, s, ADDR_MODE) == 3 for s in arm.map.servo_ids)
    assert np.allclose(arm.joints(), GOAL, atol=np.radians(1.5))


def test_a_stalled_host_trips_the_watchdog_and_the_next_cycle_falls_back(arm: Arm) -> None:
    cc = CurrentControl(arm, watchdog=0.1)
    cc.start()
    cc.hold(0.1)
    arm.clock.sleep_until(arm.clock.now() + 0.3)     # the host stalls for 300 ms
    assert _byte(arm, 2, ADDR_WATCHDOG) == 255        # every servo's watchdog expired
    sagged = arm.joints()
    # braked, not falling: the loaded shoulder sinks (about 14° in the 200 ms after the
    # expiry on the simulated plant), the rest barely move
    assert abs(sagged[1] - POSE[1]) < np.radians(20)
    assert np.all(np.abs(np.delete(sagged - POSE, 1)) < np.radians(2))
    with pytest.raises(CurrentControlError, match=r"servo \d.*fell back to position mode"
                       ) as caught:
        cc.hold(1.0)
    assert caught.value.servo_id in arm.map.servo_ids
    assert all(_byte(arm, s, ADDR_MODE) == 3 and _byte(arm, s, ADDR_WATCHDOG) == 0
               and _byte(arm, s, ADDR_TORQUE) == 1 for s in arm.map.servo_ids)
    _assert_holds(arm)


def _assert_holds(arm: Arm) -> None:
    """Position mode holds the goal the fallback set (the pose it read), within the
    position servo's own sag under load, and comes to rest there."""
    assert arm.last_goal is not None
    arm.clock.sleep_until(arm.clock.now() + 1.0)
    settled = arm.joints()
    arm.clock.sleep_until(arm.clock.now() + 0.5)
    assert np.all(np.abs(arm.joints() - settled) < np.radians(0.2)), "at rest"
    assert np.all(np.abs(settled - arm.last_goal) <= arm.sag_tolerance)


def test_an_injected_timeout_falls_back_to_position_mode_holding(
        arm: Arm, monkeypatch: pytest.MonkeyPatch) -> None:
    before = arm.joints()
    cc = CurrentControl(arm)
    cc.start()
    name = "fast_sync_read" if arm.group_read == "FAST_SYNC_READ" else "sync_read"
    real, calls = getattr(arm.link, name), []

    def flaky(*a: object, **k: object) -> object:
        calls.append(1)
        if len(calls) == 20:       # the 19th cycle's (the 1st reads where the arm is)
            raise BusTimeoutError(servo_id=3, instruction="FAST_SYNC_READ", address=126,
                                  timeout=cc.period)   # as if it waited a cycle
        return real(*a, **k)
    monkeypatch.setattr(arm.link, name, flaky)
    with pytest.raises(CurrentControlError,
                       match=r"at cycle 19 of 101: .*servo 3.*fell back to position mode: "
                             r"the arm holds where it is") as caught:
        cc.hold(1.0)
    assert caught.value.servo_id == 3
    assert all(_byte(arm, s, ADDR_MODE) == 3 for s in arm.map.servo_ids)
    assert arm.last_goal is not None      # held where current control had kept it
    assert np.all(np.abs(arm.last_goal - before) < np.radians(0.5))
    _assert_holds(arm)


def test_servos_without_current_sensing_are_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from bus_testutils import x_series
    with Arm.connect(str(x_series(tmp_path, "XL430-W250")), clock=VirtualClock()) as xl, \
            pytest.raises(InputError, match=r"servo 1 \(XL430-W250\): no current mode"):
        CurrentControl(xl)


@pytest.mark.parametrize("watchdog", [0.0, 0.005, 3.0, float("nan")])
def test_a_watchdog_out_of_range_is_refused(arm: Arm, watchdog: float) -> None:
    with pytest.raises(InputError, match="watchdog"):
        CurrentControl(arm, watchdog=watchdog)


def test_armlab_move_with_current_control(capsys: pytest.CaptureFixture[str]) -> None:
    from armlab_testutils import run_cli
    code, out, err = run_cli(capsys, "move", "puma_x", "--to", "20", "10", "-10", "20", "40",
                             "20", "--period", "1.5", "--control", "current")
    assert code == 0, err
    assert "arrived" in out and "did not arrive" not in out
    final = [float(v) for v in out.split("final joints:")[1].split(",")]
    assert np.allclose(final, np.degrees(GOAL), atol=np.degrees(TRACK_ERROR) + 1.0)


def test_armlab_move_with_current_control_refuses_servos_without_it(
        capsys: pytest.CaptureFixture[str]) -> None:
    from armlab_testutils import run_cli
    code, out, err = run_cli(capsys, "move", "puma", "--to", "0", "0", "0", "0", "0", "0",
                             "--control", "current")
    assert code != 0 and out == ""
    assert err.strip().count("\n") == 0 and "servo 1 (AX-12A): no current mode" in err


def test_an_overload_alert_falls_back_and_names_the_servo_left_limp(arm: Arm) -> None:
    arm.torque(False)
    arm.link.write(2, 36, (40).to_bytes(2, "little"))   # PWM limit 4.5 %: the shoulder trips
    arm.torque(True)
    cc = CurrentControl(arm)
    cc.start()
    with pytest.raises(CurrentControlError, match=r"servo 2.*alert.*fell back to position "
                       r"mode, but servo 2 refused the torque .*REBOOT.*servo 2 limp, the "
                       r"others hold") as caught:
        cc.hold(5.0)
    assert caught.value.servo_id == 2
    assert _byte(arm, 2, ADDR_TORQUE) == 0
    assert all(_byte(arm, s, ADDR_MODE) == 3 and _byte(arm, s, ADDR_TORQUE) == 1
               for s in arm.map.servo_ids if s != 2)


def test_a_recorded_current_mode_move_keeps_its_reference_and_every_cycles_reading(
        arm: Arm, tmp_path: object) -> None:
    from pathlib import Path

    path = Path(str(tmp_path)) / "bag"
    with arm.record(path), CurrentControl(arm) as cc:
        plan = point_to_point(arm.robot, arm.joints(), GOAL, 1.5, profile="quintic", dt=0.01)
        run = cc.track(plan)
    data = read_back(path)
    (planned,) = data.trajectories
    np.testing.assert_array_equal(planned.q, run.q_ref)
    # each cycle: the reference as the commanded joints, the group read as the measured
    # (then the hold in position mode, commanded too)
    cycles = len(run.t)
    for samples, want in ((data.commanded.q, run.q_ref), (data.measured.q, run.q)):
        assert any(np.array_equal(samples[i:i + cycles], want)
                   for i in range(len(samples) - cycles + 1))
    # the torques: asked, the goal currents sent times N·m per unit (the XM430-W350's
    # 2.69 mA unit, its data sheet's 4.1 N·m stall torque over 2.3 A at 12 V, every
    # servo mounted forward); read, the present currents; position mode records none
    unit = 2.69e-3 * 4.1 / 2.3
    asked = ~np.isnan(data.commanded.effort).any(axis=1)
    assert asked.sum() == cycles and np.isnan(data.commanded.qd).all()
    np.testing.assert_allclose(data.commanded.effort[asked], run.current * unit, rtol=1e-12)
    np.testing.assert_allclose(data.commanded.effort[asked], run.tau, atol=unit)  # unclipped
    assert run.clipped == 0
    read = ~np.isnan(data.measured.effort).any(axis=1)
    assert read.sum() == cycles and np.isfinite(data.measured.qd[read]).all()
    assert np.isnan(data.measured.qd[~read]).all()
    # the simulated current loop is ideal: each read finds the current sent the cycle before
    np.testing.assert_array_equal(data.measured.effort[read][1:],
                                  data.commanded.effort[asked][:-1])
    assert np.abs(data.measured.qd[read]).max() > 0.1        # rad/s: the arm moved
