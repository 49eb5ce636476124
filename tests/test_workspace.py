"""The sampled workspace, the document's radii, exact reach, and their CLI commands.

Golden values are typed from the founding document (its tables and "Workspace" section) in mm; the
SCARA's reachable area is derived here from the spec, not from armlab's sources:
for a radius r in [r_min, r_max] the elbow angle is ±θ2*(r) (law of cosines) and the
point's azimuth θ1 + β with β = ±atan2(l4 sin θ2*, l3 + l4 cos θ2*); with θ1 over
[−150°, 150°] the azimuths reached form one arc of min(360°, 300° + 2β*(r)), so
A = ∫ r · span(r) dr (at |azimuth| > 150° the region is bounded by the link-2 circles).
An independent Monte-Carlo membership test (planar 2R IK with limits) checks A.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest
from scipy import integrate, optimize
from scipy.ndimage import binary_erosion, maximum_filter1d

import armlab
from armlab.app import cli, cmd_workspace
from armlab.errors import InputError, JointLimitError, OutOfReachError
from armlab.model import sampled_motion
from armlab.trajectory import point_to_point
from armlab.trajectory.line import reach, reach_poses, reach_trajectory
from armlab.trajectory.workspace import (
    Workspace,
    analytic_radii,
    dilated_counts,
    sample_workspace,
)
from armlab_testutils import get_robot, random_q

# the document's lengths, mm
L3, L4 = 250.0, 247.5                       # SCARA links 1 and 2
L1_L2_L6 = 375.0 + 40.0 - 192.5             # z = l1 + l2 − l5 − l6
ANTHRO = (200.0, 155.0, 206.0)              # l2, l3, l4
PUMA = (251.6, 196.55, 162.21)              # l2, l3, l4
SAMPLES = 1 << 20

#: volume tolerances (relative): 5 mm vs 10 mm cells; the SCARA against its closed form
CONVERGENCE_TOL = 0.03
SCARA_VOLUME_TOL = 0.02

_CACHE: dict[tuple[str, float], Workspace] = {}


def workspace(arm: str, resolution: float = 0.005) -> Workspace:
    """One 2²⁰-sample workspace per arm and resolution for the whole module."""
    key = (arm, resolution)
    if key not in _CACHE:
        _CACHE[key] = sample_workspace(get_robot(arm), SAMPLES, resolution=resolution)
    return _CACHE[key]


def scara_r_min_mm() -> float:
    # OB = (l3 − l4 cos 30°, −l4 sin 30°)
    return math.hypot(L3 - L4 * math.cos(math.radians(30)), -L4 * math.sin(math.radians(30)))


def beta_star(r: float) -> float:
    """The azimuth of the SCARA's tool point relative to θ1 at radius r (m), rad."""
    l3, l4 = L3 * 1e-3, L4 * 1e-3
    c2 = (r * r - l3 * l3 - l4 * l4) / (2 * l3 * l4)
    t2 = math.acos(min(1.0, max(-1.0, c2)))
    return math.atan2(l4 * math.sin(t2), l3 + l4 * math.cos(t2))


def scara_area_m2() -> float:
    """The SCARA's reachable (x, y) area from the document (module doc), m²."""
    l3, l4 = L3 * 1e-3, L4 * 1e-3

    def span(r: float) -> float:
        return min(2 * math.pi, math.radians(300) + 2 * beta_star(r))

    area, _ = integrate.quad(lambda r: r * span(r), scara_r_min_mm() * 1e-3, l3 + l4,
                             limit=200)
    return float(area)


def scara_area_monte_carlo(n: int, seed: int = 1) -> tuple[float, float]:
    """(area, standard error) m²: uniform points in the bounding square, reachable when a
    planar 2R branch has θ1, θ2 within ±150°."""
    l3, l4 = L3 * 1e-3, L4 * 1e-3
    rng = np.random.default_rng(seed)
    half = l3 + l4
    x, y = rng.uniform(-half, half, (2, n))
    c2 = (x * x + y * y - l3 * l3 - l4 * l4) / (2 * l3 * l4)
    inside = np.abs(c2) <= 1
    lim = math.radians(150)
    ok = np.zeros(n, dtype=bool)
    for sign in (1.0, -1.0):
        t2 = sign * np.arccos(np.clip(c2, -1, 1))
        t1 = np.arctan2(y, x) - np.arctan2(l4 * np.sin(t2), l3 + l4 * np.cos(t2))
        t1 = (t1 + math.pi) % (2 * math.pi) - math.pi
        ok |= inside & (np.abs(t1) <= lim) & (np.abs(t2) <= lim)
    p = ok.mean()
    box = (2 * half) ** 2
    return float(p * box), float(math.sqrt(p * (1 - p) / n) * box)


