"""Co-design on Mars and Earth: link lengths and spring optimised with the optimal jump.

python problems/codesign.py            # starts from results/grid_<gravity>_ocp.csv if present

Writes, per gravity: results/codesign_<gravity>.json (one NLP over l1, l3, k, the paper's
symmetric diamond, multistart from the paper's design and the best OCP-grid designs),
results/codesign_<gravity>_free.json (l0 and a non-symmetric 5-bar free as well), and
results/codesign_<gravity>_nested.json (the derivative-free nested search: an independent
check that reaches the same optimum with tens of OCP solves), and results/codesign.md, the
table of all of them next to the best design of the OCP grid and its simulator validation.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from trajopt.cli import main as trajopt_main
from trajopt.design.evaluate import JumpProtocol
from trajopt.design.ocp_grid import OCP_STUDY_KNOTS, OCP_STUDY_PAW
from trajopt.report import write_markdown_table

RUNS = (
    ("", []),
    ("_free", ["--variables", "l0,l1,l2,l3,l4,k"]),
    ("_nested", ["--method", "nested", "--max-evaluations", "30"]),
)


def main() -> int:
    for gravity in ("mars", "earth"):
        for suffix, extra in RUNS:
            out = f"results/codesign_{gravity}{suffix}.json"
            cmd = ["codesign", "--gravity", gravity, "--starts", "3", *extra, "--out", out]
            print("trajopt " + " ".join(cmd), flush=True)
            code = trajopt_main(cmd)
            if code:
                return code
    write_summary()
    return 0


COLUMNS = ["gravity", "method", "variables", "l0_m", "l1_m", "l2_m", "l3_m", "l4_m", "k_n_per_m",
           "apex_body_height_m", "best_grid_apex_m", "solves", "wall_time_s", "fixed_resolve_apex_m",
           "sim_open_loop_apex_m", "sim_ff_pd_apex_m", "housings_clear"]  # fmt: skip


def write_summary(out: Path = Path("results/codesign.md")) -> None:
    p = JumpProtocol()  # the CLI's defaults, which main() runs
    rows = []
    for gravity in ("mars", "earth"):
        for suffix, _ in RUNS:
            path = Path(f"results/codesign_{gravity}{suffix}.json")
            if not path.exists():
                continue
            r = json.loads(path.read_text())
            d, v = r["design"], r.get("validation", {})
            grid = r.get("best_grid_design") or {}
            rows.append(
                {
                    "gravity": gravity,
                    "method": r["method"],
                    "variables": ",".join(n.split("_")[0] for n in r["design_variables"]),
                    **{
                        k: round(d[k], 4) if k != "k_n_per_m" else round(d[k], 1)
                        for k in COLUMNS[3:9]
                    },
                    "apex_body_height_m": r["apex_body_height_m"],
                    "best_grid_apex_m": grid.get("apex_body_height_m"),
                    "solves": r["evaluations"],
                    "wall_time_s": round(r["wall_time_s"], 1),
                    "fixed_resolve_apex_m": v.get("ocp_apex_body_height_m"),
                    "sim_open_loop_apex_m": v.get("sim_open_loop_apex_body_height_m"),
                    "sim_ff_pd_apex_m": v.get("sim_feedforward_pd_apex_body_height_m"),
                    "housings_clear": v.get("housings_clear"),
                }
            )
    write_markdown_table(
        out,
        "Co-design: link lengths and spring optimised with the optimal vertical jump",
        "problems/codesign.py",
        COLUMNS,
        rows,
        f"One-leg rail rig (moves like the biped), {p.torque_limit_nm} Nm, squat {p.squat_deg:g} deg,"
        f" AK70-10 envelope, {OCP_STUDY_PAW} stance paw with {OCP_STUDY_KNOTS} stance knots"
        " (not the OCP's default compliant paw: with it the co-design NLP's optimum is not the"
        " fixed-design optimum at its own design, which the validation requires),"
        f" spring natural length {p.spring_natural_length}{' m' if p.spring_natural_length_m else ''};"
        " the co-design NLP does not bound the squat by the housings (the design moves):"
        " housings_clear says whether its optimum's squat keeps them off the ground. "
        "nlp: one NLP over the design and the trajectory, multistart (solves = starts); nested: "
        "Nelder-Mead over fixed-design OCP solves. best_grid_apex_m: the best design of "
        "results/grid_<gravity>_ocp.csv; fixed_resolve: the OCP at the optimum with the design "
        "fixed; sim: the optimum's torques replayed in the simulator.",
    )


if __name__ == "__main__":
    sys.exit(main())
