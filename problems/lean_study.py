"""How finely must a forward jump's lean over its paw be resolved for a joint-PD replay to keep the jump?

Methods: free in pitch, the biped stands on a point paw, an unstable equilibrium (the body
falls off it with a time constant of sqrt(l / g), ~0.2 s on Earth for a ~0.3 m leg, ~0.3 s
on Mars). A forward jump leans over the paw before it pushes (`Stance.lean_knots` knots of
the stance, one step each); the OCP takes the longest lean it may (`forward_jump(lean_max_s)`,
1 s by default) although the distance is nearly flat in it. A replay from rest starts with the
lean, where the mismatch between the OCP and the simulator (the scheme's error above all)
grows with the unstable mode; joint PD does not feed back the body's state, so it cannot
stop that drift, and the push (torques at their limit much of the time) turns a millimetre
of it at the lean's end into a few % of distance.

Two sweeps, for each gravity and take-off angle (30 deg and free): the lean's knots (40-80,
steps of 25-12.5 ms over the 1 s lean) and, at 40 knots, the lean's bound (0.6, 0.8 s). Each
row solves the forward jump free in pitch with its flight transcribed
(`problems/forward_jump.py`'s problem: calibrated losses, 80 push knots, 50 flight knots;
solved cold at 40 lean knots, a finer lean then from there: `library.continuation`) and
replays it from rest open loop, with feedforward + PD and with feedforward + TVLQR. Per row:
the optimum (distance, lean), each replay's distance and apex errors against the OCP's, and
the FF+PD replay's drift at the lean's end: the COM's horizontal position over the paw,
simulator minus OCP (`ffpd_lean_end_com_error_mm`). Rows are written as they finish (an
interrupted run keeps them).

    python problems/lean_study.py          # -> results/ocp/lean_study.json, .md
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from trajopt.ocp.library import PUSH_KNOTS, continuation, forward_jump
from trajopt.ocp.solve import solve_continuation
from trajopt.ocp.transcription import problem_robot
from trajopt.ocp.validate import replay
from trajopt.report import write_markdown_table
from trajopt.sim.simulator import SimulationError

ROOT = Path(__file__).resolve().parents[1]
LEAN_KNOTS = (40, 60, 70, 80)  # over the default 1 s lean
LEAN_MAX_S = (0.6, 0.8)  # with 40 lean knots
MODES = ("open-loop", "feedforward-pd", "feedforward-lqr")
TOLERANCE = 0.02  # the replay criterion: within 2 % of the OCP's distance and apex
COLUMNS = [
    "gravity",
    "takeoff_angle",
    "lean_knots",
    "lean_max_s",
    "lean_duration_s",
    "status",
    "distance_m",
    "apogee_m",
    "takeoff_angle_deg",
    "iterations",
    "solve_time_s",
    *(f"{m}_{k}" for m in MODES for k in ("distance_error_pct", "apex_error_pct")),
    "ffpd_lean_end_com_error_mm",
    "ffpd_within_2pct",
]


def com_over_paw_m(robot, q: np.ndarray) -> float:
    """Horizontal position of the COM over the (front) paw."""
    m, d = robot.model, robot.model.createData()
    pin.framesForwardKinematics(m, d, q)
    com = pin.centerOfMass(m, d, q)
    return float(com[0] - d.oMf[m.getFrameId("leg_paw_front")].translation[0])


def study_row(gravity: str, angle: float | None, lean_knots: int, lean_max_s: float) -> dict:
    problem = forward_jump(
        gravity=gravity,
        takeoff_angle_deg=angle,
        losses="calibrated",
        gantry=False,
        knots=lean_knots + PUSH_KNOTS,
        lean_knots=lean_knots,
        flight_knots=50,
        lean_max_s=lean_max_s,
    )
    result = solve_continuation(continuation(problem))
    row = {
        "gravity": gravity,
        "takeoff_angle": "free" if angle is None else angle,
        "lean_knots": lean_knots,
        "lean_max_s": lean_max_s,
        "status": result.status,
        "success": result.success,
        "iterations": result.iterations,
        "solve_time_s": result.solve_time_s,
    }
    keys = ("distance_m", "apogee_m", "takeoff_angle_deg", "lean_duration_s")
    row.update({k: result.metrics.get(k) for k in keys})
    if not result.success:
        return row
    distance = result.metrics["distance_m"]
    robot = problem_robot(problem)
    lean_end = problem.stance.lean_knots
    ocp = result.trajectory
    for mode in MODES:
        try:
            rep = replay(result, mode)
        except SimulationError as exc:
            row[f"{mode}_distance_error_pct"] = f"diverged ({exc})"
            continue
        if rep.get("sim_distance_m") is not None:
            row[f"{mode}_distance_error_pct"] = 100.0 * (rep["sim_distance_m"] / distance - 1.0)
        row[f"{mode}_apex_error_pct"] = 100.0 * rep["apex_relative_error"]
        if mode == "feedforward-pd":
            sim = rep["trajectory"]
            k = min(int(np.searchsorted(sim.t, ocp.t[lean_end])), len(sim.t) - 1)
            drift = com_over_paw_m(robot, sim.q[k]) - com_over_paw_m(robot, ocp.q[lean_end])
            row["ffpd_lean_end_com_error_mm"] = 1e3 * drift
            errors = (row.get(f"{mode}_distance_error_pct"), row[f"{mode}_apex_error_pct"])
            row["ffpd_within_2pct"] = all(
                isinstance(e, float) and abs(e) <= 100.0 * TOLERANCE for e in errors
            )
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lean-knots", type=int, nargs="+", default=LEAN_KNOTS)
    parser.add_argument("--lean-max-s", type=float, nargs="+", default=LEAN_MAX_S)
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "ocp" / "lean_study.json")
    args = parser.parse_args(argv)
    out = args.out
    rows = []
    start = time.perf_counter()
    sweep = [(k, 1.0) for k in args.lean_knots] + [(40, s) for s in args.lean_max_s]
    cases = [(g, a, *c) for g in ("earth", "mars") for a in (30.0, None) for c in sweep]
    for i, case in enumerate(cases, 1):
        rows.append(study_row(*case))
        print(f"[{i}/{len(cases)}, {time.perf_counter() - start:.0f} s]", json.dumps(rows[-1]))
        out.write_text(json.dumps(rows, indent=1) + "\n")  # finished rows survive an interrupt
        write_markdown_table(
            out.with_suffix(".md"),
            "Lean resolution against the replays from rest (free in pitch, flight transcribed)",
            f"problems/{Path(__file__).name}",
            COLUMNS,
            rows,
            note="Errors in % of the OCP's distance and apex; the COM drift in mm.",
        )
    print(f"wrote {out} and {out.with_suffix('.md')}")
    return 0 if all(r["success"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
