"""The grid's default evaluator: the design jumping the paper's PID protocol in the simulator.

Calls :func:`trajopt.sim.protocol.simulate_paper_jump` (biped on the vertical rail, hips
locked, run as the equivalent one-leg rig; start legs straight down 0.05 m above the ground,
settle, squat 1.3 s, hold 0.5 s, saturated push back to nominal, flight holding nominal,
landing) and maps its metrics to a grid record; with the protocol's `housing_contact` the
motor housings and the body meet the ground too (a deep squat sits on them). Designs whose 5-bar cannot close at nominal, at the
squat or somewhere between, by the closed form, are flagged ``cannot_close_at_nominal``,
``cannot_close_at_squat`` or ``cannot_close_during_squat`` without simulating. The simulator's failure text becomes one-word statuses:
``cannot_close`` (geometry), ``no_liftoff``, ``no_touchdown``, ``ground_penetration``,
``closure_drift``, ``diverged``, and ``partial_squat``: the squat fell more than 10 deg short
(the spring too stiff for the torque limit) and the row keeps the jump from the squat it
reached (`squat_reached_deg`, `body_max_m`), as the paper's data keeps every design.

Every jump is checked against the energy bound (:mod:`trajopt.design.energy_bound`; a partial
squat against the bound from the squat it reached): an apex above it means the simulation
created energy, and raises.
"""

from __future__ import annotations

import math
from dataclasses import replace

from trajopt.design.energy_bound import energy_bound_jump
from trajopt.design.evaluate import JumpProtocol
from trajopt.design.space import Design

SQUAT_TOLERANCE_DEG = 10.0  # the simulator's "could squat" rule (reached >= squat - 10 deg)


def _loss_model(name: str):
    from trajopt.sim.losses import LossModel

    if name == "default":
        return LossModel()
    if name == "calibrated":
        return LossModel.calibrated()  # raises if trajopt/sim/loss_fit.json is missing
    raise ValueError(f"loss model must be default or calibrated, got {name!r}")


def status_of(failure: str | None) -> str:
    """One-word status of a `simulate_paper_jump` failure text (None: ok)."""
    if failure is None:
        return "ok"
    text = failure.lower()
    for needle, status in (
        ("penetrat", "ground_penetration"),
        ("closure", "closure_drift"),
        ("could not squat", "partial_squat"),
        ("no lift-off", "no_liftoff"),
        ("did not land", "no_touchdown"),
    ):
        if needle in text:
            return status
    if text.startswith("design"):
        return "cannot_close" if "close" in text else "invalid_design"
    return "diverged"


def _num(x) -> float:
    return math.nan if x is None else float(x)


def simulated_jump(design: Design, protocol: JumpProtocol, gains=None, timing=None) -> dict:
    """Record of `design` jumping the paper's protocol (see the module doc); `gains` and
    `timing` replace the protocol's PID gains and squat timing (sensitivity studies)."""
    from trajopt.sim.protocol import simulate_paper_jump

    bound = energy_bound_jump(design, protocol)
    if bound["status"].startswith("cannot_close"):
        return bound  # the 5-bar cannot reach the squat (or nominal) at all: no simulation
    params = protocol.robot_params(design)
    loss = _loss_model(protocol.loss_model)
    m = simulate_paper_jump(
        params, protocol.torque_limit_nm, protocol.squat_deg, protocol.gravity_m_s2, loss=loss,
        housing_contact=protocol.housing_contact,
        **({} if gains is None else {"gains": gains}),
        **({} if timing is None else {"timing": timing}),
    )  # fmt: skip
    status = status_of(m["failure"])
    lifted = bool(m.get("lifted_off", False))
    rec = {
        "body_max_m": _num(m.get("apex_body_height_m")) if lifted else math.nan,
        "body_min_m": _num(m.get("body_min_height_m")),
        "body_nominal_m": _num(m.get("body_nominal_height_m")),
        "paw_max_m": _num(m.get("paw_clearance_m")) if lifted else math.nan,
        "paw_min_m": _num(m.get("paw_min_height_m")),
        "squatted": m.get("squat_reached_deg") is not None
        and protocol.squat_deg - m["squat_reached_deg"] <= SQUAT_TOLERANCE_DEG,
        "lifted_off": lifted,
        "landed": bool(m.get("landed", False)),
        "squat_reached_deg": _num(m.get("squat_reached_deg")),
        "liftoff_velocity_m_s": _num(m.get("liftoff_vertical_velocity_m_s")),
        "peak_motor_speed_rad_s": _num(m.get("peak_motor_speed_rad_s")),
        "status": status,
    }
    if status == "partial_squat" and rec["squat_reached_deg"] > protocol.nominal_deg:
        reached = replace(protocol, squat_deg=rec["squat_reached_deg"])
        bound = energy_bound_jump(design, reached)
    if status in ("ok", "partial_squat") and rec["body_max_m"] > bound["body_max_m"] + 1e-6:
        raise ArithmeticError(
            f"simulated apex {rec['body_max_m']:.4f} m of {design} exceeds the energy bound"
            f" {bound['body_max_m']:.4f} m: the simulation created energy"
        )
    return rec
