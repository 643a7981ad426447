"""The transcribed (RATTLE) flight of a forward jump free in pitch, against physics it was not
built from.

Facts asserted (tolerances could fail): Pinocchio's COM at every flight knot is on the
ballistic parabola from the take-off state (1e-7 m) and its centroidal angular momentum at the
touchdown knot is the take-off's (1e-6 relative): momentum is conserved, which RNEA's base rows
at Verlet's knot velocities did not do (legs alternating knot to knot propelled a jump to
25 m); the distance is within 3 % of what the closed form gives from the same take-off; the
loop closures hold at the knots and the paws stay above the ground until the last knot, where
the paw is on it; the nominal posture is held over the flight's second half; a simulator
started at the OCP's take-off state and tracking its flight lands within 1 % of its distance
and 1.5 deg of its touchdown pitch, where the closed form's pitch is more than 3 deg off;
re-planned from the OCP's own take-off the flight lands at its pitch and time (0.05 deg, 1 ms),
and from a take-off spinning 0.1 rad/s slower the simulator tracking the re-planned flight
lands within 1.5 deg of the planned pitch, where tracking the OCP's flight it lands more than
4 deg off; seeded by the closed-form optimum the transcribed flight starts at its stance and converges,
and seeding it from anything but the closed-form solution of the same problem raises.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from trajopt.model.closure import closure_residual, project_state
from trajopt.ocp.library import closed_form_twin, continuation, forward_jump
from trajopt.ocp.phases import Flight
from trajopt.ocp.replan import PITCH_BOUND_MARGIN_DEG, replan_flight
from trajopt.ocp.solve import solve, solve_continuation
from trajopt.ocp.transcription import NOMINAL_HOLD_SHARE, JumpTranscription, problem_robot
from trajopt.ocp.validate import (
    OcpReplay,
    energy_audit,
    loss_model_for,
    replay,
)
from trajopt.sim.simulator import SimOptions, Simulator

FLIGHT_KNOTS = 30


def _problem(**kw):
    return forward_jump(
        gravity="earth", knots=20, lean_knots=0, gantry=False, flight_knots=FLIGHT_KNOTS, **kw
    ).with_(paw_contact="rigid")


@pytest.fixture(scope="module")
def solved():
    problem = _problem()
    assert continuation(problem) == (problem,)  # a transcribed flight solves cold
    result = solve(problem)
    assert result.success, result.status
    return problem, result, JumpTranscription(problem).fns


def _flight(problem, result):
    traj, k = result.trajectory, result.problem.flight_rows
    assert k.stop - k.start == problem.flight.knots + 1
    return traj.t[k], traj.q[k], traj.v[k]


def test_flight_conserves_momentum(solved):
    problem, result, fns = solved
    t, q, v = _flight(problem, result)
    model, data = fns.model, fns.data
    c0 = pin.centerOfMass(model, data, q[0]).copy()
    vc0 = pin.jacobianCenterOfMass(model, data, q[0]) @ v[0]
    g = fns.gravity_m_s2
    for tk, qk in zip(t - t[0], q, strict=True):
        c = pin.centerOfMass(model, data, qk)
        ballistic = c0 + vc0 * tk - np.array([0.0, 0.0, 0.5 * g * tk * tk])
        np.testing.assert_allclose(c[[0, 2]], ballistic[[0, 2]], atol=1e-7)
    pin.computeCentroidalMomentum(model, data, q[0], v[0])
    l0 = float(data.hg.angular[1])
    pin.computeCentroidalMomentum(model, data, q[-1], v[-1])
    assert abs(l0) > 1e-3  # the body spins: the check is not trivial
    assert float(data.hg.angular[1]) == pytest.approx(l0, rel=1e-6)
    # the flight's distance is the ballistic COM's, not a discretisation's propulsion
    m = result.metrics
    assert m["distance_m"] == pytest.approx(m["closed_form_distance_m"], rel=0.03)


def test_flight_energy_balance_closes(solved):
    """The flight's motor work minus its joint losses is the mechanical energy it gains, to
    the scheme's error (Pinocchio energies, the knots' torques): the take-off knot is saved
    twice, the stance's last torque then the flight's first (at 30 knots the flight's residue
    was -3.0 J of 40 J |work| while the stance's braking torque stood for the flight's)."""
    problem, result, fns = solved
    n = problem.stance.knots
    traj = result.trajectory
    assert traj.t[n + 1] == traj.t[n] and np.array_equal(traj.q[n + 1], traj.q[n])
    assert not np.allclose(traj.series["tau"][n + 1], traj.series["tau"][n])
    audit = energy_audit(result, fns, phase="flight")
    assert audit["absolute_motor_work_j"] > 5.0  # the legs brake and swing
    assert abs(audit["numerical_dissipation_j"]) < 0.02 * audit["absolute_motor_work_j"]


def test_closures_ground_and_nominal_hold(solved):
    problem, result, fns = solved
    _, q, _ = _flight(problem, result)
    assert max(float(np.max(np.abs(closure_residual(fns.robot, qk)))) for qk in q) < 1e-8
    r = fns.paw_radius_m
    paw_id = fns.model.getFrameId(fns.paw_frames[0])
    paw_z = []
    for qk in q:
        pin.framesForwardKinematics(fns.model, fns.data, qk)
        paw_z.append(float(fns.data.oMf[paw_id].translation[2]) - r)
    assert min(paw_z[1:-1]) > 0.0 and paw_z[-1] == pytest.approx(0.0, abs=1e-8)
    motors = [i for pair in fns.motor_idx for i in pair]
    first = FLIGHT_KNOTS - round(NOMINAL_HOLD_SHARE * (FLIGHT_KNOTS - problem.flight.release_knots))
    q_nom = np.asarray(result.trajectory.metadata["q_apex"])
    np.testing.assert_allclose(q[first:, motors], np.tile(q_nom[motors], (len(q) - first, 1)),
                               atol=1e-8)  # fmt: skip
    assert np.max(np.abs(q[1:first, motors] - q_nom[motors])) > 0.05  # moving before it
    assert abs(result.metrics["pitch_touchdown_deg"]) <= 20.0 + 1e-6


def _fly(problem, result, q_takeoff, v_takeoff, replan: bool = False, ctrl=None):
    """The simulator from a take-off state (the paw 0.1 mm up) at the OCP's lift-off time,
    tracking the OCP's flight (or, `replan`, the flight re-planned from that state; `ctrl`:
    that controller, reused): the first contact's time from lift-off, the body's distance from
    the OCP's start, its pitch (deg), and the controller."""
    robot, loss = problem_robot(problem), loss_model_for(problem)
    sim = Simulator(robot, loss, problem.gravity_m_s2, SimOptions(contact_substeps=4))
    t, _, _ = _flight(problem, result)
    q0, v0 = project_state(robot, q_takeoff, v_takeoff)
    q0 = q0.copy()
    q0[robot.idx_q("base_z")] += 1e-4
    ctrl = ctrl or OcpReplay(result, "open-loop", start_s=float(t[0]), replan_flight=replan)
    traj = sim.run(ctrl, q0, v0, duration_s=float(t[-1] - t[0]) + 0.2, full_series=False)
    paw = sim.paws[0]
    k_td = None
    for k, qk in enumerate(traj.q):  # the first contact (the run starts airborne)
        pin.framesForwardKinematics(sim.model, sim.data, qk)
        if sim.data.oMf[paw.frame_id].translation[2] <= robot.legs[0]["paw_radius_m"]:
            k_td = k
            break
    assert k_td is not None
    body = sim.model.getFrameId("body")
    pin.framesForwardKinematics(sim.model, sim.data, result.trajectory.q[0])
    x0 = float(sim.data.oMf[body].translation[0])
    pin.framesForwardKinematics(sim.model, sim.data, traj.q[k_td])
    distance = float(sim.data.oMf[body].translation[0]) - x0
    pitch = math.degrees(traj.q[k_td, robot.idx_q("base_pitch")])
    return float(traj.t[k_td]), distance, pitch, ctrl


