"""The contact-sequence OCP for any robot: its functions against Pinocchio, its solves against
ballistics and the energy balance, its terms and phases against bad input."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from trajopt.dynamics.forces import friction_torque, spring_generalized_force_numeric
from trajopt.model.olympus import OlympusParams, build_robot
from trajopt.model.posture import nominal_configuration
from trajopt.ocp.sequence.audit import energy_audit
from trajopt.ocp.sequence.functions import ContactFunctions
from trajopt.ocp.sequence.phases import ContactPhase, check_sequence
from trajopt.ocp.sequence.problems import PushGrid, bound, vertical_jump
from trajopt.ocp.sequence.replay import body_heights
from trajopt.ocp.sequence.solve import build, solve
from trajopt.ocp.sequence.terms import Term
from trajopt.robots.olympus import posture_term


@pytest.fixture(scope="module")
def quadruped():
    return build_robot(OlympusParams(legs=4, base="free_flyer", lock_hips=False, name="quad"))


@pytest.fixture(scope="module")
def leg_rig():
    return build_robot(OlympusParams(legs=1, base="rail", lock_hips=True, name="leg"))


def test_functions_match_pinocchio_on_a_free_flyer(quadruped) -> None:
    """COM velocity, centroidal angular momentum and the contact-force residual at random
    states equal Pinocchio's (computeCentroidalMomentum; rnea with external forces, less the
    springs' and the joints' numeric passive forces)."""
    f = ContactFunctions(quadruped, 3.71)
    model, data = f.model, f.model.createData()
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
        pin.centerOfMass(model, data, q, v)
        np.testing.assert_allclose(np.ravel(f.com_velocity(q, v)), data.vcom[0], atol=1e-10)
        hg = pin.computeCentroidalMomentum(model, data, q, v)
        np.testing.assert_allclose(np.ravel(f.angular_momentum(q, v)), hg.angular, atol=1e-10)
        forces = rng.normal(size=3 * f.n_contacts)
        ext = pin.StdVec_Force()
        for _ in range(model.njoints):
            ext.append(pin.Force.Zero())
        pin.framesForwardKinematics(model, data, q)
        for i, c in enumerate(f.contacts):
            frame = model.frames[c.frame_id]
            oMi = data.oMi[frame.parentJoint]
            arm = data.oMf[c.frame_id].translation - oMi.translation
            fw = forces[3 * i : 3 * i + 3]
            world = pin.Force(fw, np.cross(arm, fw))
            ext[frame.parentJoint] += pin.SE3(oMi.rotation, np.zeros(3)).actInv(world)
        expected = pin.rnea(model, data, q, v, a, ext)
        for spring in quadruped.springs:
            expected -= spring_generalized_force_numeric(model, data, q, v, spring, 0.002)
        expected -= friction_torque(v, model.damping, model.friction, 0.2)
        zero = np.zeros
        got = np.ravel(f.residual(q, v, a, zero(f.na), zero(f.nc), forces))
        np.testing.assert_allclose(got, expected, atol=1e-9)


def test_planar_base_angular_momentum_is_the_centroidal_pitch_momentum() -> None:
    robot = build_robot(OlympusParams(legs=2, base="planar", lock_hips=True))
    f = ContactFunctions(robot, 9.81)
    model, data = f.model, f.model.createData()
    rng = np.random.default_rng(4)
    q = nominal_configuration(robot) + 0.1 * rng.normal(size=model.nq)
    v = rng.normal(size=model.nv)
    hg = pin.computeCentroidalMomentum(model, data, q, v)
    np.testing.assert_allclose(np.ravel(f.angular_momentum(q, v)), [hg.angular[1]], atol=1e-10)
    assert [list(a) for a in f.com_axes] == [[1, 0, 0], [0, 0, 1]]


SMALL = PushGrid(squat_knots=10, push_knots=25, flight_knots=10, release_knots=6)


def test_rail_vertical_jump_is_ballistic_and_balances_energy(leg_rig) -> None:
    """Mars vertical jump of the one-leg rail rig: IPOPT converges; the flight's COM rises to
    v_z^2 / 2g above its take-off; motor work - losses = energy gained within 1 %."""
    problem = vertical_jump(leg_rig, "mars", grid=SMALL, terms=[posture_term(leg_rig)])
    result = solve(problem, max_iter=500)
    assert result.success, result.status
    f = ContactFunctions(leg_rig, 3.71)
    release = result.phase("release_flight")
    last = result.phases[-1]
    c0 = float(np.ravel(f.com(release.q[0]))[2])
    vz = float(np.ravel(f.com_velocity(release.q[0], release.v[0]))[2])
    c_apex = float(np.ravel(f.com(last.q[-1]))[2])
    assert vz > 1.0
    assert c_apex == pytest.approx(c0 + vz**2 / (2 * 3.71), rel=2e-3)
    assert last.t[-1] - release.t[0] == pytest.approx(vz / 3.71, rel=1e-6)
    audit = energy_audit(result, f)
    assert audit.motor_work_j > 10.0
    assert audit.relative_residue < 0.01, audit.as_dict()
    assert result.terms["body_apex"] > 2.0  # a body apex of metres, not a hop
    push = result.phase("push")
    peak = np.abs(push.force).max()
    assert np.abs(push.force[-1]).max() < 1e-6 * peak  # lift-off: the paw lets go of no load


def test_planar_biped_flight_keeps_its_parabola_and_angular_momentum() -> None:
    """The planar biped's Mars vertical jump (it leaves moving backward: its COM is behind its
    paws; without spin, its legs still swing): at every flight knot Pinocchio's COM is on the
    take-off's parabola (1e-6 m), its velocity the take-off's minus g t, and the centroidal
    pitch momentum the take-off's (1e-6 kg m^2/s)."""
    biped = build_robot(OlympusParams(legs=2, base="planar", lock_hips=True, name="b"))
    result = solve(vertical_jump(biped, "mars", grid=SMALL, terms=[posture_term(biped)]), max_iter=500)
    assert result.success, result.status
    model, data = biped.model, biped.model.createData()
    flights = [ph for ph in result.phases if not ph.contacts]
    q0, v0, t0 = flights[0].q[0], flights[0].v[0], flights[0].t[0]
    pin.computeCentroidalMomentum(model, data, q0, v0)
    c0, cd0, l0 = data.com[0].copy(), data.vcom[0].copy(), data.hg.angular.copy()
    g = np.array([0.0, 0.0, -3.71])
    assert abs(cd0[0]) > 0.05  # a real parabola in x and z
    for ph in flights:
        for q, v, t in zip(ph.q, ph.v, ph.t - t0, strict=True):
            pin.computeCentroidalMomentum(model, data, q, v)
            np.testing.assert_allclose(data.com[0][[0, 2]], (c0 + cd0 * t + 0.5 * g * t**2)[[0, 2]], atol=1e-6)
            np.testing.assert_allclose(data.vcom[0][[0, 2]], (cd0 + g * t)[[0, 2]], atol=1e-6)
            assert abs(data.hg.angular[1] - l0[1]) < 1e-6
    assert sum(len(ph.tau) for ph in flights) >= 16