# ------------------------------------------------------------------ analytic radii
def test_analytic_radii_are_the_documents() -> None:
    a = analytic_radii(get_robot("scara"))
    assert a is not None and a.kind == "annulus"
    assert a.r_min * 1e3 == pytest.approx(scara_r_min_mm(), abs=1e-9)
    assert a.r_max * 1e3 == pytest.approx(L3 + L4, abs=1e-9)
    assert a.z_range is not None
    assert np.allclose(np.array(a.z_range) * 1e3, [L1_L2_L6 - 200, L1_L2_L6 - 20], atol=1e-9)
    assert a.base_span == pytest.approx(math.radians(300))
    # link 2's circles at θ1 = ±150°: centred on the elbow, radius l4
    for (x, y, radius), theta1 in zip(a.circles, (-150, 150), strict=True):
        assert np.allclose(np.array([x, y, radius]) * 1e3,
                           [L3 * math.cos(math.radians(theta1)),
                            L3 * math.sin(math.radians(theta1)), L4], atol=1e-9)
    for arm, (u, f, w) in (("anthropomorphic", ANTHRO), ("puma", PUMA)):
        a = analytic_radii(get_robot(arm))
        assert a is not None and a.kind == "spheres"
        assert a.r_max * 1e3 == pytest.approx(u + f + w, abs=1e-9)
        assert a.r_min * 1e3 == pytest.approx(math.hypot(u - w, f), abs=1e-9)
    assert analytic_radii(get_robot("puma")).centre[2] * 1e3 == pytest.approx(219.55)


def test_scara_area_closed_form_agrees_with_monte_carlo() -> None:
    area, se = scara_area_monte_carlo(400_000)
    assert abs(area - scara_area_m2()) < 4 * se


# ------------------------------------------------------------------ sampled extremes
def test_scara_sampled_radii_within_and_close_to_the_annulus() -> None:
    ws = workspace("scara")
    r_min, r_max = ws.extremes.r
    assert scara_r_min_mm() - 1e-9 <= r_min * 1e3 <= scara_r_min_mm() + 0.1
    assert L3 + L4 - 0.1 <= r_max * 1e3 <= L3 + L4 + 1e-9
    assert np.allclose(np.array(ws.extremes.z) * 1e3, [L1_L2_L6 - 200, L1_L2_L6 - 20],
                       atol=0.1)


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["anthropomorphic", "puma"])
def test_sphere_arms_reach_within_the_outer_sphere(arm: str) -> None:
    ws = workspace(arm)
    a = ws.analytic
    assert a is not None
    assert a.r_max - 1e-3 <= ws.extremes.d[1] <= a.r_max + 1e-12


@pytest.mark.parametrize(("arm", "wrist"), [("anthropomorphic", 3), ("puma", 4)])
def test_inner_sphere_holds_with_the_wrist_at_most_90_degrees(arm: str, wrist: int) -> None:
    """The document's r_min folds the wrist to 90°: with the wrist limited so, no sample
    comes closer; with the model's ±150° wrist the tool does (a documented gap)."""
    robot = get_robot(arm)
    lower, upper = robot.lower.copy(), robot.upper.copy()
    lower[wrist], upper[wrist] = -math.pi / 2, math.pi / 2
    ws = sample_workspace(robot, SAMPLES, limits=(lower, upper), resolution=0.01)
    a = ws.analytic
    assert a is not None
    assert a.r_min - 1e-9 <= ws.extremes.d[0] <= a.r_min + 0.010
    assert workspace(arm).extremes.d[0] < a.r_min - 0.04


def test_scara_top_section_is_the_annulus_cut_by_the_link2_circles() -> None:
    top = workspace("scara").top
    centres = 0.5 * (top.edges[1:] + top.edges[:-1])
    front = np.abs(centres) < math.radians(140)
    back = np.abs(centres) > math.radians(160)
    assert np.all(np.isfinite(top.r_min)) and np.all(np.isfinite(top.r_max))
    # 1° bins at the inner circle hold few samples: within 3 mm each, 1 mm on average
    assert np.all((top.r_min * 1e3 >= scara_r_min_mm() - 1e-9)
                  & (top.r_min * 1e3 < scara_r_min_mm() + 3.0))
    assert np.mean(top.r_min) * 1e3 < scara_r_min_mm() + 1.0
    assert np.all(top.r_max[front] * 1e3 > L3 + L4 - 1.0)
    # behind the θ1 limits the outer radius at azimuth φ is where β*(r) = |φ| − 150°
    nearest = np.minimum(np.abs(top.edges[1:]), np.abs(top.edges[:-1]))[back]
    expected = [optimize.brentq(lambda r, phi=phi: beta_star(r) - (phi - math.radians(150)),
                                scara_r_min_mm() * 1e-3, (L3 + L4) * 1e-3) for phi in nearest]
    gap = np.asarray(expected) - top.r_max[back]
    assert np.all((gap >= -1e-9) & (gap < 3e-3))   # inside the exact bound, sampled to 3 mm


