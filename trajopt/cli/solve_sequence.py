"""`trajopt solve PROBLEM --robot ROBOT`: the contact-sequence OCP for any robot.

PROBLEM is vertical-jump, forward-jump, jump-and-land, hops or bound; ROBOT a description
file (.urdf with elements, .yaml side file, .xml MJCF). The optimum is replayed in the
simulator with feedforward + PD (the stabilised replay) and saved as .npz + .json; a solve
that did not converge prints its IPOPT status, exits 1 and saves nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from trajopt.cli import UsageError

PROBLEMS = ("vertical-jump", "forward-jump", "jump-and-land", "hops", "bound")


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


def run_sequence(args: argparse.Namespace) -> int:
    from trajopt.model.load import load_robot
    from trajopt.ocp.sequence.audit import energy_audit
    from trajopt.ocp.sequence.replay import body_metrics, replay, to_trajectory
    from trajopt.ocp.sequence.solve import solve

    robot = load_robot(args.robot)
    for warning in robot.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    problem = build_problem(args, robot)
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
    }
    if not result.success:
        print(f"IPOPT did not converge: {result.status} after {result.iterations} iterations", file=sys.stderr)
        _print(out, args.json)
        return 1
    plan = to_trajectory(result)
    ocp = body_metrics(robot, plan, problem.heading_deg)
    out.update(ocp)
    out.update({f"term_{k}": v for k, v in result.terms.items()})
    out.update(energy_audit(result).as_dict())
    plan.metrics.update({k: v for k, v in out.items() if isinstance(v, float)})
    if not args.no_sim:
        run, sim = replay(result, "ffpd")
        for k, v in sim.items():
            out[f"sim_pd_{k}"] = v
        out["sim_pd_apex_relative_error"] = sim["apex_body_height_m"] / ocp["apex_body_height_m"] - 1
        if problem.name == "forward_jump":
            out["sim_pd_distance_relative_error"] = sim["distance_m"] / ocp["distance_m"] - 1
    path = Path(args.out) if args.out else Path("results") / "ocp" / f"{problem.name}_{robot.name}_{_gname(args.gravity)}.npz"
    plan.metrics.update({k: v for k, v in out.items() if isinstance(v, float)})
    out["result_file"] = str(plan.save(path))
    _print(out, args.json)
    return 0


def _gname(gravity: str) -> str:
    return str(gravity).strip().lower().replace(".", "p")


def _print(out: dict, as_json: bool) -> None:
    clean = {k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in out.items()}
    if as_json:
        print(json.dumps(clean))
        return
    for k, v in clean.items():
        print(f"{k:36s} {v:.4f}" if isinstance(v, float) else f"{k:36s} {v}")
    sys.stdout.flush()