def test_body_height_term_is_the_body_frame_height_at_every_knot(leg_rig) -> None:
    """`body_height` has one row per knot of every phase, each Pinocchio's body-frame height
    at that knot (the guess's); as a lower bound, the solved jump's lowest knot respects it
    and the squat that went lower without it is cut short."""
    problem = vertical_jump(leg_rig, "mars", grid=SMALL, terms=[posture_term(leg_rig)])
    free = solve(problem, max_iter=500)
    lowest = min(float(body_heights(leg_rig, ph.q).min()) for ph in free.phases)
    floor = lowest + 0.02
    bounded = replace(problem, terms=[*problem.terms, Term("body_height", lower=floor)])
    tr, exprs = build(bounded)
    rows = np.ravel(tr.opti.value(exprs["body_height"], tr.opti.initial()))
    model, data = leg_rig.model, leg_rig.model.createData()
    heights = []
    for ph in tr.phases:
        for q in np.asarray(tr.opti.value(ph.q, tr.opti.initial())).T:
            pin.framesForwardKinematics(model, data, q)
            heights.append(data.oMf[leg_rig.base_frame_id].translation[2])
    np.testing.assert_allclose(rows, heights, atol=1e-12)
    result = solve(bounded, max_iter=500)
    assert result.success, result.status
    assert result.terms["body_height"] >= floor - 1e-6
    assert result.terms["body_height"] == pytest.approx(floor, abs=1e-4)  # the squat goes down to it


