"""Generic simulation protocols on OLYMPUS robots: the quadruped stands on Mars, and the
generic squat jump on the paper's biped is the paper's protocol (same setpoints, same run).
Generic sim / viz modules do not import the OLYMPUS modules."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from trajopt.model.olympus import OlympusParams, build_robot
from trajopt.sim.generic_protocols import squat_jump, squat_posture, stand
from trajopt.sim.losses import LossModel
from trajopt.sim.protocol import build_sim_robot, paper_params, simulate_jump, standing_q

MARS = 3.71


@pytest.fixture(scope="module")
def quadruped():
    return build_robot(OlympusParams(legs=4, base="free_flyer", lock_hips=False))


def test_the_quadruped_stands_on_mars(quadruped):
    assert len(quadruped.actuators) == 12 and len(quadruped.contacts) == 4
    traj = stand(quadruped, MARS, duration_s=1.5, full_series=False)
    m = traj.metrics
    assert m["weight_n"] == pytest.approx(quadruped.total_mass_kg * MARS)
    assert m["contact_force_sum_n"] == pytest.approx(m["weight_n"], rel=0.01)
    assert m["body_height_range_m"] < 1e-3  # steady over the last 0.5 s
    assert m["posture_error_rad"] < 0.01
    assert m["stands"]
    # every paw carries a share of the weight (none in the air), the body is level
    forces = traj.series["contact_force"][-1, :, 2]
    assert np.all(forces > 0.1 * m["weight_n"] / 4)
    quat = traj.q[-1, 3:7]
    assert abs(quat[3]) > np.cos(np.radians(1.0) / 2)  # tilted less than 1 deg


def test_the_quadruped_hips_keep_nominal_in_the_squat(quadruped):
    posture = squat_posture(quadruped, 0.5)
    hips = [i for i, a in enumerate(quadruped.actuators) if a.joint.endswith("_hip")]
    assert len(hips) == 4 and all(posture.direction[i] == 0 for i in hips)
    # the motors open the 5-bar: front motors towards their lower limit, rear ones the upper
    for a, d in zip(quadruped.actuators, posture.direction, strict=True):
        if a.joint.endswith("motor_front"):
            assert d == -1
        elif a.joint.endswith("motor_rear"):
            assert d == 1


def test_generic_squat_jump_is_the_paper_protocol_on_the_biped():
    """Squat fraction f takes each motor f of the way from 17.5 deg to its limit; the paper's
    theta with the same motor angles, from the same start, gives the same jump."""
    robot = build_sim_robot(paper_params())
    loss = LossModel.calibrated()
    f = 0.55
    posture = squat_posture(robot, f)
    front = robot.actuators[[a.joint for a in robot.actuators].index("left_motor_front")]
    squat_deg = -np.degrees(posture.squat_rad[robot.actuators.index(front)])
    rear = [a.joint for a in robot.actuators].index("left_motor_rear")
    assert np.degrees(posture.squat_rad[rear]) == pytest.approx(squat_deg, abs=1e-9)  # symmetric
    q0 = standing_q(robot, 0.0, 0.05)  # the paper's start: legs straight, paws 5 cm up
    generic = squat_jump(robot, "earth", f, loss=loss, q0=q0, full_series=False)
    paper = simulate_jump(squat_deg=squat_deg, loss=loss, robot=robot, full_series=False)
    g, p = generic.metrics, paper.metrics
    assert g["liftoff_time_s"] == p["liftoff_time_s"]
    assert g["apex_body_height_m"] == pytest.approx(p["apex_body_height_m"], abs=1e-6)
    assert g["squat_reached_fraction"] == pytest.approx(
        f * (p["squat_reached_deg"] - 17.5) / (squat_deg - 17.5), abs=1e-6
    )


def test_generic_sim_and_viz_do_not_import_olympus():
    modules = [
        "trajopt.sim.simulator", "trajopt.sim.compiled", "trajopt.sim.events",
        "trajopt.sim.controllers", "trajopt.sim.generic_protocols", "trajopt.sim.base",
        "trajopt.viz.series", "trajopt.viz.scene", "trajopt.viz.replay", "trajopt.viz.plots",
        "trajopt.viz.source",
    ]  # fmt: skip
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "print(sorted(k for k in sys.modules if k in "
        "('trajopt.model.olympus', 'trajopt.model.convention')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_the_mirrored_side_file_quadruped_stands_and_squats_alike(quadruped, tmp_path):
    """The same quadruped as plain URDF + side file with the right legs' 5-bar axes along -y:
    the stand is the same run, and the measured squat directions flip on the mirrored legs."""
    from trajopt.model import olympus
    from trajopt.model.load import load_robot

    params = OlympusParams(legs=4, base="free_flyer", lock_hips=False)
    mirrored = load_robot(
        olympus.write_description(params, tmp_path, form="side_file", mirror_right_axes=True)
    )
    a = stand(mirrored, MARS, duration_s=1.5, full_series=False).metrics
    b = stand(quadruped, MARS, duration_s=1.5, full_series=False).metrics
    assert a["stands"] and a["contact_force_weight_ratio"] == pytest.approx(1.0, abs=0.01)
    assert a["body_height_m"] == pytest.approx(b["body_height_m"], abs=1e-9)
    assert a["contact_force_sum_n"] == pytest.approx(b["contact_force_sum_n"], rel=1e-9)
    direction = {
        x.joint: d
        for x, d in zip(mirrored.actuators, squat_posture(mirrored).direction, strict=True)
    }
    same = {
        x.joint: d
        for x, d in zip(quadruped.actuators, squat_posture(quadruped).direction, strict=True)
    }
    for joint, d in direction.items():
        assert d == (-same[joint] if "right" in joint and "motor" in joint else same[joint])
