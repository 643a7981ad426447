"""Issue 20: the spring's natural length rule and the housings meeting the ground in a squat."""

from __future__ import annotations

import math

import pinocchio as pin
import pytest

from trajopt.design.energy_bound import energy_bound_jump, housing_floor_m, leg_posture_q
from trajopt.design.evaluate import JumpProtocol, check_record
from trajopt.design.ocp_grid import housing_squat_limit_deg, squat_height_m
from trajopt.design.sim_jump import simulated_jump
from trajopt.design.space import make_design
from trajopt.model.olympus import build_robot, housing_contact_spheres

# Closed form: at 120 deg the paw of l1 0.18, l3 0.225 is 11.3 mm below the motor axes, so with
# the paw (15 mm) on the ground the axes are 26.3 mm up: the 40 mm housings would be 13.7 mm
# into the ground.
SHORT_CALF = make_design(0.18, 0.225, 800)
HOUSING_R = 0.040


@pytest.mark.parametrize("l1", [0.10, 0.18, 0.30])
def test_natural_length_is_fixed_or_each_designs_nominal_knee_distance(l1):
    d = make_design(l1, 0.40, 800)
    fixed = build_robot(JumpProtocol().robot_params(d)).springs[0].natural_length_m
    nominal = build_robot(JumpProtocol(spring_natural_length="nominal").robot_params(d))
    assert fixed == 0.2
    knee = 0.09 + 2 * l1 * math.sin(math.radians(17.5))  # knee distance at 17.5 deg
    assert nominal.springs[0].natural_length_m == pytest.approx(knee, abs=1e-9)  # URDF: 10 digits
    assert JumpProtocol(spring_natural_length="0.25").spring_natural_length_m == 0.25


@pytest.mark.parametrize("bad", ["long", 0.0, 1.5, -0.2])
def test_bad_natural_length_is_named(bad):
    with pytest.raises(ValueError, match="spring_natural_length"):
        JumpProtocol(spring_natural_length=bad)


def test_housing_spheres_sit_on_the_motor_axes_at_the_body_height():
    params = JumpProtocol().robot_params(SHORT_CALF)
    robot = build_robot(params)
    data = robot.model.createData()
    q = leg_posture_q(robot, math.radians(100.0), base_z_m=0.3)
    pin.framesForwardKinematics(robot.model, data, q)
    spheres = dict(housing_contact_spheres(params))
    assert len(spheres) == 1 + 2 * 2 and spheres["body"] == pytest.approx(0.035)
    for leg in ("left", "right"):
        front = data.oMf[robot.frame_id(f"{leg}_thigh_front")].translation
        rear = data.oMf[robot.frame_id(f"{leg}_thigh_rear")].translation
        assert front[2] == pytest.approx(0.3) and rear[2] == pytest.approx(0.3)
        assert front[0] - rear[0] == pytest.approx(0.09)  # l0 apart, whatever the thigh angle
        assert spheres[f"{leg}_thigh_front"] == HOUSING_R
    assert housing_floor_m(robot, params, math.radians(120.0)) == pytest.approx(HOUSING_R)


def test_a_squat_into_the_housings_sits_on_them_in_the_simulator():
    off = check_record(simulated_jump(SHORT_CALF, JumpProtocol(housing_contact=False)))
    on = check_record(simulated_jump(SHORT_CALF, JumpProtocol()))
    paw_on_ground = squat_height_m(SHORT_CALF, 120.0)
    assert paw_on_ground == pytest.approx(0.0263, abs=2e-4)
    # Without housings the squat's overshoot folds the 5-bar through (paw above the motor
    # axes) and the body passes below the ground: the jump then starts from a stroke no robot has.
    assert off["body_min_m"] < 0.0 and off["status"] == "ok"
    # With them it stops on them: the two housings carry the rig (~39 N static, 2e4 N/m each,
    # ~1 mm; the squat's landing on them a few mm more).
    assert HOUSING_R - 0.006 < on["body_min_m"] < HOUSING_R
    assert on["body_max_m"] < off["body_max_m"]
    assert on["squat_reached_deg"] == pytest.approx(120.0, abs=2.0)  # paws lift, legs fold on
    assert on["status"] == "ok"
    # The energy bound starts from the body sitting on its housings.
    bound = energy_bound_jump(SHORT_CALF, JumpProtocol())
    assert bound["body_min_m"] == pytest.approx(HOUSING_R)
    assert on["body_max_m"] < bound["body_max_m"]


def test_ocp_squat_limit_is_where_the_housings_reach_the_ground():
    p = JumpProtocol()
    limit = housing_squat_limit_deg(SHORT_CALF, p)
    assert p.nominal_deg < limit < 120.0
    assert squat_height_m(SHORT_CALF, limit) == pytest.approx(HOUSING_R, abs=1e-6)
    assert squat_height_m(SHORT_CALF, limit - 1.0) > HOUSING_R
    assert housing_squat_limit_deg(make_design(0.18, 0.30, 800), p) == 120.0
    assert housing_squat_limit_deg(SHORT_CALF, JumpProtocol(housing_contact=False)) == 120.0


def test_a_squat_clear_of_the_housings_runs_exactly_as_without_them():
    """The grid study copies such rows (problems/grid_sensitivity.copy_clear_rows)."""
    d = make_design(0.18, 0.30, 800)  # motor axes 0.14 m up in the squat
    off = check_record(simulated_jump(d, JumpProtocol(housing_contact=False)))
    on = check_record(simulated_jump(d, JumpProtocol()))
    assert off["body_min_m"] > 0.065
    assert on == off
