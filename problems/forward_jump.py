"""Forward jump: the longest jump of the biped free in the sagittal plane.

Methods (the paper's forward-jump simulations, with an optimal controller): the planar
one-leg rig (both legs of the biped coincide in the sagittal plane), at rest on its paw, pushes
with the motors under the torque limit and the AK70-10 envelope; it takes off at 30 deg from
vertical (the paper) or at the best angle; the legs hold the nominal posture in flight. Two
bodies: on a gantry (pitch locked, the simulator's forward-jump rig, the counterpart of the
vertical rail), and free in pitch, which must land within 20 deg of level. Distance: body
travel from the start to touchdown (body back at its standing height); apogee: the body apex.
Earth and Mars; the calibrated joint losses; the stance paw is the simulator's compliant paw
(`JumpProblem.paw_contact`, default); each optimum replayed in the simulator on that paw, open
loop and with feedforward + PD, and open loop on a near-rigid paw (for comparison). A forward
jump prepares for ~1 s before it pushes (it rises, pitches and drops into a countermovement),
so the stance has two grids (`Stance.lean_knots`): the lean's knots (paw held, near-standing
load; 40, and 80 free in pitch with the flight transcribed, where the lean over the paw is
unstable and the replays from rest need its motion resolved: `problems/lean_study.py`) and
80 push knots resolving the paw's contact mode (`forward_jump`'s defaults). The free-angle jump starts from the
30 deg optimum (a feasible point of it: its optimum is at least as long). Free in pitch the
lean's load band is a quarter of the weight (`forward_jump`'s default), reached by continuation
from half (`library.continuation`; the row's time includes both solves): at half, the tracked
replay's paw unloads during the drop into the countermovement and the robot hops mid-stance.
Replays: open loop the lean over the paw is unstable (the body falls off the reference within
the second); feedforward + PD and feedforward + TVLQR (`trajopt.sim.lqr`) track it. Open loop
from the OCP's state at the lean's end (`replay(..., start="push")`) the push alone is
replayed without feedback: the check that the OCP's push is the simulator's, and with
feedforward + PD from there (`sim_push_feedforward-pd_*`). Joint PD does not feed back the
body's state, so the FF+PD replay from rest carries the lean's drift over the paw into the
push; the transcribed rows resolve the lean with 80 knots (`forward_jump`'s default there),
which brings that replay close to the OCP's jump where 40 knots do not
(`problems/lean_study.py` -> results/ocp/lean_study.md); the closed-form flight's rows keep 40 (their replays also
carry the closed form's flight error). Free in pitch
the table also lists the body's pitch at touchdown, the OCP's (its closed-form flight turns
the body at L / I from lift-off, the legs switched to the apex posture at once) against the
simulator's (the legs driven there by PD, which turns the body further).
Each free-pitch jump is then solved with its flight transcribed to touchdown (`forward_jump`'s
default free in pitch, 50 flight knots, solved cold at 40 lean knots and then at its 80 from
there: "free pitch, flight transcribed"): the
legs move under their limits and steer the body's pitch,
and the 20 deg bound is the touchdown knot's (`closed_form_pitch_touchdown_deg`: what the closed
form would say from the same take-off). Their flight is replayed alone from the OCP's take-off
state (`replay(..., start="takeoff")`, `sim_takeoff_*`: the check that the OCP's flight is the
simulator's), and three times more with the flight re-planned
at the simulator's lift-off and again half-way to touchdown (`replay(..., replan_flight=True)`,
`trajopt.ocp.replan`): from the push open loop, with TVLQR and with FF+PD (`*_replan_*`;
iterations and time summed over the two plans).

    python problems/forward_jump.py             # the study -> results/ocp/forward_jump.json
    trajopt solve forward-jump --gravity mars --takeoff-angle free
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from trajopt.ocp import library
from trajopt.ocp.library import forward_jump
from trajopt.report import write_markdown_table

ROOT = Path(__file__).resolve().parents[1]


def build_problem(**options):
    """The CLI entry point: `trajopt solve forward-jump [options]`."""
    return library.build_problem("forward-jump", **options)


COLUMNS = [
    "body",
    "gravity",
    "takeoff_angle",
    "status",
    "iterations",
    "solve_time_s",
    "distance_m",
    "apogee_m",
    "takeoff_angle_deg",
    "stance_duration_s",
    "lean_duration_s",
    "stance_step_bound_active",
    "energy_residue_j",
    "flight_energy_residue_j",
    "sim_open-loop_distance_m",
    "sim_open-loop_apex_m",
    "sim_feedforward-pd_distance_m",
    "sim_feedforward-pd_apex_m",
    "sim_feedforward-lqr_distance_m",
    "sim_feedforward-lqr_apex_m",
    "sim_push_open-loop_distance_m",
    "sim_push_open-loop_apex_m",
    "sim_push_feedforward-pd_distance_m",
    "sim_push_feedforward-pd_apex_m",
    "sim_rigid_paw_distance_m",
    "sim_rigid_paw_apex_m",
    "pitch_touchdown_deg",
    "closed_form_pitch_touchdown_deg",
    "sim_push_open-loop_pitch_touchdown_deg",
    "sim_feedforward-lqr_pitch_touchdown_deg",
    "sim_takeoff_distance_m",
    "sim_takeoff_pitch_touchdown_deg",
    "sim_push_open-loop_replan_distance_m",
    "sim_push_open-loop_replan_pitch_touchdown_deg",
    "sim_feedforward-lqr_replan_distance_m",
    "sim_feedforward-lqr_replan_apex_m",
    "sim_feedforward-lqr_replan_pitch_touchdown_deg",
    "sim_feedforward-pd_pitch_touchdown_deg",
    "sim_feedforward-pd_replan_distance_m",
    "sim_feedforward-pd_replan_apex_m",
    "sim_feedforward-pd_replan_pitch_touchdown_deg",
]


def write_table(rows, path):
    """Markdown table of the study (produced by this script: do not edit by hand)."""
    write_markdown_table(
        path,
        "Forward jumps (OCP, calibrated losses, replayed in the simulator)",
        f"problems/{Path(__file__).name}",
        COLUMNS,
        rows,
        note="Heights and distances in m.",
    )


FLIGHT_KNOTS = 50  # the transcribed flight's knots (free in pitch, see the module docstring)


def evaluate(problem, result, body: str, tag: str) -> dict:
    """The table's row of one optimum: its metrics, energy audit and simulator replays (the
    result saved as results/ocp/forward_{tag})."""
    from trajopt.ocp.transcription import JumpTranscription
    from trajopt.ocp.validate import energy_audit, loss_model_for, near_rigid_paw, replay
    from trajopt.sim.simulator import SimulationError

    row = {
        "body": body,
        "gravity": problem.gravity,
        "takeoff_angle": "free" if problem.takeoff_angle_deg is None else problem.takeoff_angle_deg,
        "status": result.status,
        "success": result.success,
        "iterations": result.iterations,
        "solve_time_s": result.solve_time_s,
        "lean_load_fraction": problem.stance.lean_load_fraction,
    }
    keys = (
        "distance_m",
        "apogee_m",
        "paw_clearance_m",
        "takeoff_angle_deg",
        "pitch_touchdown_deg",
        "closed_form_distance_m",
        "closed_form_pitch_touchdown_deg",
        "stance_duration_s",
        "lean_duration_s",
        "stance_step_bound_active",
        "takeoff_speed_m_s",
    )
    row.update({k: result.metrics.get(k) for k in keys if k in result.metrics})
    if not result.success:
        return row
    fns = JumpTranscription(problem).fns
    audit = energy_audit(result, fns)
    row["motor_work_j"] = audit["motor_work_j"]
    row["energy_residue_j"] = audit["numerical_dissipation_j"]
    if not problem.flight.closed_form:  # the transcribed flight's own balance
        flight = energy_audit(result, fns, phase="flight")
        row["flight_absolute_motor_work_j"] = flight["absolute_motor_work_j"]
        row["flight_energy_residue_j"] = flight["numerical_dissipation_j"]
    rigid = near_rigid_paw(loss_model_for(problem))
    replays = (
        ("sim_open-loop", "open-loop", {}),
        ("sim_feedforward-pd", "feedforward-pd", {}),
        ("sim_feedforward-lqr", "feedforward-lqr", {}),
        ("sim_push_open-loop", "open-loop", {"start": "push"}),
        ("sim_push_feedforward-pd", "feedforward-pd", {"start": "push"}),
        ("sim_rigid_paw", "open-loop", {"loss": rigid}),
    )
    if not problem.flight.closed_form:  # the flight alone; re-planned at the sim's lift-off
        replays += (
            ("sim_takeoff", "open-loop", {"start": "takeoff"}),
            ("sim_push_open-loop_replan", "open-loop", {"start": "push", "replan_flight": True}),
            ("sim_feedforward-lqr_replan", "feedforward-lqr", {"replan_flight": True}),
            ("sim_feedforward-pd_replan", "feedforward-pd", {"replan_flight": True}),
        )  # fmt: skip
    for key, mode, kwargs in replays:
        try:  # a replay that diverges is a finding for the table, not a crash
            rep = replay(result, mode, **kwargs)
        except SimulationError as exc:
            row[f"{key}_apex_m"] = f"diverged ({exc})"
            continue
        row[f"{key}_apex_m"] = rep["sim_apex_body_height_m"]
        row[f"{key}_distance_m"] = rep.get("sim_distance_m")
        if "sim_pitch_touchdown_deg" in rep:
            row[f"{key}_pitch_touchdown_deg"] = rep["sim_pitch_touchdown_deg"]
        plan = rep.get("sim_flight_replan")
        if plan:  # the re-plan's verdict and cost (wall time, the NLP's build included)
            row[f"{key}_status"] = plan["status"]
            row[f"{key}_iterations"] = plan["iterations"]
            row[f"{key}_solve_s"] = plan["solve_time_s"]
    result.save(ROOT / "results" / "ocp" / f"forward_{tag}")
    return row


def main() -> int:
    from trajopt.ocp.library import continuation
    from trajopt.ocp.solve import solve, solve_continuation

    rows = []

    def record(row):
        rows.append(row)
        print(json.dumps(row), flush=True)

    for gantry in (True, False):
        for gravity in ("earth", "mars"):
            start = None  # the free angle starts from the 30 deg optimum
            for angle in (30.0, None):
                jump = dict(gravity=gravity, takeoff_angle_deg=angle, losses="calibrated")
                # the closed-form flight first; free in pitch transcribed below
                problem = forward_jump(**jump, gantry=gantry, flight_knots=0)
                if start is None:  # free in pitch: the lean band reached from half
                    result = solve_continuation(continuation(problem))
                else:
                    result = solve(problem, warm_start=start)
                start = result.raw if result.success else None
                tag = "free" if angle is None else f"{angle:g}deg"
                body = "gantry" if gantry else "pitch"
                record(evaluate(problem, result, "gantry" if gantry else "free pitch",
                                f"{body}_{gravity}_{tag}"))  # fmt: skip
                if gantry:
                    continue
                # the flight transcribed (the default free in pitch): the legs steer the body's
                # pitch in flight and the landing bound holds on the robot's own flight
                transcribed = forward_jump(**jump, gantry=False, flight_knots=FLIGHT_KNOTS)
                flown = solve_continuation(continuation(transcribed))  # 40 lean knots, then 80
                record(evaluate(transcribed, flown, "free pitch, flight transcribed",
                                f"pitch_flight_{gravity}_{tag}"))  # fmt: skip
    out = ROOT / "results" / "ocp" / "forward_jump.json"
    out.write_text(json.dumps(rows, indent=1) + "\n")
    write_table(rows, out.with_suffix(".md"))
    print(f"wrote {out} and {out.with_suffix('.md')}")
    return 0 if all(r["success"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