@pytest.mark.slow  # about a minute: with it the fresh-clone CI run came within 20 s of its 15 minutes
def test_quadruped_bound_stride_is_ballistic_in_3d_and_lands_still(quadruped, monkeypatch) -> None:
    """One stride of the quadruped's bound on Mars (rear pair, flight, front pair, flight, all
    four), 0.3 m for the least copper losses on a coarse grid: IPOPT converges; checked with
    Pinocchio: in each flight the COM is on its take-off's parabola and the 3D angular
    momentum about the COM constant (1e-6); at each touchdown the arriving paws stop
    (frame velocity 1e-6 m/s) and the body stays above 3/4 of its start height; through the
    front pair's stance the swinging rear paws are 3 cm above the ground (the default
    `swing_clearance`); the energy audit closes within 1 % of the motor work."""
    monkeypatch.setenv("TRAJOPT_COMPILE", "0")  # a fresh machine would compile for minutes
    # on 6 knots the stances on all four paws need steps of at most 50 ms (max_stand_s)
    problem = bound(quadruped, "mars", strides=1, knots=6, min_distance_m=0.3, cost="copper_energy",
                    terms=[posture_term(quadruped)], max_stand_s=0.3)
    result = solve(problem, max_iter=1000)
    assert result.success, result.status
    assert result.terms["distance"] >= 0.3 - 1e-6
    assert energy_audit(result).relative_residue < 0.01
    model, data = quadruped.model, quadruped.model.createData()
    g = np.array([0.0, 0.0, -3.71])
    start = body_heights(quadruped, result.phases[0].q[:1])[0]
    assert min(body_heights(quadruped, ph.q).min() for ph in result.phases) >= 0.75 * start - 1e-6
    flights = 0
    for before, ph in zip(result.phases, result.phases[1:], strict=False):
        if not ph.contacts:
            flights += 1
            pin.computeCentroidalMomentum(model, data, ph.q[0], ph.v[0])
            c0, cd0, l0 = data.com[0].copy(), data.vcom[0].copy(), data.hg.angular.copy()
            for q, v, t in zip(ph.q, ph.v, ph.t - ph.t[0], strict=True):
                pin.computeCentroidalMomentum(model, data, q, v)
                np.testing.assert_allclose(data.com[0], c0 + cd0 * t + 0.5 * g * t**2, atol=1e-6)
                np.testing.assert_allclose(data.hg.angular, l0, atol=1e-6)
        if ph.v_minus is not None:  # a touchdown: the arriving paws stop
            arriving = [c for c in quadruped.contacts if c.name in ph.contacts and c.name not in before.contacts]
            assert arriving
            pin.forwardKinematics(model, data, ph.q[0], ph.v[0])
            for c in arriving:
                speed = pin.getFrameVelocity(model, data, c.frame_id, pin.LOCAL_WORLD_ALIGNED).linear
                np.testing.assert_allclose(speed, 0.0, atol=1e-6)
            assert np.abs(ph.v[0] - ph.v_minus).max() > 0.01  # an impact
    assert flights == 2
    rear = [c for c in quadruped.contacts if c.name.startswith("rear")]
    for q in result.phase("front_1").q:
        pin.framesForwardKinematics(model, data, q)
        for c in rear:
            assert data.oMf[c.frame_id].translation[2] - c.radius_m >= 0.03 - 1e-6


def test_a_released_liftoff_lets_the_paw_go_loaded_and_jumps_higher(leg_rig) -> None:
    """Without the zero-force lift-off (SequenceLimits.zero_force_liftoff False, the hops'
    seed) the rigid paw leaves the ground loaded, and the jump is at least as high."""
    from trajopt.ocp.sequence.transcription import SequenceLimits

    kept = solve(vertical_jump(leg_rig, "mars", grid=SMALL, terms=[posture_term(leg_rig)]), max_iter=500)
    released = solve(vertical_jump(leg_rig, "mars", grid=SMALL, terms=[posture_term(leg_rig)],
                                   limits=SequenceLimits(zero_force_liftoff=False)), max_iter=500)
    assert kept.success and released.success
    last = released.phase("push").force[-1]
    assert np.linalg.norm(last) > 0.05 * np.abs(released.phase("push").force).max()
    assert released.terms["body_apex"] > kept.terms["body_apex"] - 1e-4


