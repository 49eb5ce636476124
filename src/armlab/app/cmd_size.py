"""``armlab size``: actuator sizing, in the document's terms (kgf·cm beside N·m).

``armlab size ROBOT [--payload KG] [--supply V] [--trajectory CSV [--simulate]] [--factor
F]``: every
joint's worst holding torque over its limits, its torque at the document's horizontal
check pose and, with a trajectory (the CSV layout of
:func:`armlab.model.read_motion_csv`), its peak torque and speed; each
against its servo at the supply voltage, with safety factors the document's way
(nominal torque) and at the supply (stall torque, and the 1/5 steady-motion advice); the
document's lumped-figure checks beside the model's; the lightest catalog servo that
meets the factor. ``--simulate`` also follows the trajectory on the simulated arm
(:func:`armlab.app.simulation.simulate_motion`: the servos' own position control, on
armlab's plant) and puts each joint's simulated peak torque beside the estimate. Joint
values in degrees (mm), speeds in rpm and deg/s (mm/s).
"""

from __future__ import annotations

import argparse

import numpy as np

from armlab.app.cli import Count, Number, Subcommands, add_command
from armlab.app.sizing_results import (
    FactorSet,
    SimulationInfo,
    Sizing,
    Speed,
    Torque,
    sizing_data,
)
from armlab.dynamics import sizing
from armlab.errors import InputError
from armlab.model import RobotModel, SampledMotion
from armlab.robot import load_robot

__all__ = ["format_sizing", "register"]


def register(sub: Subcommands) -> None:
    p = add_command(sub, "size", _run)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--payload", type=Number("kg", "non-negative"), default=0.0, metavar="KG",
                   help="point mass at the tool, kg (default 0; the document's checks use "
                   "0.25)")
    p.add_argument("--supply", type=Number("V", "positive"), default=None, metavar="V",
                   help="servo supply voltage (default: the model's, 12 V)")
    p.add_argument("--trajectory", default=None, metavar="CSV",
                   help="sampled trajectory: columns t,q1..qn,qd1..qdn,qdd1..qddn in SI, "
                   "or with _deg (_mm) suffixes")
    p.add_argument("--factor", type=Number("", "positive"), default=2.0, metavar="F",
                   help="safety factor the recommended servo must reach (default 2)")
    p.add_argument("--basis", choices=sizing.BASES, default="stall",
                   help="torque the factor is measured on: stall torque at the supply "
                   "(default), the document's nominal torque, or the steady 1/5 of stall")
    p.add_argument("--protocol", type=int, choices=(1, 2), action="append", default=None,
                   help="only recommend servos speaking this Dynamixel protocol "
                   "(repeatable; default any)")
    p.add_argument("--samples", type=Count(1), default=4096, metavar="N",
                   help="quasi-random configurations for the worst-case search (default "
                   "4096)")
    p.add_argument("--simulate", action="store_true",
                   help="also follow the --trajectory on the simulated arm (its servos' "
                   "own position control) and show the simulated peak torques beside the "
                   "estimate")


def _run(args: argparse.Namespace) -> tuple[Sizing, str]:
    if args.simulate and args.trajectory is None:
        raise InputError("--simulate follows the move that --trajectory CSV gives: name "
                         "one (armlab traj ... --csv FILE writes it)")
    model = load_robot(args.robot).model
    report = sizing.size_actuators(model, payload=args.payload, supply=args.supply,
                                   trajectory=args.trajectory, required_factor=args.factor,
                                   basis=args.basis, protocols=args.protocol,
                                   samples=args.samples)
    peaks, info = None, None
    if args.simulate and report.trajectory is not None:
        peaks, info = _simulated_peaks(model, report.trajectory, args)
    data = sizing_data(report, model, peaks, info)
    return data, format_sizing(data)


def _simulated_peaks(model: RobotModel, motion: SampledMotion, args: argparse.Namespace
                     ) -> tuple[list[float], SimulationInfo]:
    """Each joint's peak |τ| following ``motion`` on the simulated arm, and how it ran."""
    from armlab.app.simulation import DT, settled, simulate_motion
    tracking = simulate_motion(model, settled(model, motion, 0.0), payload=args.payload,
                               supply=args.supply)
    peaks = [float(v) for v in np.max(np.abs(tracking.tau), axis=0)]
    return peaks, SimulationInfo("own", "none", DT)


# --------------------------------------------------------------------------------------
# Data → text
# --------------------------------------------------------------------------------------

def _t(value: Torque | None, width: int = 20) -> str:
    """A torque as ``kgf·cm | N·m`` (a force as ``N``), or a dash."""
    if value is None:
        return f"{'—':<{width}}"
    if value.N is not None:
        return f"{value.N:.3f} N".ljust(width)
    return f"{value.kgf_cm:7.2f} | {value.N_m:.3f}".ljust(width)