def test_simulated_flight_lands_where_the_ocp_does(solved):
    """The simulator from the OCP's take-off state, tracking the flight's torques and motor
    angles: its touchdown is the OCP's; the closed form's pitch is not."""
    problem, result, _ = solved
    t, q, v = _flight(problem, result)
    t_td, distance, pitch, _ = _fly(problem, result, q[0], v[0])
    assert t_td == pytest.approx(t[-1] - t[0], abs=0.01)
    m = result.metrics
    assert distance == pytest.approx(m["distance_m"], rel=0.01)
    assert pitch == pytest.approx(m["pitch_touchdown_deg"], abs=1.5)
    assert abs(m["closed_form_pitch_touchdown_deg"] - pitch) > 3.0
    rep = replay(result, start="takeoff")  # the library's own flight-alone replay: the same
    assert rep["sim_distance_m"] == pytest.approx(distance, abs=5e-3)
    assert rep["sim_pitch_touchdown_deg"] == pytest.approx(pitch, abs=0.5)


def test_replanned_flight_lands_at_the_planned_pitch(solved):
    """From the OCP's own take-off the re-planned flight lands when the OCP's does and as
    pitched, or PITCH_BOUND_MARGIN_DEG inside the bound where the OCP's pitch is on it (the
    same flight NLP, at least effort), its knots on its two grids (the release's
    short steps, then the rest's); from a take-off spinning 0.1 rad/s slower
    (another angular momentum) the OCP's flight lands well off its pitch and the re-planned
    one, tracked by the simulator, within 1.5 deg of it (4 deg or more: the OCP's, tracked)."""
    problem, result, _ = solved
    t, q, v = _flight(problem, result)
    aim = problem.limits.max_landing_pitch_deg - PITCH_BOUND_MARGIN_DEG  # inside the bound
    target = float(np.clip(result.metrics["pitch_touchdown_deg"], -aim, aim))
    plan = replan_flight(result, q[0], v[0], float(t[0]))
    assert plan.success, plan.status
    assert plan.pitch_touchdown_deg == pytest.approx(target, abs=0.05)
    assert plan.t[-1] == pytest.approx(t[-1], abs=1e-3)
    steps, r = np.diff(plan.t), problem.flight.release_knots  # the knots on the plan's grids
    np.testing.assert_allclose(steps[:r], steps[0], rtol=1e-9)
    np.testing.assert_allclose(steps[r:], steps[r], rtol=1e-9)
    assert steps[0] < 0.5 * steps[r]
    spun = v[0].copy()
    spun[problem_robot(problem).idx_v("base_pitch")] -= 0.1
    _, _, tracked, _ = _fly(problem, result, q[0], spun)
    _, _, replanned, ctrl = _fly(problem, result, q[0], spun, replan=True)
    assert ctrl.replanned is not None and ctrl.replanned.success
    assert len(ctrl.replans) == 2  # at the lift-off and half-way to the planned touchdown
    assert ctrl.replans[1].t[0] == pytest.approx(0.5 * (t[0] + ctrl.replans[0].t[-1]), abs=0.01)
    assert abs(tracked - target) > 4.0
    assert replanned == pytest.approx(target, abs=1.5)
    _, _, again, _ = _fly(problem, result, q[0], spun, ctrl=ctrl)  # a reused replay re-plans
    assert len(ctrl.replans) == 2 and again == pytest.approx(replanned, abs=1e-6)


