"""The grid's default evaluator: the simulator's paper-protocol jump (`trajopt.sim`)."""

from __future__ import annotations

from trajopt.design.evaluate import JumpProtocol
from trajopt.design.space import Design, design_params


class SimulatorMissing(RuntimeError):
    reason = "error_simulator_missing"


def _paper_jump():
    try:
        from trajopt.sim import simulate_paper_jump  # type: ignore[attr-defined]
    except ImportError as exc:
        raise SimulatorMissing(
            "trajopt.sim offers no simulate_paper_jump yet: use --evaluator energy-bound"
        ) from exc
    return simulate_paper_jump


def simulated_jump(design: Design, protocol: JumpProtocol) -> dict:
    """Record of `design` jumping the paper's protocol in the simulator."""
    simulate = _paper_jump()
    return simulate(
        design_params(design),
        torque_limit_nm=protocol.torque_limit_nm,
        squat_deg=protocol.squat_deg,
        gravity=protocol.gravity_m_s2,
    )
