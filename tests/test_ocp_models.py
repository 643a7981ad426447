"""The OCP's model choices checked once against the full robots and against Pinocchio.

* Symmetry: the biped on the rail with locked hips and both legs alike has, row for row, the
  one-leg rig's inverse dynamics (leg rows equal, the base row doubled), so the rig jumps like
  the biped (1e-9 relative).
* Statics: the LP holding torque against a direct virtual-work computation.
* Problem validation names the parameter and its range.
"""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.model.olympus import OlympusParams, SpringModel, build_robot
from trajopt.ocp.library import leg_rig, vertical_jump
from trajopt.ocp.problem import JumpLimits
from trajopt.ocp.robot_functions import RobotFunctions
from trajopt.ocp.solve import holding_torque
from trajopt.ocp.transcription import standing_q


def test_biped_on_rail_is_two_leg_rigs():
    rig = build_robot(leg_rig("rail", 870.0))
    biped = build_robot(
        OlympusParams(base="rail", lock_hips=True, spring=SpringModel(stiffness_n_per_m=870.0))
    )
    fr, fb = RobotFunctions(rig, 9.81), RobotFunctions(biped, 9.81)
    rng = np.random.default_rng(3)
    q_r = standing_q(rig, fr, np.radians(70.0))
    v_r, a_r = rng.normal(size=rig.nv), rng.normal(size=rig.nv) * 10
    tau_r, lam_r, f_r = rng.normal(size=2) * 10, rng.normal(size=2) * 50, rng.normal(size=2) * 80
    leg_joints = ("motor_front", "knee_front", "motor_rear", "knee_rear")

    def lift(x_r):
        x_b = np.zeros(biped.nq)
        x_b[biped.idx_q("base_z")] = x_r[rig.idx_q("base_z")]
        for side in ("left", "right"):
            for j in leg_joints:
                x_b[biped.idx_q(f"{side}_{j}")] = x_r[rig.idx_q(f"leg_{j}")]
        return x_b

    r_rig = np.asarray(fr.dynamics_residual(q_r, v_r, a_r, tau_r, lam_r, f_r)).ravel()
    r_bip = np.asarray(
        fb.dynamics_residual(
            lift(q_r), lift(v_r), lift(a_r), np.tile(tau_r, 2), np.tile(lam_r, 2), np.tile(f_r, 2)
        )
    ).ravel()
    scale = np.max(np.abs(r_rig))
    assert abs(r_bip[biped.idx_v("base_z")] - 2 * r_rig[rig.idx_v("base_z")]) < 1e-9 * scale
    for side in ("left", "right"):
        for j in leg_joints:
            diff = r_bip[biped.idx_v(f"{side}_{j}")] - r_rig[rig.idx_v(f"leg_{j}")]
            assert abs(diff) < 1e-9 * scale
    assert abs(fb.total_mass_kg - 2 * fr.total_mass_kg) < 1e-12
    assert abs(fb.total_mass_kg - 7.9) < 1e-9


def test_holding_torque_matches_virtual_work():
    """Symmetric statics: with f_x = 0, each motor holds half of the paw load's virtual work."""
    robot = build_robot(leg_rig("rail", 435.0))
    fns = RobotFunctions(robot, 9.81)
    q = standing_q(robot, fns, np.radians(90.0))
    lp = holding_torque(fns, q, 0.8)
    # Independent: tau = -dU/dq_motor along the closed 5-bar with the paw fixed, by finite
    # differences of the potential (gravity + spring) over the one-DOF posture family theta.
    import pinocchio as pin

    from trajopt.dynamics.forces import spring_energy_numeric

    def potential(theta):
        qq = standing_q(robot, fns, theta)
        e = pin.computePotentialEnergy(fns.model, fns.data, qq)
        return e + sum(spring_energy_numeric(fns.model, fns.data, qq, s) for s in robot.springs)

    h = 1e-6
    th = np.radians(90.0)
    d_u = (potential(th + h) - potential(th - h)) / (2 * h)
    # two motors share dU/dtheta equally (q_front = -theta, q_rear = +theta)
    assert abs(lp - abs(d_u) / 2) < 1e-4 * max(1.0, abs(d_u))


@pytest.mark.parametrize(
    "field,value",
    [("torque_limit_nm", 30.0), ("squat_deg", 10.0), ("friction_coefficient", 0.0)],
)
def test_limits_name_the_parameter(field, value):
    with pytest.raises(ValueError, match=field):
        JumpLimits(**{field: value})


def test_problem_rejects_bad_gravity_and_objective():
    with pytest.raises(ValueError, match="gravity"):
        vertical_jump(gravity="jupiterish")
    with pytest.raises(ValueError, match="objective"):
        vertical_jump(objective="highest")
