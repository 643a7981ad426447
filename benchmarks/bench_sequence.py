"""Solve time of the contact-sequence OCP on free-flyer robots in 3D.

Rows: the OLYMPUS quadruped (4 legs, 12 motors, hips free, free flyer) on Mars, its highest
vertical jump and its longest 30 deg forward jump; `baseline`: the same OCP on the one-leg rail
rig (the paper's rig), so the ratio says what the 3D quadruped costs over it. Targets (2-core
machine): under 10 s each. Whole solve: transcription, initial guess, IPOPT.
Usage: python benchmarks/bench_sequence.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _rows import fmt_seconds, row  # noqa: E402

from trajopt.model.olympus import OlympusParams, build_robot  # noqa: E402
from trajopt.ocp.sequence.problems import forward_jump, vertical_jump  # noqa: E402
from trajopt.ocp.sequence.solve import solve  # noqa: E402
from trajopt.robots.olympus import posture_term  # noqa: E402


def _solve(problem):
    t0 = time.perf_counter()
    result = solve(problem, max_iter=1000)
    return result, time.perf_counter() - t0


def rows(quick: bool = True) -> list[dict]:
    rig = build_robot(OlympusParams(legs=1, base="rail", lock_hips=True, name="olympus_leg"))
    base, base_s = _solve(vertical_jump(rig, "mars", terms=[posture_term(rig)]))
    quad = build_robot(OlympusParams(legs=4, base="free_flyer", lock_hips=False, name="quad"))
    cases = [("vertical jump", vertical_jump(quad, "mars", terms=[posture_term(quad)]))]
    if not quick:
        cases.append(
            ("forward jump 30 deg", forward_jump(quad, "mars", 30.0, terms=[posture_term(quad)]))
        )
    out = []
    for label, problem in cases:
        res, total_s = _solve(problem)
        out.append(
            row(
                f"sequence OCP, quadruped {label}, Mars (3D, free flyer, 4 paws)",
                "IPOPT-MUMPS",
                total_s,
                "the same OCP on the one-leg rail rig",
                base_s,
                "s per solve",
                note=(
                    f"{res.status}, {res.iterations} it (rig: {base.iterations} it); apex "
                    f"{res.terms.get('body_apex', float('nan')):.3f} m, distance "
                    f"{res.terms.get('distance', float('nan')):.3f} m"
                ),
                iterations=res.iterations,
            )
        )
    return out


if __name__ == "__main__":
    for r in rows(quick="--quick" in sys.argv):
        print(f"{r['name']}: {fmt_seconds(r['ours_s'])} vs {fmt_seconds(r['baseline_s'])} "
              f"(ratio {r['ratio']:.2f}); {r['note']}")  # fmt: skip