def _f(x: float | None) -> str:
    return "∞" if x is None else f"{x:.2f}"


def _fs(f: FactorSet | None) -> str:
    if f is None:
        return f"{'—':<22}"
    return f"{_f(f.nominal)} / {_f(f.stall)} / {_f(f.steady)}".ljust(22)


def _speed_text(s: Speed) -> str:
    return f"{s.mm_s:.1f} mm/s" if s.mm_s is not None else f"{s.deg_s:.1f} deg/s"


def _actuator_lines(d: Sizing) -> list[str]:
    """Each generic actuator's effort against the governing torque (worst holding or
    trajectory peak) and its velocity against the peak speed: ok, or short by how much."""
    rows = [(j, j.actuator) for j in d.joints if j.actuator is not None]
    if not rows:
        return []
    lines = ["  generic actuators: effort against the governing torque (worst holding or "
             "trajectory peak), velocity against the peak speed:"]
    for j, a in rows:
        notes = []
        if a.effort is None:
            notes.append("no effort given")
        elif a.torque_short is not None and (a.torque_short.N or a.torque_short.N_m):
            notes.append(f"TOO WEAK by {_t(a.torque_short).strip()}")
        else:
            notes.append(f"torque ok (factor {_f(a.factor)})")
        if a.speed_short is not None:
            short = a.speed_short.mm_s or a.speed_short.deg_s
            notes.append(f"TOO SLOW by {_speed_text(a.speed_short)}" if short
                         else "speed ok")
        effort = "—" if a.effort is None else _t(a.effort).strip()
        velocity = "—" if a.velocity is None else _speed_text(a.velocity)
        lines.append(f"    {j.name:<8} effort {effort}, velocity {velocity}, governing "
                     f"{_t(j.required).strip()}: {'; '.join(notes)}")
    return lines


def _servo_lines(d: Sizing) -> list[str]:
    if d.supply_v is None:
        return []
    v = d.supply_v
    lines = [f"  servos at {v:g} V (stall torque is an instantaneous maximum; ROBOTIS "
             f"advises at most 1/5 of it for steady motion):",
             f"    {'joint':<8} {'servo':<11} {'stall kgf·cm | N·m':<20} {'no-load rpm':>11}  "
             f"{'nominal kgf·cm':>14}  notes"]
    for j in d.joints:
        s = j.servo
        if s is None and j.actuator is not None:
            continue
        if s is None:
            lines.append(f"    {j.name:<8} {'board':<11} (no Dynamixel servo: driven by "
                         f"the controller board)")
            continue
        notes = [f"nominal = {s.nominal_basis}"] if "catalog" not in s.nominal_basis else []
        if s.extrapolated:
            notes.insert(0, f"EXTRAPOLATED ({s.rating_source})")
        if not s.in_voltage_range:
            notes.insert(0, "SUPPLY OUTSIDE ITS RATED RANGE")
        lines.append(f"    {j.name:<8} {s.model:<11} {_t(s.stall)} "
                     f"{s.no_load_speed.rpm:11.1f}  {s.nominal.kgf_cm:14.2f}  "
                     f"{'; '.join(notes)}")
    return lines


def _torque_lines(d: Sizing) -> list[str]:
    simulated = d.simulation is not None
    lines = ["  required torque, kgf·cm | N·m (force in N for a prismatic joint):",
             f"    {'joint':<8} {'worst holding':<20} {'agree':>5}  {'check pose':<20} "
             f"{'trajectory peak':<20} {'peak speed':>12}"
             + (f"  {'simulated peak':<20}" if simulated else "")]
    for j in d.joints:
        h, tr = j.holding, j.trajectory
        speed = "—"
        if tr is not None:
            sp = tr.speed
            speed = f"{sp.rpm:.1f} rpm" if sp.rpm is not None else f"{sp.mm_s:.1f} mm/s"
        agree = f"{h.agreeing}/{h.starts}" if h.starts else "—"
        lines.append(f"    {j.name:<8} {_t(h.torque)} {agree:>5}  {_t(j.check)} "
                     f"{_t(None if tr is None else tr.torque)} {speed:>12}"
                     + (f"  {_t(j.simulated)}" if simulated else ""))
    if d.simulation is not None:
        s = d.simulation
        lines.append(f"    simulated peak: the trajectory followed on the simulated arm "
                     f"({s.engine} plant, step {s.dt_s:g} s, control {s.control}: the "
                     f"servos' own position control, friction and lag included)")
    return lines


