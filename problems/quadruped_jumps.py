"""The contact-sequence OCP on free-flyer robots in 3D: the OLYMPUS quadruped on Mars, and the
biped on a free-flyer base against its one-leg rail rig.

Each case is solved with IPOPT, audited (motor work - losses = energy gained) and replayed in
the simulator from the OCP's initial state with feedforward + PD, on the simulator's near-rigid
paw (the OCP's own rigid contact) and on its default compliant paw, and with feedforward +
TVLQR through the stance (mode "tvlqr") on the near-rigid paw. Writes
results/ocp/sequence_study.md and .json, each case as soon as it is done (an interrupted run
keeps the finished cases; `--only NAME` re-runs one and keeps the others).

    python problems/quadruped_jumps.py [--only quadruped_vertical_mars]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from trajopt.model.olympus import OlympusParams, build_robot
from trajopt.ocp.sequence.audit import energy_audit
from trajopt.ocp.sequence.problems import PushGrid, forward_jump, vertical_jump
from trajopt.ocp.sequence.replay import body_metrics, replay, to_trajectory
from trajopt.ocp.sequence.solve import solve
from trajopt.ocp.sequence.terms import Term
from trajopt.report import write_markdown_table
from trajopt.robots.olympus import posture_term
from trajopt.sim.simulator import SimulationError

OUT = Path("results") / "ocp"


def quadruped():
    return build_robot(OlympusParams(legs=4, base="free_flyer", lock_hips=False, name="olympus_quadruped"))


def biped(lock_hips: bool):
    name = "olympus_biped_ff" + ("_locked_hips" if lock_hips else "")
    return build_robot(OlympusParams(legs=2, base="free_flyer", lock_hips=lock_hips, name=name))


def leg_rig():
    return build_robot(OlympusParams(legs=1, base="rail", lock_hips=True, name="olympus_leg"))


def _vertical(robot):
    return vertical_jump(robot, "mars", terms=[posture_term(robot)])


def _forward(robot):
    return forward_jump(robot, "mars", takeoff_angle_deg=30.0, terms=[posture_term(robot)])


# Each paw carries at least this share of its equal part of the weight through the squat: the
# rigid OCP may otherwise roll the body onto two paws and leave the others resting unloaded,
# which the simulator's paws leave (problems/sequence_replay_diagnosis.py).
LOADED_SQUAT = Term("contact_load", lower=0.3, label="loaded_squat")


def _vertical_loaded(robot):
    return vertical_jump(robot, "mars", terms=[posture_term(robot), LOADED_SQUAT])


def _forward_loaded(robot):
    return forward_jump(robot, "mars", takeoff_angle_deg=30.0, terms=[posture_term(robot), LOADED_SQUAT])


def planar_biped():
    return build_robot(OlympusParams(legs=2, base="planar", lock_hips=True, name="olympus_biped_planar"))


# The planar biped leans over its point paws through the squat (unstable, time constant
# ~0.34 s on Mars): its squat on 60 knots. On the default 20 (~75 ms steps) every replay of
# the 30 deg jump fell over (distance -71 % compliant paw, -81 % near-rigid, -105 % TVLQR).
LEAN_GRID = PushGrid(squat_knots=60, flight_knots=25)


def _forward_planar(robot):
    return forward_jump(robot, "mars", takeoff_angle_deg=30.0, grid=LEAN_GRID, terms=[posture_term(robot)])


def _forward_free(robot):
    return forward_jump(robot, "mars", takeoff_angle_deg=None, grid=LEAN_GRID, terms=[posture_term(robot)])


# The biped with its hip abduction joints and motors in the model, the joints held at their
# nominal angle by a constraint: the free hips' extra degrees of freedom and motors change
# nothing when they cannot move (hips free, the same biped jumps higher: its abduction
# motors do work a locked hip cannot).
HIP_HOLD_RAD = 1e-4


def hips_held(robot) -> Term:
    """The hip joints within HIP_HOLD_RAD of their nominal angle (0) at every knot: bounds,
    not an equality, because a user term's rows repeat at the knot two phases share."""
    import casadi as ca

    idx = [robot.idx_q(n) for n in robot.joint_limits if n.endswith("_hip")]
    return Term("hips_held", lower=-HIP_HOLD_RAD, upper=HIP_HOLD_RAD,
                function=lambda k: ca.vertcat(*(k.q[i] for i in idx)))


