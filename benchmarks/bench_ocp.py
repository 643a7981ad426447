"""Solver time of the jump OCPs on this machine: iterations, time per iteration, and the share
spent evaluating functions (CasADi, SX expanded) versus in IPOPT and MUMPS.

Targets (2-core machine): rail vertical jump < 1 s, planar forward jump < 5 s (on the gantry;
free in pitch too, where `trajopt solve` runs a two-solve continuation, `library.continuation`,
whose iterations and time are the sums: with the closed-form flight the lean band is reached
from the gantry's; with the flight transcribed, the default, the 80-knot lean is refined from
a cold 40-knot solve, with the URDF's losses and with the calibrated ones, `trajopt solve`'s
default), jump-and-land < 10 s of solver time. Prints a table; `--repeat N` takes the median
of N solves.

    python benchmarks/bench_ocp.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

from trajopt.ocp.library import continuation, forward_jump, jump_and_land, vertical_jump
from trajopt.ocp.solve import solve, solve_continuation

CASES = [
    ("vertical jump, rail, Earth", lambda: vertical_jump(gravity="earth"), 1.0),
    ("vertical jump, rail, Mars", lambda: vertical_jump(gravity="mars"), 1.0),
    ("forward jump 30 deg, planar, Mars", lambda: forward_jump(gravity="mars"), 5.0),
    # free in pitch, the closed-form flight: the lean band reached by continuation (two solves)
    (
        "forward jump 30 deg, free pitch, Mars",
        lambda: continuation(forward_jump(gravity="mars", gantry=False, flight_knots=0)),
        5.0,
    ),
    # free in pitch with the flight transcribed to touchdown (the default): a cold solve at 40
    # lean knots, then the default 80 refined from it (two solves)
    (
        "forward 30 deg, pitch + flight, Mars",
        lambda: continuation(forward_jump(gravity="mars", gantry=False, flight_knots=50)),
        5.0,
    ),
    # the same with the calibrated losses: `trajopt solve`'s default and the forward study's
    (
        "forward 30 deg, pitch + flight, Mars, cal.",
        lambda: continuation(
            forward_jump(gravity="mars", gantry=False, flight_knots=50, losses="calibrated")
        ),
        5.0,
    ),
    ("jump and land, rail, Earth", lambda: jump_and_land(gravity="earth"), 10.0),
]


def _solve(problem):
    return solve_continuation(problem) if isinstance(problem, tuple) else solve(problem)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    header = (
        f"{'problem':42s} {'status':18s} {'iter':>5s} {'solve s':>8s} {'ms/iter':>8s} "
        f"{'f-eval %':>8s} {'ipopt+mumps %':>13s} {'build s':>8s} {'target s':>8s}"
    )
    print(header)
    print("-" * len(header))
    ok = True
    for name, make, target in CASES:
        runs = []
        for _ in range(max(1, args.repeat)):
            t0 = time.perf_counter()
            result = _solve(make())
            runs.append((result, time.perf_counter() - t0))
        result = sorted(runs, key=lambda r: r[0].solve_time_s)[len(runs) // 2][0]
        solve_s = statistics.median(r.solve_time_s for r, _ in runs)
        st = result.stats  # a continuation: its last solve's share
        share = st["t_wall_function_evaluation_s"] / st["t_wall_total_s"]
        it = max(1, result.iterations)  # a continuation: summed over its solves
        ok &= result.success and solve_s < target
        print(
            f"{name:42s} {result.status:18s} {it:5d} {solve_s:8.3f} "
            f"{1000 * solve_s / it:8.2f} {100 * share:8.1f} {100 * (1 - share):13.1f} "
            f"{result.build_time_s:8.2f} {target:8.1f}"
        )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
