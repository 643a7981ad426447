"""Simulate a robot: one jump of the OLYMPUS biped (paper protocol or max-effort), or any
robot standing or squat-jumping.

Without --robot: the OLYMPUS biped on the vertical rail with its hips locked (the paper's
setting); with --forward-deg it is on a pitch-locked planar gantry and pushes along a line
that many degrees behind the vertical. Losses: the calibrated LossModel (trajopt/sim/loss_fit.json)
unless --loss. --protocol stand or squat-jump run the generic protocols
(trajopt.sim.generic_protocols) on it.

With --robot ROBOT (.urdf with trajopt elements, .yaml side file or .xml MJCF): --protocol
stand (PD hold of the nominal posture after a drop from --drop-height) or squat-jump (squat by
--squat-fraction of each joint's range, then a saturated push). Losses: LossModel() defaults
unless --loss (the calibration was fitted to OLYMPUS); motors saturate at each actuator's
peak_torque_nm from the description.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from trajopt.cli import UsageError, WorkFailed
from trajopt.paths import exclusive, output_path, trajectory_output

HELP = "simulate a jump (paper protocol, max-effort, squat-jump) or a stand and print its metrics"
PAPER_PROTOCOLS = ("paper", "max-effort")
GENERIC_PROTOCOLS = ("stand", "squat-jump")
PAPER_DEFAULTS = {"torque_limit": None, "squat_deg": 120.0, "spring": 435.0, "forward_deg": 0.0}

JSON_KEYS = (
    "apex_body_height_m",
    "paw_clearance_m",
    "liftoff_time_s",
    "liftoff_velocity_m_s",
    "max_closure_residual_m",
    "wall_time_s",
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--robot",
        metavar="ROBOT",
        help="robot file (.urdf, .yaml side file, .xml MJCF); default: the OLYMPUS rail biped",
    )
    parser.add_argument(
        "--protocol",
        choices=PAPER_PROTOCOLS + GENERIC_PROTOCOLS,
        help="paper, max-effort (OLYMPUS biped only), stand, squat-jump "
        "(default: paper; with --robot: stand)",
    )
    parser.add_argument(
        "--torque-limit",
        type=float,
        metavar="NM",
        help="paper protocols: motor torque saturation in Nm, (0, peak] (default: the peak)",
    )
    parser.add_argument(
        "--squat-deg",
        type=float,
        metavar="DEG",
        help="paper protocols: squat angle theta in deg, (17.5, 120] (default 120)",
    )
    parser.add_argument(
        "--spring",
        type=float,
        metavar="N_PER_M",
        help="OLYMPUS biped: equivalent knee spring stiffness in N/m, >= 0 (default 435)",
    )
    parser.add_argument(
        "--gravity",
        default="earth",
        metavar="G",
        help="earth, mars, moon or a number in m/s^2 (default earth)",
    )
    parser.add_argument(
        "--forward-deg",
        type=float,
        metavar="DEG",
        help="paper protocols: forward jump push line angle from vertical, [0, 60) (default 0)",
    )
    parser.add_argument(
        "--drop-height",
        type=float,
        default=0.05,
        metavar="M",
        help="stand, squat-jump: lowest contact above the ground at the start, [0, 10] m "
        "(default 0.05)",
    )
    parser.add_argument(
        "--squat-fraction",
        type=float,
        default=0.5,
        metavar="F",
        help="squat-jump: squat depth as a fraction of each joint's range from nominal, (0, 1) "
        "(default 0.5)",
    )
    parser.add_argument(
        "--push",
        choices=("setpoint", "max-effort"),
        default="setpoint",
        help="squat-jump: setpoint step to nominal (the paper's) or full torque until lift-off",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=2.0,
        metavar="S",
        help="stand: simulated time in s, (0.6, 60] (default 2)",
    )
    parser.add_argument("--loss", metavar="FILE", help="loss model JSON (default: calibrated)")
    parser.add_argument(
        "--one-leg",
        action="store_true",
        help="simulate the equivalent one-leg rail rig (vertical only, faster)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--out", metavar="FILE", help="save the trajectory (FILE.npz + FILE.json)")
    parser.add_argument("--html", metavar="OUT.html", help="write a meshcat replay page")


def _check(args) -> float:
    from trajopt.model.convention import MAX_SQUAT_DEG, NOMINAL_THETA_DEG
    from trajopt.sim.protocol import PEAK_TORQUE_NM
    from trajopt.units import gravity_m_s2

    if args.protocol is None:
        args.protocol = "stand" if args.robot else "paper"
    generic = args.protocol in GENERIC_PROTOCOLS
    if args.robot and not generic:
        raise UsageError(
            f"--protocol {args.protocol} is the OLYMPUS paper's squat-angle protocol: with "
            f"--robot use {' or '.join(GENERIC_PROTOCOLS)}"
        )
    for key in ("torque_limit", "squat_deg", "forward_deg") + (("spring",) if args.robot else ()):
        if generic and getattr(args, key) is not None:
            what = "--robot" if key == "spring" else f"--protocol {args.protocol}"
            raise UsageError(
                f"--{key.replace('_', '-')} does not apply to {what} (stand and squat-jump "
                "saturate each motor at its peak_torque_nm; --squat-fraction sets the squat)"
            )
    if generic and args.one_leg:
        raise UsageError(f"--one-leg is for the paper protocols, not {args.protocol}")
    if not (math.isfinite(args.drop_height) and 0.0 <= args.drop_height <= 10.0):
        raise UsageError(f"--drop-height must be in [0, 10] m, got {args.drop_height}")
    if not (math.isfinite(args.squat_fraction) and 0.0 < args.squat_fraction < 1.0):
        raise UsageError(f"--squat-fraction must be in (0, 1), got {args.squat_fraction}")
    if not (math.isfinite(args.duration) and 0.6 < args.duration <= 60.0):
        raise UsageError(f"--duration must be in (0.6, 60] s, got {args.duration}")
    for key, value in PAPER_DEFAULTS.items():
        if getattr(args, key) is None:
            setattr(args, key, PEAK_TORQUE_NM if key == "torque_limit" else value)
    peak = PEAK_TORQUE_NM
    if not (math.isfinite(args.torque_limit) and 0.0 < args.torque_limit <= peak):
        raise UsageError(f"--torque-limit must be in (0, {peak}] Nm, got {args.torque_limit}")
    if not (math.isfinite(args.squat_deg) and NOMINAL_THETA_DEG < args.squat_deg <= MAX_SQUAT_DEG):
        raise UsageError(
            f"--squat-deg must be in ({NOMINAL_THETA_DEG}, {MAX_SQUAT_DEG:g}] deg, got {args.squat_deg}"
        )
    if not (math.isfinite(args.spring) and 0.0 <= args.spring <= 1e5):
        raise UsageError(f"--spring must be in [0, 1e5] N/m, got {args.spring}")
    if not (math.isfinite(args.forward_deg) and 0.0 <= args.forward_deg < 60.0):
        raise UsageError(f"--forward-deg must be in [0, 60) deg, got {args.forward_deg}")
    if args.one_leg and args.forward_deg > 0.0:
        raise UsageError("--one-leg is for vertical rail jumps; drop it with --forward-deg")
    try:
        return gravity_m_s2(args.gravity)
    except ValueError as exc:
        raise UsageError(f"--gravity: {exc}") from None


def run(args: argparse.Namespace) -> int:
    g = _check(args)
    out_path = None if args.out is None else trajectory_output(args.out, "--out")
    if args.html is not None:
        output_path(args.html, "--html", (".html", ".htm"))
    if out_path is None:
        return _simulate(args, g, None)
    with exclusive(out_path, "--out"):
        return _simulate(args, g, out_path)


def _simulate(args: argparse.Namespace, g: float, out_path) -> int:
    """Simulate, check that the jump's events happened within the run, save and print."""
    from trajopt.sim.losses import LossModel
    from trajopt.sim.protocol import paper_params, simulate_jump

    if args.loss:
        loss = LossModel.calibrated(args.loss)
    elif args.robot:
        loss = LossModel()
    else:
        loss = LossModel.calibrated()
    base = "planar" if args.forward_deg > 0.0 else "rail"

    def progress(t, total):
        if not args.json:
            print(f"\r  simulated {t:5.2f} s", end="", file=sys.stderr, flush=True)

    if args.protocol in GENERIC_PROTOCOLS:
        return _run_generic(args, g, loss, progress, out_path)
    traj = simulate_jump(
        paper_params(args.spring, base=base),
        args.torque_limit,
        args.squat_deg,
        g,
        loss,
        protocol=args.protocol,
        forward_deg=args.forward_deg,
        use_symmetry=args.one_leg,
        progress=progress,
    )
    if not args.json:
        print(file=sys.stderr)
    traj.metadata["label"] = (
        f"{args.protocol} {args.torque_limit:g} Nm {args.squat_deg:g} deg k {args.spring:g}"
    )
    m = traj.metrics
    _check_apex(traj, g)
    out = {k: m.get(k) for k in JSON_KEYS}
    for key in ("distance_m", "apogee_m"):
        if key in m:
            out[key] = m[key]
    out.update(
        {
            "lifted_off": m["lifted_off"],
            "landed": m["landed"],
            "squat_reached_deg": m["squat_reached_deg"],
            "events": traj.events,
            "protocol": args.protocol,
            "torque_limit_nm": args.torque_limit,
            "squat_deg": args.squat_deg,
            "spring_n_per_m": args.spring,
            "gravity_m_s2": g,
            "forward_deg": args.forward_deg,
        }
    )
    _save(args, traj, out, out_path)
    if args.json:
        print(json.dumps(out, sort_keys=True))
        return 0
    if not m["lifted_off"]:
        print("no lift-off: the robot did not leave the ground within 1 s of the jump command")
        return 0
    print(f"apex (body reference) : {m['apex_body_height_m']:.3f} m")
    print(f"paw clearance         : {m['paw_clearance_m']:.3f} m")
    print(
        f"lift-off              : t = {m['liftoff_time_s']:.3f} s, {m['liftoff_velocity_m_s']:.3f} m/s"
    )
    if "distance_m" in m:
        print(f"distance / apogee     : {m['distance_m']:.3f} m / {m['apogee_m']:.3f} m")
    print(f"squat reached         : {m['squat_reached_deg']:.1f} deg")
    return _print_tail(m, out)


