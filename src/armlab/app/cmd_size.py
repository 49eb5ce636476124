"""``armlab size``: actuator sizing, in the document's terms (kgf·cm beside N·m).

``armlab size ROBOT [--payload KG] [--supply V] [--trajectory CSV] [--factor F]``: every
joint's worst holding torque over its limits, its torque at the document's horizontal
check pose and, with a trajectory (the CSV layout of
:func:`armlab.dynamics.sizing.read_trajectory_csv`), its peak torque and speed; each
against its servo at the supply voltage, with safety factors the document's way
(nominal torque) and at the supply (stall torque, and the 1/5 steady-motion advice); the
document's lumped-figure checks beside the model's; the lightest catalog servo that
meets the factor. Joint values in degrees (mm), speeds in rpm and deg/s (mm/s).
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from armlab import units
from armlab.dynamics import sizing
from armlab.model import RobotModel
from armlab.robot import load_robot

__all__ = ["format_sizing", "register", "sizing_data"]


def register(sub: Any) -> None:
    from armlab.app.cli import add_command
    p = add_command(sub, "size", "actuator sizing: holding, check-pose and trajectory "
                    "torques against each servo, safety factors, lightest servo that fits",
                    _run)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--payload", type=float, default=0.0, metavar="KG",
                   help="point mass at the tool, kg (default 0; the document's checks use "
                   "0.25)")
    p.add_argument("--supply", type=float, default=None, metavar="V",
                   help="servo supply voltage (default: the model's, 12 V)")
    p.add_argument("--trajectory", default=None, metavar="CSV",
                   help="sampled trajectory: columns t,q1..qn,qd1..qdn,qdd1..qddn in SI, "
                   "or with _deg (_mm) suffixes")
    p.add_argument("--factor", type=float, default=2.0, metavar="F",
                   help="safety factor the recommended servo must reach (default 2)")
    p.add_argument("--basis", choices=sizing.BASES, default="stall",
                   help="torque the factor is measured on: stall torque at the supply "
                   "(default), the document's nominal torque, or the steady 1/5 of stall")
    p.add_argument("--protocol", type=int, choices=(1, 2), action="append", default=None,
                   help="only recommend servos speaking this Dynamixel protocol "
                   "(repeatable; default any)")
    p.add_argument("--samples", type=int, default=4096, metavar="N",
                   help="quasi-random configurations for the worst-case search (default "
                   "4096)")


def _run(args: argparse.Namespace) -> tuple[Any, str]:
    model = load_robot(args.robot).model
    report = sizing.size_actuators(model, payload=args.payload, supply=args.supply,
                                   trajectory=args.trajectory, required_factor=args.factor,
                                   basis=args.basis, protocols=args.protocol,
                                   samples=args.samples)
    data = sizing_data(report, model)
    return data, format_sizing(data)


# --------------------------------------------------------------------------------------
# Report → JSON-able data in user units
# --------------------------------------------------------------------------------------

def _number(x: float | None) -> float | None:
    """JSON has no infinity: an unbounded factor (nothing required) is null."""
    return None if x is None or not math.isfinite(x) else float(x)


def _torque(value: float, prismatic: bool) -> dict[str, float]:
    if prismatic:
        return {"N": float(value)}
    return {"N_m": float(value),
            "kgf_cm": units.from_si(value, "kgf*cm", units.TORQUE_UNITS, "torque")}


def _speed(value: float, prismatic: bool) -> dict[str, float]:
    user = float(units.joints_to_user([value], [prismatic])[0])
    if prismatic:
        return {"mm_s": user}
    return {"deg_s": user, "rpm": value / units.speed_to_si(1.0, "rpm")}


def _grams(mass: float) -> float:
    return units.from_si(mass, "g", units.MASS_UNITS, "mass")


def _servo(s: sizing.ServoAtSupply) -> dict[str, Any]:
    return {"model": s.model, "protocol": s.protocol, "mass_g": _grams(s.mass),
            "voltage": s.voltage, "stall": _torque(s.stall_torque, False),
            "no_load_speed": _speed(s.no_load_speed, False), "extrapolated": s.extrapolated,
            "rating_source": s.rating_source, "in_voltage_range": s.in_voltage_range,
            "nominal": _torque(s.nominal_torque, False), "nominal_basis": s.nominal_basis}


def _factors(f: sizing.Factors | None) -> dict[str, Any] | None:
    if f is None:
        return None
    return {"nominal": _number(f.nominal), "stall": _number(f.stall),
            "steady": _number(f.steady), "meets_steady_advice": f.meets_steady_advice}


def _recommendation(r: sizing.Recommendation | None) -> dict[str, Any] | None:
    if r is None:
        return None
    return {"servo": None if r.servo is None else r.servo.model,
            "mass_g": None if r.servo is None else _grams(r.servo.mass),
            "protocol": None if r.servo is None else r.servo.protocol,
            "stall": None if r.servo is None else _torque(r.servo.stall_torque, False),
            "factor": _number(r.achieved), "required_factor": r.factor, "basis": r.basis,
            "candidates": [{"servo": c.servo.model, "mass_g": _grams(c.servo.mass),
                            "protocol": c.servo.protocol, "factor": _number(c.factor),
                            "meets": c.meets, "why_not": c.why_not} for c in r.candidates]}


def _joint(j: sizing.JointSizing, model: RobotModel) -> dict[str, Any]:
    p = j.prismatic
    peak = j.trajectory
    return {
        "name": j.name, "unit": "N" if p else "N·m",
        "servo": None if j.servo is None else _servo(j.servo),
        "holding": {"torque": _torque(j.holding.torque, p),
                    "q": [float(v) for v in units.joints_to_user(j.holding.q, model.prismatic)],
                    "sampled": _torque(j.holding.sampled, p),
                    "evaluated": j.holding.evaluated, "starts": j.holding.starts,
                    "agreeing": j.holding.agreeing},
        "check": None if j.check is None else _torque(j.check, p),
        "trajectory": None if peak is None else {
            "torque": _torque(peak.torque, p), "torque_time_s": peak.torque_time,
            "speed": _speed(peak.speed, p), "speed_time_s": peak.speed_time,
            "envelope": peak.envelope},
        "required": _torque(j.required, p),
        "factors": None if j.servo is None else {
            "holding": _factors(j.holding_factors), "check": _factors(j.check_factors),
            "trajectory": _factors(j.trajectory_factors)},
        "speed_factor": _number(j.speed_factor),
        "recommendation": _recommendation(j.recommendation),
    }


def _document(d: sizing.LumpedComparison) -> dict[str, Any]:
    c = d.check
    return {
        "joint": c.joint, "servo": c.servo,
        "loads": [{"what": load.what, "mass_g": _grams(load.mass),
                   "lever_mm": float(units.length_to_user(load.lever))} for load in c.loads],
        "published": _torque(c.published_torque, False),
        "published_factor": c.published_factor,
        "lumped": _torque(d.lumped_torque, False), "nominal": _torque(d.nominal_torque, False),
        "lumped_factor": d.lumped_factor,
        "model": _torque(d.model_torque, False), "model_factor": d.model_factor,
        "model_arm_mass_g": _grams(d.model_arm_mass),
        "model_arm_lever_mm": float(units.length_to_user(d.model_arm_lever)),
        "model_payload_lever_mm": float(units.length_to_user(d.model_payload_lever)),
        "reason": d.reason,
    }


def sizing_data(report: sizing.SizingReport, model: RobotModel) -> dict[str, Any]:
    """The report as JSON-able data: torques as {N_m, kgf_cm} (a prismatic joint's force
    as {N}), joint values in degrees (mm), masses in g, unbounded factors as null."""
    pose = report.check_pose
    traj = report.trajectory
    return {
        "robot": report.robot, "payload_kg": report.payload, "supply_v": report.supply,
        "gravity": report.gravity, "required_factor": report.required_factor,
        "basis": report.basis, "steady_fraction": sizing.STEADY_FRACTION,
        "check_pose": None if pose is None else {
            "q": [float(v) for v in units.joints_to_user(pose.q, model.prismatic)],
            "description": pose.description},
        "trajectory": None if traj is None else {
            "source": traj.source, "samples": int(traj.t.size),
            "duration_s": float(traj.t[-1] - traj.t[0])},
        "joints": [_joint(j, model) for j in report.joints],
        "document_checks": [_document(d) for d in report.document],
    }


# --------------------------------------------------------------------------------------
# Data → text
# --------------------------------------------------------------------------------------

def _t(value: dict[str, float] | None, width: int = 20) -> str:
    """A torque as ``kgf·cm | N·m`` (a force as ``N``), or a dash."""
    if value is None:
        return f"{'—':<{width}}"
    if "N" in value:
        return f"{value['N']:.3f} N".ljust(width)
    return f"{value['kgf_cm']:7.2f} | {value['N_m']:.3f}".ljust(width)


def _f(x: float | None) -> str:
    return "∞" if x is None else f"{x:.2f}"


def _fs(f: dict[str, Any] | None) -> str:
    if f is None:
        return f"{'—':<22}"
    return f"{_f(f['nominal'])} / {_f(f['stall'])} / {_f(f['steady'])}".ljust(22)


def _servo_lines(d: dict[str, Any]) -> list[str]:
    v = d["supply_v"]
    lines = [f"  servos at {v:g} V (stall torque is an instantaneous maximum; ROBOTIS "
             f"advises at most 1/5 of it for steady motion):",
             f"    {'joint':<8} {'servo':<11} {'stall kgf·cm | N·m':<20} {'no-load rpm':>11}  "
             f"{'nominal kgf·cm':>14}  notes"]
    for j in d["joints"]:
        s = j["servo"]
        if s is None:
            lines.append(f"    {j['name']:<8} {'board':<11} (no Dynamixel servo: driven by "
                         f"the controller board)")
            continue
        notes = [f"nominal = {s['nominal_basis']}"] if "catalog" not in s["nominal_basis"] else []
        if s["extrapolated"]:
            notes.insert(0, f"EXTRAPOLATED ({s['rating_source']})")
        if not s["in_voltage_range"]:
            notes.insert(0, "SUPPLY OUTSIDE ITS RATED RANGE")
        lines.append(f"    {j['name']:<8} {s['model']:<11} {_t(s['stall'])} "
                     f"{s['no_load_speed']['rpm']:11.1f}  {s['nominal']['kgf_cm']:14.2f}  "
                     f"{'; '.join(notes)}")
    return lines


def _torque_lines(d: dict[str, Any]) -> list[str]:
    lines = ["  required torque, kgf·cm | N·m (force in N for a prismatic joint):",
             f"    {'joint':<8} {'worst holding':<20} {'agree':>5}  {'check pose':<20} "
             f"{'trajectory peak':<20} {'peak speed':>12}"]
    for j in d["joints"]:
        h, tr = j["holding"], j["trajectory"]
        speed = "—"
        if tr is not None:
            sp = tr["speed"]
            speed = f"{sp['rpm']:.1f} rpm" if "rpm" in sp else f"{sp['mm_s']:.1f} mm/s"
        agree = f"{h['agreeing']}/{h['starts']}" if h["starts"] else "—"
        lines.append(f"    {j['name']:<8} {_t(h['torque'])} {agree:>5}  {_t(j['check'])} "
                     f"{_t(None if tr is None else tr['torque'])} {speed:>12}")
    return lines


def _factor_lines(d: dict[str, Any]) -> list[str]:
    lines = [f"  safety factors, nominal / stall at {d['supply_v']:g} V / steady (1/5 of "
             f"stall), each over the required torque (≥ 1 on steady meets the advice); "
             f"speed = no-load / peak speed; T-ω use = peak |τ|/stall + |q̇|/no-load "
             f"(≤ 1 under the servo's torque-speed line):",
             f"    {'joint':<8} {'worst holding':<22} {'check pose':<22} {'trajectory':<22} "
             f"{'speed':>6} {'T-ω use':>8}"]
    for j in d["joints"]:
        f = j["factors"]
        if f is None:
            continue
        tr = j["trajectory"]
        speed = "—" if tr is None else _f(j["speed_factor"])
        use = "—" if tr is None or tr["envelope"] is None else f"{tr['envelope']:.2f}"
        lines.append(f"    {j['name']:<8} {_fs(f['holding'])} {_fs(f['check'])} "
                     f"{_fs(f['trajectory'])} {speed:>6} {use:>8}")
    return lines


def _document_lines(d: dict[str, Any]) -> list[str]:
    if not d["document_checks"]:
        return ["  the document makes no lumped static check for this arm"]
    lines = ["  the document's static checks (weight × lever arm, 250 g payload) beside the "
             "model at the check pose:"]
    for c in d["document_checks"]:
        loads = " + ".join(f"{x['mass_g']:g} g at {x['lever_mm']:g} mm" for x in c["loads"])
        pf = "" if c["published_factor"] is None else f", factor {c['published_factor']:g}"
        lines.append(f"    {c['joint']} ({c['servo']}): document {c['published']['kgf_cm']:g} "
                     f"kgf·cm{pf}; recomputed {loads} = {c['lumped']['kgf_cm']:.3f} kgf·cm "
                     f"({c['lumped']['N_m']:.3f} N·m), factor {c['nominal']['kgf_cm']:g}/"
                     f"{c['lumped']['kgf_cm']:.3f} = {c['lumped_factor']:.3f}")
        lines.append(f"      model: {c['model']['kgf_cm']:.3f} kgf·cm ({c['model']['N_m']:.3f} "
                     f"N·m), factor {c['model_factor']:.3f}")
        lines.append(f"      why they differ: {c['reason']}")
    return lines


def _recommendation_lines(d: dict[str, Any]) -> list[str]:
    basis = {"stall": f"the stall torque at {d['supply_v']:g} V",
             "nominal": "the nominal torque (the document's way)",
             "steady": f"the steady-motion 1/5 of the stall torque at {d['supply_v']:g} V"}
    lines = [f"  lightest catalog servo with factor ≥ {d['required_factor']:g} on "
             f"{basis[d['basis']]} against the governing torque (worst holding or "
             f"trajectory peak):"]
    for j in d["joints"]:
        r = j["recommendation"]
        if r is None:
            continue
        now = j["servo"]["model"]
        if r["servo"] is None:
            pick = "NONE in the catalog"
        else:
            keep = " (keep)" if r["servo"] == now else f" (now {now})"
            pick = (f"{r['servo']}{keep}: {r['mass_g']:g} g, Protocol {r['protocol']}.0, "
                    f"factor {_f(r['factor'])}")
        lines.append(f"    {j['name']:<8} governing {_t(j['required']).strip()} → {pick}")
    return lines


def format_sizing(d: dict[str, Any]) -> str:
    """The sizing data as a terminal report."""
    lines = [f"{d['robot']}: actuator sizing, payload {d['payload_kg']:g} kg, supply "
             f"{d['supply_v']:g} V, g = {d['gravity']:g} m/s²"]
    pose = d["check_pose"]
    if pose is None:
        lines.append("  no check pose for this arm")
    else:
        lines.append(f"  check pose (the document's \"arm horizontal\"): "
                     f"{', '.join(f'{v:g}' for v in pose['q'])}")
        lines.append(f"    {pose['description']}")
    if d["trajectory"] is not None:
        tr = d["trajectory"]
        lines.append(f"  trajectory: {tr['source']}, {tr['samples']} samples over "
                     f"{tr['duration_s']:g} s")
    lines += _servo_lines(d) + _torque_lines(d) + _factor_lines(d)
    lines += _document_lines(d) + _recommendation_lines(d)
    h = d["joints"][0]["holding"]
    lines.append(f"  worst holding torque: max |C_j| over the joint limits, from "
                 f"{h['evaluated']} configurations (Sobol sequence, box corners, named poses, "
                 f"check pose) refined with L-BFGS-B; 'agree' counts the refinements that "
                 f"reached the best")
    return "\n".join(lines)
