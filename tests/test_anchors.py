"""Self-check of the benchmark anchors against a plain numpy DH product.

The reference below is written from the founding document's tables directly (lengths in mm, angles
in degrees), independently of ``anchors.PUMA_ROWS`` / ``anchors.SCARA_ROWS``, so it checks
the transcription of the tables as well as the Pinocchio and RTB constructions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("roboticstoolbox")

try:
    from benchmarks import anchors
except ImportError:  # run from inside benchmarks/
    import anchors  # type: ignore[no-redef]

N_CONFIGS = 200
TOL = 1e-12  # on every matrix entry (rotation entries and metres)
DEG = math.pi / 180.0


# ---------------------------------------------------------------- plain numpy reference


def dh(d: float, theta: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH: TransZ(d) RotZ(theta) TransX(a) RotX(alpha), written out."""
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def trans_z(d: float) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = d
    return T


def puma_ref(q: np.ndarray) -> np.ndarray:
    l1, l2, l3, l4 = 219.55e-3, 251.6e-3, 196.55e-3, 162.21e-3
    return (
        dh(l1, q[0], 0.0, -90 * DEG)
        @ dh(0.0, q[1] - 90 * DEG, l2, 0.0)
        @ dh(0.0, q[2] + 90 * DEG, 0.0, 90 * DEG)
        @ dh(l3, q[3], 0.0, -90 * DEG)
        @ dh(0.0, q[4], 0.0, 90 * DEG)
        @ dh(l4, q[5], 0.0, 0.0)
    )


def scara_ref(q: np.ndarray) -> np.ndarray:
    l1, l2, l3, l4, l6 = 375e-3, 40e-3, 250e-3, 247.5e-3, 192.5e-3
    return (
        trans_z(l1)
        @ dh(l2, q[0], l3, 0.0)
        @ dh(0.0, q[1], l4, 0.0)
        @ dh(-q[2], 0.0, 0.0, 0.0)
        @ dh(-l6, q[3], 0.0, 0.0)
    )


def generic_ref(rows, base, tool, q) -> np.ndarray:
    T = np.array(base, dtype=float)
    for (kind, d, theta, a, alpha, sign, offset), qi in zip(rows, q, strict=True):
        if kind == "revolute":
            T = T @ dh(d, sign * qi + offset, a, alpha)
        else:
            T = T @ dh(sign * qi + offset, theta, a, alpha)
    return T @ np.asarray(tool, dtype=float)


# ---------------------------------------------------------------- fixtures


