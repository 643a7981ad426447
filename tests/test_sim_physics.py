"""Physical checks of the forward simulator (each asserts a measured fact that could fail)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from trajopt.model.convention import NOMINAL_THETA, leg_joint_angles
from trajopt.model.fivebar import FiveBar
from trajopt.model.olympus import OlympusParams, SpringModel
from trajopt.sim.controllers import JointPD
from trajopt.sim.losses import LossModel
from trajopt.sim.protocol import build_sim_robot, paper_params, simulate_jump, standing_q
from trajopt.sim.simulator import SimOptions, SimulationError, Simulator


class ZeroTorque:
    def reset(self, sim, q0, v0):
        self.n = len(sim.robot.actuators)

    def __call__(self, t, q, v, contact):
        return np.zeros(self.n)


@pytest.fixture(scope="module")
def rig_jump():
    """The paper's best experiment on the one-leg rig, default (uncalibrated) losses."""
    return simulate_jump(paper_params(435.0), 18.0, 115.0, "earth", LossModel(), use_symmetry=True)


def _swinging_legs(base: str = "fixed"):
    params = OlympusParams(base=base, lock_hips=True, spring=SpringModel(stiffness_n_per_m=435.0))
    robot = build_sim_robot(params)
    q = standing_q(robot, math.radians(30.0), 5.0)  # paws far above the ground: no contact
    v = np.zeros(robot.nv)
    for leg in robot.legs:  # the leg swings back like a pendulum and opens: knees move too
        v[robot.idx_v(leg["motor_front"])] = 1.0
        v[robot.idx_v(leg["motor_rear"])] = 2.0
    from trajopt.model.closure import project_velocity

    return robot, q, project_velocity(robot, q, v)


def test_passive_frictionless_motion_conserves_energy_and_closure():
    robot, q, v = _swinging_legs()
    # Baumgarte alone must hold the closure (no projection); 4 RK4 steps per control period
    # (the tension-only spring's kink costs RK4 its order at each slack/taut crossing)
    opts = SimOptions(closure_projection_m=1.0, flight_substeps=4)
    sim = Simulator(robot, LossModel.frictionless(), "earth", opts)
    traj = sim.run(ZeroTorque(), q, v, duration_s=1.0)
    e = traj.series["energy_total_j"]
    kinetic = traj.series["energy_kinetic_j"]
    spring = traj.series["energy_spring_j"]
    assert np.max(kinetic) > 1.0 and np.max(spring) > 1.0  # energy really is exchanged
    drift = np.max(np.abs(e - e[0])) / np.max(kinetic)
    assert drift < 1e-4, f"energy drift {drift:.2e} of the peak kinetic energy"
    assert traj.metrics["max_closure_residual_m"] < 1e-6
    assert traj.metrics["closure_projections"] == 0
    # default steps: drift below 1e-4 of the total mechanical energy (ground reference)
    e = Simulator(robot, LossModel.frictionless()).run(ZeroTorque(), q, v, duration_s=1.0)
    e = e.series["energy_total_j"]
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-4


def test_damping_dissipates_and_torque_free_motion_never_gains_energy():
    robot, q, v = _swinging_legs()
    sim = Simulator(robot, LossModel(knee_damping_nms_per_rad=0.1, motor_damping_nms_per_rad=0.05))
    e = sim.run(ZeroTorque(), q, v, duration_s=0.5).series["energy_total_j"]
    assert np.all(np.diff(e) <= 1e-9 * np.max(np.abs(e)))
    assert e[-1] < e[0] - 0.1


def test_closure_drift_below_1e_6_m_in_a_full_jump(rig_jump):
    assert rig_jump.metrics["max_closure_residual_m"] < 1e-6
    assert rig_jump.metrics["landed"]


def test_ballistic_flight_apex_matches_liftoff_velocity(rig_jump):
    """On the rail only gravity acts vertically in flight: the COM apex is v^2 / (2 g) above
    the lift-off COM height, whatever the legs do."""
    sim = Simulator(build_sim_robot(paper_params().with_(name="olympus_leg", legs=1)))
    m = rig_jump.metrics
    k0 = int(np.searchsorted(rig_jump.t, rig_jump.events["liftoff"]))
    k1 = int(np.searchsorted(rig_jump.t, rig_jump.events["touchdown"]))
    com = np.array([pin.centerOfMass(sim.model, sim.data, q)[2] for q in rig_jump.q[k0:k1]])
    vz = m["liftoff_com_velocity_m_s"][1]
    predicted = m["liftoff_com_height_m"] + vz**2 / (2.0 * 9.81)
    assert vz > 2.0
    assert abs(np.max(com) - predicted) < 2e-4  # the sampled maximum is within 2 ms of the apex
    # the body reference rises the same as the COM up to the legs' motion relative to it
    assert abs(m["apex_body_height_m"] - rig_jump.series["body_height_m"][k0:k1].max()) < 1e-3


