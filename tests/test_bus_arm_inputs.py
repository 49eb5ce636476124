"""Every public call of the arm driver against bad arguments: each is refused with an
InputError (or a limit error) naming the argument, and nothing reaches the bus. The
encoder checks every sample again where the bytes are made; a trajectory must start
where the arm is."""

from __future__ import annotations

import inspect
import re
import tempfile
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armlab import point_to_point
from armlab.bus import Arm, GoalLimitError, Instruction
from armlab.bus import errors as bus_errors
from armlab.bus.goals import Goals
from armlab.bus.protocol import Decoder
from armlab.bus.sim import VirtualClock
from armlab.errors import InputError
from armlab.model import load_model

N = 4      # the SCARA's joints: the arm with every kind of device (servos, axis, gripper)


def _motion(q: Any) -> types.SimpleNamespace:
    t = np.linspace(0.0, 1.0, 5)
    return types.SimpleNamespace(robot="scara", joint_names=("theta1", "theta2", "l5",
                                                             "theta3"),
                                 prismatic=(False, False, True, False), t=t, q=q,
                                 qd=np.zeros((5, N)), qdd=np.zeros((5, N)))


#: every kind of bad value; a parameter that takes some of them lists those as allowed
BAD: dict[str, Any] = {
    "str": "10", "None": None, "bool": True, "nan": float("nan"), "inf": float("inf"),
    "-inf": -float("inf"), "huge": 1e308, "huge int": 10 ** 400, "negative": -1.0,
    "complex": 1j, "dict": {}, "object array": np.array([object()] * N),
    "float object array": np.array([0.0] * N, dtype=object), "strings": ["a"] * N,
    "bools": [True] * N, "wrong shape": np.zeros((2, 2, N)), "short": [0.0] * (N - 1),
    "empty": [], "ragged": [[0.0], [0.0, 1.0]], "NaN joint": [0.0, float("nan"), 0.1, 0.0],
    "inf joint": [0.0, 0.0, float("inf"), 0.0], "huge joint": [1e308, 0.0, 0.1, 0.0],
    "NaN motion": _motion(np.full((5, N), np.nan)),
    "string motion": _motion(np.full((5, N), "x")),
}
JOINTS = ("q", "q_goal", "trajectory")       # joint arrays: every joint value kind is bad


def _home(arm: Arm) -> np.ndarray:
    return arm.model.home


def _new_dir() -> Path:
    """A directory name no recording has taken (under a fresh temporary folder)."""
    return Path(tempfile.mkdtemp()) / "bag"


def _still(arm: Arm) -> Any:
    here = arm.joints()
    return point_to_point(arm.robot, here, here, 0.2, profile="quintic")


#: (method, parameter) → (a call with that parameter set to the value, values it takes)
CASES: dict[tuple[str, str], tuple[Callable[[Arm, Any], object], set[str]]] = {
    ("check_goals", "q"): (lambda a, v: a.check_goals(v), set()),
    ("check_goals", "first_sample"): (lambda a, v: a.check_goals(_home(a), first_sample=v),
                                      {"None", "huge int"}),
    ("check_axis", "q"): (lambda a, v: a.check_axis(v), set()),
    ("record", "path"): (lambda a, v: a.record(v), {"str"}),       # "10" names a directory
    ("record", "options"): (lambda a, v: a.record(_new_dir(), reserve=v), set()),
    ("follow", "trajectory"): (lambda a, v: a.follow(v), set()),
    ("follow", "settle"): (lambda a, v: a.follow(_still(a), settle=v), set()),
    ("follow", "tolerance"): (lambda a, v: a.follow(_still(a), tolerance=v), {"None"}),
    ("follow", "on_measure"): (lambda a, v: a.follow(_still(a), on_measure=v), {"None"}),
    ("follow", "measure_period"): (lambda a, v: a.follow(_still(a), measure_period=v),
                                   set()),
    ("move_to", "q_goal"): (lambda a, v: a.move_to(v, 1.0), set()),
    ("move_to", "duration"): (lambda a, v: a.move_to(_home(a), v), {"None"}),
    ("move_to", "profile"): (lambda a, v: a.move_to(_home(a), 1.0, profile=v), set()),
    ("move_to", "dt"): (lambda a, v: a.move_to(_home(a), 1.0, dt=v), set()),
    ("move_to", "options"): (lambda a, v: a.move_to(_home(a), 1.0, fit=v), {"bool"}),
    ("home", "duration"): (lambda a, v: a.home(v), {"None"}),
    ("rest", "duration"): (lambda a, v: a.rest(v), {"None"}),
    ("torque", "on"): (lambda a, v: a.torque(v), {"bool"}),
    ("limp", "joints"): (lambda a, v: a.limp(v), set()),
    ("hold", "joints"): (lambda a, v: a.hold(v), {"None"}),
    ("gripper", "aperture"): (lambda a, v: a.gripper(v), set()),
}
CONNECT: dict[str, tuple[Callable[[Any], object], set[str]]] = {
    "robot": (lambda v: Arm.connect(v, clock=VirtualClock()), set()),
    "url": (lambda v: Arm.connect("scara", v, clock=VirtualClock()), {"None", "str"}),
    "baud": (lambda v: Arm.connect("scara", baud=v, clock=VirtualClock()), {"None"}),
    "check": (lambda v: Arm.connect("scara", check=v, clock=VirtualClock()), {"bool"}),
    "sim_options": (lambda v: Arm.connect("scara", clock=VirtualClock(), colour=v), set()),
}


