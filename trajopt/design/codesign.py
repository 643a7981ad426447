"""Co-design: link lengths and spring stiffness optimised together with the optimal jump, in one NLP.

The design vector x (l1, l3, k by default; optionally l0 and a non-symmetric 5-bar l1..l4)
joins the vertical-jump OCP of :func:`trajopt.design.ocp_grid.ocp_problem` (the one-leg
rail rig, the grid's torque and squat limits, the AK70-10 envelope, the same mass model) as
decision variables within the grid's box (`JumpProblem.design_variables`): the robot's
placements, inertias and spring are exact polynomials of x (:mod:`trajopt.model.parametric`),
so IPOPT sees exact gradients of the apex with respect to the design and the trajectory at
once. No design that cannot close is visited: the closures hold at every knot of the NLP.

Local optima: the fixed-design OCP has poor ones (a cold start at an extreme design, e.g. on
Mars at l1 = 0.30, can end at a fraction of the apex a warm start reaches). Multistart guards against them: the NLP is solved from the paper's
design and from the best designs of the OCP grid (distinct basins, `top_designs`); the best
optimum is kept and every start's result is reported, so agreement between starts is visible.

Validation (`validate`): the apex must stay below the design's energy upper bound
(:mod:`trajopt.design.energy_bound`); the fixed-design OCP at the optimum, warm-started from
the co-design solution, must reach the same apex (it is the same problem with x fixed); its
torques are replayed in the simulator (open loop and feedforward + PD); the PID protocol is
jumped with the same design. The nested derivative-free search in
:mod:`trajopt.design.codesign_nested` is an independent check of the optimum.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from trajopt.design.evaluate import JumpProtocol
from trajopt.design.space import Design, make_design
from trajopt.model.parametric import DESIGN_PARAMETERS, DesignVariables

DEFAULT_BOUNDS = {
    "l0_m": (0.06, 0.12),
    "l1_m": (0.10, 0.30),
    "l2_m": (0.10, 0.30),
    "l3_m": (0.15, 0.45),
    "l4_m": (0.15, 0.45),
    "k_n_per_m": (600.0, 1000.0),
}  # the paper's grid box; l0 (fixed at 0.09 in the paper) within +-0.03 m


def design_variables(
    names: tuple[str, ...] = ("l1_m", "l3_m", "k_n_per_m"),
    bounds: dict[str, tuple[float, float]] | None = None,
) -> DesignVariables:
    """Design variables `names` in the grid's box (or `bounds`); symmetric unless l2/l4 are free."""
    box = {**DEFAULT_BOUNDS, **(bounds or {})}
    unknown = [n for n in names if n not in DESIGN_PARAMETERS]
    if unknown:
        raise ValueError(f"unknown design variables {unknown}; allowed: {DESIGN_PARAMETERS}")
    return DesignVariables(
        names=tuple(names),
        lower=tuple(box[n][0] for n in names),
        upper=tuple(box[n][1] for n in names),
        symmetric=True,
    )


def as_design(values: dict[str, float], start: Design) -> Design:
    """The `Design` with the optimised values (others from `start`, symmetric ties kept)."""
    l1 = values.get("l1_m", start.l1_m)
    l3 = values.get("l3_m", start.l3_m)
    d = {
        "l0_m": values.get("l0_m", start.l0_m),
        "l1_m": l1,
        "l2_m": values.get("l2_m", l1),
        "l3_m": l3,
        "l4_m": values.get("l4_m", l3),
        "k_n_per_m": values.get("k_n_per_m", start.k_n_per_m),
    }
    symmetric = math.isclose(d["l1_m"], d["l2_m"]) and math.isclose(d["l3_m"], d["l4_m"])
    return Design(**d, layout="symmetric" if symmetric else "free")


class DesignBounds:
    """The unit cube of (l1, l3, k) over a box (the grid's by default) and back to designs."""

    def __init__(self, variables: DesignVariables | None = None, l0_m: float = 0.09) -> None:
        self.variables = variables or design_variables()
        if self.variables.names != ("l1_m", "l3_m", "k_n_per_m"):
            raise ValueError(
                f"the nested search varies (l1_m, l3_m, k_n_per_m), got {self.variables.names}"
            )
        self.l0_m = l0_m

    def lower(self) -> np.ndarray:
        return np.array(self.variables.lower)

    def upper(self) -> np.ndarray:
        return np.array(self.variables.upper)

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
    starts: list[dict]  # per start: its design and fixed-design apex, the optimum reached
    wall_time_s: float
    method: str
    evaluations: int  # NLP solves (one per start) or OCP solves (nested)
    history: list[dict] = field(default_factory=list)
    result: object | None = None  # the best OcpResult (NLP) for validation and replay
    raw: dict | None = None  # the optimum's raw solution (warm starts)

    def as_dict(self) -> dict:
        d = self.design
        return {
            "method": self.method,
            "design": {
                "l0_m": d.l0_m, "l1_m": d.l1_m, "l2_m": d.l2_m, "l3_m": d.l3_m, "l4_m": d.l4_m,
                "k_n_per_m": d.k_n_per_m, "ratio_l1_l3": round(d.l1_m / d.l3_m, 4),
            },
            "apex_body_height_m": self.apex_body_height_m,
            "starts": self.starts,
            "evaluations": self.evaluations,
            "wall_time_s": self.wall_time_s,
        }  # fmt: skip


