"""Solve a jump optimal-control problem, validate it in the simulator and save it.

PROBLEM is a short name (vertical-jump, forward-jump, jump-and-land: the problems of
`trajopt.ocp.library`, which the scripts in problems/ also use) or a script that defines
`build_problem(**options) -> JumpProblem`. The optimal torques are replayed in the
forward simulator (open loop, and feedforward + PD at 500 Hz) on the simulator's compliant paw,
which the OCP's stance models by default (`--rigid-paw`: a rigid stance paw, then also replayed
open loop on a near-rigid paw, that OCP's own contact model); a failed solve is reported
with its IPOPT status, exits 1 and is not saved.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
from pathlib import Path

from trajopt.cli import UsageError, WorkFailed
from trajopt.cli.solve_sequence import (
    add_sequence_arguments,
    gravity_name,
    print_result,
    run_sequence,
    wants_sequence,
)
from trajopt.paths import exclusive, output_path, trajectory_output

HELP = "solve a jump OCP (vertical-jump, forward-jump, jump-and-land, hops, bound or problems/*.py; --robot ROBOT for any robot)"
ROOT = Path(__file__).resolve().parents[2]
MAX_KNOTS = 500  # per phase grid (the studies use up to 160): more is refused, not run for hours
DEFAULT_OUT_DIR = Path("results") / "ocp"  # relative to the current directory, never the package
SCRIPTS = {
    "vertical-jump": "vertical_jump.py",
    "forward-jump": "forward_jump.py",
    "jump-and-land": "jump_and_land.py",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("problem", help="vertical-jump | forward-jump | jump-and-land | FILE.py")
    parser.add_argument("--gravity", default="earth", help="earth, mars, moon or m/s^2")
    parser.add_argument(
        "--torque-limit",
        type=float,
        default=None,
        metavar="NM",
        help="motor torque limit in Nm (default: each actuator's peak; OLYMPUS (0, 24.8])",
    )
    parser.add_argument(
        "--squat-deg",
        type=float,
        default=120.0,
        metavar="DEG",
        help="deepest thigh opening from vertical, deg (17.5, 150]",
    )
    parser.add_argument(
        "--spring",
        type=float,
        default=435.0,
        metavar="N_PER_M",
        help="equivalent knee spring stiffness, N/m",
    )
    parser.add_argument(
        "--objective",
        default=None,
        help="body-apex | paw-clearance | distance | energy (default: the problem's)",
    )
    parser.add_argument(
        "--free-flight-posture",
        action="store_true",
        help="legs take the best posture at the apex (default: hold nominal)",
    )
    parser.add_argument(
        "--takeoff-angle",
        default=None,
        metavar="DEG|free",
        help="forward jump: take-off angle from vertical (default 30) or 'free'",
    )
    parser.add_argument(
        "--free-pitch",
        action="store_true",
        help="forward jump: body pitch free (default: the pitch-locked gantry)",
    )
    parser.add_argument("--base", default=None, help="vertical jump: rail (default) or planar")
    parser.add_argument(
        "--target-height",
        type=float,
        default=None,
        metavar="M",
        help="energy objective: body apex to reach, m",
    )
    parser.add_argument(
        "--target-distance",
        type=float,
        default=None,
        metavar="M",
        help="energy objective: forward distance to reach, m",
    )
    parser.add_argument(
        "--knots",
        type=int,
        default=None,
        help="stance knots (default 60; forward-jump the lean's + 80 push knots: 120, 160 with "
        "--free-pitch and its transcribed flight; jump-and-land 30)",
    )
    parser.add_argument(
        "--lean-knots",
        type=int,
        default=None,
        help="forward jumps: stance knots of the lean before the push (default 40; 80 with "
        "--free-pitch and its transcribed flight, where the lean over the paw is unstable; 0: "
        "one uniform grid)",
    )
    parser.add_argument(
        "--flight-knots",
        type=int,
        default=None,
        help="forward jumps: knots of a transcribed flight to touchdown, where the legs steer "
        "the body's pitch (default 50 with --free-pitch; 0, the closed-form flight, on the "
        "gantry)",
    )
    parser.add_argument(
        "--lean-max-s",
        type=float,
        default=None,
        help="forward jumps: the lean's longest duration in s (default 1.0)",
    )
    parser.add_argument(
        "--losses",
        default="calibrated",
        choices=("calibrated", "urdf"),
        help="joint losses: the simulator's fit to the paper's experiments "
        "(trajopt/sim/loss_fit.json, default) or the URDF's <dynamics>",
    )
    paw = parser.add_mutually_exclusive_group()
    paw.add_argument(
        "--rigid-paw",
        action="store_true",
        help="stance paw rigid on the ground (default: the simulator's compliant paw; "
        "jump-and-land: rigid)",
    )
    paw.add_argument(
        "--compliant-paw",
        action="store_true",
        help="stance paw the simulator's compliant one (the default but for jump-and-land; "
        "there use --knots 60: the paw's step bound caps a 30-knot push)",
    )
    parser.add_argument(
        "--warm-start",
        default=None,
        metavar="FILE",
        help="start from a saved result of the same problem",
    )
    parser.add_argument(
        "--codesign",
        default=None,
        metavar="VARS",
        help="co-design: these design numbers (of l0,l1,l2,l3,l4,k) become decision variables "
        "in the paper's grid box, e.g. l1,l3,k (not with the pitch-locked gantry)",
    )
    parser.add_argument("--max-iter", type=int, default=2000)
    parser.add_argument("--no-sim", action="store_true", help="skip the simulator replay")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="result file (default results/ocp/NAME_GRAVITY.npz)",
    )
    parser.add_argument(
        "--html", default=None, metavar="OUT.html", help="write a replay page (OCP vs simulator)"
    )
    parser.add_argument("--verbose", action="store_true", help="IPOPT output")
    add_sequence_arguments(parser)


def load_problem_module(name: str):
    """A problem script (a path to a .py file that defines build_problem(**options))."""
    path = Path(name)
    if path.suffix != ".py" or not path.is_file():
        raise UsageError(
            f"trajopt solve: unknown problem {name!r}: use one of {sorted(SCRIPTS)} or a "
            "problems/*.py script"
        )
    spec = importlib.util.spec_from_file_location(f"trajopt_problem_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # the script's own error, in one line
        raise UsageError(f"trajopt solve: {path} fails to import: {type(exc).__name__}: {exc}") from None
    if not callable(getattr(module, "build_problem", None)):
        raise UsageError(f"trajopt solve: {path} does not define build_problem(**options)")
    return module


def problem_options(args: argparse.Namespace) -> dict:
    """Command-line options as keyword arguments of `build_problem` (only those given)."""
    opts = {
        "gravity": args.gravity,
        "torque_limit_nm": args.torque_limit,
        "squat_deg": args.squat_deg,
        "spring_n_per_m": args.spring,
        "losses": args.losses,
    }
    if args.objective is not None:
        opts["objective"] = args.objective
    if args.free_flight_posture:
        opts["flight_posture"] = "free"
    if args.takeoff_angle is not None:
        if args.takeoff_angle.strip().lower() == "free":
            opts["takeoff_angle_deg"] = None
        else:
            try:
                opts["takeoff_angle_deg"] = float(args.takeoff_angle)
            except ValueError:
                raise UsageError(
                    f"--takeoff-angle must be a number of degrees or 'free', got {args.takeoff_angle!r}"
                ) from None
    if args.base is not None:
        opts["base"] = args.base
    if args.free_pitch:
        opts["gantry"] = False
    if args.target_height is not None:
        opts["target_height_m"] = args.target_height
    if args.target_distance is not None:
        opts["target_distance_m"] = args.target_distance
    if args.knots is not None:
        opts["knots"] = args.knots
    if args.lean_knots is not None:
        opts["lean_knots"] = args.lean_knots
    if args.lean_max_s is not None:
        opts["lean_max_s"] = args.lean_max_s
    if args.flight_knots is not None:
        opts["flight_knots"] = args.flight_knots
    return opts


def run(args: argparse.Namespace) -> int:
    from trajopt.ocp.solve import load_warm_start
    from trajopt.units import gravity_m_s2

    if not wants_sequence(args):
        from trajopt.model.olympus import MotorModel

        if args.torque_limit is None:
            args.torque_limit = MotorModel().peak_torque_nm  # the OLYMPUS problems: the AK70-10
        if not (0.0 < args.torque_limit <= 24.8):
            raise UsageError(f"--torque-limit must be in (0, 24.8] Nm, got {args.torque_limit}")
    if not (17.5 < args.squat_deg <= 150.0):
        raise UsageError(f"--squat-deg must be in (17.5, 150] deg, got {args.squat_deg}")
    if not (0.0 <= args.spring <= 1e5):
        raise UsageError(f"--spring must be in [0, 1e5] N/m, got {args.spring}")
    if args.max_iter < 1:
        raise UsageError(f"--max-iter must be >= 1, got {args.max_iter}")
    _check_options(args)
    try:
        gravity_m_s2(args.gravity)  # clear error for a bad gravity
    except ValueError as exc:
        raise UsageError(f"--gravity: {exc}") from None
    out_path = None
    if args.out is not None:
        out_path = trajectory_output(args.out, "--out", (".warm.npz",))
    if args.html:
        output_path(args.html, "--html", (".html", ".htm"))
    if wants_sequence(args):
        return run_sequence(args, out_path)
    warm = load_warm_start(args.warm_start) if args.warm_start else None
    from trajopt.ocp.library import BUILDERS, build_problem
    from trajopt.ocp.problem import JumpProblem

    if args.problem in BUILDERS:  # the package's own problems: no dependency on problems/
        problem = build_problem(args.problem, **problem_options(args))
    else:
        module = load_problem_module(args.problem)
        try:
            problem = module.build_problem(**problem_options(args))
        except TypeError as exc:
            raise UsageError(f"trajopt solve {args.problem}: {exc}") from None
        if not isinstance(problem, JumpProblem):
            raise UsageError(
                f"trajopt solve: {args.problem}: build_problem returned "
                f"{type(problem).__name__}, not a JumpProblem"
            )
    if args.target_height is not None:
        standing = standing_body_height_m(problem)
        if not args.target_height > standing:
            raise UsageError(
                f"--target-height must be above the standing body height {standing:.3f} m "
                f"(a lower target is no jump), got {args.target_height}"
            )
    if out_path is None:
        out_path = trajectory_output(
            DEFAULT_OUT_DIR / f"{problem.name}_{gravity_name(args.gravity)}.npz", "--out", (".warm.npz",)
        )
    with exclusive(out_path, "--out"):
        return _solve(args, problem, warm, out_path)


def _check_options(args: argparse.Namespace) -> None:
    """Ranges of the numeric options (before any work)."""
    for name in ("target_height", "target_distance", "lean_max_s"):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise UsageError(f"--{name.replace('_', '-')} must be a finite number, got {value}")
    for name in ("target_height", "target_distance"):
        if getattr(args, name) is not None and args.objective != "energy":
            raise UsageError(
                f"--{name.replace('_', '-')} is the energy objective's target: add "
                "--objective energy (otherwise it would be ignored)"
            )
    if args.target_distance is not None and not args.target_distance > 0.0:
        raise UsageError(f"--target-distance must be > 0 m, got {args.target_distance}")
    for name, lo in (("knots", 4), ("lean_knots", 0), ("flight_knots", 0)):
        value = getattr(args, name)
        if value is not None and not (lo <= value <= MAX_KNOTS):
            raise UsageError(
                f"--{name.replace('_', '-')} must be in [{lo}, {MAX_KNOTS}], got {value}"
            )


def standing_body_height_m(problem) -> float:
    """Body height above the ground of the problem's robot standing at the nominal posture
    (the apex of no jump)."""
    import pinocchio as pin

    from trajopt.model.closure import project_closure
    from trajopt.model.convention import NOMINAL_THETA, posture_q
    from trajopt.model.extent import lowest_paw_z
    from trajopt.ocp.transcription import problem_robot

    robot = problem_robot(problem)
    q = project_closure(robot, posture_q(robot, NOMINAL_THETA))
    pin.framesForwardKinematics(robot.model, robot.data, q)
    body = float(robot.data.oMf[robot.frame_id("body")].translation[2])
    return body - lowest_paw_z(robot, q)


def _solve(args: argparse.Namespace, problem, warm: dict | None, path: Path) -> int:
    """Solve, validate, save to `path` (checked, locked) and print."""
    from trajopt.ocp.library import continuation
    from trajopt.ocp.solve import solve, solve_continuation

    if args.rigid_paw:
        problem = problem.with_(paw_contact="rigid")
    if args.compliant_paw:
        problem = problem.with_(paw_contact="compliant")
    if args.codesign:
        from trajopt.cli.codesign import parse_design_variables

        variables = parse_design_variables(args.codesign, option="--codesign")
        if problem.lock_pitch:
            raise UsageError("--codesign: forward jumps need --free-pitch (the gantry is fixed)")
        try:
            problem = problem.with_(design_variables=variables)
        except ValueError as exc:
            hint = " (set the start with --spring)" if "k_n_per_m" in str(exc) else ""
            raise UsageError(f"--codesign: start design: {exc}{hint}") from None
    try:
        if warm is not None:
            result = solve(problem, warm_start=warm, max_iter=args.max_iter, verbose=args.verbose)
        else:  # a problem that needs a continuation (trajopt.ocp.library.continuation) gets it
            stages = continuation(problem)
            result = solve_continuation(stages, max_iter=args.max_iter, verbose=args.verbose)
    except MemoryError:
        raise WorkFailed(
            f"trajopt solve {args.problem}: out of memory building or solving the NLP "
            "(fewer --knots)"
        ) from None
    problem = result.problem  # with --codesign: the problem at the optimal design
    out = {
        "problem": problem.name,
        "status": result.status,
        "success": result.success,
        "solve_time_s": result.solve_time_s,
        "iterations": result.iterations,
    }
    keys = ("apex_body_height_m", "paw_clearance_m", "stance_duration_s")
    if problem.robot.base == "planar":
        keys += ("distance_m", "apogee_m", "takeoff_angle_deg", "pitch_touchdown_deg")
    if problem.stance.lean_knots:
        keys += ("lean_duration_s",)
    out.update({k: result.metrics.get(k) for k in keys})
    # a body free in pitch: the level closed form's values (the NLP's objective) beside them
    out.update({k: v for k, v in result.metrics.items() if k.startswith("unpitched_")})
    # a transcribed flight: what the closed form would say from the same take-off, beside it
    out.update({k: v for k, v in result.metrics.items() if k.startswith("closed_form_")})
    if len(result.metrics.get("continuation", ())) > 1:
        out["continuation"] = result.metrics["continuation"]
    out["stance_step_bound_active"] = result.metrics.get("stance_step_bound_active", False)
    if out["stance_step_bound_active"] and result.success:
        print(
            f"warning: the stance ({result.metrics['stance_duration_s']:.4f} s) sits on the "
            f"compliant paw's step bound ({problem.stance.push_knots} push knots x "
            f"{result.metrics['stance_max_step_s'] * 1e3:.2f} ms): the knots limit the push; "
            "raise --knots (or --rigid-paw)",
            file=sys.stderr,
        )
    if "design" in result.metrics:
        out["design"] = result.metrics["design"]
    out["sim_apex_body_height_m"] = None
    out["result_file"] = None
    if not result.success:
        out["message"] = (
            f"IPOPT did not converge ({result.status} after {result.iterations} iterations); "
            "nothing saved"
        )
        h_max = result.metrics.get("stance_max_step_s")
        if h_max is not None:  # a compliant paw: its step bound caps the push (a cause seen)
            n = problem.stance.push_knots
            where = ", where it stopped" if out["stance_step_bound_active"] else ""
            out["message"] += (
                f"; the compliant paw's step bound caps the push at {n} knots x "
                f"{h_max * 1e3:.2f} ms = {n * h_max * 1e3:.0f} ms{where}: if the push needs "
                "longer, raise --knots (or --rigid-paw)"
            )
        print_result(out, args.json)
        print(f"error: {out['message']}", file=sys.stderr)
        return 1
    from trajopt.ocp.transcription import JumpTranscription
    from trajopt.ocp.validate import energy_audit, residuals

    checks = JumpTranscription(problem)  # Pinocchio-side audit of the solution
    audit = energy_audit(result, checks.fns)
    audit.update(residuals(result, checks))
    for k in (
        "motor_work_j",
        "numerical_dissipation_j",
        "max_closure_residual_m",
        "max_paw_drift_m",
    ):
        result.trajectory.metrics[k] = audit[k]
        out[k] = audit[k]
    sim_traj = None
    if not args.no_sim and problem.landing is not None:
        from trajopt.ocp.validate import replay_landing

        rep = replay_landing(result)
        sim_traj = rep.pop("trajectory")
        for k, v in rep.items():
            result.trajectory.metrics[k] = v
            out[k] = v
    elif not args.no_sim:
        from trajopt.ocp.validate import replay

        modes = [("open-loop", "sim", "rest"), ("feedforward-pd", "sim_pd", "rest")]
        free_pitch = problem.robot.base == "planar" and not problem.lock_pitch
        if free_pitch:  # TVLQR too
            modes.append(("feedforward-lqr", "sim_lqr", "rest"))
        if problem.stance.lean_knots:  # open loop over the push alone (the lean is unstable)
            modes.append(("open-loop", "sim_push", "push"))
        transcribed = result.problem.flight_rows is not None
        if transcribed and free_pitch:  # and with the flight re-planned at the lift-off
            modes.append(("feedforward-lqr", "sim_lqr_replan", "rest"))
        for mode, prefix, start in modes:
            replan = prefix.endswith("_replan")
            rep = replay(result, mode, start=start, replan_flight=replan)
            traj = rep.pop("trajectory")
            if prefix == "sim":
                sim_traj = traj
            for k, v in rep.items():
                if k in ("mode", "start"):
                    continue
                name = k if prefix == "sim" else k.replace("sim_", f"{prefix}_", 1)
                if k == "apex_relative_error":
                    name = f"{prefix}_apex_relative_error"
                if k == "sim_flight_replan":
                    name = f"{prefix}_plan"
                result.trajectory.metrics[name] = v
                out[name] = v
        warning = landing_pitch_warning(
            out, problem.limits.max_landing_pitch_deg, transcribed=transcribed
        )
        if warning:
            print(f"warning: {warning}", file=sys.stderr)
        if problem.paw_contact == "rigid":
            # The rigid-paw OCP's own contact model (a near-rigid paw): its transcription check.
            from trajopt.ocp.validate import loss_model_for, near_rigid_paw

            rigid = replay(result, "open-loop", loss=near_rigid_paw(loss_model_for(problem)))
            for k in ("sim_apex_body_height_m", "apex_relative_error"):
                name = "sim_rigid_paw_" + k.removeprefix("sim_")
                result.trajectory.metrics[name] = rigid[k]
                out[name] = rigid[k]
    npz = result.save(path)
    out["result_file"] = str(npz)
    if args.html:
        from trajopt.viz.replay import write_html

        result.trajectory.metadata["label"] = "OCP"
        if sim_traj is not None:
            sim_traj.metadata["label"] = "simulator"
        out["html_file"] = str(write_html(result.trajectory, args.html, compare=sim_traj))
    print_result(out, args.json)
    return 0


def landing_pitch_warning(out: dict, bound_deg: float, transcribed: bool = False) -> str | None:
    """A body free in pitch: the replays that made the OCP's jump (distance within 10 %; the
    open loop from rest falls off the unstable lean) but land beyond its touchdown-pitch bound.

    The OCP's closed-form flight turns the body at L / I from lift-off, the legs at the apex
    posture at once; in the simulator PD brings them there and the shape change turns the
    body further, so its touchdown pitch can exceed the bound the OCP met. A transcribed
    flight (`transcribed`) is the simulator's, but its push leaves with another spin, which
    tracking the OCP's flight does not steer away; the message names the re-planned replays
    (`*_replan`) that land within the bound."""
    distance = out.get("distance_m")
    over = {}
    for k, v in out.items():
        if not (k.startswith("sim") and k.endswith("_pitch_touchdown_deg")):
            continue
        replay = k.removesuffix("_pitch_touchdown_deg")
        landed = out.get(f"{replay}_distance_m")
        jumped = distance and landed is not None and abs(landed / distance - 1) <= 0.1
        if jumped and abs(v) > bound_deg:
            over[replay] = v
    if not over:
        return None
    listed = ", ".join(f"{k} {v:.1f} deg" for k, v in over.items())
    held = {  # the replays whose re-planned flight landed within the bound
        k.removesuffix("_pitch_touchdown_deg"): v
        for k, v in out.items()
        if k.startswith("sim") and "_replan_" in k and k.endswith("_pitch_touchdown_deg")
        and abs(v) <= bound_deg
    }  # fmt: skip
    replanned = "".join(f"; {k} lands at {v:.1f} deg" for k, v in held.items())
    why = (
        "the simulator's push leaves with another spin than the OCP's (the *_replan replay "
        f"re-plans the flight from it{replanned})"
        if transcribed
        else "the OCP's closed-form flight does not model the legs' reconfiguration after "
        "lift-off (transcribe it: --flight-knots 50, the default free in pitch)"
    )
    return (
        f"in the simulator the body lands pitched beyond the {bound_deg:g} deg bound ({listed}; "
        f"OCP {out.get('pitch_touchdown_deg', float('nan')):.1f} deg): {why}"
    )
