"""Co-design cost: one NLP over design + trajectory against one fixed-design OCP solve.

Mars, 21.6 Nm, squat 120 deg, from the paper's design 0.18 / 0.30 / 800. `ours`: the whole
co-design NLP (robot identification, transcription, IPOPT) for (l1, l3, k) and for all six
design numbers (l0..l4, k); `baseline`: one fixed-design vertical-jump OCP solve, transcription
included, so the ratio says how many fixed-design solves a co-design costs (the nested search
needs tens: results/codesign_mars_nested.json). Usage: python benchmarks/bench_codesign.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _rows import fmt_seconds, row  # noqa: E402

from trajopt.design.codesign import codesign, design_variables  # noqa: E402
from trajopt.design.evaluate import JumpProtocol  # noqa: E402
from trajopt.design.ocp_grid import ocp_problem  # noqa: E402
from trajopt.design.space import make_design  # noqa: E402
from trajopt.ocp.solve import solve  # noqa: E402


def _timed(fun):
    t0 = time.perf_counter()
    out = fun()
    return out, time.perf_counter() - t0


def rows(quick: bool = True) -> list[dict]:
    protocol = JumpProtocol(gravity="mars")
    start = make_design(0.18, 0.30, 800.0)
    fixed, fixed_s = _timed(lambda: solve(ocp_problem(start, protocol)))
    if not fixed.success:
        raise RuntimeError(f"fixed-design baseline did not converge: {fixed.status}")
    cases = [("l1, l3, k", ("l1_m", "l3_m", "k_n_per_m"))]
    if not quick:
        cases.append(("l0..l4, k", ("l0_m", "l1_m", "l2_m", "l3_m", "l4_m", "k_n_per_m")))
    out = []
    for label, names in cases:
        res, total_s = _timed(lambda n=names: codesign(protocol, [start], design_variables(n)))
        r = res.result
        d = res.design
        out.append(
            row(
                f"co-design NLP, Mars vertical jump, design ({label}) + trajectory",
                "IPOPT-MUMPS, one NLP",
                total_s,
                "one fixed-design OCP solve",
                fixed_s,
                "s per solve",
                note=(
                    f"{r.status}, {r.iterations} it, IPOPT {r.solve_time_s:.2f} s; optimum l1 "
                    f"{d.l1_m:.4f} l3 {d.l3_m:.4f} k {d.k_n_per_m:.0f} (l0 {d.l0_m:.3f}) apex "
                    f"{res.apex_body_height_m:.4f} m vs {fixed.metrics['apex_body_height_m']:.4f}"
                    " m at the start design"
                ),
                iterations=r.iterations,
                apex_body_height_m=res.apex_body_height_m,
            )
        )
    return out


if __name__ == "__main__":
    for r in rows(quick="--quick" in sys.argv):
        print(f"{r['name']}: {fmt_seconds(r['ours_s'])} vs {fmt_seconds(r['baseline_s'])} "
              f"(ratio {r['ratio']:.2f}); {r['note']}")  # fmt: skip
