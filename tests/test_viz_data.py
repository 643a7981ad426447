"""What the viewer reads: the robot from a result's metadata, the preview jump, derived series.

The kinematic preview is checked as physics: loops closed (Pinocchio, calf tips coincide),
paws on the ground in stance, a ballistic flight (constant -g, the apex at v^2 / 2g).
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from trajopt.model.olympus import (
    BIPED,
    LEG_RIG,
    OlympusParams,
    SpringModel,
    build_robot,
    params_dict,
    params_from_dict,
)
from trajopt.trajectory import Trajectory
from trajopt.viz.kinematic_jump import KinematicJump, kinematic_jump
from trajopt.viz.series import contact_phases, motor_torques, phase_at
from trajopt.viz.source import MissingRobotError, robot_for, robot_from_metadata


@pytest.fixture(scope="module")
def leg():
    robot = build_robot(LEG_RIG)
    return robot, kinematic_jump(robot, KinematicJump(landing_s=0.1))


def test_params_round_trip_through_json():
    p = OlympusParams(name="x", legs=1, base="rail", spring=SpringModel(stiffness_n_per_m=870.0))
    for params in (p, BIPED, LEG_RIG):
        back = params_from_dict(json.loads(json.dumps(params_dict(params))))
        assert back == params
    with pytest.raises(ValueError, match="no field"):
        params_from_dict({**params_dict(BIPED), "colour": "red"})


def test_robot_from_metadata_urdf_text_params_and_missing(leg):
    robot, _ = leg
    a = robot_from_metadata({"urdf_text": robot.urdf_text})
    b = robot_from_metadata({"robot_params": json.loads(json.dumps(params_dict(LEG_RIG)))})
    for r in (a, b):
        assert r.nq == robot.nq and r.total_mass_kg == pytest.approx(robot.total_mass_kg, rel=1e-12)
    with pytest.raises(MissingRobotError, match="urdf_text, robot_params"):
        robot_from_metadata({"robot": "olympus_leg"})
    with pytest.raises(MissingRobotError, match="generator changed"):
        robot_from_metadata({"robot_params": params_dict(LEG_RIG), "robot_sha256": "0" * 64})


def test_robot_for_checks_sizes_and_hash(leg):
    robot, traj = leg
    assert robot_for(traj).nq == robot.nq
    biped = build_robot(BIPED)
    with pytest.raises(MissingRobotError, match="sha256"):
        robot_for(traj, biped)  # the result records the leg rig's hash
    bare = Trajectory(t=traj.t, q=traj.q, v=traj.v)
    with pytest.raises(ValueError, match="nq"):
        robot_for(bare, biped)


def test_kinematic_jump_is_closed_grounded_and_ballistic(leg):
    robot, traj = leg
    model, data = robot.model, robot.model.createData()
    front, rear = robot.frame_id("leg_paw_front"), robot.frame_id("leg_paw_rear")
    gaps, paw_z, body_z = [], [], []
    for q in traj.q:
        pin.framesForwardKinematics(model, data, q)
        gaps.append(np.linalg.norm(data.oMf[front].translation - data.oMf[rear].translation))
        paw_z.append(data.oMf[front].translation[2] - robot.legs[0]["paw_radius_m"])
        body_z.append(data.oMf[robot.frame_id("body")].translation[2])
    gaps, paw_z, body_z = map(np.array, (gaps, paw_z, body_z))
    assert gaps.max() < 1e-9, "every sample closes the 5-bar"
    t, ev, g = traj.t, traj.events, traj.metadata["gravity_m_s2"]
    ground = (t <= ev["liftoff"]) | (t >= ev["touchdown"])
    assert np.abs(paw_z[ground]).max() < 1e-6, "paw on the ground in stance and landing"
    assert paw_z[~ground].min() > 0.0, "paw above the ground in flight"
    flight = (t > ev["liftoff"]) & (t < ev["touchdown"])
    coeffs, residual, *_ = np.polyfit(t[flight], body_z[flight], 2, full=True)
    assert 2.0 * coeffs[0] == pytest.approx(-g, rel=1e-9), "constant acceleration -g in flight"
    assert residual[0] < 1e-20
    k_lo = int(np.searchsorted(t, ev["liftoff"]))
    z_lo = body_z[k_lo]
    v = traj.metrics["liftoff_velocity_m_s"]
    assert body_z.max() == pytest.approx(z_lo + v**2 / (2 * g), abs=1e-9)
    assert traj.metrics["apex_body_height_m"] == pytest.approx(body_z.max(), abs=1e-9)
    assert t[int(np.argmax(body_z))] == pytest.approx(ev["apex"], abs=1e-12)
    # v is the finite-difference rate of q: the base speed just before lift-off is ~ v_liftoff.
    iz = robot.idx_q("base_z")
    assert traj.v[k_lo - 1, robot.idx_v("base_z")] == pytest.approx(v, rel=0.05)
    assert traj.q[:, iz].min() > 0.0


def test_kinematic_jump_rejects_bad_shapes(leg):
    robot, _ = leg
    with pytest.raises(ValueError, match="squat_deg"):
        kinematic_jump(robot, KinematicJump(squat_deg=150.0))
    with pytest.raises(ValueError, match="landing_s"):
        kinematic_jump(robot, KinematicJump(landing_s=1.0))
    with pytest.raises(ValueError, match="moving base"):
        kinematic_jump(build_robot(LEG_RIG.with_(base="fixed")))


def test_contact_phases_from_simulator_events():
    """Controller phases (settle .. jump, open-ended) become drop / stance / flight / landing."""
    t = np.linspace(0.0, 3.0, 31)
    z = np.zeros((31, 1))
    traj = Trajectory(
        t=t,
        q=z,
        v=z,
        phases=[("settle", 0.0, 0.5), ("squat", 0.5, 1.8), ("jump", 2.3, np.inf)],
        events={"first_contact": 0.1, "liftoff": 2.4, "touchdown": 2.9},
    )
    phases = contact_phases(traj)
    assert phases == [
        ("drop", 0.0, 0.1),
        ("stance", 0.1, 2.4),
        ("flight", 2.4, 2.9),
        ("landing", 2.9, 3.0),
    ]
    assert phase_at(phases, 2.4) == "flight" and phase_at(phases, 1.0) == "stance"
    ocp = Trajectory(
        t=t, q=z, v=z, phases=[("stance", 0, 1), ("flight", 1, 3.5)], events={"liftoff": 1}
    )
    assert contact_phases(ocp) == [("stance", 0, 1), ("flight", 1, 3.0)]


def test_motor_torques_accept_nv_or_actuator_columns(leg):
    robot, traj = leg
    n = len(traj)
    acts = robot.actuators
    full = np.random.default_rng(0).normal(size=(n, robot.nv))
    traj.series["tau"] = full
    np.testing.assert_array_equal(
        motor_torques(robot, traj).values, full[:, [a.idx_v for a in acts]]
    )
    traj.series["tau"] = full[:, : len(acts)]
    np.testing.assert_array_equal(motor_torques(robot, traj).values, full[:, : len(acts)])
    traj.series["tau"] = full[:, :2]
    with pytest.raises(ValueError, match="columns"):
        motor_torques(robot, traj)
    del traj.series["tau"]
    assert motor_torques(robot, traj) is None