def test_terms_and_phases_refuse_bad_input(quadruped) -> None:
    with pytest.raises(ValueError, match="unknown term 'apex_hieght'"):
        Term("apex_hieght", weight=1.0)
    with pytest.raises(ValueError, match="give a weight"):
        Term("body_apex")
    with pytest.raises(ValueError, match="lower 2.0 > upper 1.0"):
        Term("body_apex", lower=2.0, upper=1.0)
    with pytest.raises(ValueError, match="knots must be >= 2"):
        ContactPhase("p", ("a",), knots=1)
    with pytest.raises(ValueError, match="not on the robot"):
        check_sequence([ContactPhase("p", ("front_left", "paw_9"))], [c.name for c in quadruped.contacts])
    with pytest.raises(ValueError, match="must be on the ground"):
        check_sequence([ContactPhase("p", ())], ["a"])


def test_contact_load_bounds_every_squat_paw_by_its_share(quadruped) -> None:
    """`contact_load` has one row per stance paw and squat interval, each the paw's normal
    force over its equal share of the weight (1.0 at the static guess of a level stance)."""
    import casadi as ca

    from trajopt.ocp.sequence.solve import build

    grid = PushGrid(squat_knots=4, push_knots=6, flight_knots=4, release_knots=3)
    problem = vertical_jump(quadruped, "mars", grid=grid, terms=[Term("contact_load", lower=0.3)])
    tr, exprs = build(problem)
    rows = exprs["contact_load"]
    assert rows.numel() == 4 * 4
    at_guess = np.ravel(ca.evalf(ca.substitute([rows], [tr.opti.x], [tr.opti.debug.value(tr.opti.x, tr.opti.initial())])[0]))
    total = np.ravel(ca.evalf(ca.substitute([ca.sum1(tr.phase("squat").force[2::3, :])], [tr.opti.x], [tr.opti.debug.value(tr.opti.x, tr.opti.initial())])[0]))
    np.testing.assert_allclose(total, 1.0, atol=0.05)  # the guess carries the weight
    assert at_guess.mean() == pytest.approx(1.0, abs=0.05)
    from trajopt.ocp.sequence.problems import hops

    with pytest.raises(ValueError, match="stance phase"):
        build(hops(quadruped, 1, "mars", terms=[Term("contact_load", lower=0.3, phase="rise_1")]))


@pytest.fixture(scope="module")
def planar_biped():
    return build_robot(OlympusParams(legs=2, base="planar", lock_hips=True, name="biped_planar"))


def test_balanced_stance_puts_the_biped_com_over_its_paws(planar_biped, quadruped) -> None:
    """The planar biped's nominal COM is 13.8 mm behind its paws: no forces on its point paws
    hold it still (a pitching moment is left). The balanced stance has its COM over them,
    the paws carrying the weight, the body level, the joints within 0.06 rad of the
    nominal's. The quadruped stands still on its nominal stance: kept as it is."""
    from trajopt.ocp.sequence.problems import balanced_stance
    from trajopt.ocp.sequence.solve import static_support

    f = ContactFunctions(planar_biped, 3.71)
    names = [c.name for c in planar_biped.contacts]

    def leftover(q):
        tau, lam, force = static_support(f, q, names)
        zero = np.zeros(f.nv)
        res = f.residual(q, zero, zero, tau, f.weight_n * lam, f.weight_n * force)
        return float(np.max(np.abs(np.ravel(res)))), force

    q_nom = nominal_configuration(planar_biped)
    behind = float(np.ravel(f.contact_position(q_nom))[0] - np.ravel(f.com(q_nom))[0])
    assert behind == pytest.approx(0.0138, abs=5e-4)
    unheld, _ = leftover(q_nom)  # least squares: part of m g 13.8 mm (0.40 N m) is left
    assert unheld > 0.1
    q = balanced_stance(planar_biped, "mars")
    c = np.ravel(f.com(q))
    paws = np.ravel(f.contact_position(q)).reshape(-1, 3)
    assert abs(c[0] - paws[0, 0]) < 1e-6 and abs(c[0] - paws[1, 0]) < 1e-6
    np.testing.assert_allclose(paws[:, 2], [c.radius_m for c in planar_biped.contacts], atol=1e-9)
    residual, force = leftover(q)
    assert residual < 1e-8
    assert force[2::3].sum() == pytest.approx(1.0, abs=1e-8)  # the weight, on the paws
    np.testing.assert_allclose(force[2::3], 0.5, atol=1e-4)  # (the split is the least norm's)
    assert q[2] == 0.0 and np.max(np.abs(q[3:] - q_nom[3:])) < 0.06
    assert np.array_equal(balanced_stance(quadruped, "mars"), nominal_configuration(quadruped))