def test_side_section_outline_bounds_the_occupied_cells() -> None:
    side = workspace("scara").side
    h = side.resolution
    occupied_r = side.r_edges[:-1][side.occupied.any(axis=1)]
    assert occupied_r.min() <= scara_r_min_mm() * 1e-3 < occupied_r.min() + h
    assert occupied_r.max() <= (L3 + L4) * 1e-3 < occupied_r.max() + h
    seg = side.outline
    assert seg.ndim == 3 and seg.shape[1:] == (2, 2) and len(seg) > 0
    lengths = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
    assert np.allclose(lengths, h)
    # a rectangle of cells: the outline is its perimeter
    assert len(seg) == 2 * (side.occupied.any(axis=1).sum() + side.occupied.any(axis=0).sum())


# ------------------------------------------------------------------ volume
@pytest.mark.slow
@pytest.mark.parametrize("arm", ["scara", "anthropomorphic", "puma"])
def test_volume_converges_between_resolutions(arm: str) -> None:
    fine, coarse = workspace(arm, 0.005).volume, workspace(arm, 0.010).volume
    assert abs(fine.value - coarse.value) <= CONVERGENCE_TOL * fine.value
    for v in (fine, coarse):
        assert v.lower <= v.value <= v.upper


@pytest.mark.parametrize("resolution", [0.005, 0.010])
def test_scara_volume_is_the_annulus_sector_area_times_the_z_range(resolution: float) -> None:
    expected = scara_area_m2() * 0.180   # z range: l5 from 20 to 200 mm
    v = workspace("scara", resolution).volume
    assert abs(v.value - expected) <= SCARA_VOLUME_TOL * expected
    assert v.lower <= expected <= v.upper


@pytest.mark.slow
def test_volume_agrees_with_plain_voxel_occupancy() -> None:
    """A plain reference: occupied 10 mm cubes of 4·2²⁰ FK samples, boundary cubes half."""
    robot = get_robot("scara")
    rng = np.random.default_rng(3)
    h = 0.010
    cells = [np.floor(robot.fk(random_q(robot, rng, 1 << 20))[:, :3, 3] / h).astype(int)
             for _ in range(4)]
    idx = np.concatenate(cells)
    lo = idx.min(axis=0)
    occ = np.zeros(idx.max(axis=0) - lo + 1, dtype=bool)
    occ[tuple((idx - lo).T)] = True
    inner = binary_erosion(occ, border_value=0)
    voxels = (inner.sum() + 0.5 * (occ.sum() - inner.sum())) * h ** 3
    assert workspace("scara").volume.value == pytest.approx(voxels, rel=0.03)


@pytest.mark.parametrize("density", [0.002, 0.05, 0.5])
def test_dilated_counts_equal_a_circular_maximum_filter(density: float) -> None:
    mask = np.random.default_rng(11).random((20, 30, 720)) < density
    for window in (1, 2, 97, 601, 720):
        reference = maximum_filter1d(mask.view(np.uint8), window, axis=2, mode="wrap")
        assert np.array_equal(dilated_counts(mask, window), reference.sum(axis=2))


def test_sampling_is_deterministic_and_reports_progress() -> None:
    calls: list[tuple[float, str]] = []
    robot = get_robot("puma")
    a = sample_workspace(robot, 200_000, seed=5, progress=lambda f, m: calls.append((f, m)))
    b = sample_workspace(robot, 200_000, seed=5)
    assert a.volume == b.volume and a.extremes == b.extremes
    assert len(calls) == math.ceil(200_000 / 65_536)
    assert calls[-1] == (1.0, "200,000 samples")
    assert a.points.shape == (100_000, 3)


def test_sampling_rejects_bad_arguments() -> None:
    robot = get_robot("scara")
    with pytest.raises(InputError, match=r"samples must be a whole number 1 \.\. 100,000,000"):
        sample_workspace(robot, 0)
    with pytest.raises(InputError, match=r"limits must be \(lower, upper\), each \(4,\)"):
        sample_workspace(robot, 10, limits=(robot.lower[:3], robot.upper[:3]))


