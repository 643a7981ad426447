"""Co-design of the 5-bar link lengths and spring stiffness with the optimal vertical jump.

Default (`--method nlp`): one NLP whose decision variables are the design (l1, l3, k by
default; `--variables` adds l0 or a non-symmetric 5-bar) and the jump trajectory
(trajopt.design.codesign), multistart from the paper's design and the best designs of the
OCP grid (results/grid_<gravity>_ocp.csv, from `trajopt grid --evaluator ocp`).
`--method nested`: the derivative-free nested search, an independent check (slower).
The optimum is validated: fixed-design re-solve, simulator replays, the PID protocol.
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
from trajopt.paths import output_path

HELP = "co-design link lengths and spring with the optimal jump (one NLP, multistart)"
SHORT_NAMES = {
    "l0": "l0_m",
    "l1": "l1_m",
    "l2": "l2_m",
    "l3": "l3_m",
    "l4": "l4_m",
    "k": "k_n_per_m",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gravity", default="mars", help="earth | mars | moon | m/s^2 (default mars)")
    p.add_argument("--torque-limit-nm", type=float, default=21.6, help="default 21.6 (the grid's)")
    p.add_argument("--squat-deg", type=float, default=120.0, help="deepest squat (default 120)")
    p.add_argument("--method", choices=("nlp", "nested"), default="nlp", help="default nlp")
    p.add_argument(
        "--variables",
        default="l1,l3,k",
        help="design variables, from l0,l1,l2,l3,l4,k (default l1,l3,k: the symmetric diamond;"
        " l2/l4 free the rear chain)",
    )
    p.add_argument(
        "--bound",
        action="append",
        default=[],
        metavar="NAME=LO:HI",
        help="box of a variable (default the paper's grid; l0 0.06:0.12), e.g. --bound l3=0.2:0.4",
    )
    p.add_argument(
        "--grid", type=Path, help="OCP grid CSV (default results/grid_<gravity>_ocp.csv)"
    )
    p.add_argument(
        "--starts", type=int, default=3, help="multistart: best grid designs (default 3)"
    )
    p.add_argument(
        "--max-evaluations", type=int, default=40, help="nested only: OCP solves per start"
    )
    p.add_argument("--no-validate", action="store_true", help="skip the validation")
    p.add_argument("--out", type=Path, help="JSON result (default results/codesign_<gravity>.json)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def parse_design_variables(text: str, bound_items: list[str] = (), option: str = "--variables"):
    """DesignVariables from 'l1,l3,k' and ['l3=0.2:0.4', ...] (UsageError naming the problem)."""
    from trajopt.design.codesign import design_variables

    names = []
    for token in (t.strip() for t in text.split(",") if t.strip()):
        if token not in SHORT_NAMES and token not in SHORT_NAMES.values():
            raise UsageError(f"{option}: unknown {token!r}; allowed {', '.join(SHORT_NAMES)}")
        names.append(SHORT_NAMES.get(token, token))
    bounds = {}
    for item in bound_items:
        try:
            name, box = item.split("=")
            lo, hi = (float(x) for x in box.split(":"))
        except ValueError:
            raise UsageError(f"--bound {item!r}: expected NAME=LO:HI, e.g. l3=0.2:0.4") from None
        if name not in SHORT_NAMES and name not in SHORT_NAMES.values():
            raise UsageError(
                f"--bound: unknown variable {name!r}; allowed {', '.join(SHORT_NAMES)}"
            )
        bounds[SHORT_NAMES.get(name, name)] = (lo, hi)
    try:
        return design_variables(tuple(names), bounds)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    from trajopt.design.codesign import codesign, top_designs, validate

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
    variables = parse_design_variables(args.variables, args.bound)
    if args.method == "nested" and variables.names != ("l1_m", "l3_m", "k_n_per_m"):
        raise UsageError("--method nested varies l1,l3,k only")
    if args.grid is not None and not args.grid.is_file():
        raise UsageError(f"--grid {args.grid}: no such grid CSV")
    path = output_path(
        args.out or Path("results") / f"codesign_{protocol.gravity_name}.json", "--out", (".json",)
    )
    grid = args.grid or Path("results") / f"grid_{protocol.gravity_name}_ocp.csv"
    best_grid, starts = None, [make_design(0.18, 0.30, 800.0)]  # the paper's design first
    if grid.exists():
        rows = [r for r in read_grid_csv(grid) if r["layout"] == "symmetric"]
        starts += [d for d in top_designs(rows, args.starts) if d.key != starts[0].key]
        ok = [r for r in rows if r["status"] == "ok" and math.isfinite(r["body_max_m"])]
        if ok:
            b = max(ok, key=lambda r: r["body_max_m"])
            best_grid = {"l1_m": b["l1_m"], "l3_m": b["l3_m"], "k_n_per_m": b["k_n_per_m"],
                         "apex_body_height_m": b["body_max_m"], "grid": str(grid)}  # fmt: skip
    lo, hi = variables.lower, variables.upper
    for d in starts:  # starts outside a user box are moved into it
        for name, a, b in zip(variables.names, lo, hi, strict=True):
            if not (a <= getattr(d, name) <= b):
                raise UsageError(
                    f"start design {name}={getattr(d, name)} is outside --bound {name}={a}:{b}"
                )
    log = None if args.json else print
    if args.method == "nlp":
        result = codesign(protocol, starts, variables, log=log)
    else:
        from trajopt.design.codesign_nested import codesign_nested

        result = codesign_nested(protocol, starts, max_evaluations=args.max_evaluations, log=log)
    out = result.as_dict()
    out["gravity"] = protocol.gravity_name
    out["protocol"] = protocol.as_dict()
    out["design_variables"] = {n: [a, b] for n, a, b in zip(variables.names, lo, hi, strict=True)}
    out["best_grid_design"] = best_grid
    out["starts_from"] = "paper design" + (f" + best designs of {grid}" if grid.exists() else "")
    if best_grid is not None:
        out["gain_over_best_grid_m"] = out["apex_body_height_m"] - best_grid["apex_body_height_m"]
    if not args.no_validate:
        out["validation"] = validate(result, protocol)
    out["history"] = result.history
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    if args.json:
        print(json.dumps({k: v for k, v in out.items() if k != "history"}, indent=2))
    else:
        d = out["design"]
        print(
            f"co-design ({protocol.gravity_name}, {result.method}): l1={d['l1_m']:.4f}"
            f" l3={d['l3_m']:.4f} k={d['k_n_per_m']:.1f} apex {out['apex_body_height_m']:.4f} m"
            f" in {out['wall_time_s']:.1f} s ({out['evaluations']} solves) -> {path}"
        )
        if best_grid:
            print(f"best grid design: apex {best_grid['apex_body_height_m']:.4f} m")
    return 0