def _at_guess(tr, expr) -> np.ndarray:
    import casadi as ca

    x0 = tr.opti.debug.value(tr.opti.x, tr.opti.initial())
    return np.ravel(ca.evalf(ca.substitute([expr], [tr.opti.x], [x0])[0]))


def test_forward_jump_terms_measure_the_touchdown_and_add_no_empty_rows(planar_biped) -> None:
    """The touchdown tilt of a jump that ends in flight is the flight's last knot's (it was its
    first: the take-off, 0.1 rad here, not the touchdown's 0.3); and no constraint row a term
    adds has a zero gradient (the planar biped's lateral take-off velocity was 0 = 0)."""
    import casadi as ca

    from trajopt.ocp.sequence.problems import forward_jump
    from trajopt.ocp.sequence.solve import build

    grid = PushGrid(squat_knots=4, push_knots=6, flight_knots=4, release_knots=3)
    tr, exprs = build(forward_jump(planar_biped, "mars", 30.0, grid=grid))
    flight = tr.phase("flight")
    tr.opti.set_initial(flight.q[2, 1:], np.linspace(0.1, 0.3, flight.knots))
    tr.opti.set_initial(tr.phase("release_flight").q[2, 1:], 0.1)
    assert _at_guess(tr, exprs["touchdown_attitude"])[0] == pytest.approx(0.3, abs=1e-6)
    jac = ca.Function("constraint_jacobian", [tr.opti.x], [ca.jacobian(tr.opti.g, tr.opti.x)])
    rows = np.abs(np.asarray(jac(tr.opti.debug.value(tr.opti.x, tr.opti.initial())))).max(axis=1)
    from_terms = [i for i in range(rows.size) if "terms.py" in tr.opti.debug.g_describe(i)]
    assert len(from_terms) == 5  # the 2 contact heights, spin, touchdown tilt, take-off angle
    assert min(rows[from_terms]) > 1e-6
    assert "lateral_takeoff_velocity" not in exprs


def test_clearance_holds_the_wall_full_height_over_its_whole_width(planar_biped) -> None:
    """Paws over the wall, 2 mm inside either face or at its centre: the `clearance` row is
    the paw's height over the real (sharp) wall's top within 0.7 % of its height (the
    unwidened smoothed wall was only 55 % high 2 mm inside a face); well beyond the wall,
    it is the paw's height over the ground. The touchdown knot has no row (on the ground,
    the smoothed wall's tail had pushed the landing 14 cm further)."""
    from trajopt.ocp.sequence.problems import obstacle_hop
    from trajopt.ocp.sequence.solve import build

    grid = PushGrid(squat_knots=4, push_knots=6, flight_knots=8, release_knots=3)
    d, h, w = 1.5, 1.0, 0.1
    tr, exprs = build(obstacle_hop(planar_biped, "mars", d, h, w, grid=grid))
    f = tr.fns
    offset = float(np.ravel(f.contact_position(tr.q0))[0] - tr.q0[0])  # paw x - base x
    targets = np.array([1.0, d - w / 2 + 0.002, d - 0.02, d, d + 0.02, d + w / 2 - 0.002, 2.0, 2.5])
    flight = tr.phase("flight")
    tr.opti.set_initial(flight.q[0, 1:], targets - offset + tr.q0[0])
    tr.opti.set_initial(flight.q[1, 1:], 1.2)
    rows = _at_guess(tr, exprs["clearance"])
    n_release = tr.phase("release_flight").knots
    # every knot in the air: the release's after the take-off, the flight's but its touchdown
    assert rows.size == 2 * (n_release + flight.knots - 1)
    left = rows[2 * n_release : 2 * n_release + flight.knots]  # the flight's rows of the left paw
    q = _at_guess(tr, flight.q[:, 1:]).reshape(f.nq, -1)
    radius = planar_biped.contacts[0].radius_m
    for k in range(flight.knots):
        paw = np.ravel(f.contact_position(q[:, k]))[:3]
        assert paw[0] - tr.q0[0] == pytest.approx(targets[k], abs=1e-9)
        over = abs(paw[0] - tr.q0[0] - d) <= w / 2
        sharp = paw[2] - radius - (h if over else 0.0)
        assert left[k] == pytest.approx(sharp, abs=0.007 * h), (k, targets[k])