def codesign(
    protocol: JumpProtocol,
    starts: list[Design],
    variables: DesignVariables | None = None,
    max_iter: int = 3000,
    log=None,
) -> CodesignResult:
    """One co-design NLP (design + trajectory) from each start; the best optimum found."""
    from trajopt.design.ocp_grid import ocp_problem
    from trajopt.ocp.solve import solve

    if not starts:
        raise ValueError("codesign needs at least one start design")
    variables = variables or design_variables()
    t0 = time.perf_counter()
    report, best = [], None
    for start in starts:
        t_start = time.perf_counter()
        # the housing squat limit depends on the design: `validate` checks it at the optimum
        problem = ocp_problem(start, protocol, housing_limit=False).with_(
            design_variables=variables
        )
        result = solve(problem, max_iter=max_iter)
        entry = {
            "start": asdict(start),
            "status": result.status,
            "success": result.success,
            "iterations": result.iterations,
            "solve_time_s": result.solve_time_s,
            "wall_time_s": time.perf_counter() - t_start,
        }
        if result.success:
            entry["optimum"] = result.metrics["design"]
            entry["apex_body_height_m"] = result.metrics["apex_body_height_m"]
            if best is None or entry["apex_body_height_m"] > best[0]:
                best = (entry["apex_body_height_m"], start, result)
        report.append(entry)
        if log:
            where = (
                " ".join(f"{k}={v:.4f}" for k, v in entry["optimum"].items())
                if result.success
                else ""
            )
            log(
                f"  from l1={start.l1_m:.3f} l3={start.l3_m:.3f} k={start.k_n_per_m:.0f}: "
                f"{result.status}, {result.iterations} it, {entry['wall_time_s']:.1f} s {where}"
                + (f" -> {entry['apex_body_height_m']:.4f} m" if result.success else "")
            )
    if best is None:
        statuses = sorted({e["status"] for e in report})
        raise RuntimeError(f"co-design NLP failed from every start (status {statuses})")
    apex, start, result = best
    return CodesignResult(
        design=as_design(result.metrics["design"], start),
        apex_body_height_m=apex,
        starts=report,
        wall_time_s=time.perf_counter() - t0,
        method="nlp",
        evaluations=len(starts),
        result=result,
        raw=result.raw,
    )


def validate(result: CodesignResult, protocol: JumpProtocol) -> dict:
    """The optimum checked independently (module doc): fixed-design re-solve, simulator
    replays of its torques, and the PID protocol on the same design."""
    from trajopt.design.energy_bound import energy_bound_jump
    from trajopt.design.evaluate import check_record
    from trajopt.design.ocp_grid import housing_squat_limit_deg, ocp_problem
    from trajopt.design.sim_jump import simulated_jump
    from trajopt.ocp.solve import fixed_design_warm_start, solve
    from trajopt.ocp.validate import replay

    design = result.design
    if result.method == "nlp":  # the optimum's exact numbers, not the rounded design
        fixed = solve(result.result.problem, warm_start=fixed_design_warm_start(result.raw))
    else:
        fixed = solve(ocp_problem(design, protocol), warm_start=result.raw)
    if not fixed.success:
        raise RuntimeError(
            f"re-solving the co-design optimum at fixed design failed: {fixed.status}"
        )
    apex = fixed.metrics["apex_body_height_m"]
    bound = energy_bound_jump(design, protocol)["body_max_m"]
    if not apex <= bound + 1e-6:
        raise ArithmeticError(
            f"co-design apex {apex:.4f} m of {design} exceeds the energy bound {bound:.4f} m"
        )
    out = {
        "energy_bound_apex_m": bound,
        "fixed_design_status": fixed.status,
        "fixed_design_iterations": fixed.iterations,
        "ocp_apex_body_height_m": apex,
        "fixed_vs_codesign_relative_difference": (apex - result.apex_body_height_m)
        / result.apex_body_height_m,
        # the optimum's squat against the deepest one that keeps the housings off the ground
        "initial_squat_deg": fixed.metrics.get("initial_squat_deg"),
        "housing_squat_limit_deg": housing_squat_limit_deg(design, protocol),
    }
    out["housings_clear"] = bool(
        out["initial_squat_deg"] is not None
        and out["initial_squat_deg"] <= out["housing_squat_limit_deg"] + 1e-6
    )
    for mode in ("open-loop", "feedforward-pd"):
        r = replay(fixed, mode)
        key = mode.replace("-", "_")
        out[f"sim_{key}_apex_body_height_m"] = r["sim_apex_body_height_m"]
        out[f"sim_{key}_relative_error"] = r["apex_relative_error"]
    pid = check_record(simulated_jump(design, protocol))
    out["pid_protocol_status"] = pid["status"]
    out["pid_protocol_apex_body_height_m"] = pid["body_max_m"] if pid["status"] == "ok" else None
    return out


def top_designs(rows: list[dict], n: int, min_separation: float = 0.15) -> list[Design]:
    """The best `n` ok designs of grid rows, at least `min_separation` apart in the unit cube
    of (l1, l3, k) over the grid's box (distinct basins for the multistart)."""
    unit = DesignBounds().unit
    ok = sorted(
        (r for r in rows if r["status"] == "ok" and math.isfinite(r["body_max_m"])),
        key=lambda r: -r["body_max_m"],
    )
    chosen: list[Design] = []
    for r in ok:
        d = make_design(r["l1_m"], r["l3_m"], r["k_n_per_m"], r["l0_m"])
        if all(np.linalg.norm(unit(d) - unit(c)) >= min_separation for c in chosen):
            chosen.append(d)
        if len(chosen) == n:
            break
    return chosen


__all__ = [
    "CodesignResult",
    "DesignBounds",
    "DEFAULT_BOUNDS",
    "as_design",
    "codesign",
    "design_variables",
    "top_designs",
    "validate",
]
