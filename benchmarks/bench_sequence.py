"""Solve time of the contact-sequence OCP on free-flyer robots in 3D.

Rows: the OLYMPUS quadruped (4 legs, 12 motors, hips free, free flyer) on Mars, its highest
vertical jump and its longest 30 deg forward jump, every paw loaded through the squat (the
study's and the README's problems); the rail rig's three consecutive hops (each
to >= 1 m, least electrical energy: the copper-loss seed and the electrical stage); the
quadruped's 2-stride bound (1 m for the least electrical energy: problems.bound's default). `baseline`: the highest vertical jump on the one-leg rail rig (the
paper's rig), so the ratio says what each problem costs over it. Targets (2-core machine):
under 10 s each for the single jumps. Whole solve: transcription, initial guess, IPOPT (both
stages of a seeded solve); a robot's compiled knot derivatives are cached, so run once to warm
the cache (trajopt.ocp.sequence.derivatives). `--quick`: the quadruped vertical jump and the hops only.
Usage: python benchmarks/bench_sequence.py [--quick]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _rows import fmt_seconds, row  # noqa: E402

from trajopt.model.olympus import OlympusParams, build_robot  # noqa: E402
from trajopt.ocp.sequence.problems import bound, forward_jump, hops, vertical_jump  # noqa: E402
from trajopt.ocp.sequence.solve import solve  # noqa: E402
from trajopt.ocp.sequence.terms import Term  # noqa: E402
from trajopt.robots.olympus import posture_term  # noqa: E402


def _solve(problem):
    t0 = time.perf_counter()
    result = solve(problem, max_iter=2000)
    return result, time.perf_counter() - t0


def _note(res, base) -> str:
    stages = " + ".join(str(st["iterations"]) for st in res.stages)
    values = {k: v for k, v in res.terms.items() if k in ("body_apex", "distance") or k.startswith("apex_") and not k.endswith("_vz")}
    shown = ", ".join(f"{k} {v:.3f} m" for k, v in values.items())
    return (f"{res.status}, {res.iterations} it ({stages}; rig: {base.iterations} it), IPOPT "
            f"{res.solve_time_s:.1f} s of the whole; {shown}")


def rows(quick: bool = True) -> list[dict]:
    rig = build_robot(OlympusParams(legs=1, base="rail", lock_hips=True, name="olympus_leg"))
    base, base_s = _solve(vertical_jump(rig, "mars", terms=[posture_term(rig)]))
    quad = build_robot(OlympusParams(legs=4, base="free_flyer", lock_hips=False, name="quad"))
    quad_label = "quadruped {}, Mars (3D, free flyer, 4 paws)"
    quad_terms = [posture_term(quad), Term("contact_load", lower=0.3, label="loaded_squat")]
    cases = [(quad_label.format("vertical jump"), vertical_jump(quad, "mars", terms=quad_terms))]
    if not quick:
        cases.append((quad_label.format("forward jump 30 deg"), forward_jump(quad, "mars", 30.0, terms=quad_terms)))
    cases.append(("rail rig, 3 hops >= 1 m, Mars, least electrical energy", hops(rig, 3, "mars", terms=[posture_term(rig)])))
    if not quick:
        cases.append((quad_label.format("bound, 2 strides"), bound(quad, "mars", strides=2, terms=[posture_term(quad)])))
    out = []
    for label, problem in cases:
        res, total_s = _solve(problem)
        out.append(
            row(
                f"sequence OCP, {label}",
                "IPOPT-MUMPS",
                total_s,
                "the rail rig's highest vertical jump (same OCP code)",
                base_s,
                "s per solve",
                note=_note(res, base),
                iterations=res.iterations,
            )
        )
    return out


if __name__ == "__main__":
    for r in rows(quick="--quick" in sys.argv):
        print(f"{r['name']}: {fmt_seconds(r['ours_s'])} vs {fmt_seconds(r['baseline_s'])} "
              f"(ratio {r['ratio']:.2f}); {r['note']}")  # fmt: skip