def test_replan_needs_a_transcribed_flight():
    closed = solve(closed_form_twin(_problem()))
    with pytest.raises(ValueError, match="transcribed flight"):
        OcpReplay(closed, replan_flight=True)
    with pytest.raises(ValueError, match="transcribed flight"):
        replan_flight(closed, closed.trajectory.q[0], closed.trajectory.v[0], 0.0)
    with pytest.raises(ValueError, match="transcribed flight"):
        replay(closed, start="takeoff")


def test_flight_seed_starts_where_the_closed_form_ended(solved):
    """Seeded by the closed-form optimum of the same problem (its variables are a prefix of
    the transcribed NLP's), the stance starts at that optimum and IPOPT converges, directly or
    as a continuation's second stage (the same solve). On this small instance it ends at
    another local optimum than the cold solve (1.871 m against 1.979 m), within the bound."""
    problem, result, _ = solved
    closed = solve(closed_form_twin(problem))
    assert closed.success, closed.status
    tr = JumpTranscription(problem)
    tr.set_initial_guess()
    tr.set_flight_seed(closed)
    stance = np.asarray(tr.opti.debug.value(tr.phases[0].q, tr.opti.initial()))
    np.testing.assert_allclose(stance.T, closed.trajectory.q[: problem.stance.knots + 1],
                               atol=1e-12)  # fmt: skip
    seeded = solve(problem, flight_seed=closed)
    assert seeded.success, seeded.status
    assert abs(seeded.metrics["pitch_touchdown_deg"]) <= 20.0 + 1e-6
    staged = solve_continuation((closed_form_twin(problem), problem))
    assert [s["status"] for s in staged.metrics["continuation"]] == ["Solve_Succeeded"] * 2
    assert staged.metrics["distance_m"] == pytest.approx(seeded.metrics["distance_m"], rel=1e-9)


