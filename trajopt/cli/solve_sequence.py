"""`trajopt solve PROBLEM --robot ROBOT`: the contact-sequence OCP for any robot.

PROBLEM is vertical-jump, forward-jump, jump-and-land, hops or bound; ROBOT a description
file (.urdf with elements, .yaml side file, .xml MJCF). The optimum is replayed in the
simulator with feedforward + PD and with feedforward + TVLQR through the stance (keys
sim_pd_*, sim_pd_rigid_paw_*, sim_lqr_rigid_paw_*) and saved as .npz + .json; a solve
that did not converge prints its IPOPT status, exits 1 and saves nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from trajopt.cli import UsageError
from trajopt.paths import exclusive, trajectory_output

PROBLEMS = ("vertical-jump", "forward-jump", "jump-and-land", "hops", "bound")


# hops: the one-leg rail rig (the biped's leg on the paper's vertical rail; the free biped's
# COM is 13.8 mm behind its paws, so it pitches in a vertical hop: problems/hop_study.py)
DEFAULT_ROBOTS = {"hops": "olympus_leg.urdf", "bound": "olympus_quadruped.urdf"}
# (replay mode, simulator paw, JSON key prefix) of the replays a solve reports
SIM_REPLAYS = (
    ("ffpd", "compliant", "sim_pd"),
    ("ffpd", "rigid", "sim_pd_rigid_paw"),
    ("tvlqr", "rigid", "sim_lqr_rigid_paw"),
)
# a hop's replay keys (the near-rigid paw's FF+PD is the sim_pd_*)
HOP_PREFIXES = {
    ("ffpd", "compliant"): "sim_pd_compliant_paw",
    ("ffpd", "rigid"): "sim_pd",
    ("tvlqr", "rigid"): "sim_lqr_rigid_paw",
}


def add_sequence_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the any-robot path (`--robot`, and the hops and bound problems)."""
    parser.add_argument(
        "--robot",
        default=None,
        metavar="ROBOT",
        help="solve the contact-sequence OCP for this robot (.urdf, .yaml side file or .xml MJCF); "
        "hops default to urdf/olympus_leg.urdf (the rail rig), bound to urdf/olympus_quadruped.urdf",
    )
    parser.add_argument("--heading-deg", type=float, default=0.0, help="--robot forward jump: direction from +x, deg")
    parser.add_argument("--hops", type=int, default=3, help="hops: number of consecutive hops (1-10)")
    parser.add_argument("--min-apex", type=float, default=1.0, metavar="M", help="hops: least body apex of each hop, m")
    parser.add_argument("--strides", type=int, default=2, help="bound: number of strides (1-6)")
    parser.add_argument("--cost", action="append", metavar="NAME:WEIGHT", help="--robot: add a built-in cost term")
    parser.add_argument(
        "--constraint", action="append", metavar="NAME:LOWER:UPPER",
        help="--robot: add a built-in constraint term (an empty bound is none)",
    )


def wants_sequence(args: argparse.Namespace) -> bool:
    return args.robot is not None or args.problem in DEFAULT_ROBOTS


def parse_term(text: str, kind: str):
    """`NAME:WEIGHT` (a cost) or `NAME:LOWER:UPPER` (a constraint; an empty bound is none)."""
    from trajopt.ocp.sequence.terms import BUILTIN_TERMS, Term

    parts = text.split(":")
    name = parts[0]
    if name not in BUILTIN_TERMS:
        raise UsageError(f"--{kind} {text!r}: unknown term {name!r} (built-ins: {', '.join(sorted(BUILTIN_TERMS))})")
    try:
        if kind == "cost":
            if len(parts) != 2:
                raise UsageError(f"--cost {text!r}: write NAME:WEIGHT")
            return Term(name, weight=float(parts[1]), label=f"cost_{name}")
        if len(parts) != 3:
            raise UsageError(f"--constraint {text!r}: write NAME:LOWER:UPPER (a bound may be empty)")
        lo = float(parts[1]) if parts[1] else None
        hi = float(parts[2]) if parts[2] else None
        return Term(name, lower=lo, upper=hi, label=f"constraint_{name}")
    except ValueError as exc:
        raise UsageError(f"--{kind} {text!r}: {exc}") from None


def build_problem(args: argparse.Namespace, robot):
    """The SequenceProblem the arguments ask for."""
    from trajopt.ocp.sequence import problems
    from trajopt.ocp.sequence.transcription import SequenceLimits

    extra = [parse_term(t, "cost") for t in args.cost or []]
    extra += [parse_term(t, "constraint") for t in args.constraint or []]
    if robot.legs:  # OLYMPUS 5-bar legs: the paper's posture limits
        from trajopt.robots.olympus import posture_term

        extra.append(posture_term(robot, squat_deg=args.squat_deg))
    limits = SequenceLimits(torque_limit_nm=args.torque_limit)
    common = {"gravity": args.gravity, "limits": limits, "terms": extra}
    name = args.problem
    if name == "vertical-jump":
        return problems.vertical_jump(robot, **common)
    if name == "forward-jump":
        angle = None if str(args.takeoff_angle).lower() == "free" else float(args.takeoff_angle or 30.0)
        return problems.forward_jump(robot, takeoff_angle_deg=angle, heading_deg=args.heading_deg, **common)
    if name == "jump-and-land":
        return problems.jump_and_land(robot, **common)
    if name == "hops":
        return problems.hops(robot, n_hops=args.hops, min_apex_m=args.min_apex, **common)
    if name == "bound":
        return problems.bound(robot, strides=args.strides, **common)
    raise UsageError(f"problem {name!r} is not one of {', '.join(PROBLEMS)} for --robot")