def test_contact_force_is_unilateral_and_inside_the_friction_cone(rig_jump):
    f = rig_jump.series["contact_force"]
    assert np.min(f[:, :, 2]) >= 0.0
    assert np.max(f[:, :, 2]) > 100.0  # the push and the landing load the paw
    mu = LossModel().contact.friction_coefficient
    assert np.all(np.hypot(f[:, :, 0], f[:, :, 1]) <= mu * f[:, :, 2] + 1e-9)
    in_flight = (rig_jump.t > rig_jump.events["liftoff"]) & (
        rig_jump.t < rig_jump.events["touchdown"]
    )
    assert np.all(f[in_flight] == 0.0)


def test_spring_never_pushes(rig_jump):
    force = rig_jump.series["spring_force_n"]
    assert np.min(force) >= 0.0
    assert np.max(force) > 50.0  # stretched in the squat
    # slack below the natural length: at nominal and straighter the cord carries nothing
    robot = build_sim_robot(paper_params().with_(name="olympus_leg", legs=1))
    spring = robot.springs[0]
    g = FiveBar.from_leg(robot.legs[0])
    iq = robot.idx_q(robot.legs[0]["motor_front"]), robot.idx_q(robot.legs[0]["motor_rear"])
    length = g.knee_distance(rig_jump.q[:, iq[0]], rig_jump.q[:, iq[1]])
    slack = length < spring.natural_length_m
    assert slack.any()
    assert np.all(force[slack, 0] == 0.0)


def test_standing_torque_matches_statics():
    """Hold the nominal posture on the rail, then compare the motor torques with virtual work:
    tau_i = dV/dq_i on the closed chain, V = gravity (links) + spring - N z_paw (ground force
    N = M g on the paw), with the knees from the closed-form 5-bar and finite differences."""
    robot = build_sim_robot(paper_params().with_(name="olympus_leg", legs=1))
    q0 = standing_q(robot, NOMINAL_THETA, robot.legs[0]["paw_radius_m"] - 0.002)
    sim = Simulator(robot, LossModel(), "earth")
    traj = sim.run(JointPD(q0), q0, duration_s=2.0, full_series=False)
    tau = traj.series["tau"][-50:].mean(axis=0)
    q = traj.q[-1]
    assert np.max(np.abs(traj.v[-50:])) < 1e-3  # it is standing still
    fn = traj.series["contact_force"][-1, 0, 2]
    weight = robot.total_mass_kg * 9.81
    assert abs(fn - weight) < 1e-3 * weight

    leg = robot.legs[0]
    g = FiveBar.from_leg(leg)
    spring = robot.springs[0]
    model, data = robot.model, robot.data
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    i_front, i_rear = robot.idx_q(leg["motor_front"]), robot.idx_q(leg["motor_rear"])

    def potential(qf, qr):
        qq = q.copy()
        qq[robot.idx_q("base_z")] = 0.0  # body held still: only the leg moves
        qq[i_front], qq[i_rear] = qf, qr
        pose = g.fk(qf, qr)
        qq[robot.idx_q(leg["knee_front"])] = pose.knee_front_angle
        qq[robot.idx_q(leg["knee_rear"])] = pose.knee_rear_angle
        # gravity of every link below the body (the body's own term is constant)
        v_grav = pin.computePotentialEnergy(model, data, qq)
        stretch = max(0.0, float(g.knee_distance(qf, qr)) - spring.natural_length_m)
        return v_grav + 0.5 * spring.stiffness_n_per_m * stretch**2 - fn * float(pose.paw[1])

    h = 1e-6
    qf, qr = q[i_front], q[i_rear]
    statics = np.array(
        [
            (potential(qf + h, qr) - potential(qf - h, qr)) / (2 * h),
            (potential(qf, qr + h) - potential(qf, qr - h)) / (2 * h),
        ]
    )
    # the paw's friction force (the stick anchor may hold a little shear after settling)
    ft = traj.series["contact_force"][-1, 0, 0]
    jac = g.jacobian(qf, qr)
    statics -= ft * np.asarray(jac)[0]
    assert np.max(np.abs(statics)) > 1.0  # a real load
    np.testing.assert_allclose(tau, statics, rtol=2e-3, atol=5e-3)


def test_biped_on_rail_equals_the_one_leg_rig():
    loss = LossModel(motor_damping_nms_per_rad=0.05)
    kw = dict(full_series=False)
    biped = simulate_jump(paper_params(), 21.6, 90.0, "mars", loss, **kw).metrics
    rig = simulate_jump(paper_params(), 21.6, 90.0, "mars", loss, use_symmetry=True, **kw).metrics
    assert biped["apex_body_height_m"] > 2.0
    assert abs(biped["apex_body_height_m"] - rig["apex_body_height_m"]) < 1e-6
    assert abs(biped["paw_clearance_m"] - rig["paw_clearance_m"]) < 1e-6


