"""The grid's default evaluator: the design jumping the paper's PID protocol in `trajopt.sim`.

If the simulator offers `trajopt.sim.simulate_paper_jump` it is used; until then a local shim
runs `Simulator` + `PaperProtocol` itself: the biped on the vertical rail (hips locked)
starts at rest standing at nominal (17.5 deg, paws on the ground), settles `SETTLE_S`, squats
1.3 s, holds 0.5 s, is commanded back to nominal at the torque limit, flies holding nominal
and is stopped shortly after touchdown. The run is long enough for the energy bound's apex
(:mod:`trajopt.design.energy_bound`), so a missing touchdown means a real failure.

Status: ``ok``; ``cannot_close_at_nominal`` / ``cannot_close_at_squat`` (geometry);
``cannot_squat`` (the legs stayed more than `SQUAT_TOLERANCE_DEG` short of the squat:
motors too weak against spring and weight, or the knee blocks); ``no_liftoff``;
``no_touchdown``; ``ground_penetration``, ``closure_drift``, ``diverged`` (the simulator
raised, see :class:`trajopt.sim.simulator.SimulationError`).
"""

from __future__ import annotations

import math

import numpy as np

from trajopt.design.energy_bound import energy_bound_jump, leg_posture_q
from trajopt.design.evaluate import JumpProtocol, failed
from trajopt.design.space import Design, design_params
from trajopt.model.fivebar import FiveBar
from trajopt.model.olympus import build_robot
from trajopt.units import deg

SETTLE_S = 0.2  # standing at nominal before the squat (the paper gives none)
SQUAT_TOLERANCE_DEG = 10.0  # "could squat": reached at least squat - this at the jump command
AFTER_TOUCHDOWN_S = 0.05
LOSS_MODELS = ("default", "calibrated")


def _loss_model(name: str):
    from trajopt.sim.losses import LossModel

    if name == "default":
        return LossModel()
    if name == "calibrated":
        return LossModel.calibrated()  # raises if results/loss_fit.json is missing
    raise ValueError(f"loss model must be one of {LOSS_MODELS}, got {name!r}")


def _status_of(error: Exception) -> str:
    text = str(error)
    if "penetrat" in text:
        return "ground_penetration"
    if "closure" in text:
        return "closure_drift"
    return "diverged"


def simulated_jump(design: Design, protocol: JumpProtocol) -> dict:
    """Record of `design` jumping the paper's protocol (see the module doc)."""
    try:
        from trajopt.sim import simulate_paper_jump  # type: ignore[attr-defined]
    except ImportError:
        simulate_paper_jump = None
    if simulate_paper_jump is not None:
        return simulate_paper_jump(
            design_params(design),
            torque_limit_nm=protocol.torque_limit_nm,
            squat_deg=protocol.squat_deg,
            gravity=protocol.gravity_m_s2,
        )
    from trajopt.sim.controllers import JumpTiming, PaperProtocol
    from trajopt.sim.simulator import SimulationError, Simulator

    bound = energy_bound_jump(design, protocol)
    if bound["status"].startswith("cannot_close"):
        return bound
    robot = build_robot(design_params(design))
    leg = robot.legs[0]
    radius = float(leg["paw_radius_m"])
    th_n = deg(protocol.nominal_deg)
    h_nominal = radius - float(FiveBar.from_leg(leg).paw(-th_n, th_n)[1])
    q0 = leg_posture_q(robot, th_n, base_z_m=h_nominal)
    g = protocol.gravity_m_s2
    timing = JumpTiming(settle_s=SETTLE_S, nominal_deg=protocol.nominal_deg)
    rise = max(bound["body_max_m"] - h_nominal, 0.0)
    duration = timing.jump_time_s + 0.3 + 2.0 * math.sqrt(2.0 * rise / g) * 1.05
    sim = Simulator(robot, _loss_model(protocol.loss_model), gravity=g)
    controller = PaperProtocol(protocol.torque_limit_nm, protocol.squat_deg, timing=timing)
    try:
        traj = sim.run(
            controller, q0, duration_s=duration, stop_after_touchdown_s=AFTER_TOUCHDOWN_S,
            full_series=False,
        )  # fmt: skip
        if not (traj.metrics["lifted_off"] and traj.metrics["landed"]):
            # The simulator's online stop condition takes a one-sample loss of contact after
            # the jump command for a flight and may stop before the real one: run it all.
            controller = PaperProtocol(protocol.torque_limit_nm, protocol.squat_deg, timing=timing)
            traj = sim.run(controller, q0, duration_s=duration, full_series=False)
    except SimulationError as exc:
        return failed(_status_of(exc))
    t = traj.t
    z = traj.series["body_height_m"]
    paw = np.min(traj.series["paw_height_m"], axis=1)
    m = traj.metrics
    k_jump = int(np.searchsorted(t, timing.jump_time_s))
    k_squat = int(np.searchsorted(t, SETTLE_S))
    iqf, iqr = robot.idx_q(leg["motor_front"]), robot.idx_q(leg["motor_rear"])
    reached_deg = math.degrees(0.5 * (traj.q[k_jump, iqr] - traj.q[k_jump, iqf]))
    squatted = reached_deg >= protocol.squat_deg - SQUAT_TOLERANCE_DEG
    lifted, landed = bool(m["lifted_off"]), bool(m["landed"])
    rec = {
        "body_max_m": m["apex_body_height_m"] if lifted else float(np.max(z[k_jump:])),
        "body_min_m": float(np.min(z)),
        "body_nominal_m": float(z[k_squat]),
        "paw_max_m": m["paw_clearance_m"] if lifted else float(np.max(paw[k_jump:])),
        "paw_min_m": float(np.min(paw)),
        "squatted": squatted,
        "lifted_off": lifted,
        "landed": landed,
        "squat_reached_deg": reached_deg,
        "liftoff_velocity_m_s": m.get("liftoff_vertical_velocity_m_s") or math.nan,
        "peak_motor_speed_rad_s": m["peak_motor_speed_rad_s"],
    }
    if not squatted:
        rec["status"] = "cannot_squat"
    elif not lifted:
        rec["status"] = "no_liftoff"
    elif not landed:
        rec["status"] = "no_touchdown"
    else:
        rec["status"] = "ok"
    if rec["status"] == "ok" and rec["body_max_m"] > bound["body_max_m"] + 1e-6:
        raise ArithmeticError(
            f"simulated apex {rec['body_max_m']:.4f} m of {design} exceeds the energy bound"
            f" {bound['body_max_m']:.4f} m: the simulation created energy"
        )
    return rec
