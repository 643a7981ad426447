"""The paper's grid search, Earth and Mars: results/grid_<gravity>.csv, .png, grid_summary_*.

Runs `trajopt grid` once per gravity with the paper's ranges (l1 0.10-0.30 m, l3 0.15-0.45 m,
k 600-1000 N/m, l0 0.09 m, squat 120 deg, 21.6 Nm) on the local pool. `--step-mm` coarsens
the length steps (the paper's is 5 mm; the simulator's rate decides what fits in a session,
see benchmarks/bench_grid.py). Interrupted runs resume: just run the same command again.

    python problems/grid_search.py                    # the paper's 5 mm grid
    python problems/grid_search.py --step-mm 10       # 21 x 31 x 5 = 3,255 designs
    python problems/grid_search.py --evaluator ocp --step-mm 20 --l3-step-mm 30 --k-step 200 \
        --suffix _ocp                                 # optimal jumps, 11 x 11 x 3 designs
"""

from __future__ import annotations

import argparse
import sys

from trajopt.cli import main as trajopt_main


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gravity", nargs="+", default=["earth", "mars"])
    ap.add_argument("--step-mm", type=float, default=5.0, help="l1 and l3 step (default 5)")
    ap.add_argument("--l3-step-mm", type=float, help="l3 step if not --step-mm")
    ap.add_argument("--k-step", default="100", help="stiffness step in N/m (default 100)")
    ap.add_argument("--evaluator", default="sim")
    ap.add_argument("--layout", default="symmetric")
    ap.add_argument("--torque-limit-nm", default="21.6")
    ap.add_argument("--loss-model", default="default")
    ap.add_argument("--workers", default=None)
    ap.add_argument("--suffix", default="", help="output results/grid_<gravity><suffix>.csv")
    args, extra = ap.parse_known_args(argv)
    step = f"{args.step_mm / 1000.0:g}"
    step3 = f"{(args.l3_step_mm or args.step_mm) / 1000.0:g}"
    for gravity in args.gravity:
        cmd = [
            "grid", "--gravity", gravity, "--l1", "0.10", "0.30", step, "--l3", "0.15", "0.45", step3,
            "--k", "600", "1000", args.k_step, "--l0", "0.09", "--squat-deg", "120",
            "--torque-limit-nm", args.torque_limit_nm, "--evaluator", args.evaluator,
            "--layout", args.layout, "--loss-model", args.loss_model, *extra,
        ]  # fmt: skip
        if args.suffix:
            cmd += ["--out", f"results/grid_{gravity}{args.suffix}.csv"]
        if args.workers:
            cmd += ["--workers", args.workers]
        print("trajopt " + " ".join(cmd), flush=True)
        code = trajopt_main(cmd)
        if code:
            return code
    return 0


if __name__ == "__main__":
    sys.exit(main())
