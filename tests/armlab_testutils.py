"""Small independent helpers shared by the tests (imported as a module).

The geometry helpers are written from the founding document, not from armlab's sources,
so that the tests check the package against an independent statement of the geometry.

Every wait on real time in the tests goes through :func:`scaled`: a hang guard, which only
ends a wait that would otherwise never end and is never a claim about speed. It stretches
with the load per core (at least 1) and with ``ARMLAB_TEST_TIME_SCALE`` (a factor, default
1), so a busy machine waits longer instead of failing. Durations a test reasons about run
on a simulated clock instead. tests/test_package.py keeps literal timeouts out of tests/.
"""

from __future__ import annotations

import os
import subprocess
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

import armlab

ARMS = ("scara", "anthropomorphic", "puma")

#: branch count of each arm's closed-form solver (the founding document: 2 elbow / 2x2 / 2x2x2)
BRANCH_COUNT = {"scara": 2, "anthropomorphic": 4, "puma": 8}

_ROBOTS: dict[str, armlab.Robot] = {}


# ------------------------------------------------------------------ hang guards


def time_scale() -> float:
    """How much longer than on an idle machine a hang guard waits here."""
    text = os.environ.get("ARMLAB_TEST_TIME_SCALE", "1")
    try:
        factor = float(text)
    except ValueError:
        factor = float("nan")
    if not 0.0 < factor < float("inf"):
        raise ValueError(f"ARMLAB_TEST_TIME_SCALE must be a positive number; got {text!r}")
    try:
        per_core = os.getloadavg()[0] / (os.cpu_count() or 1)
    except (AttributeError, OSError):      # no load average on this platform
        per_core = 1.0
    return factor * max(1.0, per_core)


def scaled(seconds: float) -> float:
    """A hang guard of ``seconds`` on an idle machine, stretched for this one (s)."""
    return seconds * time_scale()


def scaled_ms(seconds: float) -> float:
    """:func:`scaled` in milliseconds, as Playwright takes its timeouts."""
    return 1e3 * scaled(seconds)


STARTUP = scaled(60.0)    # s for a subprocess to print its first line (numba caches)
DEADLINE = scaled(10.0)   # s for anything polled or waited on


def get_robot(name: str) -> armlab.Robot:
    """One Robot per shipped arm for the whole session (kernels compile once)."""
    if name not in _ROBOTS:
        _ROBOTS[name] = armlab.load_robot(name)
    return _ROBOTS[name]


def random_q(robot: armlab.Robot, rng: np.random.Generator, size: int | tuple[int, ...]
             ) -> np.ndarray:
    """Uniform random joint vectors within the limits, shape (*size, n)."""
    size = (size,) if isinstance(size, int) else tuple(size)
    return rng.uniform(robot.lower, robot.upper, size=(*size, robot.n))


def revolute_mask(robot: armlab.Robot) -> np.ndarray:
    return np.array([not j.prismatic for j in robot.joints])


def joint_distance(robot: armlab.Robot, qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """Largest per-joint difference, revolute joints compared modulo 2*pi, (...,)."""
    d = np.asarray(qa, dtype=float) - np.asarray(qb, dtype=float)
    rev = revolute_mask(robot)
    d = np.where(rev, np.abs(np.angle(np.exp(1j * d))), np.abs(d))
    return np.max(d, axis=-1)


def rotation_error(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Geodesic angle (rad) between rotations (..., 3, 3), via scipy (not arccos)."""
    Ra = np.asarray(Ra, dtype=float)
    Rb = np.asarray(Rb, dtype=float)
    E = np.swapaxes(Ra, -1, -2) @ Rb
    flat = Rotation.from_matrix(E.reshape(-1, 3, 3)).magnitude()
    return flat.reshape(E.shape[:-2])


def position_error(Ta: np.ndarray, Tb: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.asarray(Ta)[..., :3, 3] - np.asarray(Tb)[..., :3, 3], axis=-1)


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: np.ndarray | float) -> np.ndarray:
    """RotZ(a), (..., 3, 3) for an array of angles."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((*a.shape, 3, 3))
    R[..., 0, 0] = c
    R[..., 0, 1] = -s
    R[..., 1, 0] = s
    R[..., 1, 1] = c
    R[..., 2, 2] = 1.0
    return R


# ------------------------------------------------------------- a user model on disk

#: the user PUMA's base: translation in mm, roll-pitch-yaw in degrees
USER_BASE_XYZ_MM = (100.0, -50.0, 20.0)
USER_BASE_RPY_DEG = (30.0, -20.0, 90.0)
USER_TOOL_XYZ_MM = (0.0, 0.0, 50.0)


def shipped_model_text(name: str) -> str:
    return (resources.files("armlab.model") / "data" / f"{name}.toml").read_text(
        encoding="utf-8")


def write_user_puma(directory: Path) -> Path:
    """The shipped puma.toml with a rotated, shifted base and a 50 mm tool along z6."""
    text = shipped_model_text("puma")
    old_base = "[base]\nxyz = [0, 0, 0]\nrpy = [0, 0, 0]\n"
    old_tool = "[tool]\nxyz = [0, 0, 0]\nrpy = [0, 0, 0]\n"
    assert old_base in text and old_tool in text, "shipped puma.toml changed layout"
    bx = ", ".join(f"{v:g}" for v in USER_BASE_XYZ_MM)
    br = ", ".join(f"{v:g}" for v in USER_BASE_RPY_DEG)
    tx = ", ".join(f"{v:g}" for v in USER_TOOL_XYZ_MM)
    text = text.replace(old_base, f"[base]\nxyz = [{bx}]\nrpy = [{br}]\n")
    text = text.replace(old_tool, f"[tool]\nxyz = [{tx}]\nrpy = [0, 0, 0]\n")
    path = directory / "puma_with_tool.toml"
    path.write_text(text, encoding="utf-8")
    return path


def user_base_matrix() -> np.ndarray:
    """T_world_0 of the user PUMA, built by hand: R = Rz(yaw)·Ry(pitch)·Rx(roll)."""
    roll, pitch, yaw = np.radians(USER_BASE_RPY_DEG)
    T = np.eye(4)
    T[:3, :3] = rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)
    T[:3, 3] = np.array(USER_BASE_XYZ_MM) * 1e-3
    return T


def user_tool_matrix() -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = np.array(USER_TOOL_XYZ_MM) * 1e-3
    return T


def run_cli(capsys: Any, *argv: str) -> tuple[int, str, str]:
    """``armlab ARGV`` in-process: (exit status, stdout, stderr); no warning may escape."""
    import warnings

    from armlab.app.cli import main
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main(list(argv))
    out, err = capsys.readouterr()
    assert not caught, [str(w.message) for w in caught]
    return code, out, err


def stop_process(proc: subprocess.Popen[str]) -> None:
    """End a program a test started: SIGTERM, then SIGKILL if it has not gone within a
    hang guard."""
    proc.terminate()
    try:
        proc.wait(timeout=DEADLINE)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
