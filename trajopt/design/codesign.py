"""Co-design: link lengths and spring stiffness optimised together with the optimal jump.

What is here is the *nested* form: an outer bounded Nelder-Mead search over the design
x = (l1, l3, k) (symmetric diamond, l0 fixed, the grid's bounds, scaled to the unit cube)
whose objective is the apex of the vertical-jump OCP solved for that design
(:func:`trajopt.design.ocp_grid.ocp_jump`, same limits and mass model as the grids), each
solve warm-started from the nearest design solved so far. Multistart: the search runs from
each of the best few designs of the OCP grid (or given starts) and keeps the best; since
Nelder-Mead only accepts improvements, the result is at least as high as its best start.
Continuation: each start is reached by warm-started solves along a line from the nearest
design already solved (the paper's design first): the OCP has poor local optima that a cold
start at an extreme design can fall into (seen: 1.0 m instead of 7.2 m on Mars at l1 = 0.30).
Designs whose 5-bar cannot close along the squat, or whose OCP fails, count as -inf.

The one-NLP form (lengths and k as decision variables of the trajectory NLP, through the
CasADi twin's symbolic placement/inertia overrides) needs the OCP's RobotFunctions and
JumpTranscription to accept design parameters; they do not yet (see the report).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from trajopt.design.evaluate import JumpProtocol
from trajopt.design.space import Design, make_design


@dataclass(frozen=True)
class DesignBounds:
    """Box of the search (the paper's grid ranges by default)."""

    l1_m: tuple[float, float] = (0.10, 0.30)
    l3_m: tuple[float, float] = (0.15, 0.45)
    k_n_per_m: tuple[float, float] = (600.0, 1000.0)
    l0_m: float = 0.09

    def __post_init__(self) -> None:
        for name in ("l1_m", "l3_m", "k_n_per_m"):
            lo, hi = getattr(self, name)
            if not (0.0 <= lo < hi):
                raise ValueError(f"bounds {name} must satisfy 0 <= lower < upper, got {lo}, {hi}")

    def lower(self) -> np.ndarray:
        return np.array([self.l1_m[0], self.l3_m[0], self.k_n_per_m[0]])

    def upper(self) -> np.ndarray:
        return np.array([self.l1_m[1], self.l3_m[1], self.k_n_per_m[1]])

    def design(self, u: np.ndarray) -> Design:
        """Design at unit-cube point u (clipped into the box)."""
        x = self.lower() + np.clip(u, 0.0, 1.0) * (self.upper() - self.lower())
        return make_design(round(x[0], 5), round(x[1], 5), round(x[2], 2), self.l0_m)

    def unit(self, d: Design) -> np.ndarray:
        x = np.array([d.l1_m, d.l3_m, d.k_n_per_m])
        return (x - self.lower()) / (self.upper() - self.lower())


@dataclass
class CodesignResult:
    design: Design
    apex_body_height_m: float
    starts: list[dict]  # per start: design, its apex, the optimum reached, evaluations
    evaluations: int
    wall_time_s: float
    history: list[dict] = field(default_factory=list)  # every design solved, in order
    raw: dict | None = None  # the optimum's OCP solution (for a simulator replay)

    def as_dict(self) -> dict:
        d = self.design
        return {
            "design": {
                "l1_m": d.l1_m, "l3_m": d.l3_m, "k_n_per_m": d.k_n_per_m, "l0_m": d.l0_m,
                "ratio_l1_l3": round(d.l1_m / d.l3_m, 4),
            },
            "apex_body_height_m": self.apex_body_height_m,
            "starts": self.starts,
            "evaluations": self.evaluations,
            "wall_time_s": self.wall_time_s,
        }  # fmt: skip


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


def codesign(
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


def validate_in_simulator(design: Design, protocol: JumpProtocol, raw: dict | None) -> dict:
    """Replay the optimum's OCP torques in the simulator, and jump it with the PID protocol."""
    from trajopt.design.evaluate import check_record
    from trajopt.design.ocp_grid import ocp_problem
    from trajopt.design.sim_jump import simulated_jump
    from trajopt.ocp.solve import solve
    from trajopt.ocp.validate import replay

    result = solve(ocp_problem(design, protocol), warm_start=raw)
    if not result.success:
        raise RuntimeError(f"re-solving the co-design optimum failed: {result.status}")
    out = {"ocp_apex_body_height_m": result.metrics["apex_body_height_m"]}
    for mode in ("open-loop", "feedforward-pd"):
        r = replay(result, mode)
        out[f"sim_{mode.replace('-', '_')}_apex_body_height_m"] = r["sim_apex_body_height_m"]
        out[f"sim_{mode.replace('-', '_')}_relative_error"] = r["apex_relative_error"]
    pid = check_record(simulated_jump(design, protocol))
    out["pid_protocol_status"] = pid["status"]
    out["pid_protocol_apex_body_height_m"] = pid["body_max_m"] if pid["status"] == "ok" else None
    return out


def top_designs(rows: list[dict], n: int, min_separation: float = 0.15) -> list[Design]:
    """The best `n` ok designs of grid rows, at least `min_separation` apart in the unit cube
    (distinct basins for the multistart)."""
    bounds = DesignBounds()
    ok = sorted(
        (r for r in rows if r["status"] == "ok" and math.isfinite(r["body_max_m"])),
        key=lambda r: -r["body_max_m"],
    )
    chosen: list[Design] = []
    for r in ok:
        d = make_design(r["l1_m"], r["l3_m"], r["k_n_per_m"], r["l0_m"])
        if all(np.linalg.norm(bounds.unit(d) - bounds.unit(c)) >= min_separation for c in chosen):
            chosen.append(d)
        if len(chosen) == n:
            break
    return chosen