def test_torque_speed_envelope_and_peak():
    robot = build_sim_robot(paper_params().with_(name="olympus_leg", legs=1))
    sim = Simulator(robot)
    act = robot.actuators[0]
    w_full, w_free = act.full_torque_speed_rad_s, act.no_load_speed_rad_s
    mid = 0.5 * (w_full + w_free)
    out = sim.motor_torque(np.array([30.0, 30.0]), np.array([mid, -mid]))
    assert out[0] == pytest.approx(0.5 * 24.8)  # motoring: half-way down the taper
    assert out[1] == pytest.approx(24.8)  # braking: peak only
    assert sim.motor_torque(np.array([10.0, -10.0]), np.array([w_free + 1, -w_free - 1]))[0] == 0.0
    np.testing.assert_allclose(out[0], act.torque_bound(mid))


def test_divergence_raises_instead_of_returning_numbers():
    robot = build_sim_robot(paper_params().with_(name="olympus_leg", legs=1))
    q0 = standing_q(robot, NOMINAL_THETA, 0.05)
    soft = LossModel().with_(contact_stiffness_n_per_m=50.0, contact_max_penetration_m=0.03)
    sim = Simulator(robot, soft)
    with pytest.raises(SimulationError, match="penetrates"):
        sim.run(JointPD(q0), q0, duration_s=1.0)


def test_gravity_names_and_bad_values():
    robot = build_sim_robot(paper_params().with_(name="olympus_leg", legs=1))
    assert Simulator(robot, gravity="mars").gravity_m_s2 == 3.71
    assert Simulator(robot, gravity=2.5).gravity_m_s2 == 2.5
    with pytest.raises(ValueError, match="unknown gravity"):
        Simulator(robot, gravity="jupiter")


def test_leg_joint_angles_close_the_loop_at_the_start():
    robot = build_sim_robot(paper_params().with_(name="olympus_leg", legs=1))
    q = standing_q(robot, NOMINAL_THETA, 0.05)
    sim = Simulator(robot)
    assert sim.closure_residual(q) < 1e-12
    assert np.min(sim.paw_heights(q)) == pytest.approx(0.05 - 0.015)
    angles = leg_joint_angles(NOMINAL_THETA, FiveBar.from_leg(robot.legs[0]))
    assert angles["motor_front"] == pytest.approx(-NOMINAL_THETA)


def test_gantry_stands_on_its_paws():
    """The pitch-locked planar base (forward jumps) drops onto its paws and stands: the two
    normal forces carry the weight, the closures hold."""
    robot = build_sim_robot(paper_params(base="planar"), lock_pitch=True)
    q0 = standing_q(robot, NOMINAL_THETA, 0.02)
    traj = Simulator(robot, LossModel()).run(JointPD(q0), q0, duration_s=1.0, full_series=False)
    assert traj.metrics["max_closure_residual_m"] < 1e-6
    fn = traj.series["contact_force"][-25:, :, 2].sum(axis=1).mean()
    assert fn == pytest.approx(robot.total_mass_kg * 9.81, rel=2e-3)
    assert np.max(np.abs(traj.v[-25:])) < 1e-2


@pytest.mark.parametrize("base", ["planar", "free_flyer"])
def test_floating_bases_conserve_momentum_in_flight(base):
    """In the air, with the legs driven by PD to a squat (internal torques only), the COM
    falls ballistically and the centroidal angular momentum stays constant."""
    params = OlympusParams(base=base, lock_hips=base == "planar")
    robot = build_sim_robot(params)
    q0 = standing_q(robot, NOMINAL_THETA, 3.0)
    v0 = np.zeros(robot.nv)
    v0[2 if base == "planar" else 4] = 1.5  # pitch rate (planar: base_pitch; free flyer: wy)
    v0[1 if base == "planar" else 2] = 2.0  # upwards
    from trajopt.model.closure import project_velocity

    v0 = project_velocity(robot, q0, v0)
    target = standing_q(robot, np.radians(80.0), 3.0)
    sim = Simulator(robot, LossModel(), "earth")
    traj = sim.run(JointPD(target), q0, v0, duration_s=0.5, full_series=False)
    m, d = sim.model, sim.data
    com, momentum = [], []
    for q, v in zip(traj.q, traj.v, strict=True):
        pin.computeCentroidalMomentum(m, d, q, v)
        com.append(d.com[0].copy())
        momentum.append(d.hg.angular.copy())
    com, momentum = np.array(com), np.array(momentum)
    t = traj.t
    pin.centerOfMass(m, d, traj.q[0], traj.v[0])
    ballistic = com[0, 2] + d.vcom[0][2] * t - 0.5 * 9.81 * t**2
    i_front = robot.idx_q(robot.legs[0]["motor_front"])
    assert abs(traj.q[-1, i_front] - q0[i_front]) > 0.5  # the legs did squat in the air
    assert np.max(np.abs(com[:, 2] - ballistic)) < 1e-5
    assert np.max(np.abs(momentum - momentum[0])) < 1e-5 * max(1.0, np.max(np.abs(momentum)))
    assert np.max(np.abs(momentum[0])) > 0.05  # there is angular momentum to conserve
    assert traj.metrics["max_closure_residual_m"] < 1e-6
