"""Optimal jumps across designs: every design of a (coarse) grid solved with the jump OCP.

Each design gets the vertical-jump OCP of :func:`trajopt.ocp.library.vertical_jump` (the
one-leg rail rig that moves like the biped, same torque limit and squat limit as the PID
grid, the AK70-10 torque-speed envelope, free stance time, legs at nominal in flight) and the
same mass model (:func:`trajopt.design.space.design_params`). Designs are visited in a snake
order (k outermost, then l1, l3 alternating up and down) so that each solve is warm-started
from the solution of its grid neighbour; a warm-started solve that fails is retried from the
default initial guess (a two-point multistart), and a design that fails both is flagged with
IPOPT's status, never given a number.

Records use the grid's columns (:mod:`trajopt.design.store`): `body_max_m` is the OCP's
apex (recomputed by Pinocchio from the take-off state), `body_min_m` and `body_nominal_m`
the closed-form heights at the OCP's initial squat (its choice, up to the squat limit) and at
nominal, `paw_min_m` 0 (the stance keeps the paws on the
ground), `landed` False (the OCP has no landing phase), `squat_reached_deg` the optimal
initial squat. Results stream to a resumable CSV; a resumed sweep warm-starts from scratch
at its first design, so its numbers may differ from an uninterrupted run within IPOPT's
tolerance (or, where the NLP has several local optima, by the optimum found: the multistart
note in the summary counts how many designs needed the cold start).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from trajopt.design.energy_bound import energy_bound_jump
from trajopt.design.evaluate import JumpProtocol, check_record, failed
from trajopt.design.grid import GridRun, grid_meta
from trajopt.design.space import Design, GridSpec
from trajopt.design.store import GridStore
from trajopt.model.olympus import OlympusParams

OCP_EVALUATOR = "ocp"
# The design studies' stance paw and knots. Not the OCP's default compliant paw: with it the
# co-design NLP's optimum is not the fixed-design optimum at its own design (the fixed-design
# re-solve warm-started there jumps higher), failing the co-design's validation
# (tests/test_design_codesign.py); with the rigid paw at 40 knots the two agree.
OCP_STUDY_PAW = "rigid"
OCP_STUDY_KNOTS = 40
PAW_RADIUS_M = OlympusParams().paw_radius_m
HOUSING_LIMIT_STEP_DEG = 0.5  # scan step of the housing squat limit, refined by bisection


def snake_order(spec: GridSpec) -> list[int]:
    """Indices of `spec.designs()` in a path where each design neighbours the previous one
    (boustrophedon: k outermost, then l1, then l3, each reversing direction every pass)."""
    n1, n3, nk = spec.shape()
    order, row = [], 0
    for ik in range(nk):
        for i1 in range(n1) if ik % 2 == 0 else range(n1 - 1, -1, -1):
            for i3 in range(n3) if row % 2 == 0 else range(n3 - 1, -1, -1):
                order.append((i1 * n3 + i3) * nk + ik)
            row += 1
    return order


def squat_height_m(design: Design, squat_deg: float) -> float:
    """Body height with the paws on the ground at squat angle `squat_deg` (closed form)."""
    from trajopt.model.fivebar import FiveBar

    th = math.radians(squat_deg)
    fivebar = FiveBar(design.l0_m, design.l1_m, design.l2_m, design.l3_m, design.l4_m)
    return PAW_RADIUS_M - float(fivebar.paw(-th, th)[1])


def housing_squat_limit_deg(design: Design, protocol: JumpProtocol) -> float:
    """The deepest squat (deg, up to the protocol's) with the paws on the ground and every
    housing/body sphere above it: the first angle past nominal where the paw-on-ground body
    height drops below the housings' floor (`energy_bound.housing_floor_m`), or the protocol's
    squat if none does (or without `housing_contact`)."""
    from trajopt.design.energy_bound import housing_floor_m
    from trajopt.model.olympus import build_robot

    if not protocol.housing_contact:
        return protocol.squat_deg
    params = protocol.robot_params(design)
    robot = build_robot(params)

    def clear(theta_deg: float) -> bool:
        return squat_height_m(design, theta_deg) >= housing_floor_m(
            robot, params, math.radians(theta_deg)
        )

    lo = protocol.nominal_deg
    n = int(math.ceil((protocol.squat_deg - lo) / HOUSING_LIMIT_STEP_DEG))
    for _ in range(n):
        hi = min(lo + HOUSING_LIMIT_STEP_DEG, protocol.squat_deg)
        if not clear(hi):
            for _step in range(30):  # bisection to ~1e-9 deg
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if clear(mid) else (lo, mid)
            return lo
        lo = hi
    return protocol.squat_deg


def ocp_problem(design: Design, protocol: JumpProtocol, housing_limit: bool = True):
    """The vertical-jump OCP of `design` under the protocol's gravity and limits.

    `OCP_STUDY_PAW` stance paw with `OCP_STUDY_KNOTS` stance knots; the protocol's spring
    rule; the squat limit is the protocol's, or shallower where the squat would put a housing
    on the ground (`housing_squat_limit_deg`: the OCP's stance keeps the paws on it). A
    co-design, whose design moves, passes `housing_limit=False` and checks the optimum."""
    from trajopt.ocp.library import vertical_jump

    rig = replace(protocol.robot_params(design), name="olympus_leg", legs=1)
    problem = vertical_jump(
        gravity=protocol.gravity_m_s2,
        torque_limit_nm=protocol.torque_limit_nm,
        squat_deg=housing_squat_limit_deg(design, protocol)
        if housing_limit
        else protocol.squat_deg,
        spring_n_per_m=design.k_n_per_m,
        knots=OCP_STUDY_KNOTS,
    )
    return problem.with_(robot=rig, paw_contact=OCP_STUDY_PAW)


def ocp_jump(design: Design, protocol: JumpProtocol, warm: dict | None = None):
    """(record, raw solution or None, used_cold_start) of the optimal jump of `design`."""
    from trajopt.ocp.solve import InfeasibleRequest, solve

    bound = energy_bound_jump(design, protocol)
    if bound["status"].startswith("cannot_close"):
        return check_record(bound), None, False
    problem = ocp_problem(design, protocol)
    try:
        result = solve(problem, warm_start=warm) if warm is not None else None
        cold = result is None or not result.success
        if cold:
            result = solve(problem)
    except InfeasibleRequest:
        rec = dict(bound, status="cannot_hold_any_squat", body_max_m=math.nan)
        rec.update(paw_max_m=math.nan, lifted_off=False, landed=False, squatted=False)
        return check_record(rec), None, False
    m = result.metrics
    squat = m.get("initial_squat_deg", math.nan)
    rec = {
        "body_max_m": m["apex_body_height_m"] if result.success else math.nan,
        "body_min_m": squat_height_m(design, squat) if result.success else math.nan,
        "body_nominal_m": bound["body_nominal_m"],
        "paw_max_m": m["paw_clearance_m"] if result.success else math.nan,
        "paw_min_m": 0.0,
        "squatted": result.success,
        "lifted_off": result.success,
        "landed": False,
        "squat_reached_deg": squat,
        "liftoff_velocity_m_s": m.get("takeoff_speed_m_s", math.nan),
        "peak_motor_speed_rad_s": m.get("peak_motor_speed_rad_s", math.nan),
        "status": "ok" if result.success else f"ocp_{result.status}",
    }
    if result.success and rec["body_max_m"] > bound["body_max_m"] + 1e-6:
        raise ArithmeticError(
            f"OCP apex {rec['body_max_m']:.4f} m of {design} exceeds the energy bound"
            f" {bound['body_max_m']:.4f} m: the transcription lets forces do work"
        )
    return check_record(rec), (result.raw if result.success else None), cold


def ocp_design_jump(design: Design, protocol: JumpProtocol) -> dict:
    """The registered per-design evaluator "ocp": one cold-started solve (no neighbours)."""
    return ocp_jump(design, protocol)[0]


def run_ocp_grid(
    spec: GridSpec,
    protocol: JumpProtocol,
    out: str | Path,
    restart: bool = False,
    progress: bool = True,
) -> GridRun:
    """Solve every design of `spec` in snake order with neighbour warm starts (sequential)."""
    t0 = time.perf_counter()
    designs = spec.designs()
    store = GridStore(out, grid_meta(spec, protocol, OCP_EVALUATOR), restart=restart)
    store.check_on_grid({d.key for d in designs})
    done = store.done
    run = GridRun(Path(out), len(designs), 0, sum(d.key in done for d in designs))
    bar = tqdm(
        total=len(designs), initial=run.resumed, desc=f"ocp grid {protocol.gravity_name}",
        unit="design", disable=not progress, file=sys.stderr,
    )  # fmt: skip
    warm = None
    try:
        for index in snake_order(spec):
            d = designs[index]
            if d.key in done:
                continue
            t1 = time.perf_counter()
            try:
                rec, raw, cold = ocp_jump(d, protocol, warm)
            except Exception as exc:  # flagged with the reason, the sweep goes on
                rec, raw, cold = check_record(failed(f"error_{type(exc).__name__}")), None, True
                run.errors.append(f"{','.join(d.key)}: {type(exc).__name__}: {exc}")
            store.append(d, rec, time.perf_counter() - t1)
            if cold and warm is not None and rec["status"] == "ok":
                run.notes.append(f"{','.join(d.key)}: warm start failed, cold start succeeded")
            if raw is not None:
                warm = raw
            run.evaluated += 1
            bar.update(1)
    finally:
        bar.close()
        store.close()
    return run.finish(store, designs, t0)
