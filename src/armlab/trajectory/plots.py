"""Figures: a trajectory's joint positions, velocities and accelerations; the workspace.

Matplotlib through its object API (a :class:`~matplotlib.figure.Figure` saved by the Agg
canvas for PNG and the SVG one for SVG; no pyplot, so no global backend is switched);
the file's extension chooses the format. Axes are in the user's units through
:mod:`armlab.units`: degrees, deg/s, deg/s² (mm, mm/s, mm/s² for a prismatic joint).

- :func:`plot_trajectory` takes any motion (:class:`~armlab.model.motion.Motion`:
  ``t (N,)`` s, ``q, qd, qdd (N, n)`` SI and the robot's name, joint names and kinds) —
  a :class:`~armlab.trajectory.Trajectory`, a
  :class:`~armlab.trajectory.line.CartesianLine`, a
  :class:`~armlab.model.motion.SampledMotion` from arrays or a file. Three stacked
  panels, like the document's figure of its profile.
- :func:`plot_workspace` draws a :class:`~armlab.trajectory.workspace.Workspace`: the
  top (x-y) and side (r-z) views of the sampled points (hexbin, log counts), the
  sampled boundary (the polar hull; the occupied-cell outline) and the document's
  radii as circles and arcs, labelled, in mm.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from numpy.typing import NDArray

from armlab import units
from armlab.errors import InputError
from armlab.model.motion import Motion, SampledMotion
from armlab.trajectory.workspace import Workspace

__all__ = ["FORMATS", "plot_format", "plot_trajectory", "plot_workspace",
           "trajectory_figure", "workspace_figure"]

FloatArray = NDArray[np.float64]

#: file extensions and the format matplotlib writes for them
FORMATS = {".png": "png", ".svg": "svg"}


def plot_format(path: str | Path) -> tuple[Path, str]:
    """``(path, format)`` for a plot file; InputError unless it ends in .png or .svg."""
    p = Path(path)
    fmt = FORMATS.get(p.suffix.lower())
    if fmt is None:
        raise InputError(f"plot file {p}: the extension chooses the format; use one of "
                         f"{', '.join(FORMATS)}")
    return p, fmt


def plot_trajectory(motion: Motion, path: str | Path, *, title: str | None = None) -> Path:
    """:func:`trajectory_figure` written to ``path`` (``.png`` or ``.svg``); the path."""
    p, fmt = plot_format(path)
    trajectory_figure(motion, title=title).savefig(p, format=fmt, dpi=120)
    return p


def trajectory_figure(motion: Motion, *, title: str | None = None) -> Figure:
    """Position, velocity and acceleration of every joint of ``motion`` over time, three
    stacked panels sharing the time axis; a legend entry per joint with its unit."""
    m = SampledMotion.of(motion)
    fig = Figure(figsize=(9.5, 8.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    rows = (("position", m.q, ""), ("velocity", m.qd, "/s"), ("acceleration", m.qdd, "/s²"))
    for ax, (label, values, rate) in zip(axes, rows, strict=True):
        user = units.joints_to_user(values, m.prismatic)
        for j, name in enumerate(m.joint_names):
            unit = units.USER_LENGTH if m.prismatic[j] else units.USER_ANGLE
            ax.plot(m.t, user[:, j], label=f"{name} ({unit}{rate})")
        kinds = sorted({units.USER_LENGTH if p else units.USER_ANGLE for p in m.prismatic})
        ax.set_ylabel(f"{label} ({'; '.join(k + rate for k in kinds)})")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small")
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title or f"{m.robot}: {m.t.size} samples over {m.duration:.3f} s")
    return fig


def _mm(values: Any) -> FloatArray:
    return units.length_to_user(values)


def plot_workspace(ws: Workspace, path: str | Path, *, title: str | None = None) -> Path:
    """:func:`workspace_figure` written to ``path`` (``.png`` or ``.svg``); the path."""
    p, fmt = plot_format(path)
    workspace_figure(ws, title=title).savefig(p, format=fmt, dpi=110)
    return p


def workspace_figure(ws: Workspace, *, title: str | None = None) -> Figure:
    """Top (x-y) and side (r-z) views of a sampled workspace with its sampled boundary
    and the document's radii, labelled, mm; one legend for both views, below them."""
    fig = Figure(figsize=(13.0, 7.0), layout="constrained")
    top, side = fig.subplots(1, 2)
    for ax, view in ((top, _top_view), (side, _side_view)):
        view(ax, ws)
        ax.grid(True, alpha=0.3)
    labelled: dict[str, Any] = {}
    for ax in (top, side):
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            labelled.setdefault(label, handle)
    fig.legend(list(labelled.values()), list(labelled), loc="outside lower center", ncols=2,
               fontsize="small")
    mm3 = float(units.length_to_user(1.0)) ** 3
    v = ws.volume
    fig.suptitle(title or (
        f"{ws.robot} workspace: {ws.samples:,} samples; volume {v.value:.4f} m³ "
        f"({v.value * mm3:.3e} {units.USER_LENGTH}³) at "
        f"{float(_mm(v.resolution)):g} {units.USER_LENGTH} cells"))
    return fig


