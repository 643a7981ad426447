"""Our simulator against MuJoCo on the same open-loop torques: a short paper-protocol jump."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from trajopt.crosscheck.compare import compare_jump, mujoco_options_like, torques_from
from trajopt.crosscheck.mujoco_replay import grounded_posture, load_replay, replay
from trajopt.model.olympus import OlympusParams, build_robot
from trajopt.sim.contact import ContactModel
from trajopt.sim.losses import LossModel
from trajopt.sim.paper_controllers import PaperProtocol
from trajopt.sim.simulator import Simulator

pytest.importorskip("mujoco")

JUMP_TIMESTEP_S = 2.5e-4


def _jump(loss: LossModel | None = None):
    """Biped on the rail, hips locked (the paper's rig): 21.6 Nm, 90 deg squat, to the apex."""
    robot = build_robot(OlympusParams(base="rail", lock_hips=True))
    sim = Simulator(robot, loss=loss)
    ctrl = PaperProtocol(21.6, 90.0)
    q0 = grounded_posture(robot, math.radians(17.5))
    reference = sim.run(ctrl, q0, duration_s=ctrl.jump_time_s + 0.6, full_series=False)
    duration = reference.events["apex"] - ctrl.jump_time_s + 0.05
    return robot, sim, ctrl, reference, duration


@pytest.fixture(scope="module")
def paper_jump():
    return _jump()


def test_open_loop_replay_in_ours_reproduces_the_closed_loop_jump(paper_jump):
    """Sanity of the replay itself: the PD's recorded torques, replayed open loop from the
    jump command, give our engine the same jump (same integrator, same torques)."""
    robot, sim, ctrl, reference, duration = paper_jump
    comparison = compare_jump(robot, sim, reference, ctrl.jump_time_s, duration)
    assert comparison.ours["apex_body_height_m"] == pytest.approx(
        reference.metrics["apex_body_height_m"], rel=1e-9
    )


def test_engines_agree_on_liftoff_velocity_and_apex(paper_jump):
    robot, sim, ctrl, reference, duration = paper_jump
    options = mujoco_options_like(sim, JUMP_TIMESTEP_S)
    c = compare_jump(robot, sim, reference, ctrl.jump_time_s, duration, mujoco_options=options)
    assert c.ours["apex_body_height_m"] > 0.9  # a real jump (paper: 1.07 m at these settings)
    assert c.liftoff_velocity_relative_difference < 0.03, c.as_dict()
    assert c.apex_relative_difference < 0.03, c.as_dict()
    # closure drift, both engines: ours Baumgarte-stabilised, MuJoCo soft connect constraints
    assert c.ours["max_closure_residual_m"] < 1e-5
    assert c.mujoco["max_closure_residual_m"] < 5e-5


def test_with_a_stiff_paw_the_engines_agree_within_one_percent():
    """The ~2 % lift-off velocity gap with the compliant TPU paw is the contact model (our
    Hunt-Crossley paw sinks 10 mm and damps; MuJoCo's soft constraint barely penetrates):
    with a stiff paw both engines agree much closer."""
    stiff = LossModel(contact=ContactModel(stiffness_n_per_m=1e6, hunt_crossley_s_per_m=0.1))
    robot, sim, ctrl, reference, duration = _jump(stiff)
    options = mujoco_options_like(sim, JUMP_TIMESTEP_S)
    c = compare_jump(robot, sim, reference, ctrl.jump_time_s, duration, mujoco_options=options)
    assert c.liftoff_velocity_relative_difference < 0.01, c.as_dict()
    assert c.apex_relative_difference < 0.01, c.as_dict()


def test_mujoco_flight_is_ballistic(paper_jump):
    """In MuJoCo's flight the centre of mass rises to z0 + vz^2 / (2 g) (Pinocchio's COM of
    MuJoCo's states): the exported masses and gravity make a physical free flight."""
    robot, sim, ctrl, reference, duration = paper_jump
    torques, k = torques_from(reference, ctrl.jump_time_s)
    options = mujoco_options_like(sim, JUMP_TIMESTEP_S)
    options = type(options)(**{**options.__dict__, "duration_s": duration})
    traj = replay(
        robot,
        torques,
        reference.q[k],
        reference.v[k],
        options,
        session=load_replay(robot, options),
        envelope=sim.motor_torque,
    )
    i0 = int(np.searchsorted(traj.t, traj.events["liftoff"]))
    model, data = robot.model, robot.data
    com_z = np.array([pin.centerOfMass(model, data, q)[2] for q in traj.q[i0:]])
    pin.centerOfMass(model, data, traj.q[i0], traj.v[i0])
    z0, vz = data.com[0][2], data.vcom[0][2]
    predicted = z0 + vz**2 / (2.0 * sim.gravity_m_s2)
    assert vz > 3.0
    assert com_z.max() == pytest.approx(predicted, rel=2e-3)


def test_benchmark_rows_carry_the_required_fields(paper_jump):
    """`benchmarks/run.py --json` rows: name, ours_s, baseline, baseline_s, ratio; the MuJoCo
    cross-check rows add apex_relative_difference (built here from a real comparison)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_mujoco import _comparison_row
    from run import markdown

    robot, sim, ctrl, reference, duration = paper_jump
    options = mujoco_options_like(sim, 5e-4)
    c = compare_jump(robot, sim, reference, ctrl.jump_time_s, duration, mujoco_options=options)
    r = _comparison_row("paper", c, "x")
    for key in ("name", "ours_s", "baseline", "baseline_s", "ratio", "apex_relative_difference"):
        assert key in r
    assert r["ratio"] == pytest.approx(r["ours_s"] / r["baseline_s"])
    assert r["apex_relative_difference"] == pytest.approx(c.apex_relative_difference)
    table = markdown([r])
    assert table.count("\n") == 2 and "apex diff" in table
