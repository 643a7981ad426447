"""Jump and land: push, fly, touch down and come to rest within the motors' limits.

Methods: the biped on the rail (symmetric one-leg rig); stance as in the vertical jump, a
transcribed flight (the legs move freely, the paw stays above the ground), touchdown through a
plastic impulse map with the loop closures active (the paw stops), then a landing stance that
ends at rest, statically held, with the torques within the limit and the AK70-10 envelope. The
objective is the body apex (nominal posture at the apex) or, with --objective energy and
--target-height, the least electrical energy. Two pushes: on the rigid paw (the library's
default, 30 stance knots, seeded by the closed-form vertical jump of the same stance:
`library.continuation`), as the landing's impulse map and stance are rigid; and on the
simulator's compliant paw (60 stance knots, as the vertical jump, from a cold start).
Replayed with feedforward + PD, the landing's clock restarted at the simulator's touchdown, on
the OCP's own paw (near-rigid for the rigid push, the simulator's compliant paw for the
compliant one, whose landing is rigid in the OCP: the replay rests lower by about the paw's
static compression: `sim_rest_offset_mm` against `paw_static_compression_mm`); then the rest posture held on the OCP's
static rest torque. The rigid push's apex replayed on the simulator's compliant paw is listed
for comparison (its push on the softer paw loses height).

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
STANCE_KNOTS = {"rigid": 30, "compliant": 60}  # see the module docstring


def build_problem(**options):
    """The CLI entry point: `trajopt solve jump-and-land [options]`."""
    return library.build_problem("jump-and-land", **options)


COLUMNS = [
    "gravity",
    "paw_contact",
    "stance_knots",
    "status",
    "iterations",
    "solve_time_s",
    "apex_body_height_m",
    "sim_apex_body_height_m",
    "ocp_touchdown_s",
    "sim_touchdown_s",
    "ocp_rest_body_height_m",
    "sim_final_body_height_m",
    "sim_rest_offset_mm",
    "paw_static_compression_mm",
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
        note="Heights and distances in m; `sim_rest_offset_mm`: the replay's rest height "
        "minus the OCP's.",
    )


def main() -> int:
    from trajopt.ocp.solve import solve_continuation
    from trajopt.ocp.validate import loss_model_for, replay_landing

    rows = []
    for paw_contact, knots in STANCE_KNOTS.items():
        for gravity in ("earth", "mars"):
            problem = jump_and_land(
                gravity=gravity, losses="calibrated", knots=knots, paw_contact=paw_contact
            )
            result = solve_continuation(library.continuation(problem))
            traj = result.trajectory
            row = {
                "gravity": gravity,
                "paw_contact": paw_contact,
                "stance_knots": knots,
                "status": result.status,
                "success": result.success,
                "iterations": result.iterations,
                "solve_time_s": result.solve_time_s,
                "continuation": result.metrics["continuation"],
                "apex_body_height_m": result.metrics["apex_body_height_m"],
                "stance_duration_s": result.metrics["stance_duration_s"],
                "paw_static_compression_mm": 1e3 * result.metrics["initial_paw_penetration_m"],
                "events": traj.events,
            }
            if result.success:
                rep = replay_landing(result)  # on the OCP's own paw
                rep.pop("trajectory")
                row.update(rep)
                offset = rep["sim_final_body_height_m"] - rep["ocp_rest_body_height_m"]
                row["sim_rest_offset_mm"] = 1e3 * offset
                if paw_contact == "rigid":
                    compliant = replay_landing(result, loss=loss_model_for(result.problem))
                    row["sim_compliant_paw_apex_m"] = compliant["sim_apex_body_height_m"]
                else:  # its own paw is the compliant one
                    row["sim_compliant_paw_apex_m"] = rep["sim_apex_body_height_m"]
                name = "jump_and_land" + ("_compliant" if paw_contact == "compliant" else "")
                result.save(ROOT / "results" / "ocp" / f"{name}_{gravity}")
            rows.append(row)
            print(json.dumps(row), flush=True)
    out = ROOT / "results" / "ocp" / "jump_and_land.json"
    out.write_text(json.dumps(rows, indent=1) + "\n")
    write_table(rows, out.with_suffix(".md"))
    print(f"wrote {out} and {out.with_suffix('.md')}")
    return 0 if all(r["success"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
