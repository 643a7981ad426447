"""A stance with a lean (`Stance.lean_knots`): two time grids in one RATTLE stance.

Facts checked on the Earth forward jump on the gantry (the library's default, 40 lean knots
then 80 push knots): the knot times follow the two grids; the lean holds the paw where it
stands (Pinocchio, 1e-8 m) under a load within the lean band of the standing one; the push
obeys the simulator's compliant paw law (1e-6 N) with its step resolving the contact mode; the
variable-step scheme still closes the energy balance (1 % of the motor work); the simulator
(compliant paw, feedforward + PD) lands within 2 % of the OCP's distance.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from trajopt.ocp.library import forward_jump
from trajopt.ocp.phases import Stance
from trajopt.ocp.solve import solve
from trajopt.ocp.transcription import CONTACT_MODE_RESOLUTION, JumpTranscription
from trajopt.ocp.validate import energy_audit, replay, residuals


@pytest.fixture(scope="module")
def gantry_earth():
    problem = forward_jump(gravity="earth", gantry=True, losses="calibrated")
    result = solve(problem)
    assert result.success, result.status
    return problem, result, JumpTranscription(problem)


def test_knot_times_follow_the_two_grids(gantry_earth):
    problem, result, tr = gantry_earth
    spec = problem.stance
    t = result.trajectory.t[: spec.knots + 1]
    h = np.diff(t)
    lean, push = h[: spec.lean_knots], h[spec.lean_knots :]
    assert np.ptp(lean) < 1e-12 and np.ptp(push) < 1e-12
    assert abs(lean.sum() - result.metrics["lean_duration_s"]) < 1e-12
    assert lean[0] > 5 * push[0]  # the lean's step is long, the push's short
    assert tr.contact_mode_rad_s() * push[0] <= CONTACT_MODE_RESOLUTION * (1 + 1e-6)
    # the flag says whether the push's step sits on the compliant paw's bound
    at_bound = push[0] >= result.metrics["stance_max_step_s"] * (1 - 1e-4)
    assert result.metrics["stance_step_bound_active"] == at_bound


def test_lean_holds_the_paw_under_a_near_standing_load(gantry_earth):
    problem, result, tr = gantry_earth
    spec, fns = problem.stance, tr.fns
    traj = result.trajectory
    fid = fns.model.getFrameId(fns.paw_frames[0])
    paw = []
    for q in traj.q[: spec.lean_knots + 1]:
        pin.framesForwardKinematics(fns.model, fns.data, q)
        paw.append(fns.data.oMf[fid].translation.copy())
    paw = np.array(paw)
    assert np.max(np.abs(paw - paw[0])) < 1e-8  # IPOPT's 1e-6 on the hold scaled by ~1 mm
    force = traj.series["contact_force"][: spec.lean_knots + 1, 0][:, [0, 2]]
    band = spec.lean_load_fraction * fns.weight_n
    assert np.max(np.abs(force - force[0])) <= band * (1 + 1e-6)
    # the push obeys the compliant law; the lean's offset from it (held paw against the law
    # at the knots' positions and velocities) is reported apart
    res = residuals(result, tr)
    assert res["max_contact_law_residual_n"] < 1e-6
    assert res["max_lean_contact_law_residual_n"] > 1e-3


def test_energy_balance_closes_across_the_two_grids(gantry_earth):
    problem, result, tr = gantry_earth
    audit = energy_audit(result, tr.fns)
    assert audit["motor_work_j"] > 30.0
    assert abs(audit["numerical_dissipation_j"]) < 0.01 * audit["motor_work_j"], audit


def test_simulator_lands_where_the_ocp_does(gantry_earth):
    _, result, _ = gantry_earth
    sim = replay(result, "feedforward-pd")
    distance = result.metrics["distance_m"]
    assert abs(sim["sim_distance_m"] - distance) < 0.02 * distance, (sim, distance)


def test_push_start_is_the_ocp_state_at_the_lean_end(gantry_earth):
    """The state at the lean's last knot: on the closures (1e-9 m), at the knot's
    configuration (1e-6 m or rad), its velocity the scheme's continuous one there (the
    step-weighted chords; projected onto the closures, within 2 % of the fastest coordinate),
    and the paw where the lean held it (1e-6 m)."""
    problem, result, tr = gantry_earth
    from trajopt.model.closure import closure_residual, closure_terms
    from trajopt.ocp.transcription import problem_robot
    from trajopt.ocp.validate import push_start

    robot = problem_robot(problem)
    t0, q0, v0 = push_start(result, robot)
    lean = problem.stance.lean_knots
    traj = result.trajectory
    assert t0 == pytest.approx(result.metrics["lean_duration_s"], abs=1e-12)
    assert np.max(np.abs(closure_residual(robot, q0))) < 1e-9
    assert np.max(np.abs(q0 - traj.q[lean])) < 1e-6
    t = traj.t[: problem.stance.knots + 1]
    chords = np.diff(traj.q[: problem.stance.knots + 1], axis=0) / np.diff(t)[:, None]
    h0, h1 = t[lean] - t[lean - 1], t[lean + 1] - t[lean]
    v_cont = (h1 * chords[lean - 1] + h0 * chords[lean]) / (h0 + h1)
    speed = np.max(np.abs(v_cont))
    assert speed > 0.5  # the lean ends in motion (into the countermovement)
    assert np.max(np.abs(traj.v[lean] - v_cont)) < 1e-9 * speed  # the scheme's knot velocity
    assert np.max(np.abs(v0 - v_cont)) < 0.02 * speed
    _, jac = closure_terms(robot, q0)
    assert np.max(np.abs(jac @ v0)) < 1e-9
    fid = robot.model.getFrameId(tr.fns.paw_frames[0])
    data = robot.model.createData()
    paws = []
    for q in (q0, traj.q[0]):
        pin.framesForwardKinematics(robot.model, data, q)
        paws.append(data.oMf[fid].translation.copy())
    assert np.max(np.abs(paws[0] - paws[1])) < 1e-6


def test_open_loop_push_lands_where_the_ocp_does(gantry_earth):
    """Open loop from the lean's end (the unstable lean left out), the simulator's push lands
    within 2 % of the OCP's distance and apex: the push's dynamics are the simulator's."""
    _, result, _ = gantry_earth
    sim = replay(result, "open-loop", start="push")
    assert sim["start"] == "push"
    # on the OCP's clock: the simulator's paw lets go within 5 ms of the OCP's lift-off
    assert abs(sim["sim_liftoff_time_s"] - result.trajectory.events["liftoff"]) < 0.005
    distance, apex = result.metrics["distance_m"], result.metrics["apex_body_height_m"]
    assert abs(sim["sim_distance_m"] - distance) < 0.02 * distance, (sim, distance)
    assert abs(sim["sim_apex_body_height_m"] - apex) < 0.02 * apex, (sim, apex)