def _factor_lines(d: Sizing) -> list[str]:
    if all(j.factors is None for j in d.joints):
        return []
    lines = [f"  safety factors, nominal / stall at {d.supply_v:g} V / steady (1/5 of "
             f"stall), each over the required torque (≥ 1 on steady meets the advice); "
             f"speed = no-load / peak speed; T-ω use = peak |τ|/stall + |q̇|/no-load "
             f"(≤ 1 under the servo's torque-speed line):",
             f"    {'joint':<8} {'worst holding':<22} {'check pose':<22} {'trajectory':<22} "
             f"{'speed':>6} {'T-ω use':>8}"]
    for j in d.joints:
        f = j.factors
        if f is None:
            continue
        tr = j.trajectory
        speed = "—" if tr is None else _f(j.speed_factor)
        use = "—" if tr is None or tr.envelope is None else f"{tr.envelope:.2f}"
        lines.append(f"    {j.name:<8} {_fs(f.holding)} {_fs(f.check)} "
                     f"{_fs(f.trajectory)} {speed:>6} {use:>8}")
    return lines


def _document_lines(d: Sizing) -> list[str]:
    if not d.document_checks:
        return ["  the document makes no lumped static check for this arm"]
    lines = ["  the document's static checks (weight × lever arm, 250 g payload) beside the "
             "model at the check pose:"]
    for c in d.document_checks:
        loads = " + ".join(f"{x.mass_g:g} g at {x.lever_mm:g} mm" for x in c.loads)
        pf = "" if c.published_factor is None else f", factor {c.published_factor:g}"
        lines.append(f"    {c.joint} ({c.servo}): document {c.published.kgf_cm:g} "
                     f"kgf·cm{pf}; recomputed {loads} = {c.lumped.kgf_cm:.3f} kgf·cm "
                     f"({c.lumped.N_m:.3f} N·m), factor {c.nominal.kgf_cm:g}/"
                     f"{c.lumped.kgf_cm:.3f} = {c.lumped_factor:.3f}")
        lines.append(f"      model: {c.model.kgf_cm:.3f} kgf·cm ({c.model.N_m:.3f} "
                     f"N·m), factor {c.model_factor:.3f}")
        lines.append(f"      why they differ: {c.reason}")
    return lines


def _recommendation_lines(d: Sizing) -> list[str]:
    if all(j.recommendation is None for j in d.joints):
        return []
    basis = {"stall": f"the stall torque at {d.supply_v:g} V",
             "nominal": "the nominal torque (the document's way)",
             "steady": f"the steady-motion 1/5 of the stall torque at {d.supply_v:g} V"}
    lines = [f"  lightest catalog servo with factor ≥ {d.required_factor:g} on "
             f"{basis[d.basis]} against the governing torque (worst holding or "
             f"trajectory peak):"]
    for j in d.joints:
        r = j.recommendation
        if r is None:
            continue
        now = None if j.servo is None else j.servo.model
        if r.servo is None:
            pick = "NONE in the catalog"
        else:
            keep = " (keep)" if r.servo == now else f" (now {now})"
            pick = (f"{r.servo}{keep}: {r.mass_g:g} g, Protocol {r.protocol}.0, "
                    f"factor {_f(r.factor)}")
        lines.append(f"    {j.name:<8} governing {_t(j.required).strip()} → {pick}")
    return lines


def format_sizing(d: Sizing) -> str:
    """The sizing data as a terminal report."""
    supply = "" if d.supply_v is None else f", supply {d.supply_v:g} V"
    lines = [f"{d.robot}: actuator sizing, payload {d.payload_kg:g} kg{supply}, "
             f"g = {d.gravity:g} m/s²"]
    pose = d.check_pose
    if pose is None:
        lines.append("  no check pose for this arm")
    else:
        lines.append(f"  check pose (the document's \"arm horizontal\"): "
                     f"{', '.join(f'{v:g}' for v in pose.q)}")
        lines.append(f"    {pose.description}")
    if d.trajectory is not None:
        tr = d.trajectory
        lines.append(f"  trajectory: {tr.source}, {tr.samples} samples over "
                     f"{tr.duration_s:g} s")
    lines += _servo_lines(d) + _torque_lines(d) + _actuator_lines(d) + _factor_lines(d)
    lines += _document_lines(d) + _recommendation_lines(d)
    h = d.joints[0].holding
    lines.append(f"  worst holding torque: max |C_j| over the joint limits, from "
                 f"{h.evaluated} configurations (Sobol sequence, box corners, named poses, "
                 f"check pose) refined with L-BFGS-B; 'agree' counts the refinements that "
                 f"reached the best")
    return "\n".join(lines)
