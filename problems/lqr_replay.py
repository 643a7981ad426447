"""TVLQR replay ("feedforward-lqr") against feedforward + PD on four OCP jumps (Mars).

Rows: the rigid-paw forward jump free in pitch (30 deg, 60 knots) replayed on the near-rigid
paw (its own contact model) and on the default compliant simulator paw; the gantry forward
jump (compliant OCP, 60 knots); the vertical main job (rail, compliant). Each replay reports
the simulated distance and body apex against the OCP's, and the seconds the linearisation
along the stance takes.

    python problems/lqr_replay.py     # -> results/ocp/lqr_replay.json and .md
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from trajopt.ocp.library import forward_jump, vertical_jump
from trajopt.ocp.solve import solve
from trajopt.ocp.validate import loss_model_for, near_rigid_paw, replay
from trajopt.report import write_markdown_table

ROOT = Path(__file__).resolve().parents[1]
MODES = ("feedforward-pd", "feedforward-lqr")


def cases():
    """(name, problem, paw) of every row; paw "near-rigid" or "compliant"."""
    free = forward_jump(
        gravity="mars", takeoff_angle_deg=30.0, gantry=False, losses="calibrated", knots=60
    ).with_(paw_contact="rigid")
    gantry = forward_jump(gravity="mars", takeoff_angle_deg=30.0, gantry=True, knots=60)
    return [
        ("forward free pitch, rigid OCP", free, "near-rigid"),
        ("forward free pitch, rigid OCP", free, "compliant"),
        ("forward gantry", gantry, "compliant"),
        ("vertical main job", vertical_jump(gravity="mars"), "compliant"),
    ]


def rel(sim, ocp):
    return None if sim is None or ocp is None else (sim - ocp) / ocp


def main() -> int:
    rows, solved = [], {}
    for name, problem, paw in cases():
        if name not in solved:
            solved[name] = solve(problem)
        result = solved[name]
        if not result.success:
            raise RuntimeError(f"{name}: the OCP did not converge ({result.status})")
        loss = near_rigid_paw(loss_model_for(problem)) if paw == "near-rigid" else None
        row = {
            "case": name,
            "sim paw": paw,
            "ocp distance m": result.metrics.get("distance_m"),
            "ocp apex m": result.metrics["apex_body_height_m"],
        }
        for mode in MODES:
            wall = time.perf_counter()
            out = replay(result, mode, loss=loss)
            ctrl = out["trajectory"].metadata["controller"]
            tag = "pd" if mode == "feedforward-pd" else "lqr"
            dist = out.get("sim_distance_m")
            row[f"{tag} distance m"] = dist
            row[f"{tag} distance err"] = rel(dist, row["ocp distance m"])
            row[f"{tag} apex m"] = out["sim_apex_body_height_m"]
            row[f"{tag} apex err"] = out["apex_relative_error"]
            row[f"{tag} replay s"] = time.perf_counter() - wall
            if tag == "lqr":
                row["lqr linearisation s"] = ctrl["lqr"]["linearisation_s"]
        rows.append(row)
        print(json.dumps(row), flush=True)
    out_dir = ROOT / "results" / "ocp"
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "lqr_replay.json").write_text(json.dumps(rows, indent=1) + "\n")
    write_markdown_table(
        out_dir / "lqr_replay.md",
        "TVLQR replay against feedforward + PD (Mars)",
        "problems/lqr_replay.py",
        list(rows[0]),
        rows,
        "Errors relative to the OCP's distance and body apex.",
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