@pytest.mark.parametrize(("kwargs", "message"), [
    # 3e9 samples ran for hours; a negative seed was numpy's ValueError; a 1e-12 m cell
    # overflowed the grid's int64 size check into numpy's "array is too big"
    ({"samples": 3_000_000_000}, r"samples must be a whole number 1 \.\. 100,000,000 \(more "
     r"would run for many minutes and change no result\); got 3000000000"),
    ({"samples": 10.5}, "samples must be a whole number"),
    ({"seed": -1}, r"seed must be a whole number ≥ 0; got -1"),
    ({"seed": 1.5}, r"seed must be a whole number ≥ 0; got 1.5"),
    ({"resolution": 1e-12}, r"resolution must be a finite number ≥ 1e-06 m \(finer cells "
     r"would not fit the grid\); got 1e-12 m"),
    ({"resolution": math.inf}, "resolution must be a finite number"),
    ({"resolution": math.nan}, "resolution must be a finite number"),
    ({"angle_resolution": 0.0}, "angle_resolution must be a finite number ≥ 1e-05 rad"),
    ({"resolution": 2e-6}, r"the workspace grid would need [\d,]+ cells, more than the "
     r"400,000,000 \(400 MB\) it may use: choose a coarser resolution"),
])
def test_sampling_bounds_the_work_it_is_asked_for(kwargs: dict[str, Any], message: str
                                                  ) -> None:
    with pytest.raises(InputError, match=message):
        sample_workspace(get_robot("scara"), **{"samples": 1000, **kwargs})


# ------------------------------------------------------------------ reach
@pytest.mark.parametrize("azimuth", [0.0, 90.0])
def test_scara_reach_at_the_outer_radius(azimuth: float) -> None:
    robot = get_robot("scara")
    u = np.array([math.cos(math.radians(azimuth)), math.sin(math.radians(azimuth)), 0.0])
    z = np.array([0.0, 0.0, 0.100])
    outside = reach(robot, u * (L3 + L4 + 1.0) * 1e-3 + z)
    assert not outside.ok and outside.q is None
    assert isinstance(outside.error, OutOfReachError)
    assert outside.reason == ("scara: target out of reach: the tool axis is 498.500 mm from "
                              "the shoulder, 1.000 mm beyond the maximum reach 497.500 mm")
    inside = reach(robot, u * (L3 + L4 - 1.0) * 1e-3 + z)
    assert inside.ok and inside.reason == "" and inside.q is not None
    assert np.allclose(robot.fk(inside.q)[:3, 3], u * (L3 + L4 - 1.0) * 1e-3 + z, atol=1e-12)


def test_scara_reach_at_the_inner_radius() -> None:
    robot = get_robot("scara")
    z = np.array([0.0, 0.0, 0.100])
    assert reach(robot, np.array([scara_r_min_mm() + 1.0, 0, 0]) * 1e-3 + z).ok
    closer = reach(robot, np.array([scara_r_min_mm() - 1.0, 0, 0]) * 1e-3 + z)
    assert not closer.ok and isinstance(closer.error, JointLimitError)
    assert "theta2" in closer.reason and "outside its limits [-150.000, 150.000]°" in closer.reason


def test_reach_of_an_orientation_a_5dof_arm_cannot_take() -> None:
    robot = get_robot("anthropomorphic")
    q = np.radians([20, 10, 30, -20, 15])
    T = robot.fk(q)
    xyz = T[:3, 3]
    exact = reach(robot, xyz, armlab.rpy_from_matrix(T[:3, :3]))
    assert exact.ok and exact.orientation_error < 1e-9
    tilted = reach(robot, xyz, armlab.rpy_from_matrix(T[:3, :3]) + np.radians([0, 0, 25]))
    assert not tilted.ok and tilted.q is not None
    assert tilted.reason.startswith("anthropomorphic: the arm cannot take the requested "
                                    "orientation: ")
    assert np.allclose(robot.fk(tilted.q)[:3, 3], xyz, atol=1e-9)


@pytest.mark.parametrize("arm", ["scara", "anthropomorphic", "puma"])
def test_reach_poses_of_random_configurations(arm: str) -> None:
    """Seeded sweep: the pose of every in-limits configuration is reachable."""
    robot = get_robot(arm)
    T = robot.fk(random_q(robot, np.random.default_rng(7), 2000))
    result = reach_poses(robot, T)
    assert result.ok and result.reachable.all() and result.index is None
    T[1234, 0, 3] += 1.0
    result = reach_poses(robot, T, t=0.01 * np.arange(2000))
    assert not result.ok and result.index == 1234 and result.reachable.sum() == 1999
    assert result.reason.startswith(f"sample 1234 (t = 12.340 s): {arm}: target out of reach")


