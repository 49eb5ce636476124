"""Plots: written, non-empty, valid PNG / SVG by their headers; what the figures hold."""

from __future__ import annotations

import math
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from armlab.app import cli, cmd_workspace
from armlab.errors import InputError
from armlab.model import sampled_motion
from armlab.trajectory import point_to_point
from armlab.trajectory.line import cartesian_line
from armlab.trajectory.plots import (
    plot_trajectory,
    plot_workspace,
    trajectory_figure,
    workspace_figure,
)
from armlab.trajectory.workspace import Workspace, sample_workspace
from armlab_testutils import get_robot

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

_WS: dict[str, Workspace] = {}


def ws(arm: str) -> Workspace:
    if arm not in _WS:
        _WS[arm] = sample_workspace(get_robot(arm), 200_000, keep=50_000)
    return _WS[arm]


def assert_image(path: Path) -> None:
    data = path.read_bytes()
    assert len(data) > 10_000
    if path.suffix.lower() == ".png":
        assert data.startswith(PNG_MAGIC)
        width, height = (int.from_bytes(data[16 + 4 * i:20 + 4 * i], "big") for i in range(2))
        assert width > 500 and height > 500
    else:
        assert data.lstrip().startswith(b"<?xml")
        root = ET.fromstring(data)
        assert root.tag.endswith("svg")


def scara_line():  # type: ignore[no-untyped-def]
    return cartesian_line(get_robot("scara"), np.array([0.3, 0.1, 0.1]),
                          np.array([0.1, 0.35, 0.15]), 2.0, rpy=[0, 0, math.radians(30)])


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".png", ".svg"])
def test_trajectory_plot_is_written(tmp_path: Path, suffix: str) -> None:
    path = plot_trajectory(scara_line(), tmp_path / f"line{suffix}")
    assert path == tmp_path / f"line{suffix}"
    assert_image(path)


def test_trajectory_figure_has_three_panels_with_units() -> None:
    fig = trajectory_figure(scara_line())
    axes = fig.get_axes()
    assert len(axes) == 3
    labels = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in axes]
    assert labels[0] == ["theta1 (deg)", "theta2 (deg)", "l5 (mm)", "theta3 (deg)"]
    assert labels[1] == ["theta1 (deg/s)", "theta2 (deg/s)", "l5 (mm/s)", "theta3 (deg/s)"]
    assert labels[2][2] == "l5 (mm/s²)"
    assert [ax.get_ylabel() for ax in axes] == ["position (deg; mm)", "velocity (deg/s; mm/s)",
                                                "acceleration (deg/s²; mm/s²)"]
    assert axes[2].get_xlabel() == "time (s)"
    # the plotted values are the samples in user units
    line = scara_line()
    x, y = axes[0].get_lines()[2].get_data()
    assert np.allclose(x, line.t) and np.allclose(y, line.q[:, 2] * 1e3)
    x, y = axes[1].get_lines()[0].get_data()
    assert np.allclose(y, np.degrees(line.qd[:, 0]))
    assert fig.get_suptitle() == "scara: 201 samples over 2.000 s"


