"""What the driver records while a :class:`~armlab.recording.Recording` is attached.

:meth:`armlab.bus.Arm.record` starts one on the arm's clock. From then on the driver
writes, without extra bus traffic except where said:

- every goal it sends (streamed samples, settling re-sends, holds) on
  ``/joint_states/commanded``, at the time it sends it;
- every full reading of the joints (:meth:`~armlab.bus.Arm.joints`, the settling
  reads, a GUI's measured arm) on ``/joint_states`` with its ``/tf``; while it streams,
  it reads all joints every :data:`MEASURE_PERIOD` s (on a
  Protocol 2.0 bus the one group read each tick already does: every tick);
- each move's plan on ``/planned_trajectory``;
- every device's condition (``/diagnostics``: voltage, temperature, load, error bits; one
  READ per device) when the recording starts and after each move, or on a servo error.

When the recording stops early (a nearly full disk), the driver stops the move it is
streaming at the next tick and holds the arm, as a stop request does, and raises
:class:`~armlab.bus.errors.RecordingStopped` naming the cause. A move never starts with a
recording that has stopped.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from armlab import checks
from armlab.bus.diagnostics import arm_status, diagnostic_entry
from armlab.bus.errors import BusError, UnsupportedError
from armlab.bus.link import Feature
from armlab.errors import InputError

if TYPE_CHECKING:
    from armlab.bus.arm import Arm
    from armlab.recording import Recording

__all__ = ["MEASURE_PERIOD", "record_diagnostics", "start"]

#: s between full readings while a recorded move streams on a link without a group read
#: (one READ per device each: 25 a second, as the GUI's measured arm, adds about 1.5
#: transactions a 10 ms tick to the PUMA's one)
MEASURE_PERIOD = 0.04


def start(arm: Arm, path: str | Path, **options: Any) -> Recording:
    """A new recording of ``arm`` in ``path`` (:class:`~armlab.recording.Recording`'s
    ``options``), attached: the driver writes to it until it closes."""
    if not isinstance(path, (str, os.PathLike)) or not str(path):
        raise InputError(f"path must name a new directory (a str or a Path); got "
                         f"{checks.quote(path)}")
    if arm.recording is not None and not arm.recording.closed:
        raise InputError(f"{arm.model.name}: already recording to {arm.recording.path}; "
                         "close that recording first")
    from armlab.recording import Recording  # rosbags: loaded when first recorded
    recording = Recording(path, arm.robot, clock=arm.clock.now, **_options(options))
    arm.recording = recording
    record_diagnostics(arm)
    return recording


def _options(options: dict[str, Any]) -> dict[str, Any]:
    """The recording's options checked: ``epoch_ns`` (ns, a whole number), ``reserve``
    (bytes, a whole number), ``free_space`` (a function of the path)."""
    unknown = sorted(set(options) - {"epoch_ns", "reserve", "free_space"})
    if unknown:
        raise InputError(f"record options: unknown {', '.join(unknown)} (epoch_ns, reserve, "
                         "free_space)")
    out = dict(options)
    for name in ("epoch_ns", "reserve"):
        if name in out:
            out[name] = checks.count(f"record options: {name}", out[name])
            if out[name] >= 2**63:
                raise InputError(f"record options: {name} = {out[name]} is too large")
    if "free_space" in out:
        out["free_space"] = checks.callback("record options: free_space", out["free_space"])
    return out


def record_diagnostics(arm: Arm) -> None:
    """Every device's condition into the attached recording (none: nothing read)."""
    recording = arm.recording
    if recording is None or recording.closed or not arm.can.supports(Feature.DIAGNOSTICS):
        return
    try:
        statuses = arm_status(arm)
    except (BusError, UnsupportedError):      # the move's own error says more
        return
    names = {sid: arm.model.joints[j].name
             for sid, j in zip(arm.map.servo_ids, arm.map.servo_joints, strict=True)}
    recording.diagnostics(arm.clock.now(), [
        diagnostic_entry(s, names.get(s.servo_id, "board")) for s in statuses])
