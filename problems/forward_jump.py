"""Forward jump: the longest jump of the biped free in the sagittal plane.

Methods (the paper's forward-jump simulations, with an optimal controller): the planar
one-leg rig (base x, z and pitch free; both legs of the biped coincide in the sagittal plane),
at rest on its paw, pushes with the motors under the torque limit and the AK70-10 envelope; it
takes off at 30 deg from vertical (the paper) or at the best angle; the legs hold the nominal
posture in flight and the body must land within 20 deg of level. Distance: body travel from the
start to touchdown (body back at its standing height); apogee: the body apex. Earth and Mars.

    python problems/forward_jump.py             # the study -> results/ocp/forward_jump.json
    trajopt solve forward-jump --gravity mars --takeoff-angle free
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from trajopt.ocp.library import forward_jump

ROOT = Path(__file__).resolve().parents[1]


def build_problem(**options):
    """The CLI entry point: `trajopt solve forward-jump [options]`."""
    options.pop("base", None)
    return forward_jump(**options)


def main() -> int:
    from trajopt.ocp.solve import solve

    rows = []
    for gravity in ("earth", "mars"):
        for angle in (30.0, None):
            result = solve(forward_jump(gravity=gravity, takeoff_angle_deg=angle))
            row = {
                "gravity": gravity,
                "takeoff_angle": "free" if angle is None else angle,
                "status": result.status,
                "success": result.success,
                "iterations": result.iterations,
                "solve_time_s": result.solve_time_s,
            }
            row.update(
                {
                    k: result.metrics.get(k)
                    for k in (
                        "distance_m",
                        "apogee_m",
                        "paw_clearance_m",
                        "takeoff_angle_deg",
                        "pitch_touchdown_deg",
                        "stance_duration_s",
                        "takeoff_speed_m_s",
                    )
                }
            )
            if result.success:
                tag = "free" if angle is None else f"{angle:g}deg"
                result.save(ROOT / "results" / "ocp" / f"forward_{gravity}_{tag}")
            rows.append(row)
            print(json.dumps(row), flush=True)
    out = ROOT / "results" / "ocp" / "forward_jump.json"
    out.write_text(json.dumps(rows, indent=1) + "\n")
    print(f"wrote {out}")
    return 0 if all(r["success"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