def test_push_start_needs_a_lean():
    problem = forward_jump(gravity="earth", knots=20, lean_knots=0, gantry=True)
    result = solve(problem.with_(paw_contact="rigid"))
    assert result.success, result.status
    with pytest.raises(ValueError, match="lean_knots > 0"):
        replay(result, "open-loop", start="push")
    with pytest.raises(ValueError, match="start must be one of"):
        replay(result, "open-loop", start="lean")


def test_free_pitch_starts_level():
    problem = forward_jump(gravity="earth", knots=20, lean_knots=0, gantry=False, flight_knots=0)
    problem = problem.with_(paw_contact="rigid")
    result = solve(problem)
    assert result.success, result.status
    ip = JumpTranscription(problem).fns.base_idx["base_pitch"]
    assert abs(result.trajectory.q[0, ip]) < 1e-9


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"knots": 10, "lean_knots": 8}, "lean_knots must be an integer in"),
        ({"knots": 40, "lean_knots": 10, "lean_load_fraction": 0.0}, "lean_load_fraction"),
        ({"knots": 40, "lean_knots": 10, "lean_duration_s": (0.9, 1.0)}, "shortest lean"),
    ],
)
def test_bad_leans_are_rejected(kwargs, match):
    if "lean_duration_s" in kwargs:
        kwargs = {**kwargs, "duration_s": (0.05, 0.8)}
    with pytest.raises(ValueError, match=match):
        Stance(**kwargs)


def test_continuation_reaches_the_free_pitch_band_and_the_free_angle():
    """Free in pitch at a free angle: first 30 deg at half the weight's band, then 30 deg at a
    quarter, then the free angle; the gantry at 30 deg and a vertical jump need one solve."""
    from trajopt.ocp.library import continuation, vertical_jump

    free = forward_jump(gravity="mars", gantry=False, takeoff_angle_deg=None, flight_knots=0)
    stages = continuation(free)
    got = [(s.takeoff_angle_deg, s.stance.lean_load_fraction) for s in stages]
    assert got == [(30.0, 0.5), (30.0, 0.25), (None, 0.25)]
    assert len(continuation(forward_jump(gravity="mars"))) == 1
    assert len(continuation(vertical_jump(gravity="mars"))) == 1


def test_lean_bound_is_an_option():
    problem = forward_jump(gravity="earth", lean_max_s=2.0)
    assert problem.stance.lean_duration_s == (0.02, 2.0)
    assert problem.stance.duration_s[1] == pytest.approx(2.2)
    with pytest.raises(ValueError, match="lean_max_s must be > 0.02 s"):
        forward_jump(lean_max_s=0.01)


def test_free_pitch_resolves_its_lean_finer():
    """Free in pitch the lean has 80 knots (12.5 ms steps over 1 s), on the gantry 40; the push
    keeps its 80 either way, and a uniform grid its 120."""
    free, gantry = forward_jump(gantry=False), forward_jump()
    assert (free.stance.lean_knots, free.stance.push_knots) == (80, 80)
    assert (gantry.stance.lean_knots, gantry.stance.push_knots) == (40, 80)
    assert forward_jump(lean_knots=0).stance.knots == 120
    assert forward_jump(gantry=False, lean_knots=60).stance.knots == 140