def _check_apex(traj, g: float) -> None:
    """A run that lifted off must have reached its apex (else the work failed)."""
    if traj.metrics["lifted_off"] and not traj.metrics["apex_reached"]:
        z, t = traj.series["body_height_m"], traj.t
        rise = (z[-1] - z[-2]) / (t[-1] - t[-2]) if len(t) > 1 else float("nan")
        raise WorkFailed(
            f"the simulation ended at t = {t[-1]:.2f} s before the apex (body at "
            f"{z[-1]:.2f} m, still rising at {rise:.2f} m/s): at {g:g} m/s^2 the flight outlasts "
            "the run; nothing saved"
        )


def _save(args, traj, out: dict, out_path, robot=None) -> None:
    """--out (checked: `out_path`) and --html of a finished run (their paths go into `out`)."""
    if out_path is not None:
        out["trajectory"] = str(traj.save(out_path))
    if args.html:
        try:
            from trajopt.viz.replay import write_html
        except ImportError as exc:  # the viewer is optional
            raise UsageError(f"--html needs trajopt.viz.replay: {exc}") from None
        robots = None if robot is None else (robot,)
        out["html"] = str(write_html(traj, args.html, robots=robots))


GENERIC_KEYS = {
    "stand": (
        "stands",
        "weight_n",
        "contact_force_sum_n",
        "contact_force_weight_ratio",
        "body_height_m",
        "body_height_range_m",
        "posture_error_rad",
    ),
    "squat-jump": (
        "squat_fraction",
        "squat_reached_fraction",
        "push",
        "body_nominal_height_m",
        "body_min_height_m",
        "torque_limits_nm",
    ),
}