def test_the_matrix_covers_every_parameter_of_every_public_method() -> None:
    """A new public method or parameter of Arm must join the matrix."""
    covered = set(CASES) | {("connect", p) for p in CONNECT}
    wanted = set()
    for name, member in inspect.getmembers(Arm, callable):
        if name.startswith("_"):
            continue
        params = list(inspect.signature(member).parameters)
        wanted |= {(name, p) for p in params if p not in ("self", "cls")}
    assert wanted == covered


class Packets:
    """How many packets the driver sent, counted where they leave it."""

    def __init__(self, arm: Arm):
        self.count = 0
        self.codes: list[int] = []
        transport = arm.link.transport
        original = transport.write
        decoder = Decoder()

        def write(data: bytes) -> None:
            self.codes += [p.code for p in decoder.feed(data)]
            original(data)

        transport.write = write  # type: ignore[method-assign]


def _arm() -> Arm:
    return Arm.connect("scara", clock=VirtualClock())


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES), ids="-".join)
def test_bad_arguments_are_refused_and_nothing_is_sent(case: tuple[str, str]) -> None:
    call, allowed = CASES[case]
    with _arm() as arm:
        for kind, value in BAD.items():
            if kind in allowed:
                continue
            packets = Packets(arm)
            with pytest.raises((InputError, GoalLimitError)) as info:
                call(arm, value)
            if case[1] not in JOINTS:       # a joint array's error names the joint instead
                word = "options" if case[1] == "options" else case[1]
                assert word.split("_")[0] in str(info.value) or "fit" in str(info.value), (
                    kind, info.value)
            assert packets.codes == [] or all(
                c == Instruction.READ for c in packets.codes), (kind, packets.codes)
            assert all(c not in (Instruction.WRITE, Instruction.SYNC_WRITE)
                       for c in packets.codes), kind


@pytest.mark.parametrize("param", sorted(CONNECT))
def test_bad_connect_arguments_are_refused(param: str) -> None:
    call, allowed = CONNECT[param]
    for kind, value in BAD.items():
        if kind in allowed or (param == "url" and kind == "None"):
            continue
        with pytest.raises(InputError) as info:
            call(value)
        assert (param if param != "sim_options" else "colour") in str(info.value), kind


def test_gripper_refuses_a_string_naming_the_argument() -> None:
    with _arm() as arm:
        packets = Packets(arm)
        with pytest.raises(InputError, match=r"aperture must be a number; got '10' \(str\)"):
            arm.gripper("10")  # type: ignore[arg-type]
        with pytest.raises(InputError, match=r"aperture must be a number; got None"):
            arm.gripper(None)  # type: ignore[arg-type]
        assert packets.codes == []


def test_move_to_refuses_strings_and_object_arrays() -> None:
    with _arm() as arm:
        with pytest.raises(InputError, match="q_goal must hold real numbers, not strings"):
            arm.move_to(["0", "0", "0.1", "0"], 1.0)
        with pytest.raises(InputError, match="q_goal must hold real numbers, not Python obj"):
            arm.move_to(np.array([0.0, 0.0, 0.1, 0.0], dtype=object), 1.0)


def test_the_encoder_checks_every_sample_where_the_bytes_are_made() -> None:
    goals = Goals(load_model("scara"))
    q, speed = np.array([0.0, 0.0, 0.1, 0.0]), np.ones(N)
    assert sorted(goals.payloads(q, speed)) == [1, 2, 3, 100]    # the axis on the board
    with pytest.raises(InputError, match="theta2 = nan is not a finite number"):
        goals.payloads(np.array([0.0, np.nan, 0.1, 0.0]), speed)
    with pytest.raises(InputError, match="the speed of l5 is inf"):
        goals.payloads(q, np.array([1.0, 1.0, np.inf, 1.0]))
    with pytest.raises(GoalLimitError, match=r"theta1 = 180\.000°"):
        goals.payloads(np.array([np.pi, 0.0, 0.1, 0.0]), speed)
    with pytest.raises(InputError, match="the encoder takes 4 goals"):
        goals.payloads(np.zeros(3), np.ones(3))