def test_flight_seed_must_be_the_closed_form_twin(solved):
    problem, result, _ = solved
    with pytest.raises(ValueError, match="closed-form flight"):
        JumpTranscription(problem).set_flight_seed(result)  # a transcribed result
    closed = solve(closed_form_twin(problem))
    with pytest.raises(ValueError, match="pass one of warm_start, flight_seed and lean_seed"):
        solve(problem, warm_start=closed.raw, flight_seed=closed)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"knots": 10, "release_knots": 8}, "release_knots must be an integer in"),
        ({"knots": 30, "release_knots": 5, "release_duration_s": (4.5, 5.0)}, "shortest release"),
        ({"knots": 30, "max_velocity_step_rad_s": 0.0}, "max_velocity_step_rad_s"),
        ({"knots": 0, "release_knots": 2}, "release_knots must be an integer in"),
    ],
)
def test_bad_flights_are_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Flight(**kwargs)


def test_free_pitch_transcribes_its_flight_by_default():
    """Free in pitch a forward jump transcribes its flight (50 knots, 10 of them the release)
    and solves it cold at 40 lean knots, then at its own 80 from there; the gantry keeps the
    closed form; a jump-and-land's flight cannot take the release grid."""
    from trajopt.ocp.library import jump_and_land

    free = forward_jump(gravity="mars", gantry=False)
    assert (free.flight.knots, free.flight.release_knots) == (50, 10)
    coarse, fine = continuation(free)
    assert fine == free
    assert coarse == forward_jump(gravity="mars", gantry=False, lean_knots=40)
    assert continuation(forward_jump(gravity="mars", gantry=False, lean_knots=40)) == (coarse,)
    assert forward_jump(gravity="mars").flight.closed_form
    jal = jump_and_land()
    with pytest.raises(ValueError, match="release_knots"):
        jal.with_(phases=(jal.stance, Flight(knots=30, release_knots=5), jal.landing))


def test_codesign_with_a_transcribed_flight():
    """Co-design (l1, l3) of the free-pitch forward jump with its flight transcribed: the
    design moves inside its box, the landing pitch holds its bound, and at the optimal design
    (the fixed-design problem the result carries) Pinocchio's COM is on the parabola at every
    flight knot (1e-7 m): the momentum rows hold with the design's own masses and lengths."""
    from trajopt.design.codesign import design_variables

    dv = design_variables(("l1_m", "l3_m"))
    problem = _problem().with_(design_variables=dv)
    result = solve(problem)
    assert result.success, result.status
    start = dv.values(problem.robot)
    design = np.array([result.metrics["design"][n] for n in dv.names])
    inside = (design >= np.array(dv.lower) - 1e-8) & (design <= np.array(dv.upper) + 1e-8)
    assert inside.all()  # within IPOPT's bound tolerance
    assert np.max(np.abs(design - start)) > 1e-3  # the design moved
    assert abs(result.metrics["pitch_touchdown_deg"]) <= 20.0 + 1e-6
    fixed = result.problem  # the problem at the optimal design
    assert fixed.design_variables is None
    fns = JumpTranscription(fixed).fns
    t, q, v = _flight(fixed, result)
    c0 = pin.centerOfMass(fns.model, fns.data, q[0]).copy()
    vc0 = pin.jacobianCenterOfMass(fns.model, fns.data, q[0]) @ v[0]
    for tk, qk in zip(t - t[0], q, strict=True):
        c = pin.centerOfMass(fns.model, fns.data, qk)
        ballistic = c0 + vc0 * tk - np.array([0.0, 0.0, 0.5 * fns.gravity_m_s2 * tk * tk])
        np.testing.assert_allclose(c[[0, 2]], ballistic[[0, 2]], atol=1e-7)