def _run_generic(args, g: float, loss, progress, out_path) -> int:
    """`stand` or `squat-jump` on --robot (or the OLYMPUS rail biped without it)."""
    from trajopt.sim.generic_protocols import squat_jump, stand
    from trajopt.sim.simulator import SimulationError

    if args.robot:
        from trajopt.model.load import load_robot

        robot = load_robot(args.robot)
    else:
        from trajopt.sim.protocol import build_sim_robot, paper_params

        robot = build_sim_robot(paper_params(args.spring))
    try:
        if args.protocol == "stand":
            traj = stand(robot, g, args.drop_height, args.duration, loss, progress=progress)
        else:
            traj = squat_jump(
                robot, g, args.squat_fraction, args.drop_height, args.push, loss,
                progress=progress,
            )  # fmt: skip
    except SimulationError as exc:
        if not args.json:
            print(file=sys.stderr)
        print(f"error: simulation of {robot.name!r} failed: {exc}", file=sys.stderr)
        return 1
    if not args.json:
        print(file=sys.stderr)
    traj.metadata["label"] = f"{robot.name} {args.protocol}"
    m = traj.metrics
    if args.protocol == "squat-jump":
        _check_apex(traj, g)
    out = {k: m.get(k) for k in JSON_KEYS}
    for key in ("distance_m", "apogee_m", *GENERIC_KEYS[args.protocol]):
        if key in m:
            out[key] = m[key]
    out.update(
        {
            "lifted_off": m["lifted_off"],
            "landed": m["landed"],
            "events": traj.events,
            "protocol": args.protocol,
            "robot": robot.name,
            "description_file": traj.metadata.get("description_file"),
            "gravity_m_s2": g,
            "drop_height_m": args.drop_height,
        }
    )
    _save(args, traj, out, out_path, robot)
    if args.json:
        print(json.dumps(out, sort_keys=True))
        return 0
    print(f"robot                 : {robot.name} ({args.protocol}, g = {g:g} m/s^2)")
    if args.protocol == "stand":
        print(f"stands                : {m['stands']}")
        print(
            f"contact forces        : {m['contact_force_sum_n']:.3f} N for a weight of "
            f"{m['weight_n']:.3f} N (ratio {m['contact_force_weight_ratio']:.5f})"
        )
        print(
            f"body height           : {m['body_height_m']:.4f} m "
            f"(range {m['body_height_range_m']:.2e} m over the last {m['settle_window_s']:g} s)"
        )
    elif not m["lifted_off"]:
        print("no lift-off: the robot did not leave the ground within 1 s of the jump command")
    else:
        print(f"apex (base frame)     : {m['apex_body_height_m']:.3f} m")
        print(f"contact clearance     : {m['paw_clearance_m']:.3f} m")
        print(f"lift-off              : t = {m['liftoff_time_s']:.3f} s")
        print(f"squat reached         : {m['squat_reached_fraction']:.3f} of the range")
    return _print_tail(m, out)


def _print_tail(m: dict, out: dict) -> int:
    """The closing lines of a run's text report."""
    print(f"max closure residual  : {m['max_closure_residual_m']:.2e} m")
    print(f"wall time             : {m['wall_time_s']:.2f} s")
    for key in ("trajectory", "html"):
        if key in out:
            print(f"{key:22s}: {out[key]}")
    return 0
