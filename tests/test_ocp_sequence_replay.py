"""The sequence OCP's stabilised replay: the contact chart on a free-flyer quadruped (its
coordinates, its pinned dynamics) and the TVLQR replay of the rail rig against FF+PD."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from trajopt.model.closure import closure_terms
from trajopt.model.olympus import OlympusParams, build_robot
from trajopt.model.posture import nominal_configuration
from trajopt.ocp.sequence.problems import vertical_jump
from trajopt.ocp.sequence.replay import body_metrics, replay, to_trajectory
from trajopt.ocp.sequence.solve import solve
from trajopt.ocp.sequence.stabilise import knot_velocities
from trajopt.robots.olympus import posture_term
from trajopt.sim.losses import LossModel, near_rigid_paw
from trajopt.sim.lqr import LWA, PinnedDynamics
from trajopt.sim.lqr_contact import ContactChart
from trajopt.sim.simulator import Simulator
from trajopt.trajectory import Trajectory


@pytest.fixture(scope="module")
def quadruped():
    return build_robot(OlympusParams(legs=4, base="free_flyer", lock_hips=False, name="quad"))


def _constraint_jacobian(robot, q, paws):
    _, jac = closure_terms(robot, q)
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    rows = [pin.getFrameJacobian(robot.model, data, f, LWA)[:3] for f in paws]
    return np.vstack([jac, *rows]), data


def test_contact_chart_of_a_quadruped_on_its_four_paws(quadruped) -> None:
    """Four paws pinned in 3D: the chart's coordinates are the free flyer's six; its basis
    spans the null space of closures + paws; a chart point keeps the paws where they were
    and the loops closed, and its chart error gives back the coordinates."""
    robot = quadruped
    q = nominal_configuration(robot)
    paws = tuple(c.frame_id for c in robot.contacts)
    chart = ContactChart(robot, paws, q)
    assert chart.ni == 6 and list(chart.independent_v) == list(range(6))
    jac, data = _constraint_jacobian(robot, q, paws)
    basis = chart.basis(q)
    assert np.abs(jac @ basis).max() < 1e-9
    assert np.linalg.matrix_rank(basis) == 6
    before = np.array([data.oMf[f].translation for f in paws])
    rng = np.random.default_rng(3)
    z = np.concatenate([rng.uniform(-0.01, 0.01, 6), rng.uniform(-0.2, 0.2, 6)])
    v_ref = np.zeros(robot.nv)
    q1, v1 = chart.state(q, v_ref, z)
    pin.framesForwardKinematics(robot.model, data, q1)
    after = np.array([data.oMf[f].translation for f in paws])
    assert np.abs(after - before).max() < 1e-10
    assert np.abs(closure_terms(robot, q1)[0]).max() < 1e-10
    assert np.abs(_constraint_jacobian(robot, q1, paws)[0] @ v1).max() < 1e-9
    assert np.allclose(chart.error(q1, v1, q, v_ref), z, atol=1e-9)


def test_pinned_dynamics_holds_three_paws_still(quadruped) -> None:
    """Gauss's principle on the simulator's acceleration with three paws pinned in 3D: the
    paws' classical accelerations vanish, the free paw's does not, and the loops stay closed
    at acceleration level (J a + dJ v = 0 on the closures)."""
    robot = quadruped
    sim = Simulator(robot, near_rigid_paw(LossModel()), "mars")
    q = nominal_configuration(robot)
    paws = tuple(c.frame_id for c in robot.contacts)
    chart = ContactChart(robot, paws[:3], q)
    rng = np.random.default_rng(5)
    _, v = chart.state(q, np.zeros(robot.nv), np.concatenate([np.zeros(chart.ni), rng.uniform(-0.5, 0.5, chart.ni)]))
    tau = rng.uniform(-5.0, 5.0, len(robot.actuators))
    a = PinnedDynamics(sim, chart)(q, v, tau)
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q, v, a)
    pin.updateFramePlacements(robot.model, data)
    acc = [pin.getFrameClassicalAcceleration(robot.model, data, f, LWA).linear for f in paws]
    assert np.abs(np.array(acc[:3])).max() < 1e-7
    assert np.linalg.norm(acc[3]) > 1e-2
    closure_acc = []
    for c in robot.closures:
        a1 = pin.getFrameClassicalAcceleration(robot.model, data, c.frame1_id, LWA).linear
        a2 = pin.getFrameClassicalAcceleration(robot.model, data, c.frame2_id, LWA).linear
        closure_acc.append(a1 - a2)
    assert np.abs(np.array(closure_acc)).max() < 1e-6


def test_contact_chart_drops_the_rows_two_paws_repeat() -> None:
    """The free-flyer biped with locked hips on both paws: its legs move in their sagittal
    planes, so both paws' lateral rows are the base's (equal); the chart keeps five of the six
    paw rows (it raised 'singular' before), its basis still spans the null space of the
    closures and all six rows, and Gauss's principle on it holds both paws still in 3D from
    rest; moving, the dropped row's acceleration is second order in the velocity (the paws'
    lateral distance changes as cos of the roll): halving the velocity quarters it."""
    robot = build_robot(OlympusParams(legs=2, base="free_flyer", lock_hips=True, name="b"))
    q = nominal_configuration(robot)
    paws = tuple(c.frame_id for c in robot.contacts)
    jac, _ = _constraint_jacobian(robot, q, paws)
    assert np.linalg.matrix_rank(jac[-6:]) == 5
    chart = ContactChart(robot, paws, q)
    assert len(chart.paw_pairs) == 5 and sorted(r for _, r in chart.paw_pairs) == [0, 0, 1, 2, 2]
    basis = chart.basis(q)
    assert np.abs(jac @ basis).max() < 1e-9
    assert chart.ni == robot.nv - np.linalg.matrix_rank(jac)
    sim = Simulator(robot, near_rigid_paw(LossModel()), "mars")
    dynamics, data = PinnedDynamics(sim, chart), robot.model.createData()
    rng = np.random.default_rng(7)
    tau = rng.uniform(-5.0, 5.0, len(robot.actuators))
    _, v = chart.state(q, np.zeros(robot.nv), np.concatenate([np.zeros(chart.ni), rng.uniform(-0.5, 0.5, chart.ni)]))

    def paw_accelerations(v):
        pin.forwardKinematics(robot.model, data, q, v, dynamics(q, v, tau))
        pin.updateFramePlacements(robot.model, data)
        return np.array([pin.getFrameClassicalAcceleration(robot.model, data, f, LWA).linear for f in paws])

    assert np.abs(paw_accelerations(0.0 * v)).max() < 1e-7
    moving, slower = np.abs(paw_accelerations(v)).max(), np.abs(paw_accelerations(0.5 * v)).max()
    assert moving > 1e-4 and moving / slower == pytest.approx(4.0, rel=0.05)


def test_knot_velocities_remove_the_odd_even_mode() -> None:
    """Knots moving at a steady 1 m/s with knot velocities alternating 0 / 2 m/s (the midpoint
    rule's odd-even mode: their interval means are all 1 m/s): the interior knots get 1 m/s,
    the first and last keep theirs."""
    model = pin.buildModelFromXML(
        "<robot name='r'><link name='w'/><link name='b'><inertial><mass value='1'/>"
        "<inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link>"
        "<joint name='x' type='prismatic'><parent link='w'/><child link='b'/>"
        "<axis xyz='1 0 0'/><limit lower='-9' upper='9' effort='1' velocity='1'/></joint></robot>"
    )

    class Robot:
        pass

    robot = Robot()
    robot.model = model
    t = np.linspace(0.0, 1.0, 11)
    v = np.where(np.arange(11) % 2 == 0, 0.0, 2.0)[:, None]
    plan = Trajectory(t=t, q=t[:, None].copy(), v=v, series={})
    smooth = knot_velocities(robot, plan, t_end=1.0)
    assert np.allclose(smooth[1:-1, 0], 1.0, atol=1e-12)
    assert smooth[0, 0] == 0.0 and smooth[-1, 0] == 0.0


@pytest.mark.slow
def test_tvlqr_replay_of_the_rail_rig_is_within_2_percent_and_no_worse_than_ffpd() -> None:
    """The rail rig's Mars vertical jump (the study's grid) replayed on the near-rigid paw:
    TVLQR through the stance lands its apex within 2 % of the OCP's and no further than
    FF+PD's. (On a coarser squat grid, 190 ms steps, the affine TVLQR's offsets ask the paw
    to pull and the rig hops: not tested, reported.)"""
    rig = build_robot(OlympusParams(legs=1, base="rail", lock_hips=True, name="leg"))
    problem = vertical_jump(rig, "mars", terms=[posture_term(rig)])
    result = solve(problem, max_iter=500)
    assert result.success, result.status
    apex = body_metrics(rig, to_trajectory(result))["apex_body_height_m"]
    errors = {}
    for mode in ("ffpd", "tvlqr"):
        _, sim = replay(result, mode, paw="rigid")
        errors[mode] = abs(sim["apex_body_height_m"] / apex - 1)
    assert errors["tvlqr"] < 0.02, errors
    assert errors["tvlqr"] <= errors["ffpd"] + 1e-3, errors


def test_riccati_cost_to_go_across_a_dimension_change() -> None:
    """The Riccati recursion on a chart that loses a coordinate half way (A_k of n_k+1 x n_k,
    per-step Q and R): the closed loop's accumulated cost from z0 equals z0' P0 z0."""
    from trajopt.sim.lqr import riccati_gains

    rng = np.random.default_rng(11)
    n_steps, switch = 40, 20
    dims = [4 if k <= switch else 2 for k in range(n_steps + 1)]
    a_d = [np.eye(dims[k + 1], dims[k]) + 0.05 * rng.standard_normal((dims[k + 1], dims[k])) for k in range(n_steps)]
    b_d = [0.1 * rng.standard_normal((dims[k + 1], 2)) for k in range(n_steps)]
    q = [np.diag(rng.uniform(0.5, 2.0, dims[k])) for k in range(n_steps)]
    r = [np.diag(rng.uniform(0.1, 1.0, 2)) for _ in range(n_steps)]
    q_final = np.eye(dims[-1]) * 3.0
    gains, offsets, p0 = riccati_gains(a_d, b_d, q, r, q_final)
    start = rng.standard_normal(4)
    z, cost = start, 0.0
    for k in range(n_steps):
        u = -gains[k] @ z - offsets[k]
        cost += z @ q[k] @ z + u @ r[k] @ u
        z = a_d[k] @ z + b_d[k] @ u
    cost += z @ q_final @ z
    assert np.allclose(offsets[0], 0.0)
    assert cost == pytest.approx(start @ p0 @ start, rel=1e-10)
