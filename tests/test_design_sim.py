"""The simulator evaluator of the grid: one real jump, checked against independent physics."""

from __future__ import annotations

import pytest

from trajopt.design.energy_bound import energy_bound_jump
from trajopt.design.evaluate import JumpProtocol, check_record
from trajopt.design.sim_jump import simulated_jump, status_of
from trajopt.design.space import make_design


def test_paper_design_jumps_below_the_energy_bound_and_ballistically():
    d = make_design(0.18, 0.30, 800)
    p = JumpProtocol(gravity="earth")
    rec = check_record(simulated_jump(d, p))
    assert rec["status"] == "ok" and rec["squatted"] and rec["lifted_off"] and rec["landed"]
    bound = energy_bound_jump(d, p)
    # Losses (damping, torque-speed taper, leg kinetic energy) keep it well below the bound.
    assert rec["body_nominal_m"] < rec["body_max_m"] < bound["body_max_m"]
    assert rec["body_nominal_m"] == pytest.approx(bound["body_nominal_m"], abs=0.01)
    # Flight is ballistic: from the lift-off velocity the body rises v^2 / 2g (to within the
    # legs' motion relative to it), so it lifted off between the squat and full extension.
    rise = rec["liftoff_velocity_m_s"] ** 2 / (2 * 9.81)
    assert rec["body_min_m"] < rec["body_max_m"] - rise < 0.18 + 0.30 + 0.015
    assert 0.0 < rec["paw_max_m"] < rec["body_max_m"]
    assert rec["paw_min_m"] > -0.03  # landed without penetrating beyond the paw compliance


@pytest.mark.parametrize(
    "failure, status",
    [
        (None, "ok"),
        ("simulation: paw penetrates the ground by 0.04 m at t = 3 s", "ground_penetration"),
        ("simulation: loop closure drifted 2e-4 m", "closure_drift"),
        ("simulation: state is not finite at t = 2 s (diverged)", "diverged"),
        ("could not squat: reached 27.6 of 120 deg", "partial_squat"),
        ("no lift-off within 1 s of the jump command", "no_liftoff"),
        ("did not land within the simulated time", "no_touchdown"),
        ("design: 5-bar cannot close at q_front=...", "cannot_close"),
    ],
)
def test_failure_texts_become_one_word_statuses(failure, status):
    assert status_of(failure) == status


def test_a_squat_that_falls_short_keeps_its_jump_below_the_bound_from_that_squat():
    """l1 0.30, l3 0.45, k 1000: 21.6 Nm cannot stretch the spring to 120 deg."""
    from dataclasses import replace

    d = make_design(0.30, 0.45, 1000)
    p = JumpProtocol()
    rec = check_record(simulated_jump(d, p))
    assert rec["status"] == "partial_squat" and not rec["squatted"] and rec["lifted_off"]
    assert p.nominal_deg < rec["squat_reached_deg"] < 110.0
    bound = energy_bound_jump(d, replace(p, squat_deg=rec["squat_reached_deg"]))
    assert rec["body_nominal_m"] < rec["body_max_m"] < bound["body_max_m"]