def run_sequence(args: argparse.Namespace, out_path: Path | None = None) -> int:
    """Solve, audit, replay and save (`out_path`: the checked --out, None: the default)."""
    from trajopt.model.load import load_robot

    if args.robot is None:
        from trajopt.model.olympus import committed_path  # the default robots are OLYMPUS's

        args.robot = str(committed_path(DEFAULT_ROBOTS[args.problem]))
    if not 1 <= args.hops <= 10:
        raise UsageError(f"--hops must be in [1, 10], got {args.hops}")
    if not 1 <= args.strides <= 6:
        raise UsageError(f"--strides must be in [1, 6], got {args.strides}")
    if args.torque_limit is not None and not args.torque_limit > 0.0:
        raise UsageError(f"--torque-limit must be > 0 Nm, got {args.torque_limit}")
    robot = load_robot(args.robot)
    for warning in robot.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    problem = build_problem(args, robot)
    if out_path is None:
        out_path = trajectory_output(
            Path("results") / "ocp" / f"{problem.name}_{robot.name}_{gravity_name(args.gravity)}.npz", "--out"
        )
    with exclusive(out_path, "--out"):
        return _solve(args, robot, problem, out_path)


def _solve(args: argparse.Namespace, robot, problem, out_path: Path) -> int:
    from trajopt.ocp.sequence.audit import (
        energy_audit,
        hop_report,
        landing_report,
        total_electrical_energy_j,
    )
    from trajopt.ocp.sequence.hop_replay import replay_hops
    from trajopt.ocp.sequence.replay import body_metrics, replay, to_trajectory
    from trajopt.ocp.sequence.solve import solve

    result = solve(problem, max_iter=args.max_iter, verbose=args.verbose)
    out = {
        "status": result.status,
        "success": result.success,
        "problem": problem.name,
        "robot": robot.name,
        "robot_file": str(args.robot),
        "iterations": result.iterations,
        "solve_time_s": result.solve_time_s,
        "wall_time_s": result.wall_time_s,
        "stages": result.stages,
    }
    if not result.success:
        print(f"IPOPT did not converge: {result.status} after {result.iterations} iterations", file=sys.stderr)
        print_result(out, args.json)
        return 1
    plan = to_trajectory(result)
    ocp = body_metrics(robot, plan, problem.heading_deg)
    out.update(ocp)
    out.update({f"term_{k}": v for k, v in result.terms.items()})
    out.update(energy_audit(result).as_dict())
    out["electrical_energy_j"] = total_electrical_energy_j(result)
    plan.metrics.update({k: v for k, v in out.items() if isinstance(v, float)})
    hops = hop_report(result) if problem.name.startswith("hops") else None
    if hops is not None:
        out.update(landing_report(result))
    sim_traj = None
    if not args.no_sim:  # FF+PD on the simulator's own paw, then on its near-rigid one (the
        # OCP's contact); TVLQR (the stabilised replay) on the near-rigid paw
        from trajopt.sim.simulator import SimulationError

        for mode, paw, prefix in SIM_REPLAYS:
            try:
                if hops is None:
                    run, sim = replay(result, mode, paw=paw)
                else:  # re-timed at each touchdown; per hop, sim_pd_* is FF+PD on the near-rigid paw
                    run, sim, apexes, flights = replay_hops(result, paw=paw, mode=mode)
                    hop_prefix = HOP_PREFIXES[(mode, paw)]
                    out[f"{hop_prefix}_flights"] = flights
                    for hop, apex in zip(hops, apexes, strict=True):
                        hop[f"{hop_prefix}_apex_body_height_m"] = apex
                        hop[f"{hop_prefix}_apex_relative_error"] = apex / hop["apex_body_height_m"] - 1
            except SimulationError as exc:  # a replay that diverged is reported, never measured
                out[f"{prefix}_error"] = str(exc)
                continue
            sim_traj = sim_traj or run
            for k, v in sim.items():
                out[f"{prefix}_{k}"] = v
            out[f"{prefix}_apex_relative_error"] = sim["apex_body_height_m"] / ocp["apex_body_height_m"] - 1
            if abs(ocp["distance_m"]) > 0.05:
                out[f"{prefix}_distance_relative_error"] = sim["distance_m"] / ocp["distance_m"] - 1
    if hops is not None:
        out["hops"] = hops
    plan.metrics.update({k: v for k, v in out.items() if isinstance(v, float)})
    out["result_file"] = str(plan.save(out_path))
    if args.html:
        from trajopt.viz.replay import write_html

        plan.metadata["label"] = "OCP"
        robots = (robot,) if sim_traj is None else (robot, robot)
        if sim_traj is not None:
            sim_traj.metadata["label"] = "simulator (FF+PD)"
        out["html_file"] = str(write_html(plan, args.html, compare=sim_traj, robots=robots))
    print_result(out, args.json)
    return 0


def gravity_name(gravity: str) -> str:
    """A gravity option as it appears in default result names (mars, 3p71)."""
    return str(gravity).strip().lower().replace(".", "p")


def finite(v):
    """`v` with every non-finite float (in nested dicts and lists too) replaced by None."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: finite(x) for k, x in v.items()}
    if isinstance(v, list):
        return [finite(x) for x in v]
    return v


def print_result(out: dict, as_json: bool) -> None:
    """A solve's report: one JSON object (no NaN), or one aligned line per key."""
    clean = {k: finite(v) for k, v in out.items()}
    if as_json:
        print(json.dumps(clean))
        return
    for k, v in clean.items():
        print(f"{k:32s} {v:.4f}" if isinstance(v, float) else f"{k:32s} {v}")
    sys.stdout.flush()