def test_a_sample_turned_nan_after_the_check_stops_the_move_and_holds() -> None:
    """Whatever corrupts a checked sample before it is sent (here: a check that lets it
    through), the encoder raises the typed error, sends no byte of it, and the arm
    holds where it is."""
    with _arm() as arm:
        arm.torque(True)
        here = arm.joints()
        goal = here + np.array([0.3, 0.3, 0.0, 0.3])
        plan = point_to_point(arm.robot, here, goal, 1.0, profile="quintic")
        s = plan.samples()
        q = s.q.copy()
        q[50:, 1] = np.nan
        checked = arm.goals.check
        arm.goals.check = lambda *a, **k: q  # type: ignore[method-assign]
        with pytest.raises(InputError, match="theta2 = nan"):
            arm.follow(plan)
        arm.goals.check = checked  # type: ignore[method-assign]
        sim = arm.link.simulator
        hold = arm.last_goal                                   # goal = where it was
        assert hold is not None
        assert not np.allclose(sim.joint_positions(), goal, atol=0.05)   # stopped on the way
        # a joint caught mid-move brakes and swings about the hold (the SCARA's base at
        # about 0.9 Hz); it comes to rest there, inside its margin (the SCARA's joints
        # carry no gravity load), not creeping back at the slowest speed
        sim.clock.sleep_until(sim.clock.now() + 6.0)
        rest = sim.joint_positions()
        assert np.all(np.abs(rest - hold) <= arm.tolerance), (rest, hold)
        sim.clock.sleep_until(sim.clock.now() + 1.0)
        assert np.allclose(sim.joint_positions(), rest, atol=6e-3)


def test_follow_refuses_a_trajectory_that_does_not_start_where_the_arm_is() -> None:
    """The README's sequence: move_to(q), then a trajectory planned from home. Following
    it would swing the arm back to home first; it is refused, nothing is written, and
    the message says where the arm is, where the trajectory starts, and what to do."""
    with _arm() as arm:
        home = arm.model.home
        q = home + np.radians([30.0, -20.0, 0.0, 10.0])
        # 2 s, not 1 s: the SCARA's base (0.3 kg·m² on the AX-12A's compliance ramp, about
        # 0.9 Hz, damping ratio 0.07) ends a 1 s move of 30° 28 units past its goal and
        # rings for seconds; its lag goes with the acceleration, a quarter in 2 s
        assert arm.move_to(q, 2.0).arrived
        plan = point_to_point(arm.robot, home, home + np.radians([10, 0, 0, 0]), 1.0,
                              profile="quintic")
        packets = Packets(arm)
        with pytest.raises(bus_errors.NotAtStartError) as info:
            arm.follow(plan)
        text = str(info.value)
        assert re.search(r"theta1: the arm is at (29|30)\.\d+°, the trajectory starts at "
                         r"0\.000°", text), text
        assert re.search(r"theta2: the arm is at -19\.\d+°", text), text
        assert "l5" not in text                                # it is where it should be
        assert "move_to the trajectory's first sample first" in text
        assert all(c == Instruction.READ for c in packets.codes)
        assert info.value.joints == (0, 1, 3)
        # from where the arm is, the same motion goes
        again = point_to_point(arm.robot, arm.joints(), home, 2.0, profile="quintic")
        assert arm.follow(again).arrived


def test_follow_accepts_a_start_within_the_servos_tolerance() -> None:
    with _arm() as arm:
        here = arm.joints()
        res = arm.map.bindings[0].model.resolution
        start = here + np.array([1.4 * res, 0.0, 0.0, 0.0])     # inside 1.5 raw units
        plan = point_to_point(arm.robot, start, start, 0.2, profile="quintic")
        assert arm.follow(plan).sent > 0
    # an arm that holds no goal yet (after a move it may rest short of the goal it holds,
    # within its compliance: Arm.sag_tolerance)
    with _arm() as arm:
        start = here + np.array([1.6 * res, 0.0, 0.0, 0.0])
        plan = point_to_point(arm.robot, start, start, 0.2, profile="quintic")
        with pytest.raises(bus_errors.NotAtStartError):
            arm.follow(plan)


@pytest.mark.slow
def test_the_readmes_python_snippet_runs() -> None:
    """The README's driver lines make sense as written: no motion that starts elsewhere."""
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    block = readme.split("## From Python", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    exec(compile(block, "README.md", "exec"), {})
