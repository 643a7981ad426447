"""Simulate one jump of the OLYMPUS biped with the paper's protocol or the max-effort heuristic.

The biped is on the vertical rail with its hips locked (the paper's setting); with
--forward-deg it is on a pitch-locked planar gantry and pushes along a line that many degrees
behind the vertical. Losses: the calibrated LossModel (results/loss_fit.json) unless --loss.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from trajopt.cli import UsageError, WorkFailed
from trajopt.paths import exclusive, output_path, trajectory_output

HELP = "simulate one jump (paper protocol or max-effort) and print its metrics"

JSON_KEYS = (
    "apex_body_height_m",
    "paw_clearance_m",
    "liftoff_time_s",
    "liftoff_velocity_m_s",
    "max_closure_residual_m",
    "wall_time_s",
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--protocol", choices=("paper", "max-effort"), default="paper")
    parser.add_argument(
        "--torque-limit",
        type=float,
        default=24.8,
        metavar="NM",
        help="motor torque saturation in Nm, (0, 24.8] (default 24.8)",
    )
    parser.add_argument(
        "--squat-deg",
        type=float,
        default=120.0,
        metavar="DEG",
        help="squat angle theta in deg, (17.5, 120] (default 120)",
    )
    parser.add_argument(
        "--spring",
        type=float,
        default=435.0,
        metavar="N_PER_M",
        help="equivalent knee spring stiffness in N/m, >= 0 (default 435)",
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
        default=0.0,
        metavar="DEG",
        help="forward jump: push line angle from vertical, [0, 60) (default 0)",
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
    from trajopt.units import gravity_m_s2

    peak = 24.8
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
    else:
        loss = LossModel.calibrated()
    base = "planar" if args.forward_deg > 0.0 else "rail"

    def progress(t, total):
        if not args.json:
            print(f"\r  simulated {t:5.2f} s", end="", file=sys.stderr, flush=True)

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
    if m["lifted_off"] and not m["apex_reached"]:
        z, t = traj.series["body_height_m"], traj.t
        rise = (z[-1] - z[-2]) / (t[-1] - t[-2]) if len(t) > 1 else float("nan")
        raise WorkFailed(
            f"the simulation ended at t = {t[-1]:.2f} s before the apex (body at "
            f"{z[-1]:.2f} m, still rising at {rise:.2f} m/s): at {g:g} m/s^2 the flight outlasts "
            "the run; nothing saved"
        )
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
    if out_path is not None:
        out["trajectory"] = str(traj.save(out_path))
    if args.html:
        try:
            from trajopt.viz.replay import write_html
        except ImportError as exc:  # the viewer is optional
            raise UsageError(f"--html needs trajopt.viz.replay: {exc}") from None
        out["html"] = str(write_html(traj, args.html))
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
    print(f"max closure residual  : {m['max_closure_residual_m']:.2e} m")
    print(f"wall time             : {m['wall_time_s']:.2f} s")
    for key in ("trajectory", "html"):
        if key in out:
            print(f"{key:22s}: {out[key]}")
    return 0