def test_swing_clearance_rows_are_the_swinging_paws_height_over_its_ramp(planar_biped) -> None:
    """The planar biped on its left paw (the right just lifted), a flight, both paws: the
    `swing_clearance` rows are the right paw's height (Pinocchio's, less its radius) over
    0.05 m ramped from its lift-off over 3 knots, one per knot after the lift-off; the
    stances on both paws add none; a sequence with no paw swinging in a stance is refused.
    `joint_acceleration` is the sum over intervals of |v_k+1 - v_k|^2 / h over the leg joints
    (numpy, on alternating knot velocities: the odd-even mode it suppresses)."""
    from trajopt.ocp.sequence.motion_terms import swing_profile
    from trajopt.ocp.sequence.solve import SequenceProblem

    both = ("left", "right")
    phases = [ContactPhase("both", both, 4), ContactPhase("left", ("left",), 6),
              ContactPhase("flight", (), 4), ContactPhase("land", both, 4)]
    term = Term("swing_clearance", lower=0.0, params={"height_m": 0.05, "ramp_knots": 3})
    smooth = Term("joint_acceleration", weight=1.0)
    tr, exprs = build(SequenceProblem(planar_biped, phases, [term, smooth], gravity="mars"))
    left = tr.phase("left")
    joints = list(range(tr.fns.base_nv, tr.fns.nv))
    wiggle = np.outer(np.ones(len(joints)), (-1.0) ** np.arange(left.knots + 1))
    tr.opti.set_initial(left.v[joints, :], wiggle)
    expected = 0.0
    for ph in tr.phases:
        v = _at_guess(tr, ph.v).reshape(tr.fns.nv, -1)[joints]
        expected += np.sum(np.diff(v, axis=1) ** 2) / float(_at_guess(tr, ph.step)[0])
    assert expected > 1.0
    assert float(_at_guess(tr, exprs["joint_acceleration"])[0]) == pytest.approx(expected, rel=1e-12)
    tr.opti.set_initial(left.q[1, 1:], tr.q0[1] + np.linspace(0.01, 0.06, left.knots))  # rising
    rows = _at_guess(tr, exprs["swing_clearance"])
    q = _at_guess(tr, left.q).reshape(tr.fns.nq, -1)
    model, data = planar_biped.model, planar_biped.model.createData()
    paw = planar_biped.contacts[1]
    heights = []
    for k in range(1, left.knots + 1):
        pin.framesForwardKinematics(model, data, q[:, k])
        heights.append(data.oMf[paw.frame_id].translation[2] - paw.radius_m)
    wanted = np.array(heights) - 0.05 * np.minimum(1.0, np.arange(1, left.knots + 1) / 3)
    np.testing.assert_allclose(rows, wanted, atol=1e-12)
    assert heights[-1] - heights[0] == pytest.approx(0.05, abs=1e-9)  # the rows follow the body
    np.testing.assert_allclose(swing_profile(6, True, True, 3), [0, 1 / 3, 2 / 3, 1, 2 / 3, 1 / 3, 0])
    with pytest.raises(ValueError, match="swing_clearance needs a stance phase"):
        build(SequenceProblem(planar_biped, [phases[0], phases[2], phases[3]], [term], gravity="mars"))
