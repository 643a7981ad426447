"""Jump and land: push, fly, touch down and come to rest within the motors' limits.

Methods: the biped on the rail (symmetric one-leg rig); stance as in the vertical jump, a
transcribed flight (the legs move freely, the paw stays above the ground), touchdown through a
plastic impulse map with the loop closures active (the paw stops), then a landing stance that
ends at rest, statically held, with the torques within the limit and the AK70-10 envelope. The
objective is the body apex (nominal posture at the apex) or, with --objective energy and
--target-height, the least electrical energy. The push stands on the rigid paw, as the
landing's impulse map and stance do (`jump_and_land(paw_contact=...)`; with the compliant
paw a cold start on Mars stops at a false point of infeasibility: see `jump_and_land`); 30
stance knots (at 50 the KKT systems of this problem are so ill-conditioned that MUMPS
reallocates its memory and an iteration takes ~0.3 s instead of ~10 ms: 278 iterations in
42 s on Earth). Replayed with feedforward + PD, the landing's clock restarted at the
simulator's touchdown, on the OCP's own near-rigid paw; then the rest posture held on the
OCP's static rest torque. The apex replayed on the simulator's compliant paw is listed for
comparison (its softer push loses height).

    python problems/jump_and_land.py            # -> results/ocp/jump_and_land.json
    trajopt solve jump-and-land --gravity mars
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from trajopt.ocp import library
from trajopt.ocp.library import jump_and_land
from trajopt.report import write_markdown_table

ROOT = Path(__file__).resolve().parents[1]
STANCE_KNOTS = 30  # see the module docstring


def build_problem(**options):
    """The CLI entry point: `trajopt solve jump-and-land [options]`."""
    return library.build_problem("jump-and-land", **options)


COLUMNS = [
    "gravity",
    "status",
    "iterations",
    "solve_time_s",
    "apex_body_height_m",
    "sim_apex_body_height_m",
    "ocp_touchdown_s",
    "sim_touchdown_s",
    "ocp_rest_body_height_m",
    "sim_final_body_height_m",
    "sim_final_body_speed_m_s",
    "sim_peak_torque_nm",
    "sim_compliant_paw_apex_m",
]


def write_table(rows, path):
    """Markdown table of the study (produced by this script: do not edit by hand)."""
    write_markdown_table(
        path,
        "Jump and land on the rail (OCP, calibrated losses, event-triggered replay)",
        f"problems/{Path(__file__).name}",
        COLUMNS,
        rows,
        note="Heights and distances in m.",
    )


def main() -> int:
    from trajopt.ocp.solve import solve
    from trajopt.ocp.validate import loss_model_for, replay_landing

    rows = []
    for gravity in ("earth", "mars"):
        result = solve(jump_and_land(gravity=gravity, losses="calibrated", knots=STANCE_KNOTS))
        traj = result.trajectory
        row = {
            "gravity": gravity,
            "status": result.status,
            "success": result.success,
            "iterations": result.iterations,
            "solve_time_s": result.solve_time_s,
            "apex_body_height_m": result.metrics["apex_body_height_m"],
            "stance_duration_s": result.metrics["stance_duration_s"],
            "events": traj.events,
        }
        if result.success:
            rep = replay_landing(result)  # on the OCP's own (near-rigid) paw
            rep.pop("trajectory")
            row.update(rep)
            compliant = replay_landing(result, loss=loss_model_for(result.problem))
            row["sim_compliant_paw_apex_m"] = compliant["sim_apex_body_height_m"]
            result.save(ROOT / "results" / "ocp" / f"jump_and_land_{gravity}")
        rows.append(row)
        print(json.dumps(row), flush=True)
    out = ROOT / "results" / "ocp" / "jump_and_land.json"
    out.write_text(json.dumps(rows, indent=1) + "\n")
    write_table(rows, out.with_suffix(".md"))
    print(f"wrote {out} and {out.with_suffix('.md')}")
    return 0 if all(r["success"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