def _vertical_hips_held(robot):
    return vertical_jump(robot, "mars", terms=[posture_term(robot), hips_held(robot)])


CASES = {
    "leg_rig_vertical_mars": (leg_rig, _vertical),
    "biped_planar_vertical_mars": (planar_biped, _vertical),
    "biped_ff_locked_hips_vertical_mars": (lambda: biped(True), _vertical),
    "quadruped_vertical_mars": (quadruped, _vertical),
    "quadruped_forward30_mars": (quadruped, _forward),
    "biped_ff_hips_free_vertical_mars": (lambda: biped(False), _vertical),
    "biped_ff_hips_held_vertical_mars": (lambda: biped(False), _vertical_hips_held),
    "quadruped_vertical_loaded_squat_mars": (quadruped, _vertical_loaded),
    "quadruped_forward30_loaded_squat_mars": (quadruped, _forward_loaded),
    "biped_planar_forward30_mars": (planar_biped, _forward_planar),
    "biped_planar_forward_free_mars": (planar_biped, _forward_free),
}


# (replay mode, simulator paw, column prefix)
REPLAYS = (
    ("ffpd", "rigid", "sim_rigid"),
    ("ffpd", "compliant", "sim_compliant"),
    ("tvlqr", "rigid", "sim_lqr_rigid"),
)


def run_case(name: str) -> dict:
    make_robot, make_problem = CASES[name]
    robot = make_robot()
    problem = make_problem(robot)
    result = solve(problem, max_iter=1000)
    row = {
        "case": name,
        "robot": robot.name,
        "status": result.status,
        "success": result.success,
        "iterations": result.iterations,
        "solve_time_s": result.solve_time_s,
    }
    if not result.success:
        return row
    ocp = body_metrics(robot, to_trajectory(result), problem.heading_deg)
    row.update({f"ocp_{k}": v for k, v in ocp.items()})
    row.update(energy_audit(result).as_dict())
    row.pop("phase_energy_residues_j")
    for mode, paw, tag in REPLAYS:
        try:
            _, sim = replay(result, mode, paw=paw)
        except SimulationError as exc:  # a replay that diverged is reported, never measured
            row[f"{tag}_error"] = str(exc)
            continue
        row[f"{tag}_apex_m"] = sim["apex_body_height_m"]
        row[f"{tag}_apex_error"] = sim["apex_body_height_m"] / ocp["apex_body_height_m"] - 1
        if problem.name == "forward_jump":
            row[f"{tag}_distance_m"] = sim["distance_m"]
            row[f"{tag}_distance_error"] = sim["distance_m"] / ocp["distance_m"] - 1
        for angle in ("roll", "pitch", "yaw"):
            row[f"{tag}_{angle}_end_deg"] = sim[f"{angle}_end_deg"]
    return row


COLUMNS = [
    "case", "status", "iterations", "solve_time_s", "ocp_apex_body_height_m", "ocp_distance_m",
    "energy_residue_relative", "sim_rigid_apex_error", "sim_rigid_distance_error",
    "sim_rigid_roll_end_deg", "sim_rigid_pitch_end_deg", "sim_rigid_yaw_end_deg",
    "sim_compliant_apex_error", "sim_compliant_distance_error",
    "sim_lqr_rigid_apex_error", "sim_lqr_rigid_distance_error", "sim_lqr_rigid_roll_end_deg",
    "sim_lqr_rigid_pitch_end_deg", "sim_lqr_rigid_yaw_end_deg",
]  # fmt: skip


