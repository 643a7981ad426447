"""The vertical-jump OCP on four solver backends against the project's IPOPT (MUMPS) solve.

Baseline: `trajopt.ocp.solve.solve(rigid_paw(vertical_jump(knots=N)))`, what `trajopt solve
vertical-jump --rigid-paw` runs: IPOPT with MUMPS on the Opti transcription, RATTLE stance (the
default scheme) on the rigid stance paw (the stage-wise NLP does not write the compliant paw
that `trajopt solve` models by default). Ours: the
same NLP in stage order (`trajopt.crosscheck.backends.build_stagewise`) solved by IPOPT, FATROP
(stage-wise Riccati), and both on CasADi-generated C compiled with gcc (cached under
~/.cache/trajopt/casadi; a first compilation is slow, once per N and solver, and is
reported as `compile_s`, never inside the solve time), and the baseline's own NLP (Opti order,
`trajopt solve`'s IPOPT options) on compiled C. Every row says whether the backend
converged and how far its optimum (the body apex) is from the baseline's; a backend that did
not converge is reported with its status and not timed again.
Usage: python benchmarks/bench_backends.py [--quick] [--json]
"""

from __future__ import annotations

import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _rows import row, unavailable  # noqa: E402

KNOTS = (20, 40)
SAME_OPTIMUM_RTOL = 1e-6
MAX_ITER = 500  # several times the iterations the rows report; a backend still iterating has not converged


def rows(quick: bool = False, allow_compile: bool | None = None) -> list[dict]:
    try:
        from trajopt.crosscheck.backends import (
            BACKENDS,
            NotCompiled,
            build_stagewise,
            rigid_paw,
            solve_backend,
            transcription_nlp,
        )
        from trajopt.ocp.library import vertical_jump
        from trajopt.ocp.solve import solve
    except ImportError as exc:
        return [unavailable("vertical jump OCP backends", f"trajopt.ocp: {exc}")]
    allow = (not quick) if allow_compile is None else allow_compile
    repeats = 3 if quick else 5
    out = []
    for n in KNOTS:
        problem = rigid_paw(vertical_jump(knots=n))  # the contact the stage-wise NLP writes
        runs = [solve(problem) for _ in range(repeats)]
        base = runs[0]
        if not base.success:
            out.append(unavailable(f"vertical jump OCP N={n}", f"baseline status {base.status}"))
            continue
        base_s = statistics.median(r.solve_time_s for r in runs)
        base_apex = float(base.metrics["apex_body_height_m"])
        baseline = f"trajopt.ocp IPOPT-MUMPS (Opti, {problem.scheme}, rigid paw)"
        stagewise = build_stagewise(problem)
        # the stage-wise NLP on every backend, and `trajopt solve`'s own NLP on compiled C
        cases = [(stagewise, b, f"{b} (stage-wise NLP)") for b in BACKENDS]
        cases.append((transcription_nlp(problem), "ipopt-codegen", "ipopt-codegen (Opti NLP)"))
        for nlp, backend, label in cases:
            name = f"vertical jump OCP N={n} ({problem.scheme}): {label}"
            try:
                results = [solve_backend(nlp, backend, MAX_ITER, allow)]
                if results[0].success:  # a failed solve is reported once, not timed
                    results += [
                        solve_backend(nlp, backend, MAX_ITER, allow) for _ in range(repeats - 1)
                    ]
            except NotCompiled as exc:
                out.append(unavailable(name, f"{exc}; run benchmarks/run.py once without --quick"))
                continue
            r = results[0]
            diff = abs(r.apex_body_height_m - base_apex) / base_apex
            note = f"{r.iterations} vs {base.iterations} iterations"
            if not r.success:
                note = f"did not converge (status {r.status!r}, {r.iterations} iterations)"
            elif diff > SAME_OPTIMUM_RTOL:
                note += f"; optimum differs by {diff:.1e}"
            else:
                note += f"; same optimum (apex rel. diff {diff:.0e})"
            out.append(
                row(
                    name,
                    label,
                    statistics.median(x.solve_time_s for x in results),
                    baseline,
                    base_s,
                    "s per solve",
                    note=note,
                    status=r.status,
                    success=r.success,
                    iterations=r.iterations,
                    baseline_iterations=base.iterations,
                    s_per_iteration=statistics.median(x.solve_time_s for x in results)
                    / max(1, r.iterations),
                    baseline_s_per_iteration=base_s / max(1, base.iterations),
                    apex_m=r.apex_body_height_m,
                    baseline_apex_m=base_apex,
                    optimum_relative_difference=diff,
                    same_optimum=bool(r.success and diff <= SAME_OPTIMUM_RTOL),
                    compile_s=max(x.compile_time_s for x in results),
                    build_s=statistics.median(x.build_time_s for x in results),
                )
            )
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(rows("--quick" in sys.argv), indent=1, default=float))