def test_reach_trajectory() -> None:
    robot = get_robot("puma")
    traj = point_to_point(robot, robot.home, np.radians([60, 30, -40, 20, 50, 10]), 2.0)
    assert reach_trajectory(robot, traj).ok

    q = traj.q.copy()
    q[57:, 1] = math.radians(95)
    bent = sampled_motion(robot.model, traj.t, q, traj.qd, traj.qdd)
    result = reach_trajectory(robot, bent)
    assert not result.ok and result.index == 57 and result.time == pytest.approx(0.57)
    assert result.reason == ("sample 57 (t = 0.570 s): puma: theta2 = 95.000° is 5.000° "
                             "outside its limits [-90.000, 90.000]° (RX-64 with FR05-H1 "
                             "bracket)")


# ------------------------------------------------------------------ CLI
def run(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, *argv: str
        ) -> tuple[int, str, str]:
    """``armlab`` in-process, with the workspace commands registered (until cli.py lists
    cmd_workspace among its command modules)."""
    modules = cli._command_modules()
    if cmd_workspace not in modules:
        monkeypatch.setattr(cli, "_command_modules", lambda: [*modules, cmd_workspace])
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_reach(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    code, out, err = run(capsys, monkeypatch, "reach", "scara", "496.5", "0", "100")
    assert (code, err) == (0, "")
    assert out.startswith("scara: (496.5, 0, 100) mm is reachable: theta1 = ")
    code, out, err = run(capsys, monkeypatch, "reach", "scara", "498.5", "0", "100")
    assert (code, out) == (1, "")
    assert err == ("armlab: scara: target out of reach: the tool axis is 498.500 mm from the "
                   "shoulder, 1.000 mm beyond the maximum reach 497.500 mm\n")
    code, out, err = run(capsys, monkeypatch, "reach", "puma", "300", "100", "200", "--json")
    d = json.loads(out)
    assert code == 0 and d["reachable"] and len(d["q"]) == 6
    q = np.array(d["q"])
    assert np.allclose(get_robot("puma").fk(np.radians(q))[:3, 3], [0.3, 0.1, 0.2], atol=1e-9)


def test_cli_reach_orientation(capsys: pytest.CaptureFixture[str],
                               monkeypatch: pytest.MonkeyPatch) -> None:
    robot = get_robot("anthropomorphic")
    T = robot.fk(np.radians([20, 10, 30, -20, 15]))
    rpy = np.degrees(armlab.rpy_from_matrix(T[:3, :3])) + np.array([0.0, 0.0, 25.0])
    code, out, err = run(capsys, monkeypatch, "reach", "anthropomorphic",
                         *[np.format_float_positional(v, trim="0") for v in T[:3, 3] * 1e3],
                         "--rpy", *[np.format_float_positional(v, trim="0") for v in rpy])
    assert (code, out) == (1, "")
    assert err.startswith("armlab: anthropomorphic: the arm cannot take the requested "
                          "orientation: ")


def test_cli_workspace(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
                       ) -> None:
    code, out, err = run(capsys, monkeypatch, "workspace", "scara", "--samples", "300000",
                         "--json")
    assert code == 0
    assert err.splitlines()[-1].startswith("[##############################] 100.0%")
    d: dict[str, Any] = json.loads(out)
    assert d["samples"] == 300_000 and d["document"]["kind"] == "annulus"
    assert d["document"]["r_max_mm"] == pytest.approx(L3 + L4)
    assert d["document"]["r_min_mm"] == pytest.approx(scara_r_min_mm())
    assert d["document"]["r_min_mm"] <= d["sampled"]["r_mm"][0] < d["document"]["r_min_mm"] + 1
    assert d["volume"]["m3"] == pytest.approx(scara_area_m2() * 0.18, rel=0.03)
    assert d["volume"]["mm3"] == pytest.approx(d["volume"]["m3"] * 1e9)
    code, out, err = run(capsys, monkeypatch, "workspace", "puma", "--samples", "100000")
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("puma workspace: 100,000 samples in ")
    assert lines[2].split() == ["document", "sampled"]
    assert lines[3].split()[:2] == ["r_min", "215.922"]
    assert lines[4].split()[:2] == ["r_max", "610.360"]
    assert "inside the document's inner sphere" in lines[5]


def test_cli_workspace_bad_input(capsys: pytest.CaptureFixture[str],
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    code, out, err = run(capsys, monkeypatch, "workspace", "scara", "--samples", "0")
    assert (code, out) == (2, "")
    assert err == ("armlab workspace: error: argument --samples: expected a whole number ≥ 1, "
                   "got '0' (usage: armlab workspace --help)\n")