@pytest.fixture(scope="module")
def free_pitch_earth():
    """The Earth 30 deg jump free in pitch, flight transcribed: solved at 40 lean knots, then
    at the default 80 from there (`library.continuation`)."""
    coarse = forward_jump(gravity="earth", gantry=False, losses="calibrated", lean_knots=40)
    fine = forward_jump(gravity="earth", gantry=False, losses="calibrated")
    r40 = solve(coarse)
    assert r40.success, r40.status
    r80 = solve(fine, lean_seed=r40)
    assert r80.success, r80.status
    return r40, r80


def test_a_finer_lean_starts_from_the_coarse_one(free_pitch_earth):
    """The refined guess is the coarse solution on the finer lean grid: the push and flight
    copied, every second lean knot the coarse one; the optimum moves by < 1e-4 of the
    distance (the lean's resolution hardly changes it). Another problem is refused."""
    r40, r80 = free_pitch_earth
    tr = JumpTranscription(r80.problem)
    x = tr.lean_refined_x(r40)
    tr.opti.set_initial(tr.opti.x, x)
    q = np.asarray(tr.opti.debug.value(tr.phases[0].q, tr.opti.initial()))
    q40 = r40.trajectory.q[: r40.problem.stance.knots + 1].T
    np.testing.assert_allclose(q[:, :81:2], q40[:, :41], atol=1e-12)
    np.testing.assert_allclose(q[:, 80:], q40[:, 40:], atol=1e-12)
    assert r80.metrics["distance_m"] == pytest.approx(r40.metrics["distance_m"], rel=1e-4)
    other = forward_jump(gravity="mars", gantry=False, losses="calibrated")
    with pytest.raises(ValueError, match="lean refinement needs a solution of the same problem"):
        JumpTranscription(other).lean_refined_x(r40)


def test_joint_pd_replays_the_free_pitch_jump_from_rest_once_the_lean_is_resolved(
    free_pitch_earth,
):
    """Free in pitch (Earth, 30 deg, flight transcribed) the lean over the paw is unstable and
    amplifies the scheme's error: with 40 lean knots (25 ms steps) the feedforward + PD replay
    from rest leaves the lean with its COM ~2.7 mm behind the OCP's and lands 9 % short; with
    the default 80 (12.5 ms) it lands within 2 % of the OCP's distance and apex (measured
    -0.8 % and +0.6 %, problems/lean_study.py)."""
    for result, within in zip(free_pitch_earth, (False, True), strict=True):
        rep = replay(result, "feedforward-pd")
        distance_error = rep["sim_distance_m"] / result.metrics["distance_m"] - 1.0
        if within:
            assert abs(distance_error) < 0.02 and abs(rep["apex_relative_error"]) < 0.02
        else:
            assert distance_error < -0.05


def test_tvlqr_reference_passes_through_the_knots(gantry_earth):
    """The TVLQR reference between RATTLE's knots passes through their configurations and
    velocities (1e-12), across the lean's 25 ms steps: integrating cell-constant accelerations
    from the start instead drifted 4e-3 rad by the lean's end."""
    from trajopt.ocp.validate import _rattle_interpolant

    problem, result, _ = gantry_earth
    n = problem.stance.knots
    t, q, v = (result.trajectory.t[: n + 1], result.trajectory.q[: n + 1],
               result.trajectory.v[: n + 1])  # fmt: skip
    q_i, v_i = _rattle_interpolant(t, q, v, t)
    assert np.max(np.abs(q_i - q)) < 1e-12 and np.max(np.abs(v_i - v)) < 1e-12


def test_a_lean_needs_the_rattle_stance():
    """The implicit-Euler stance has one grid: a lean there is refused, not ignored."""
    problem = forward_jump(gravity="earth").with_(paw_contact="rigid")
    with pytest.raises(ValueError, match="lean_knots > 0 .* scheme='rattle'"):
        problem.with_(scheme="implicit-euler")


def test_tvlqr_holds_the_lean_and_lands_where_the_ocp_does(gantry_earth):
    """Feedforward + TVLQR with the lean's weights (`replay_lqr_weights`: torque fraction
    3e-2) lands within 2 % in distance and apex (the minimum-effort 1e-3 landed +3.4 % /
    -3.3 % off: the lean drifted)."""
    from trajopt.ocp.validate import LQR_TORQUE_FRACTION_LEAN, replay_lqr_weights

    problem, result, _ = gantry_earth
    assert replay_lqr_weights(problem).torque_fraction == LQR_TORQUE_FRACTION_LEAN
    rep = replay(result, "feedforward-lqr")
    assert abs(rep["sim_distance_m"] / result.metrics["distance_m"] - 1) < 0.02
    assert abs(rep["apex_relative_error"]) < 0.02