def older_forward_jumps(rows: dict[str, dict]) -> str:
    """The planar biped's forward jumps beside the single-phase OCP's free-pitch rows
    (results/ocp/forward_jump.json, python problems/forward_jump.py): same robot and gravity,
    but its own start (its balanced stance chosen by the NLP), lean phase, compliant paw and
    flight posture, and a touchdown pitch within 20 deg (its take-off may spin)."""
    path = OUT / "forward_jump.json"
    if not path.exists():
        return ""
    old = {(r["body"], str(r["takeoff_angle"])): r for r in json.loads(path.read_text()) if r["gravity"] == "mars"}
    parts = []
    for case, angle in (("biped_planar_forward30_mars", "30.0"), ("biped_planar_forward_free_mars", "free")):
        row, ref = rows.get(case, {}), old.get(("free pitch", angle))
        if row.get("success") and ref and ref.get("success"):
            parts.append(
                f"{case}: {row['ocp_distance_m']:.3f} m against the single-phase OCP's "
                f"{ref['distance_m']:.3f} m (free pitch, Mars, take-off {angle}; "
                f"{100 * (row['ocp_distance_m'] / ref['distance_m'] - 1):+.1f} %)"
            )
    if not parts:
        return ""
    return (
        " The planar biped's forward jumps start from its balanced stance "
        "(trajopt.ocp.sequence.problems.balanced_stance: from the nominal one, 13.8 mm behind its "
        "paws, they were infeasible), squat on 60 knots and touch down within 20 deg of level; "
        + "; ".join(parts)
        + ". The single-phase OCP (results/ocp/forward_jump.md) chooses its own balanced start, "
        "leans on a compliant paw, holds a flight posture and lets the take-off spin."
    )


def write(rows: dict[str, dict]) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "sequence_study.json").write_text(json.dumps(rows, indent=1) + "\n")
    consistency = ""
    planar = rows.get("biped_planar_vertical_mars", {}).get("ocp_apex_body_height_m")
    locked = rows.get("biped_ff_locked_hips_vertical_mars", {}).get("ocp_apex_body_height_m")
    if planar and locked:
        consistency = (
            f" The biped on a free-flyer base (hips locked) jumps {100 * (locked / planar - 1):+.3f} % "
            "of the same biped on the planar base (x, z, pitch): the same motion, a consistency "
            "check of the 3D formulation. Both pitch, and jump lower than the rail rig: the "
            "biped's COM is 13.8 mm behind its paws (the hip motors sit behind the 5-bar), so "
            "on two point paws it cannot stand still, and it leaves with a horizontal velocity."
        )
    held = rows.get("biped_ff_hips_held_vertical_mars", {}).get("ocp_apex_body_height_m")
    free = rows.get("biped_ff_hips_free_vertical_mars", {}).get("ocp_apex_body_height_m")
    if planar and held:
        consistency += (
            f" With its hip joints and motors in the model but the joints held at their nominal "
            f"angle by a constraint (`hips_held`), it jumps {100 * (held / planar - 1):+.3f} % of "
            "the planar biped"
        )
        if free:
            consistency += (
                f"; with them free, {100 * (free / planar - 1):+.3f} %: its abduction motors do "
                "work that a held hip cannot (a different robot, not an inconsistency)"
            )
        consistency += "."
    consistency += older_forward_jumps(rows)
    write_markdown_table(
        OUT / "sequence_study.md",
        "Contact-sequence OCP: free-flyer jumps on Mars, replayed with feedforward + PD and TVLQR",
        "problems/quadruped_jumps.py",
        COLUMNS,
        list(rows.values()),
        note="Errors are simulator / OCP - 1; the rigid paw is the simulator's near-rigid "
        "contact (1e6 N/m, the OCP's own contact model), the compliant one its default TPU "
        "paw (2e4 N/m), which the rigid-contact OCP does not model; sim_lqr_rigid is "
        "feedforward + TVLQR through the stance (trajopt.ocp.sequence.stabilise), then FF+PD, "
        "on the near-rigid paw (a dash where the replay diverged or its chart was singular: the "
        ".json says why in sim_lqr_rigid_error; reported, never measured); angles are the body's at the end of the replay (the apex of a vertical jump, the touchdown of a forward one)."
        + consistency
        + " Why the quadruped's replays fall: `python problems/sequence_replay_diagnosis.py PLAN` "
        "prints a plan's stance and replay side by side (its squat's normal forces alternate "
        "from one interval to the next, two paws stay on the ground unloaded and leave it in "
        "the replay, the push is saturated).",
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=sorted(CASES), action="append")
    args = parser.parse_args(argv)
    path = OUT / "sequence_study.json"
    rows = json.loads(path.read_text()) if path.exists() else {}
    for name in args.only or list(CASES):
        print(f"[{name}] solving ...", flush=True)
        rows[name] = run_case(name)
        print(f"[{name}] {rows[name]['status']} {rows[name].get('ocp_apex_body_height_m')}", flush=True)
        write(rows)
    failed = [n for n, r in rows.items() if not r["success"]]
    if failed:
        print(f"did not converge: {failed}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
