"""Vertical jump: the highest body apex the motors can reach from a standing squat.

Methods (as the paper's simulations, with an optimal controller instead of a saturated PID):
the biped with locked hips on a vertical rail, modelled by the symmetric one-leg rig; it starts
at rest in any posture up to the squat limit, its motors limited to the torque limit and the
AK70-10 torque-speed envelope, and pushes until lift-off; in flight the legs hold the nominal
17.5 deg posture. Reported: body apex (5-bar motor axes) and paw clearance. Then the same
robot free in the sagittal plane (planar base, pitch free) with a vertical take-off; Earth and
Mars gravity. The stance paw is the simulator's compliant paw; 60 stance knots (the library's
default, also `trajopt solve vertical-jump`'s), so that the step that resolves its contact
mode (<= 2.2 ms) leaves the push its natural length (`stance_duration_s` in the table). Each
optimum is replayed in the simulator open loop and with feedforward + PD.

    python problems/vertical_jump.py            # the study -> results/ocp/vertical_jump.json
    trajopt solve vertical-jump --gravity mars  # one solve through the CLI
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from trajopt.ocp import library
from trajopt.ocp.library import vertical_jump
from trajopt.report import write_markdown_table

ROOT = Path(__file__).resolve().parents[1]
KNOTS = 60  # stance knots: the compliant paw's step bound leaves the push its natural length


def build_problem(**options):
    """The CLI entry point: `trajopt solve vertical-jump [options]`."""
    return library.build_problem("vertical-jump", **options)


COLUMNS = [
    "base",
    "gravity",
    "spring_n_per_m",
    "flight_posture",
    "objective",
    "status",
    "iterations",
    "solve_time_s",
    "apex_body_height_m",
    "paw_clearance_m",
    "stance_duration_s",
    "sim_open-loop_apex_body_height_m",
    "sim_feedforward-pd_apex_body_height_m",
    "sim_open-loop_paw_clearance_m",
    "sim_feedforward-pd_paw_clearance_m",
]


def write_table(rows, path):
    """Markdown table of the study (produced by this script: do not edit by hand)."""
    write_markdown_table(
        path,
        "Vertical jumps (OCP, calibrated losses, replayed in the simulator)",
        f"problems/{Path(__file__).name}",
        COLUMNS,
        rows,
        note="Heights and distances in m.",
    )


def main() -> int:
    from trajopt.ocp.solve import solve
    from trajopt.ocp.validate import replay

    rows = []
    cases = [
        (base, gravity, spring, "nominal", "body-apex")
        for base in ("rail", "planar")
        for gravity in ("earth", "mars")
        for spring in (435.0, 870.0)
    ]
    # Flight posture: extending the legs at the apex raises the body, tucking raises the paws.
    cases += [
        ("rail", gravity, 435.0, "free", objective)
        for gravity in ("earth", "mars")
        for objective in ("body-apex", "paw-clearance")
    ]
    for base, gravity, spring, posture, objective in cases:
        problem = vertical_jump(
            gravity=gravity,
            spring_n_per_m=spring,
            base=base,
            losses="calibrated",
            flight_posture=posture,
            objective=objective,
            knots=KNOTS,
        )
        result = solve(problem)
        row = {
            "base": base,
            "gravity": gravity,
            "spring_n_per_m": spring,
            "flight_posture": posture,
            "objective": objective,
            "status": result.status,
            "success": result.success,
            "iterations": result.iterations,
            "solve_time_s": result.solve_time_s,
        }
        row.update(
            {
                k: result.metrics[k]
                for k in ("apex_body_height_m", "paw_clearance_m", "stance_duration_s")
            }
        )
        if result.success:
            for mode in ("open-loop", "feedforward-pd"):
                rep = replay(result, mode)
                row[f"sim_{mode}_apex_body_height_m"] = rep["sim_apex_body_height_m"]
                row[f"sim_{mode}_paw_clearance_m"] = rep["sim_paw_clearance_m"]
            tag = "" if posture == "nominal" else f"_free_{objective}"
            result.save(ROOT / "results" / "ocp" / f"vertical_{base}_{gravity}_k{spring:.0f}{tag}")
        rows.append(row)
        print(json.dumps(row), flush=True)
    out = ROOT / "results" / "ocp" / "vertical_jump.json"
    out.write_text(json.dumps(rows, indent=1) + "\n")
    write_table(rows, out.with_suffix(".md"))
    print(f"wrote {out} and {out.with_suffix('.md')}")
    return 0 if all(r["success"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
