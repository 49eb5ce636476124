"""Figures of a recording: each joint commanded against measured, over time.

Matplotlib through its object API (no pyplot, so no global backend is switched; the Agg
canvas writes PNG, the SVG one SVG), written by
:func:`armlab.trajectory.plots.plot_format`'s rule (the extension chooses the format).
Joint values are in the user's units (degrees; mm for a prismatic joint), converted here
at the edge; a joint's kind comes from the recording's own URDF
(:attr:`armlab.recording.Recorded.prismatic`), so a recording plots without its model.
Not imported by :mod:`armlab.recording` itself: matplotlib loads only when a figure is
asked for.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.figure import Figure

from armlab import units
from armlab.errors import InputError
from armlab.recording.errors import RecordingError
from armlab.recording.reader import Recorded
from armlab.trajectory.plots import plot_format

__all__ = ["plot_recording", "recording_figure", "selected_joints"]


def plot_recording(recorded: Recorded, path: str | Path, *,
                   joints: Sequence[str] | None = None, title: str | None = None) -> Path:
    """:func:`recording_figure` written to ``path`` (``.png`` or ``.svg``); the path."""
    p, fmt = plot_format(path)
    recording_figure(recorded, joints=joints, title=title).savefig(p, format=fmt, dpi=110)
    return p


def selected_joints(recorded: Recorded, joints: Sequence[str] | None) -> list[int]:
    """The indices of ``joints`` (names, in the order given; None: all) among the
    recording's; an InputError names an unknown one and the recording's joints."""
    if joints is None:
        return list(range(recorded.n))
    if not joints:
        raise InputError("joints: name at least one joint")
    out = []
    for name in joints:
        if name not in recorded.joints:
            raise InputError(f"{recorded.path}: no joint {name!r} in the recording; its "
                             f"joints: {', '.join(recorded.joints)}")
        out.append(recorded.joints.index(name))
    return list(dict.fromkeys(out))


def recording_figure(recorded: Recorded, *, joints: Sequence[str] | None = None,
                     title: str | None = None) -> Figure:
    """One panel per joint (``joints``: names, default all), stacked on a shared time
    axis (s since the recording's start): the goals sent (dashed, label "commanded")
    and the joint read (solid, "measured"; a joint not read is a gap)."""
    chosen = selected_joints(recorded, joints)
    c, m = recorded.commanded, recorded.measured
    if len(c) == 0 and len(m) == 0:
        raise RecordingError(f"{recorded.path}: no joint samples to plot (neither "
                             "commanded nor measured)")
    prismatic = recorded.prismatic
    fig = Figure(figsize=(9.5, 1.4 + 1.9 * len(chosen)), layout="constrained")
    axes = fig.subplots(len(chosen), 1, sharex=True, squeeze=False)[:, 0]
    commanded = units.joints_to_user(c.q, prismatic)
    measured = units.joints_to_user(m.q, prismatic)
    for ax, j in zip(axes, chosen, strict=True):
        unit = units.USER_LENGTH if prismatic[j] else units.USER_ANGLE
        ax.plot(c.t, commanded[:, j], "--", color="C0", lw=1.0, label="commanded")
        ax.plot(m.t, measured[:, j], color="C1", lw=1.5, label="measured")
        _panel(ax, f"{recorded.joints[j]} ({unit})")
    axes[-1].set_xlabel("time since the recording's start (s)")
    end = max(float(s.t[-1]) for s in (c, m) if len(s))
    fig.suptitle(title or f"{recorded.robot or recorded.path.name}: commanded against "
                 f"measured, {len(c)} commanded and {len(m)} measured samples over "
                 f"{end:.3f} s")
    return fig


def _panel(ax: Axes, ylabel: str) -> None:
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small")