@pytest.mark.slow
def test_trajectory_figure_takes_any_motion(tmp_path: Path) -> None:
    """A trajectory, a line, samples from arrays and a plain object with the motion's
    members are all plotted with their robot's joint names and units."""
    robot = get_robot("puma")
    traj = point_to_point(robot, robot.home, np.radians([60, 30, -40, 20, 50, 10]), 2.0)
    samples = sampled_motion(robot.model, traj.t, traj.q, traj.qd, traj.qdd)
    plain = types.SimpleNamespace(robot="two", t=traj.t, q=traj.q[:, :2], qd=traj.qd[:, :2],
                                  qdd=traj.qdd[:, :2], joint_names=("a", "b"),
                                  prismatic=(False, True))
    for motion, legend in ((traj, "theta6 (deg)"), (samples, "theta6 (deg)"),
                           (scara_line(), "theta3 (deg)"), (plain, "b (mm)")):
        fig = trajectory_figure(motion)
        assert fig.get_axes()[0].get_legend().get_texts()[-1].get_text() == legend
        assert fig.get_suptitle().startswith(f"{motion.robot}: ")
        x, y = fig.get_axes()[1].get_lines()[0].get_data()
        assert np.array_equal(x, motion.t) and np.allclose(y, np.degrees(motion.qd[:, 0]))
    assert [t.get_text() for t in trajectory_figure(plain).get_axes()[1].get_legend()
            .get_texts()] == ["a (deg/s)", "b (mm/s)"]
    assert_image(plot_trajectory(samples, tmp_path / "samples.svg"))
    with pytest.raises(InputError, match="has no joint_names, prismatic"):
        trajectory_figure(types.SimpleNamespace(robot="x", t=traj.t, q=traj.q, qd=traj.qd,
                                                qdd=traj.qdd))


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["scara", "anthropomorphic", "puma"])
@pytest.mark.parametrize("suffix", [".png", ".svg"])
def test_workspace_plot_is_written(tmp_path: Path, arm: str, suffix: str) -> None:
    assert_image(plot_workspace(ws(arm), tmp_path / f"{arm}{suffix}"))


def test_workspace_figure_draws_the_documents_radii() -> None:
    fig = workspace_figure(ws("scara"))
    top, side = fig.get_axes()[:2]
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == [
        "sampled outer boundary (per 1°)", "sampled inner boundary (per 1°)",
        "document r_max = 497.5 mm (about the base axis)",
        "document r_min = 128.8 mm (about the base axis)",
        "document: circles of link 2 at the θ1 limits",
        "occupied-cell outline (5 mm cells)",
        "document z range 22.5..202.5 mm (prismatic limits)"]
    x, y = top.get_lines()[2].get_data()
    assert np.allclose(np.hypot(x, y), 497.5)
    x, y = top.get_lines()[4].get_data()            # link 2 at θ1 = −150°
    assert np.allclose(np.hypot(x - 250 * math.cos(math.radians(-150)),
                                y - 250 * math.sin(math.radians(-150))), 247.5)
    assert top.get_xlabel() == "x (mm)" and side.get_xlabel().startswith("r, distance")
    puma = workspace_figure(ws("puma"))
    labels = [t.get_text() for t in puma.legends[0].get_texts()]
    assert "document r_max = 610.4 mm (sphere about the shoulder)" in labels
    x, y = puma.get_axes()[1].get_lines()[0].get_data()
    assert np.allclose(np.hypot(x, y - 219.55), 610.36)


@pytest.mark.slow
def test_plot_format_follows_the_extension(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"use one of \.png, \.svg"):
        plot_trajectory(scara_line(), tmp_path / "line.pdf")
    with pytest.raises(InputError, match=r"use one of \.png, \.svg"):
        plot_workspace(ws("scara"), tmp_path / "ws")
    assert_image(plot_trajectory(scara_line(), tmp_path / "LINE.PNG"))


@pytest.mark.slow
def test_cli_plots(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
                   tmp_path: Path) -> None:
    modules = cli._command_modules()
    if cmd_workspace not in modules:
        monkeypatch.setattr(cli, "_command_modules", lambda: [*modules, cmd_workspace])
    line_png, ws_svg = tmp_path / "line.png", tmp_path / "ws.svg"
    code = cli.main(["line", "puma", "--from-xyz", "350", "100", "200", "--to-xyz", "250",
                     "-200", "350", "--plot", str(line_png)])
    out, _ = capsys.readouterr()
    assert code == 0 and out.splitlines()[-1] == f"  plot written to {line_png}"
    assert_image(line_png)
    code = cli.main(["workspace", "anthropomorphic", "--samples", "100000", "--plot",
                     str(ws_svg)])
    out, _ = capsys.readouterr()
    assert code == 0 and out.splitlines()[-1] == f"  plot written to {ws_svg}"
    assert_image(ws_svg)
    code = cli.main(["workspace", "scara", "--samples", "1000", "--plot",
                     str(tmp_path / "no" / "such" / "dir.png")])
    _, err = capsys.readouterr()
    assert code == 2 and err.splitlines()[-1].startswith("armlab: error: cannot write the plot to ")
