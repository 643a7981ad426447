"""Co-design, nested and derivative-free: an independent check of the one-NLP co-design.

An outer bounded Nelder-Mead search over the design x = (l1, l3, k) (symmetric diamond, l0
fixed, the grid's box, scaled to the unit cube) whose objective is the apex of the
vertical-jump OCP solved for that design (:func:`trajopt.design.ocp_grid.ocp_jump`, same
limits and mass model as the grids), each solve warm-started from the nearest design solved
so far. Multistart from the best designs of the OCP grid; since Nelder-Mead only accepts
improvements, the result is at least as high as its best start. Continuation: each start is
reached by warm-started solves along a line from the nearest design already solved (the
paper's design first), because a cold start at an extreme design can fall into a poor local
optimum (see :mod:`trajopt.design.codesign`). Designs whose 5-bar cannot close along
the squat, or whose OCP fails, count as -inf. It needs tens of OCP solves where the NLP of
:mod:`trajopt.design.codesign` needs one per start.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict

import numpy as np

from trajopt.design.codesign import CodesignResult, DesignBounds
from trajopt.design.evaluate import JumpProtocol
from trajopt.design.space import Design, make_design


class _Objective:
    """-apex of the OCP at a unit-cube point, cached, warm-started from the nearest solve."""

    def __init__(self, protocol: JumpProtocol, bounds: DesignBounds, log=None):
        self.protocol, self.bounds, self.log = protocol, bounds, log
        self.cache: dict[tuple, tuple[float, dict | None]] = {}
        self.history: list[dict] = []

    def _nearest_raw(self, u: np.ndarray) -> dict | None:
        best, dist = None, math.inf
        for h in self.history:
            if h["raw"] is not None:
                dd = float(np.linalg.norm(h["u"] - u))
                if dd < dist:
                    best, dist = h["raw"], dd
        return best

    def apex(self, d: Design) -> tuple[float, dict | None]:
        from trajopt.design.ocp_grid import ocp_jump

        if d.key in self.cache:
            return self.cache[d.key]
        u = self.bounds.unit(d)
        t0 = time.perf_counter()
        rec, raw, _ = ocp_jump(d, self.protocol, self._nearest_raw(u))
        apex = rec["body_max_m"] if rec["status"] == "ok" else -math.inf
        previous = [h["apex"] for h in self.history if h["design"].key == d.key]
        if previous and max(previous) > apex:  # a re-solve never loses a better optimum
            apex = max(previous)
            raw = next(
                h["raw"] for h in self.history if h["design"].key == d.key and h["apex"] == apex
            )
        self.cache[d.key] = (apex, raw)
        self.history.append(
            {"u": u, "raw": raw, "design": d, "apex": apex, "status": rec["status"],
             "wall_time_s": time.perf_counter() - t0}
        )  # fmt: skip
        if self.log:
            self.log(
                f"  l1={d.l1_m:.4f} l3={d.l3_m:.4f} k={d.k_n_per_m:.1f}: {rec['status']} {apex:.4f} m"
            )
        return apex, raw

    def walk_to(self, target: Design, step: float = 0.1) -> None:
        """Continuation: solve designs on the straight line (unit cube) from the nearest solved
        design to `target`, each warm-started from the previous one, so that `target` is
        solved in the basin reached from its neighbours (as the OCP grid's snake does) rather
        than from the default initial guess, which can end in a poor local optimum."""
        solved = [h for h in self.history if h["raw"] is not None]
        if not solved:
            self.apex(make_design(0.18, 0.30, 800.0, self.bounds.l0_m))  # the paper's design
            solved = [h for h in self.history if h["raw"] is not None]
            if not solved:
                return
        u1 = self.bounds.unit(target)
        u0 = min((h["u"] for h in solved), key=lambda u: float(np.linalg.norm(u - u1)))
        n = int(math.ceil(float(np.linalg.norm(u1 - u0)) / step))
        for i in range(1, n):
            d = self.bounds.design(u0 + (u1 - u0) * i / n)
            if d.key in self.cache:  # already solved (cold): re-solve along the path
                del self.cache[d.key]
            self.apex(d)
        self.cache.pop(target.key, None)
        self.apex(target)

    def __call__(self, u: np.ndarray) -> float:
        apex, _ = self.apex(self.bounds.design(np.asarray(u)))
        return -apex if math.isfinite(apex) else 1e3


def codesign_nested(
    protocol: JumpProtocol,
    starts: list[Design],
    bounds: DesignBounds | None = None,
    max_evaluations: int = 40,
    simplex_step: float = 0.08,
    log=None,
) -> CodesignResult:
    """Nested co-design from each start (see the module doc); the best optimum found."""
    from scipy.optimize import minimize

    if not starts:
        raise ValueError("codesign needs at least one start design")
    if max_evaluations < 4:
        raise ValueError(f"max_evaluations must be >= 4 (a simplex), got {max_evaluations}")
    bounds = bounds or DesignBounds()
    t0 = time.perf_counter()
    objective = _Objective(protocol, bounds, log)
    report = []
    for start in starts:
        u0 = np.clip(bounds.unit(start), 0.0, 1.0)
        simplex = [u0]
        for i in range(3):
            e = np.zeros(3)
            e[i] = simplex_step if u0[i] + simplex_step <= 1.0 else -simplex_step
            simplex.append(u0 + e)
        n0 = len(objective.history)
        objective.walk_to(bounds.design(u0))
        res = minimize(
            objective, u0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * 3,
            options={"initial_simplex": np.array(simplex), "maxfev": max_evaluations,
                     "xatol": 2e-3, "fatol": 1e-4},
        )  # fmt: skip
        best = bounds.design(res.x)
        report.append(
            {
                "start": {"l1_m": start.l1_m, "l3_m": start.l3_m, "k_n_per_m": start.k_n_per_m},
                "start_apex_body_height_m": objective.apex(start)[0],
                "optimum": {"l1_m": best.l1_m, "l3_m": best.l3_m, "k_n_per_m": best.k_n_per_m},
                "apex_body_height_m": -float(res.fun),
                "evaluations": len(objective.history) - n0,
                "converged": bool(res.success),
                "message": str(res.message),
            }
        )
    solved = [h for h in objective.history if math.isfinite(h["apex"])]
    if not solved:
        raise RuntimeError("co-design found no design whose OCP solved")
    top = max(solved, key=lambda h: h["apex"])
    return CodesignResult(
        design=top["design"],
        apex_body_height_m=top["apex"],
        starts=report,
        evaluations=len(objective.history),
        wall_time_s=time.perf_counter() - t0,
        method="nested",
        history=[
            {
                **asdict(h["design"]),
                "apex_body_height_m": h["apex"],
                "status": h["status"],
                "wall_time_s": h["wall_time_s"],
            }
            for h in objective.history
        ],  # fmt: skip
        raw=top["raw"],
    )


__all__ = ["codesign_nested"]
