"""Co-design of the 5-bar link lengths and spring stiffness with the optimal vertical jump.

Nested search (see trajopt.design.codesign): bounded Nelder-Mead over (l1, l3, k) in the
paper's grid ranges, each design's apex from the vertical-jump OCP, multistart from the best
designs of the OCP grid (results/grid_<gravity>_ocp.csv, from `trajopt grid --evaluator ocp`).
The optimum is validated in the simulator (OCP torques replayed, and the PID protocol).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from trajopt.cli import UsageError
from trajopt.design.evaluate import JumpProtocol
from trajopt.design.space import make_design
from trajopt.design.store import read_grid_csv

HELP = "co-design link lengths and spring with the optimal jump (nested OCP, multistart)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gravity", default="mars", help="earth | mars | moon | m/s^2 (default mars)")
    p.add_argument("--torque-limit-nm", type=float, default=21.6, help="default 21.6 (the grid's)")
    p.add_argument("--squat-deg", type=float, default=120.0, help="deepest squat (default 120)")
    p.add_argument(
        "--grid", type=Path, help="OCP grid CSV (default results/grid_<gravity>_ocp.csv)"
    )
    p.add_argument(
        "--starts", type=int, default=3, help="multistart: best grid designs (default 3)"
    )
    p.add_argument("--max-evaluations", type=int, default=40, help="OCP solves per start")
    p.add_argument("--no-validate", action="store_true", help="skip the simulator validation")
    p.add_argument("--out", type=Path, help="JSON result (default results/codesign_<gravity>.json)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def run(args: argparse.Namespace) -> int:
    from trajopt.design.codesign import codesign, top_designs, validate_in_simulator

    try:
        protocol = JumpProtocol(
            gravity=args.gravity, torque_limit_nm=args.torque_limit_nm, squat_deg=args.squat_deg
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if not (1 <= args.starts <= 20):
        raise UsageError(f"--starts must be in [1, 20], got {args.starts}")
    if not (4 <= args.max_evaluations <= 1000):
        raise UsageError(f"--max-evaluations must be in [4, 1000], got {args.max_evaluations}")
    grid = args.grid or Path("results") / f"grid_{protocol.gravity_name}_ocp.csv"
    best_grid = None
    if grid.exists():
        rows = [r for r in read_grid_csv(grid) if r["layout"] == "symmetric"]
        starts = top_designs(rows, args.starts)
        ok = [r for r in rows if r["status"] == "ok" and math.isfinite(r["body_max_m"])]
        if ok:
            b = max(ok, key=lambda r: r["body_max_m"])
            best_grid = {"l1_m": b["l1_m"], "l3_m": b["l3_m"], "k_n_per_m": b["k_n_per_m"],
                         "apex_body_height_m": b["body_max_m"], "grid": str(grid)}  # fmt: skip
    else:
        starts = []
    if not starts:
        starts = [make_design(0.18, 0.30, 800.0)]  # the paper's design, said in the output
    result = codesign(protocol, starts, max_evaluations=args.max_evaluations)
    out = result.as_dict()
    out["gravity"] = protocol.gravity_name
    out["protocol"] = protocol.as_dict()
    out["best_grid_design"] = best_grid
    out["starts_from"] = str(grid) if grid.exists() else "paper design (no OCP grid found)"
    if best_grid is not None:
        out["gain_over_best_grid_m"] = out["apex_body_height_m"] - best_grid["apex_body_height_m"]
    if not args.no_validate:
        out["validation"] = validate_in_simulator(result.design, protocol, result.raw)
    out["history"] = result.history
    path = args.out or Path("results") / f"codesign_{protocol.gravity_name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    if args.json:
        print(json.dumps({k: v for k, v in out.items() if k != "history"}, indent=2))
    else:
        d = out["design"]
        print(
            f"co-design ({protocol.gravity_name}): l1={d['l1_m']:.4f} l3={d['l3_m']:.4f}"
            f" k={d['k_n_per_m']:.1f} apex {out['apex_body_height_m']:.3f} m in"
            f" {out['wall_time_s']:.1f} s ({out['evaluations']} OCP solves) -> {path}"
        )
        if best_grid:
            print(f"best grid design: apex {best_grid['apex_body_height_m']:.3f} m")
    return 0