def _document(ws: Workspace) -> list[tuple[float, str, str]]:
    """(radius mm, colour, label) of the document's two radii."""
    a = ws.analytic
    if a is None:
        return []
    where = "about the base axis" if a.kind == "annulus" else "sphere about the shoulder"
    return [(float(_mm(r)), colour, f"document {name} = {float(_mm(r)):.1f} "
             f"{units.USER_LENGTH} ({where})")
            for r, colour, name in ((a.r_max, "tab:red", "r_max"),
                                    (a.r_min, "tab:orange", "r_min"))]


def _top_view(ax: Axes, ws: Workspace) -> None:
    pts = _mm(ws.points)
    ax.hexbin(pts[:, 0], pts[:, 1], gridsize=110, bins="log", cmap="Blues", mincnt=1,
              linewidths=0)
    centres = 0.5 * (ws.top.edges[1:] + ws.top.edges[:-1])
    cx, cy = (float(v) for v in _mm(ws.top.axis_xy))
    for radii, style, label in ((ws.top.r_max, "-", "sampled outer boundary (per 1°)"),
                                (ws.top.r_min, "--", "sampled inner boundary (per 1°)")):
        ok = np.isfinite(radii)
        r = _mm(radii[ok])
        ax.plot(cx + r * np.cos(centres[ok]), cy + r * np.sin(centres[ok]), style,
                color="black", lw=1.0, label=label)
    circle = np.linspace(0.0, 2 * math.pi, 361)
    for rr, colour, label in _document(ws):
        ax.plot(cx + rr * np.cos(circle), cy + rr * np.sin(circle), ":", color=colour,
                lw=1.6, label=label)
    for x, y, radius in (() if ws.analytic is None else ws.analytic.circles):
        x, y, rr = (float(v) for v in _mm([x, y, radius]))
        ax.plot(x + rr * np.cos(circle), y + rr * np.sin(circle), "-.", color="tab:green",
                lw=0.9, label="document: circles of link 2 at the θ1 limits")
    ax.set(xlabel=f"x ({units.USER_LENGTH})", ylabel=f"y ({units.USER_LENGTH})",
           title="top view (x-y)", aspect="equal")


def _side_view(ax: Axes, ws: Workspace) -> None:
    pts = _mm(ws.points)
    r = np.hypot(pts[:, 0] - float(_mm(ws.top.axis_xy[0])),
                 pts[:, 1] - float(_mm(ws.top.axis_xy[1])))
    ax.hexbin(r, pts[:, 2], gridsize=90, bins="log", cmap="Blues", mincnt=1, linewidths=0)
    ax.add_collection(LineCollection(list(_mm(ws.side.outline)), colors="black",
                                     linewidths=0.8, label=f"occupied-cell outline "
                                     f"({float(_mm(ws.side.resolution)):g} "
                                     f"{units.USER_LENGTH} cells)"))
    a = ws.analytic
    if a is not None and a.z_range is not None:
        z0, z1 = (float(v) for v in _mm(a.z_range))
        for rr, colour, label in _document(ws):
            ax.plot([rr, rr], [z0, z1], ":", color=colour, lw=1.6, label=label)
        for z in (z0, z1):
            ax.plot([float(_mm(a.r_min)), float(_mm(a.r_max))], [z, z], ":", color="grey",
                    lw=1.2, label=f"document z range {z0:.1f}..{z1:.1f} "
                    f"{units.USER_LENGTH} (prismatic limits)")
    elif a is not None:
        arc = np.linspace(-math.pi / 2, math.pi / 2, 181)
        zc = float(_mm(a.centre[2]))
        for rr, colour, label in _document(ws):
            ax.plot(rr * np.cos(arc), zc + rr * np.sin(arc), ":", color=colour, lw=1.6,
                    label=label)
    ax.set(xlabel=f"r, distance from the base axis ({units.USER_LENGTH})",
           ylabel=f"z ({units.USER_LENGTH})", title="side view (r-z)", aspect="equal")