def _configs(lo: np.ndarray, hi: np.ndarray, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(lo, hi, (N_CONFIGS, len(lo)))


PUMA_Q = _configs(np.full(6, -math.pi), np.full(6, math.pi), seed=1)
SCARA_Q = _configs(
    np.array([-150 * DEG, -150 * DEG, 0.02, -150 * DEG]),
    np.array([150 * DEG, 150 * DEG, 0.2, 150 * DEG]),
    seed=2,
)


def _random_rigid(rng: np.random.Generator) -> np.ndarray:
    Qm, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(Qm) < 0:
        Qm[:, 0] = -Qm[:, 0]
    T = np.eye(4)
    T[:3, :3] = Qm
    T[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    return T


def _random_arm(seed: int):
    """Mixed R/P arm with both signs, offsets, and junk in the ignored variable field."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(7):
        kind = "prismatic" if i in (2, 5) else "revolute"
        rows.append(
            (
                kind,
                rng.uniform(-0.3, 0.3),
                rng.uniform(-3, 3),
                rng.uniform(-0.3, 0.3),
                rng.uniform(-3, 3),
                float(rng.choice([-1.0, 1.0])) if i not in (1, 5) else -1.0,
                rng.uniform(-1, 1) if kind == "revolute" else rng.uniform(-0.2, 0.2),
            )
        )
    return rows, _random_rigid(rng), _random_rigid(rng)


ARMS = {
    "puma": (anchors.PUMA_ROWS, anchors.PUMA_BASE, anchors.PUMA_TOOL, None, PUMA_Q, puma_ref),
    "scara": (
        anchors.SCARA_ROWS,
        anchors.SCARA_BASE,
        anchors.SCARA_TOOL,
        anchors.SCARA_QLIM,
        SCARA_Q,
        scara_ref,
    ),
}


def _assert_close(T: np.ndarray, R: np.ndarray, what: str) -> None:
    T = np.asarray(T)
    assert T.shape == (4, 4), what
    err = np.max(np.abs(T - R))
    assert err <= TOL, f"{what}: max |dT| = {err:.3e}"


# ---------------------------------------------------------------- FK checks


@pytest.mark.parametrize("name", sorted(ARMS))
def test_reference_matches_generic_product(name: str) -> None:
    """The hand-written reference equals the generic product over the table rows."""
    rows, base, tool, _, Q, ref = ARMS[name]
    for q in Q:
        _assert_close(generic_ref(rows, base, tool, q), ref(q), f"{name} table")


@pytest.mark.parametrize("name", sorted(ARMS))
def test_pinocchio_fk(name: str) -> None:
    rows, base, tool, _, Q, ref = ARMS[name]
    model, data, fid = anchors.pinocchio_model(rows, base, tool)
    assert model.nq == len(rows)
    assert model.frames[fid].name == "tool"
    for q in Q:
        _assert_close(anchors.pinocchio_fk(model, data, fid, q), ref(q), f"{name} pin q={q}")


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(ARMS))
def test_rtb_fk(name: str) -> None:
    rows, base, tool, qlim, Q, ref = ARMS[name]
    robot = anchors.rtb_robot(rows, base, tool, qlim=qlim)
    ets = anchors.rtb_ets(robot)
    for q in Q:
        R = ref(q)
        _assert_close(anchors.rtb_fk(robot, q), R, f"{name} rtb_fk(robot) q={q}")
        _assert_close(anchors.rtb_fk(ets, q), R, f"{name} rtb_fk(ets) q={q}")
        _assert_close(robot.fkine(q).A, R, f"{name} DHRobot.fkine q={q}")


@pytest.mark.parametrize("name", sorted(ARMS))
def test_batched_fk(name: str) -> None:
    rows, base, tool, qlim, Q, ref = ARMS[name]
    R = np.stack([ref(q) for q in Q])
    model, data, fid = anchors.pinocchio_model(rows, base, tool)
    robot = anchors.rtb_robot(rows, base, tool, qlim=qlim)
    for what, Tb in (
        ("rtb_fk_batch", anchors.rtb_fk_batch(robot, Q)),
        ("pinocchio_fk_many", anchors.pinocchio_fk_many(model, data, fid, Q)),
    ):
        assert Tb.shape == (len(Q), 4, 4), what
        assert np.max(np.abs(Tb - R)) <= TOL, what
    assert anchors.rtb_fk_batch(robot, Q[:1]).shape == (1, 4, 4)


@pytest.mark.parametrize("seed", [10, 11, 12])
def test_generic_arm_signs_offsets_base_tool(seed: int) -> None:
    rows, base, tool = _random_arm(seed)
    model, data, fid = anchors.pinocchio_model(rows, base, tool)
    robot = anchors.rtb_robot(rows, base, tool)
    for q in np.random.default_rng(seed).uniform(-2.5, 2.5, (N_CONFIGS, len(rows))):
        R = generic_ref(rows, base, tool, q)
        _assert_close(anchors.pinocchio_fk(model, data, fid, q), R, "pin generic")
        _assert_close(anchors.rtb_fk(robot, q), R, "rtb generic")
        _assert_close(robot.fkine(q).A, R, "DHRobot.fkine generic")


def test_dh_frames_in_pinocchio() -> None:
    """Frame "dh_i" is DH frame i: base @ A_1 ... A_i."""
    import pinocchio as pin

    rows, base, tool = _random_arm(3)
    model, data, _ = anchors.pinocchio_model(rows, base, tool)
    q = np.random.default_rng(4).uniform(-2, 2, len(rows))
    pin.framesForwardKinematics(model, data, q)
    for i in range(1, len(rows) + 1):
        fid = model.getFrameId(f"dh_{i}")
        R = generic_ref(rows[:i], base, np.eye(4), q[:i])
        _assert_close(data.oMf[fid].homogeneous, R, f"dh_{i}")


def test_pinocchio_model_valid_for_dynamics() -> None:
    import pinocchio as pin

    for rows, base, tool in (
        (anchors.PUMA_ROWS, anchors.PUMA_BASE, anchors.PUMA_TOOL),
        (anchors.SCARA_ROWS, anchors.SCARA_BASE, anchors.SCARA_TOOL),
    ):
        model, data, _ = anchors.pinocchio_model(rows, base, tool)
        q = np.full(model.nq, 0.1)
        Mq = pin.crba(model, data, q)
        Mq = np.triu(Mq) + np.triu(Mq, 1).T
        assert np.all(np.linalg.eigvalsh(Mq) > 0)
        tau = pin.rnea(model, data, q, np.zeros(model.nv), np.zeros(model.nv))
        assert np.all(np.isfinite(tau))


def test_bad_rows_rejected() -> None:
    with pytest.raises(ValueError, match="sign must be"):
        anchors.pinocchio_model([("revolute", 0, 0, 0, 0, 2.0, 0)])
    with pytest.raises(ValueError, match="kind must be"):
        anchors.rtb_robot([("helical", 0, 0, 0, 0, 1.0, 0)])
    with pytest.raises(ValueError, match="not a rigid homogeneous transform"):
        anchors.pinocchio_model(anchors.PUMA_ROWS, base=np.ones((4, 4)))


# ---------------------------------------------------------------- IK and timing smoke tests


@pytest.mark.parametrize("name", sorted(ARMS))
def test_ik_reaches_targets(name: str) -> None:
    rows, base, tool, qlim, Q, ref = ARMS[name]
    lim = anchors.PUMA_QLIM if qlim is None else qlim
    model, data, fid = anchors.pinocchio_model(rows, base, tool)
    robot = anchors.rtb_robot(rows, base, tool, qlim=qlim)
    rng = np.random.default_rng(7)
    for q in Q[:10]:
        T = ref(q)
        for res in (
            anchors.rtb_ik(robot, T),
            anchors.pinocchio_ik(model, data, fid, T, qlim=lim, rng=rng),
        ):
            assert res.success
            assert res.pos_err < 1e-9 and res.rot_err < 1e-9


def test_median_time() -> None:
    calls = []
    t = anchors.median_time(lambda: calls.append(1), repeat=3, number=10)
    assert t > 0.0
    assert len(calls) >= 30 + 1  # warm-up calls are not timed but do run
