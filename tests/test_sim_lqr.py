"""TVLQR (trajopt.sim.lqr): the linearisation against the simulator's own step and Pinocchio's
contact dynamics, the Riccati gains on a robot balancing on its paw, the OCP replay."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import null_space, solve_discrete_are
from scipy.optimize import fsolve

from trajopt.model.olympus import build_robot
from trajopt.ocp.library import leg_rig
from trajopt.sim.controllers import JointPD
from trajopt.sim.losses import LossModel
from trajopt.sim.lqr import (
    ClosureChart,
    LqrWeights,
    PinnedDynamics,
    TrackingReference,
    TvlqrController,
    discretise,
    linearise,
    riccati_gains,
)
from trajopt.sim.protocol import standing_q
from trajopt.sim.simulator import SimOptions, SimulationError, Simulator

PERIOD = 0.002
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Hold:
    """A constant torque command."""

    def __init__(self, tau):
        self.tau = np.asarray(tau, dtype=float)

    def reset(self, sim, q0, v0) -> None:
        pass

    def __call__(self, t, q, v, contact):
        return self.tau


@pytest.fixture(scope="module")
def standing():
    """The planar leg rig (free in pitch) balanced on its compliant paw at a 60 deg squat:
    pitch, paw compression and the two motor torques solved for zero acceleration."""
    robot = build_robot(leg_rig("planar"))
    sim = Simulator(robot, LossModel(), "mars", SimOptions(contact_substeps=4))
    chart = ClosureChart(robot)
    paw = sim.paws[0].frame_id
    q_nominal = standing_q(robot, np.deg2rad(60.0), sim.paws[0].radius_m)
    pin.framesForwardKinematics(sim.model, sim.data, q_nominal)
    anchor = sim.data.oMf[paw].translation[:2].copy()
    iz, ip, ix = (robot.idx_q(j) for j in ("base_z", "base_pitch", "base_x"))
    zero_v = np.zeros(robot.nv)

    def state(x):
        q = q_nominal.copy()
        q[iz] += x[0]
        q[ip] += x[1]
        q = chart.state(q, zero_v, np.zeros(2 * chart.ni))[0]
        pin.framesForwardKinematics(sim.model, sim.data, q)
        q[ix] += anchor[0] - sim.data.oMf[paw].translation[0]  # the paw on its anchor
        return q

    def residual(x):
        sim.paws[0].anchor = list(anchor)
        return sim.acceleration(state(x), zero_v, x[2:])[chart.independent_v][1:]

    x = fsolve(residual, [-1e-3, 0.0, 5.0, -5.0], xtol=1e-13)
    q = state(x)
    assert np.max(np.abs(residual(x))) < 1e-8
    return sim, chart, q, x[2:], anchor


def _linear_model(sim, chart, q, tau, anchor, dynamics=None):
    sim.paws[0].anchor = list(anchor)
    dynamics = dynamics or sim.acceleration
    a, b, f0 = linearise(dynamics, chart, q, np.zeros(sim.model.nv), tau)
    sim.paws[0].anchor = None
    return a, b, f0


def test_linearisation_predicts_the_simulator_step(standing):
    """Ad z + Bd du against the simulator's own control period (RK4, 4 substeps) from a
    perturbed state on the closures (the paw kept on its stick point, where the simulator
    anchors its friction): the increments agree within 2 % for 1e-4 perturbations."""
    sim, chart, q, tau, anchor = standing
    a, b, f0 = _linear_model(sim, chart, q, tau, anchor)
    assert np.max(np.abs(f0[chart.ni :])) < 1e-8  # an equilibrium: no drift
    ad, bd = discretise(a, b, PERIOD)
    zero_v = np.zeros(sim.model.nv)
    base = sim.run(Hold(tau), q, zero_v, duration_s=PERIOD, full_series=False)
    pin.computeJointJacobians(sim.model, sim.data, q)
    pin.updateFramePlacements(sim.model, sim.data)
    paw_x = pin.getFrameJacobian(sim.model, sim.data, sim.paws[0].frame_id, LWA)[0]
    keep_paw = null_space((paw_x @ chart.basis(q))[None, :])
    rng = np.random.default_rng(0)
    for _ in range(3):
        z = np.concatenate([keep_paw @ rng.normal(size=keep_paw.shape[1]), rng.normal(size=5)])
        z *= 1e-4
        du = rng.normal(size=2) * 1e-2
        q1, v1 = chart.state(q, zero_v, z)
        step = sim.run(Hold(tau + du), q1, v1, duration_s=PERIOD, full_series=False)
        simulated = chart.error(step.q[-1], step.v[-1], base.q[-1], base.v[-1]) - z
        predicted = ad @ z + bd @ du - z
        assert np.linalg.norm(simulated - predicted) < 0.02 * np.linalg.norm(predicted)


def test_pinned_dynamics_is_pinocchio_with_a_paw_constraint(standing):
    """The simulator's acceleration plus the paw pinned (Gauss's principle, PinnedDynamics)
    equals Pinocchio's constrained dynamics with the closures and a 3D paw contact, on a
    moving state with the knee spring slack and the paw unloaded (only motor torques, joint
    losses and gravity act)."""
    sim, _, _, _, _ = standing
    robot = sim.robot
    paw = sim.paws[0]
    chart = ClosureChart(robot, (paw.frame_id,))
    q = standing_q(robot, np.deg2rad(17.5), paw.radius_m + 1e-3)  # spring slack, paw above
    q[robot.idx_q("base_pitch")] = 0.1
    q = chart.state(q, np.zeros(robot.nv), np.zeros(2 * chart.ni))[0]
    rng = np.random.default_rng(1)
    v = chart.basis(q) @ rng.normal(size=chart.ni)
    tau = np.array([3.0, -2.0])
    pinned = PinnedDynamics(sim, chart)(q, v, tau)

    model, data = sim.model, sim.model.createData()
    pin.framesForwardKinematics(model, data, q)
    frame = model.frames[paw.frame_id]
    world = pin.SE3(np.eye(3), data.oMf[paw.frame_id].translation.copy())
    contact = pin.RigidConstraintModel(
        pin.ContactType.CONTACT_3D, model, frame.parentJoint, frame.placement, 0, world, LWA
    )
    models = robot.constraint_models(0.0, 0.0)
    models.append(contact)
    datas = pin.StdVec_RigidConstraintData()
    for cm in models:
        datas.append(cm.createData())
    pin.initConstraintDynamics(model, data, models, datas)
    generalised = sim.passive_torque(v)
    generalised[[a.idx_v for a in robot.actuators]] += sim.motor_torque(tau, v[[3, 5]])
    prox = pin.ProximalSettings(1e-12, 1e-8, 20)
    expected = pin.constraintDynamics(model, data, q, v, generalised, models, datas, prox)
    assert np.max(np.abs(pinned - expected)) < 1e-6 * max(1.0, np.max(np.abs(expected)))
    assert np.max(np.abs(pinned)) > 1.0  # a real motion, not a trivial zero


def test_riccati_gains_stabilise_the_robot_on_its_paw(standing):
    """The robot on a point paw is open-loop unstable (it falls over its paw); the Riccati
    recursion converges to the DARE gain and its closed loop has spectral radius < 1."""
    sim, chart, q, tau, anchor = standing
    a, b, _ = _linear_model(sim, chart, q, tau, anchor)
    ad, bd = discretise(a, b, PERIOD)
    assert max(abs(np.linalg.eigvals(ad))) > 1.01  # unstable: a fall of ~18 1/s
    weights = LqrWeights()
    cost = np.diag(chart.weights(weights))
    effort = np.eye(2) / 24.8**2
    gains, offsets, _ = riccati_gains([ad] * 3000, [bd] * 3000, cost, effort, cost)
    p_inf = solve_discrete_are(ad, bd, cost, effort)
    k_inf = np.linalg.solve(effort + bd.T @ p_inf @ bd, bd.T @ p_inf @ ad)
    assert np.max(np.abs(gains[0] - k_inf)) < 1e-6 * np.max(np.abs(k_inf))
    assert np.max(np.abs(offsets[0])) == 0.0  # no defects, no offset
    assert max(abs(np.linalg.eigvals(ad - bd @ gains[0]))) < 0.999


def test_tvlqr_recovers_a_push_that_joint_pd_does_not(standing):
    """A 0.5 rad/s pitch push on the balanced robot: TVLQR on the constant reference (the
    simulator's compliant paw linearised, the infinite-horizon terminal cost) brings it back
    within 10 mrad in 2 s (the slow mode: 0.3 s); joint PD to the standing motor angles
    (kp 85, kd 2) lets it fall (|pitch error| > 0.5 rad, or a crash)."""
    sim, chart, q, tau, anchor = standing
    n = 500
    nv = sim.model.nv
    ref = TrackingReference(
        PERIOD, np.tile(q, (n + 1, 1)), np.zeros((n + 1, nv)), np.tile(tau, (n, 1))
    )
    ctrl = TvlqrController(ref, 24.8, stance="compliant", terminal="dare")
    push = np.zeros(2 * chart.ni)
    push[chart.ni + 2] = 0.5  # the pitch rate
    q1, v1 = chart.state(q, np.zeros(nv), push)
    traj = sim.run(ctrl, q1, v1, duration_s=2.0, full_series=False)
    ip = sim.robot.idx_q("base_pitch")
    assert abs(traj.q[-1, ip] - q[ip]) < 1e-2
    assert np.max(np.abs(traj.q[:, ip] - q[ip])) < 0.2
    assert ctrl.linearisation_s is not None

    joint = JointPD(q)
    try:
        fallen = sim.run(joint, q1, v1, duration_s=2.0, full_series=False)
        worst = np.max(np.abs(fallen.q[:, ip] - q[ip]))
    except SimulationError:  # the fall ends in a crash the simulator reports
        worst = np.inf
    assert worst > 0.5


def test_bad_input_names_the_parameter():
    with pytest.raises(ValueError, match="torque_fraction"):
        LqrWeights(torque_fraction=0.0)
    with pytest.raises(ValueError, match="TrackingReference"):
        TrackingReference(PERIOD, np.zeros((3, 7)), np.zeros((3, 7)), np.zeros((3, 2)))
    ref = TrackingReference(PERIOD, np.zeros((2, 7)), np.zeros((2, 7)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="stance"):
        TvlqrController(ref, 24.8, stance="sticky")
    with pytest.raises(ValueError, match="torque_limit_nm"):
        TvlqrController(ref, 0.0)


@pytest.mark.slow
def test_lqr_replay_of_the_free_pitch_forward_jump():
    """The rigid-paw Mars forward jump free in pitch (30 deg, 60 knots; a 0.75 s lean over the
    paw, then the push) on the near-rigid paw: feedforward + PD lands > 10 % long (it cannot
    hold the underactuated lean), TVLQR within 3 % of the OCP's distance. Its apex is 5-8 %
    high (a 2 deg steeper take-off: the lean lags by ~0.03 rad before the push), measured,
    not yet explained (see the README)."""
    from trajopt.ocp.library import forward_jump
    from trajopt.ocp.solve import solve
    from trajopt.ocp.validate import loss_model_for, near_rigid_paw, replay

    problem = forward_jump(
        gravity="mars",
        takeoff_angle_deg=30.0,
        gantry=False,
        losses="calibrated",
        knots=60,
        lean_knots=0,
        flight_knots=0,
    ).with_(paw_contact="rigid", level_start=False)
    result = solve(problem)
    assert result.success, result.status
    loss = near_rigid_paw(loss_model_for(problem))
    distance = result.metrics["distance_m"]
    pd = replay(result, "feedforward-pd", loss=loss)
    lqr = replay(result, "feedforward-lqr", loss=loss)
    assert pd["sim_distance_m"] / distance - 1 > 0.10
    assert abs(lqr["sim_distance_m"] / distance - 1) < 0.03
    assert 0.0 < lqr["apex_relative_error"] < 0.08
    lin_s = lqr["trajectory"].metadata["controller"]["lqr"]["linearisation_s"]
    assert lin_s < 30.0  # ~3 s for the 373 control periods of the stance
