"""PID-protocol map vs OCP-optimal map of the same designs: figure, ranks, best designs.

Reads results/grid_<gravity><pid-suffix>.csv (trajopt grid, paper protocol) and
results/grid_<gravity>_ocp.csv (trajopt grid --evaluator ocp) and writes
results/grid_compare_<gravity>.png, .json and .md.

    python problems/grid_compare.py --pid-suffix _20x30mm
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from trajopt.design.heatmaps import plot_comparison
from trajopt.design.store import read_grid_csv
from trajopt.design.summary import compare_maps


def _table(title: str, rows: list[dict], own: str, other: str) -> list[str]:
    lines = [f"### {title}", "", f"| l1 (m) | l3 (m) | k (N/m) | {own} apex (m) | {other} apex (m) | rank in {other} |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        lines.append(
            f"| {r['l1_m']:.3f} | {r['l3_m']:.3f} | {r['k_n_per_m']:.0f} |"
            f" {r['apex_body_height_m']:.3f} | {r['other_apex_body_height_m']:.3f} | {r['rank_in_other']} |"
        )
    return [*lines, ""]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gravity", nargs="+", default=["earth", "mars"])
    ap.add_argument("--pid-suffix", default="", help="PID grid file suffix (e.g. _20x30mm)")
    ap.add_argument("--results", type=Path, default=Path("results"))
    args = ap.parse_args(argv)
    for g in args.gravity:
        pid_path = args.results / f"grid_{g}{args.pid_suffix}.csv"
        ocp_path = args.results / f"grid_{g}_ocp.csv"
        pid, ocp = read_grid_csv(pid_path), read_grid_csv(ocp_path)
        cmp = compare_maps(pid, ocp)
        cmp.update({"gravity": g, "pid_grid": str(pid_path), "ocp_grid": str(ocp_path)})
        png = plot_comparison(
            [("PID protocol", pid), ("OCP-optimal", ocp)],
            args.results / f"grid_compare_{g}.png",
            f"{g}: paper PID protocol vs optimal jump (OCP), 21.6 Nm, squat <= 120 deg",
        )
        (args.results / f"grid_compare_{g}.json").write_text(json.dumps(cmp, indent=2) + "\n")
        md = [f"# PID protocol vs optimal jump, {g}", "",
              f"{cmp['designs_in_both']} designs solved by both ({pid_path}, {ocp_path});"
              f" Spearman rank correlation of the apexes {cmp['spearman_rank_correlation']:.3f};"
              f" mean OCP gain {cmp['mean_gain_b_minus_a_m']:.3f} m.", "",
              *_table("Best designs of the PID map", cmp["top_a"], "PID", "OCP"),
              *_table("Best designs of the OCP map", cmp["top_b"], "OCP", "PID"),
              "### Best designs of the OCP map, whatever the PID protocol made of them", "",
              "| l1 (m) | l3 (m) | k (N/m) | OCP apex (m) | PID status |", "|---|---|---|---|---|",
              *(f"| {r['l1_m']:.3f} | {r['l3_m']:.3f} | {r['k_n_per_m']:.0f} |"
                f" {r['apex_body_height_m']:.3f} | {r['status_in_other']} |" for r in cmp["top_b_any"]),
              "", f"Figure: {png.name}", ""]  # fmt: skip
        (args.results / f"grid_compare_{g}.md").write_text("\n".join(md))
        print(f"{g}: rho = {cmp['spearman_rank_correlation']:.3f} -> {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
