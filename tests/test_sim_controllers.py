"""Controllers, the paper protocol, the calibrated loss model and simulate_paper_jump."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from trajopt.model.fivebar import FiveBar
from trajopt.sim.calibration import EXPERIMENTS
from trajopt.sim.controllers import PAPER_GAINS, FeedforwardPD, Gains, TorqueReplay
from trajopt.sim.losses import LOSS_FIT_FILE, LossModel
from trajopt.sim.paper_controllers import (
    JumpTiming,
    LegSetpoints,
    MaxEffort,
    PaperProtocol,
    check_squat_deg,
)
from trajopt.sim.protocol import (
    DROP_HEIGHT_M,
    build_sim_robot,
    leg_rig_params,
    paper_params,
    simulate_jump,
    simulate_paper_jump,
    standing_q,
)
from trajopt.sim.simulator import Simulator
from trajopt.trajectory import Trajectory

LOSS = LossModel(motor_damping_nms_per_rad=0.05)


@pytest.fixture(scope="module")
def rig():
    return build_sim_robot(leg_rig_params(paper_params()))


@pytest.fixture(scope="module")
def jump(rig):
    return simulate_jump(paper_params(), 21.6, 90.0, "earth", LOSS, robot=rig)


def test_open_loop_replay_reproduces_the_jump(rig, jump):
    """The applied torques, replayed open loop on the same 500 Hz grid, give the same jump."""
    sim = Simulator(rig, LOSS)
    q0 = standing_q(rig, 0.0, DROP_HEIGHT_M)
    replay = sim.run(TorqueReplay(jump), q0, duration_s=jump.t[-1], full_series=False)
    assert replay.metrics["apex_body_height_m"] == pytest.approx(
        jump.metrics["apex_body_height_m"], abs=1e-6
    )
    # a 10 % weaker push (same squat) is visibly lower: the check can fail
    scale = np.where(jump.t >= jump.metrics["jump_time_s"], 0.9, 1.0)[:, None]
    weak = Trajectory(jump.t, jump.q, jump.v, series={"tau": scale * jump.series["tau"]})
    lower = sim.run(TorqueReplay(weak), q0, duration_s=jump.t[-1], full_series=False)
    assert lower.metrics["apex_body_height_m"] < jump.metrics["apex_body_height_m"] - 0.05


def test_feedforward_pd_tracks_its_reference(rig, jump):
    sim = Simulator(rig, LOSS)
    q0 = standing_q(rig, 0.0, DROP_HEIGHT_M)
    tracked = sim.run(FeedforwardPD(jump), q0, duration_s=jump.t[-1], full_series=False)
    assert tracked.metrics["apex_body_height_m"] == pytest.approx(
        jump.metrics["apex_body_height_m"], abs=2e-3
    )


def test_paper_protocol_timing_and_setpoints():
    c = PaperProtocol(18.0, 115.0)
    nominal = math.radians(17.5)
    assert c.jump_time_s == pytest.approx(2.3)
    assert c.theta_ref(0.1) == (nominal, 0.0)
    mid, rate = c.theta_ref(0.5 + 0.65)
    assert mid == pytest.approx(0.5 * (nominal + math.radians(115.0)))
    assert rate == pytest.approx((math.radians(115.0) - nominal) / 1.3)
    assert c.theta_ref(2.0) == (math.radians(115.0), 0.0)
    assert c.theta_ref(2.31) == (nominal, 0.0)  # the jump command: back to nominal
    with pytest.raises(ValueError, match="squat angle"):
        check_squat_deg(121.0)
    with pytest.raises(ValueError, match="torque_limit_nm"):
        PaperProtocol(-1.0, 90.0)


def test_jump_phase_uses_the_torque_limit_and_legs_hold_nominal_in_flight(jump):
    t, tau = jump.t, jump.series["tau"]
    push = (t >= 2.3) & (t < jump.events["liftoff"])
    assert np.max(np.abs(tau[push])) == pytest.approx(21.6)
    assert np.max(np.abs(tau)) <= 21.6 + 1e-9
    # at the apex the leg is back at the nominal 17.5 deg (within a degree)
    k = int(np.searchsorted(t, jump.events["apex"]))
    theta = 0.5 * (jump.q[k, 3] - jump.q[k, 1])
    assert math.degrees(theta) == pytest.approx(17.5, abs=1.0)


def test_max_effort_outjumps_the_pid_protocol(rig, jump):
    best = simulate_jump(
        paper_params(), 21.6, 90.0, "earth", LOSS, protocol="max-effort", robot=rig
    )
    assert best.metrics["apex_body_height_m"] > jump.metrics["apex_body_height_m"] + 0.02


def test_forward_setpoints_put_the_paw_on_the_tilted_line(rig):
    leg = rig.legs[0]
    sp = LegSetpoints(leg, 30.0)
    g = FiveBar.from_leg(leg)
    for theta_deg in (17.5, 60.0, 120.0):
        qf, qr = sp(math.radians(theta_deg))
        px, pz = g.paw(qf, qr)
        assert math.degrees(math.atan2(-px, -pz)) == pytest.approx(30.0, abs=0.05)
    assert sp(0.5) != LegSetpoints(leg)(0.5)


def test_forward_jump_travels_forward():
    traj = simulate_jump(
        paper_params(base="planar"), 24.8, 120.0, "earth", LOSS, forward_deg=30.0,
        full_series=False, timing=JumpTiming(settle_s=0.3),
    )  # fmt: skip
    m = traj.metrics
    assert m["distance_m"] > 1.0
    vx, vz = m["liftoff_com_velocity_m_s"]
    assert 25.0 < math.degrees(math.atan2(vx, vz)) < 40.0


def test_calibrated_loss_model_loads_and_fits_the_experiments():
    assert LOSS_FIT_FILE.is_file()
    record = json.loads(LOSS_FIT_FILE.read_text())
    assert len(record["fitted_parameters"]) <= 3
    assert record["solver"]["status"] > 0
    loss = LossModel.calibrated()
    for e in EXPERIMENTS:  # re-simulated now, not read from the file
        m = simulate_paper_jump(paper_params(), e.torque_limit_nm, e.squat_deg, "earth", loss)
        assert m["ok"], m["failure"]
        assert abs(m["apex_body_height_m"] / e.apex_body_height_m - 1.0) < 0.03, e.label


def test_calibrated_missing_file_raises(tmp_path):
    with pytest.raises(FileNotFoundError, match="no calibrated loss model"):
        LossModel.calibrated(tmp_path / "none.json")


def test_simulate_paper_jump_reports_failures_without_numbers():
    weak = simulate_paper_jump(paper_params(), 0.5, 120.0, "earth", LOSS)
    assert not weak["ok"] and weak["failure"].startswith("no lift-off")
    assert weak["apex_body_height_m"] is None and weak["paw_clearance_m"] is None
    # A squat that falls short keeps the hop from where it got (2 Nm: 30 deg of 120), flagged.
    short = simulate_paper_jump(paper_params(), 2.0, 120.0, "earth", LOSS)
    assert not short["ok"] and short["partial_squat"]
    assert short["failure"].startswith("could not squat") and short["squat_reached_deg"] < 40.0
    assert short["apex_body_height_m"] > short["body_nominal_height_m"]
    bad = simulate_paper_jump(
        paper_params().with_(geometry=paper_params().geometry.__class__(l3=0.02, l4=0.02)),
        20.0, 90.0, "earth", LOSS,
    )  # fmt: skip
    assert not bad["ok"] and bad["failure"].startswith("design")


def test_simulated_trajectory_round_trips(tmp_path, jump):
    path = jump.save(tmp_path / "jump")
    back = Trajectory.load(path)
    np.testing.assert_array_equal(back.q, jump.q)
    assert back.events == pytest.approx(jump.events)
    assert back.metrics["apex_body_height_m"] == jump.metrics["apex_body_height_m"]
    for key in ("tau", "contact_force", "body_height_m", "paw_height_m", "spring_force_n"):
        assert key in back.series
    assert "energy_total_j" in back.series
    assert back.metadata["robot_sha256"]


def test_ballistic_fast_forward_changes_nothing_but_the_cost(rig):
    kw = dict(robot=rig, full_series=False)
    full = simulate_jump(paper_params(), 24.8, 120.0, "mars", LOSS, **kw)
    fast = simulate_jump(paper_params(), 24.8, 120.0, "mars", LOSS, ballistic_flight=True, **kw)
    assert fast.metrics["ballistic_periods"] > 1000  # most of the 2.4 s flight
    assert full.metrics["ballistic_periods"] == 0
    for key in ("apex_body_height_m", "paw_clearance_m", "max_penetration_m"):
        assert fast.metrics[key] == pytest.approx(full.metrics[key], abs=1e-5), key
    assert fast.events["touchdown"] == pytest.approx(full.events["touchdown"], abs=0.0021)
    assert fast.t[-1] == pytest.approx(full.t[-1], abs=0.0021)  # same stop after landing
    assert fast.metrics["rk4_steps"] < 0.7 * full.metrics["rk4_steps"]


@pytest.mark.parametrize("spring", [435.0, 870.0])
def test_pid_squat_reaches_the_commanded_angle_within_the_torque_limit(spring):
    """Under the spring and the body's weight the PID's integral removes the static squat
    error by the end of the 0.5 s hold (a PD squat goes 2.5-12 deg deeper); the torque,
    commanded and applied, never exceeds the limit."""
    params = paper_params(spring)
    for torque, squat in ((14.4, 90.0), (18.0, 115.0), (24.8, 120.0)):
        m = simulate_paper_jump(params, torque, squat, "earth", LOSS)
        assert m["ok"], m["failure"]
        assert m["squat_reached_deg"] == pytest.approx(squat, abs=1.0), (torque, squat)
        assert m["peak_motor_torque_nm"] <= torque + 1e-9
    pd = simulate_paper_jump(params, 24.8, 120.0, "earth", LOSS, gains=Gains())
    assert pd["squat_reached_deg"] > 123.0  # without the integral: deeper than commanded


def _bound_protocol(rig, cls=PaperProtocol, **kw):
    c = cls(10.0, 90.0, **kw)
    c.reset(Simulator(rig, LOSS), None, None)
    return c


def test_pid_anti_windup_and_reset_at_the_jump_command(rig):
    c = _bound_protocol(rig)
    ki, lim = PAPER_GAINS.ki_nm_per_rad_s, c.torque_limit_nm
    q = standing_q(rig, math.radians(17.5), 0.0)
    v = np.zeros(rig.nv)
    on_ground = np.ones(1, dtype=bool)
    # a small error in stance integrates: ki * err * t
    q_small = q.copy()
    q_small[c._iq] -= 0.002 * np.array([-1.0, 1.0])  # 0.002 rad deeper than nominal
    for k in range(51):
        c(0.002 * k, q_small, v, on_ground)
    assert c.integral_torque_nm == pytest.approx(ki * 0.002 * 0.1 * np.array([-1.0, 1.0]))
    # a saturating error (the leg held 1 rad off) does not wind the integral up
    before = c.integral_torque_nm.copy()
    q_far = q.copy()
    q_far[c._iq] -= 1.0 * np.array([-1.0, 1.0])
    for k in range(51, 500):
        tau = c(0.002 * k, q_far, v, on_ground)
        assert np.all(np.abs(tau) <= lim + 1e-12)
    np.testing.assert_array_equal(c.integral_torque_nm, before)
    # airborne: the integral is zero (PD hold of the posture)
    c(1.0, q_small, v, np.zeros(1, dtype=bool))
    assert not np.any(c.integral_torque_nm)
    # the clamp: a long unsaturated error never makes ki * I exceed the limit
    c = _bound_protocol(rig, gains=Gains(kp_nm_per_rad=1.0, kd_nms_per_rad=0.0, ki_nm_per_rad_s=50))
    q_mid = q.copy()
    q_mid[c._iq] -= 0.05 * np.array([-1.0, 1.0])
    for k in range(1000):
        c(0.002 * k, q_mid, v, on_ground)
    assert np.max(np.abs(c.integral_torque_nm)) <= lim + 1e-12
    # the jump command resets the integral
    c = _bound_protocol(rig)
    for k in range(51):
        c(0.002 * k, q_small, v, on_ground)
    assert np.any(c.integral_torque_nm)
    c(c.jump_time_s, q_small, v, on_ground)
    assert np.max(np.abs(c.integral_torque_nm)) <= ki * 0.002 * 0.002 * (1 + 1e-9)


def _run_controller(rig, controller, gravity="earth"):
    sim = Simulator(rig, LOSS, gravity)
    q0 = standing_q(rig, 0.0, DROP_HEIGHT_M)
    return sim.run(
        controller, q0, duration_s=5.0, stop_after_touchdown_s=0.05, full_series=False,
        ballistic_flight=True,
    )  # fmt: skip


def test_stance_only_integral_equals_the_always_on_pid(rig):
    """Holding the integral at zero in flight (default) is the always-on PID up to ~1 mm: in
    free fall nothing loads the joints; it keeps the ballistic fast-forward usable."""
    stance = _run_controller(rig, PaperProtocol(24.8, 120.0))
    always = _run_controller(rig, PaperProtocol(24.8, 120.0, integrate_in_flight=True))
    for key, tol in (("apex_body_height_m", 5e-4), ("paw_clearance_m", 2e-3)):
        assert stance.metrics[key] == pytest.approx(always.metrics[key], abs=tol), key
    assert stance.metrics["apex_body_height_m"] != always.metrics["apex_body_height_m"]
    assert stance.metrics["ballistic_periods"] > 200
    # max-effort shares the squat: it reaches the commanded angle too
    effort = _run_controller(rig, MaxEffort(24.8, 120.0))
    k = int(np.searchsorted(effort.t, 2.3))
    theta = 0.5 * (effort.q[k, 3] - effort.q[k, 1])
    assert math.degrees(theta) == pytest.approx(120.0, abs=1.0)
