"""Jump problems for any robot with contacts and a nominal posture.

Each builder returns a declarative `SequenceProblem` (phases + terms); pass `terms` to add
costs or constraints of your own (e.g. a robot's posture limits, :mod:`trajopt.robots`), and
`limits` for torque, envelope and friction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trajopt.model.robot import RobotModel
from trajopt.ocp.sequence.motion_terms import wall_reach_m
from trajopt.ocp.sequence.phases import ContactPhase
from trajopt.ocp.sequence.solve import SequenceProblem
from trajopt.ocp.sequence.terms import Term
from trajopt.ocp.sequence.transcription import SequenceLimits
from trajopt.units import gravity_m_s2


def _names(robot: RobotModel, contacts) -> tuple[str, ...]:
    names = tuple(c.name for c in robot.contacts) if contacts is None else tuple(contacts)
    if not names:
        raise ValueError(f"robot {robot.name!r} declares no contacts to jump from")
    return names


@dataclass(frozen=True)
class PushGrid:
    """The stance as two grids: a slow squat (long steps, accelerations bounded) and a fast
    push whose steps resolve the motors' motion (its largest duration / knots)."""

    squat_knots: int = 20
    max_squat_s: float = 1.5
    squat_accel: float = 50.0  # rad/s^2
    squat_speed: float = 3.0  # rad/s: quasi-static, so that its long steps stay accurate
    push_knots: int = 40
    max_push_s: float = 0.25
    flight_knots: int = 20
    flight_accel: float = 20.0  # rad/s^2: the legs only reach their flight posture
    release_knots: int = 10  # the flight's start, where the legs leave their push speed
    max_release_s: float = 0.1

    def stance(self, names, suffix: str = "", first: bool = True) -> list[ContactPhase]:
        squat = ContactPhase(
            f"squat{suffix}", names, self.squat_knots, 0.1 if first else 0.05,
            self.max_squat_s, self.squat_accel, self.squat_speed,
        )
        push = ContactPhase(f"push{suffix}", names, self.push_knots, 0.02, self.max_push_s)
        return [squat, push]

    def flight(self, name: str = "flight", max_s: float = 5.0) -> list[ContactPhase]:
        """A release on fine steps (the legs decelerate from their take-off speed), then the
        flight on long steps with the legs' accelerations bounded."""
        release = ContactPhase(f"release_{name}", (), self.release_knots, 0.01, self.max_release_s)
        return [release, ContactPhase(name, (), self.flight_knots, 0.05, max_s, self.flight_accel)]


def balanced_stance(
    robot: RobotModel,
    gravity: str | float = "earth",
    contacts=None,
    limits: SequenceLimits | None = None,
    tol: float = 1e-9,
) -> np.ndarray:
    """The nominal stance if it stands still on `contacts` (gravity held by torques within
    the peak and contact forces inside the friction pyramid), else the stance nearest to it
    that does: the joints closest to the nominal's, the base's orientation and horizontal
    position kept, the contacts on the ground.

    Why: the OLYMPUS biped's nominal COM is 13.8 mm behind its paws, so from the nominal
    stance it starts falling backward, and on point paws (its support has no length in x)
    its motors cannot bring the COM back over them: only the body's small inertia reacts
    (with the quasi-static squat, even a COM over the paws was Infeasible_Problem_Detected).
    A jump that must leave forward without spin (the push through the COM, the paws behind
    it) was then infeasible, and IPOPT ended on a 1 cm drop of the legs."""
    import casadi as ca

    from trajopt.model.posture import nominal_configuration, vertical_base_index
    from trajopt.ocp.sequence.functions import ContactFunctions
    from trajopt.ocp.sequence.solve import static_support

    names = _names(robot, contacts)
    limits = limits or SequenceLimits()
    fns = ContactFunctions(robot, gravity_m_s2(gravity))
    q_nom = nominal_configuration(robot)
    mu = limits.friction_coefficient * limits.friction_use
    peak = np.array([a.peak_torque_nm for a in fns.actuators])

    def residual(q, tau, lam, force):
        full = ca.MX.zeros(3 * fns.n_contacts) if isinstance(force, ca.MX) else np.zeros(3 * fns.n_contacts)
        for j, n in enumerate(names):
            i = fns.contact_index[n]
            full[3 * i : 3 * i + 3] = force[3 * j : 3 * j + 3]
        zero = np.zeros(fns.nv)
        return fns.residual(q, zero, zero, tau, fns.weight_n * lam, fns.weight_n * full) / fns.weight_n

    tau, lam, force = static_support(fns, q_nom, names)
    r = np.asarray(residual(q_nom, tau, lam, force)).ravel()
    fz = force[2::3]
    inside = all(np.all(np.abs(ft) <= mu * fz + tol) for ft in (force[0::3], force[1::3]))
    if np.max(np.abs(r)) < tol and np.all(fz >= -tol) and inside and np.all(np.abs(tau) <= peak):
        return q_nom
    opti = ca.Opti()
    q = opti.variable(fns.nq)
    tau, force = opti.variable(fns.na), opti.variable(3 * len(names))
    lam = opti.variable(fns.nc) if fns.nc else ca.MX(0, 1)
    if fns.nc:
        opti.subject_to(fns.closure(q) == 0)
    pos = fns.contact_position(q)
    for c in fns.contacts:
        z = pos[3 * fns.contact_index[c.name] + 2]
        opti.subject_to(z == c.radius_m) if c.name in names else opti.subject_to(z >= c.radius_m)
    opti.subject_to(residual(q, tau, lam, force) == 0)
    opti.subject_to(force[2::3] >= 0)
    for ft in (force[0::3], force[1::3]):
        opti.subject_to(opti.bounded(-mu * force[2::3], ft, mu * force[2::3]))
    opti.subject_to(opti.bounded(-peak, tau, peak))
    iz = vertical_base_index(robot)
    nb = robot.model.joints[1].nq if fns.base == "free_flyer" else fns.base_nv
    kept = [i for i in range(nb) if i != iz]  # the base's orientation and horizontal position
    if kept:
        opti.subject_to(q[kept] == q_nom[kept])
    opti.minimize(ca.sumsqr(q[nb:] - q_nom[nb:]))
    opti.set_initial(q, q_nom)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10})
    try:
        sol = opti.solve()
    except RuntimeError as exc:
        raise ValueError(
            f"robot {robot.name!r}: no stance near the nominal one stands still on {list(names)} "
            f"({opti.stats()['return_status']})"
        ) from exc
    return np.asarray(sol.value(q), float).ravel()


def no_spin(robot: RobotModel) -> list[Term]:
    """The take-off spin constraint, for a base that can turn (free flyer, planar)."""
    from trajopt.ocp.sequence.functions import base_turns

    return [Term("takeoff_spin", lower=0.0, upper=0.0)] if base_turns(robot) else []


def no_lateral(robot: RobotModel, heading_deg: float) -> list[Term]:
    """The take-off's COM velocity across the heading zero, for a base that can move across
    it (on a planar base the row is 0 = 0: its gradient is zero, a degenerate constraint)."""
    from trajopt.ocp.sequence.functions import base_translates_along

    psi = math.radians(heading_deg)
    across = (-math.sin(psi), math.cos(psi), 0.0)
    params = {"heading_deg": heading_deg}
    term = Term("lateral_takeoff_velocity", lower=0.0, upper=0.0, params=params)
    return [term] if base_translates_along(robot, across) else []


MAX_TOUCHDOWN_TILT_DEG = 20.0  # as the older OCP's free-pitch forward jumps (max_landing_pitch_deg)


def upright_touchdown(robot: RobotModel, max_tilt_deg: float | None) -> list[Term]:
    """The body's tilt at the touchdown within `max_tilt_deg`, for a base that can turn: a
    flight without spin still turns the body by moving the legs, and unbounded, the planar
    biped's longest 30 deg jump turned 87 deg in the air and touched down with its body under
    its paws (0.34 m below the ground)."""
    from trajopt.ocp.sequence.functions import base_turns

    if max_tilt_deg is None or not base_turns(robot):
        return []
    return [Term("touchdown_attitude", upper=math.radians(max_tilt_deg))]


def vertical_jump(
    robot: RobotModel,
    gravity: str | float = "earth",
    grid: PushGrid = PushGrid(),
    contacts=None,
    limits: SequenceLimits | None = None,
    terms: list[Term] = (),
) -> SequenceProblem:
    """The highest jump from the nominal stance: squat and push on every contact, fly to the
    apex (the COM's vertical velocity zero), maximise the body frame's height there. A body
    free to turn leaves without spin (angular momentum about the COM zero): a jump, not a
    tumble."""
    names = _names(robot, contacts)
    phases = [*grid.stance(names), *grid.flight()]
    return SequenceProblem(
        robot,
        phases,
        [Term("body_apex", weight=-1.0), Term("com_vertical_velocity", lower=0.0, upper=0.0),
         *no_spin(robot), *terms],
        gravity=gravity,
        limits=limits or SequenceLimits(),
        name="vertical_jump",
    )


def forward_jump(
    robot: RobotModel,
    gravity: str | float = "earth",
    takeoff_angle_deg: float | None = 30.0,
    heading_deg: float = 0.0,
    grid: PushGrid = PushGrid(flight_knots=25),
    contacts=None,
    limits: SequenceLimits | None = None,
    terms: list[Term] = (),
    max_touchdown_tilt_deg: float | None = MAX_TOUCHDOWN_TILT_DEG,
) -> SequenceProblem:
    """The longest jump along `heading_deg` (0 = the world's +x), its take-off
    `takeoff_angle_deg` from vertical (None: free), to the touchdown of every contact with the
    body within `max_touchdown_tilt_deg` of level (a base that can turn; None: any);
    maximises the body frame's travel along the heading. Starts from `balanced_stance`."""
    names = _names(robot, contacts)
    phases = [*grid.stance(names), *grid.flight()]
    params = {"heading_deg": heading_deg}
    own = [
        Term("distance", weight=-1.0, params=params),
        Term("contact_heights", lower=0.0, upper=0.0),
        *no_lateral(robot, heading_deg),
        *no_spin(robot),
        *upright_touchdown(robot, max_touchdown_tilt_deg),
    ]
    if takeoff_angle_deg is not None:
        a = math.radians(takeoff_angle_deg)
        own.append(Term("takeoff_angle", lower=a, upper=a, params=params))
    return SequenceProblem(
        robot,
        phases,
        [*own, *terms],
        gravity=gravity,
        limits=limits or SequenceLimits(),
        name="forward_jump",
        q0=balanced_stance(robot, gravity, names, limits),
        heading_deg=heading_deg,
        takeoff_angle_guess_deg=30.0 if takeoff_angle_deg is None else takeoff_angle_deg,
    )


ENERGY_COSTS = ("electrical_energy", "motor_energy")


def energy_seed(cost: str) -> tuple[Term, ...]:
    """The smooth seed of a cost that counts only positive power (see `solve`): copper losses."""
    return (Term("copper_energy", weight=1.0),) if cost in ENERGY_COSTS else ()


def hop_phases(names, n_hops: int, grid: PushGrid) -> list[ContactPhase]:
    """A quasi-static squat and a push; then, n times, a release, a rise to the apex and a fall
    to touchdown, each touchdown followed by a stance that absorbs it and pushes again on the
    push's fine steps (the legs leave an impact too fast for a quasi-static phase); then a
    landing to rest."""
    phases = list(grid.stance(names, "_1"))
    for i in range(1, n_hops + 1):
        if i > 1:
            phases.append(ContactPhase(f"stance_{i}", names, grid.push_knots, 0.05, 2 * grid.max_push_s))
        phases += grid.flight(f"rise_{i}", 3.0)
        phases.append(ContactPhase(f"fall_{i}", (), grid.flight_knots, 0.05, 3.0, grid.flight_accel))
    phases.append(ContactPhase("landing", names, grid.push_knots, 0.1, 1.0))
    return phases


def hops(
    robot: RobotModel,
    n_hops: int = 3,
    gravity: str | float = "earth",
    min_apex_m: float = 1.0,
    cost: str = "electrical_energy",
    grid: PushGrid = PushGrid(squat_knots=15, push_knots=30, flight_knots=12),
    contacts=None,
    limits: SequenceLimits | None = None,
    terms: list[Term] = (),
    seed_releases_liftoff: bool = True,
) -> SequenceProblem:
    """`n_hops` consecutive vertical hops, each to at least `min_apex_m` of body apex, landing
    and pushing again without coming to rest, then landing to rest; minimises `cost`. An
    energy cost (positive power only: braking is free, so a braking motor's torque is
    undetermined) is started from the least copper losses under the same constraints
    (`seed_costs`): from the standing guess IPOPT ran to its iteration limit on it. With
    `seed_releases_liftoff` that seed lets the paws leave loaded (a continuation: from a cold
    start the zero-force lift-offs can end at a poor local optimum)."""
    names = _names(robot, contacts)
    phases = hop_phases(names, n_hops, grid)
    own = [Term(cost, weight=1.0)]
    for i in range(1, n_hops + 1):
        rise = f"rise_{i}"
        own += [
            Term("body_apex", lower=min_apex_m, phase=rise, label=f"apex_{i}"),
            Term("com_vertical_velocity", lower=0.0, upper=0.0, phase=rise, label=f"apex_{i}_vz"),
        ]
    own.append(Term("rest", lower=0.0, upper=0.0))
    return SequenceProblem(
        robot, phases, own + list(terms), gravity=gravity, limits=limits or SequenceLimits(),
        name=f"hops_{n_hops}", seed_costs=energy_seed(cost), seed_releases_liftoff=seed_releases_liftoff,
    )


def obstacle_hop(
    robot: RobotModel,
    gravity: str | float = "earth",
    wall_distance_m: float = 1.5,
    wall_height_m: float = 1.0,
    wall_width_m: float = 0.1,
    heading_deg: float = 0.0,
    cost: str = "electrical_energy",
    grid: PushGrid = PushGrid(flight_knots=40),
    contacts=None,
    limits: SequenceLimits | None = None,
    terms: list[Term] = (),
    max_touchdown_tilt_deg: float | None = MAX_TOUCHDOWN_TILT_DEG,
    clearance_margin_m: float = 0.0,
) -> SequenceProblem:
    """A hop over a wall `wall_height_m` high and `wall_width_m` thick whose centre stands
    `wall_distance_m` ahead (along `heading_deg`): squat, push, fly with every contact
    sphere above the wall at every flight knot in the air (`clearance`), touch down with every
    contact 5 cm beyond the reach of the term's smoothed wall (`wall_reach_m`) and the body
    within `max_touchdown_tilt_deg` of level (as `forward_jump`, from whose `balanced_stance`
    it starts); minimises `cost`. `clearance_margin_m`: the contacts' least height over the
    wall (a margin for a replay's tracking error; the term's value is over wall + margin). The flight's knots are 40 so that a contact
    crossing the wall meets a knot in it (the simulator's replay checks between knots)."""
    if not (wall_distance_m > 0.0 and wall_height_m > 0.0 and wall_width_m > 0.0):
        raise ValueError(
            f"wall_distance_m, wall_height_m and wall_width_m must be > 0, got "
            f"{wall_distance_m}, {wall_height_m}, {wall_width_m}"
        )
    if not clearance_margin_m >= 0.0:
        raise ValueError(f"clearance_margin_m must be >= 0, got {clearance_margin_m}")
    names = _names(robot, contacts)
    phases = [*grid.stance(names), *grid.flight()]
    heading = {"heading_deg": heading_deg}
    # the margin as a taller wall (a lower bound on the term would also lift the paws over
    # the ground everywhere else, right after the take-off too: infeasible)
    height = wall_height_m + clearance_margin_m
    wall = {**heading, "distance_m": wall_distance_m, "height_m": height, "width_m": wall_width_m}
    radius = max(c.radius_m for c in robot.contacts if c.name in names)
    own = [
        Term(cost, weight=1.0),
        Term("clearance", lower=0.0, params=wall),
        Term("contact_heights", lower=0.0, upper=0.0),
        # 5 cm beyond the reach of the term's smoothed wall (motion_terms.clearance)
        Term("contact_travel", lower=wall_distance_m + wall_reach_m(wall_width_m, radius) + 0.05, params=heading),
        *no_lateral(robot, heading_deg),
        *no_spin(robot),
        *upright_touchdown(robot, max_touchdown_tilt_deg),
    ]
    return SequenceProblem(
        robot, phases, own + list(terms), gravity=gravity, limits=limits or SequenceLimits(),
        q0=balanced_stance(robot, gravity, names, limits),
        name="obstacle_hop", heading_deg=heading_deg, takeoff_angle_guess_deg=35.0,
        takeoff_speed_guess_m_s=3.0, seed_costs=energy_seed(cost),
    )


def jump_and_land(
    robot: RobotModel,
    gravity: str | float = "earth",
    grid: PushGrid = PushGrid(squat_knots=15, push_knots=30, flight_knots=12),
    landing_knots: int = 30,
    contacts=None,
    limits: SequenceLimits | None = None,
    terms: list[Term] = (),
) -> SequenceProblem:
    """The highest vertical jump that lands again on every contact and comes to rest."""
    names = _names(robot, contacts)
    phases = [
        *grid.stance(names),
        *grid.flight("rise", 3.0),
        ContactPhase("fall", (), grid.flight_knots, 0.05, 3.0, grid.flight_accel),
        ContactPhase("landing", names, landing_knots, 0.1, 1.0),
    ]
    own = [
        Term("body_apex", weight=-1.0, phase="rise"),
        Term("com_vertical_velocity", lower=0.0, upper=0.0, phase="rise"),
        Term("rest", lower=0.0, upper=0.0),
    ]
    return SequenceProblem(
        robot, phases, own + list(terms), gravity=gravity, limits=limits or SequenceLimits(),
        name="jump_and_land",
    )


def front_and_rear(robot: RobotModel, contacts=None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The contacts split by their x in the base frame at the nominal posture: (rear, front)."""
    import numpy as np
    import pinocchio as pin

    from trajopt.model.posture import nominal_configuration

    names = _names(robot, contacts)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, nominal_configuration(robot))
    base = data.oMf[robot.base_frame_id]
    x = {c.name: base.actInv(data.oMf[c.frame_id]).translation[0] for c in robot.contacts if c.name in names}
    order = sorted(names, key=lambda n: x[n])
    half = len(order) // 2
    if len(order) < 2 or np.isclose(x[order[half - 1]], x[order[half]]):
        raise ValueError(f"robot {robot.name!r}: its contacts have no front and rear pairs to bound on")
    return tuple(order[:half]), tuple(order[half:])


def bound(
    robot: RobotModel,
    gravity: str | float = "earth",
    strides: int = 2,
    knots: int = 12,
    contacts=None,
    limits: SequenceLimits | None = None,
    terms: list[Term] = (),
    min_distance_m: float | None = 1.0,
    cost: str = "electrical_energy",
    flight_accel: float | None = 20.0,
    max_touchdown_tilt_deg: float | None = MAX_TOUCHDOWN_TILT_DEG,
    min_body_height_fraction: float | None = 0.75,
    swing_clearance_m: float | None = 0.03,
    smoothing_weight: float | None = 1e-5,
    max_stand_s: float = 1.0,
) -> SequenceProblem:
    """A bound of `strides` strides (rear pair, flight, front pair, flight) from the nominal
    stance to a touchdown on every contact: at least `min_distance_m` along +x for the least
    `cost` (an energy cost seeded by the least copper losses, as `hops`), the body within
    `max_touchdown_tilt_deg` of level at every touchdown and its frame at least
    `min_body_height_fraction` of its starting height at every knot (unbounded, the
    quadruped's least-energy bound folded its 5-bar legs over and carried the body 0.39 m
    below the ground); `flight_accel` (rad/s^2) bounds the legs' accelerations in the flights
    (unbounded, a bound exploited its coarse flights: 45 % of the motor work unexplained by
    the energy audit); the swinging pair at least `swing_clearance_m` above the ground
    through the other pair's stance (the `swing_clearance` term: without it the least-energy
    bound skimmed its swinging paws along the ground, and its replays scuffed them and fell);
    `smoothing_weight` (J per (rad/s^2)^2 s) weighs the `joint_acceleration` regulariser of
    the energy cost, which removes the knot-to-knot velocity alternation an energy cost leaves
    free (its legs swung at +-5 rad/s from knot to knot, and the TVLQR replays tracking it fell
    short). `max_stand_s`: the longest stance on all four paws at either end (`phases.bound`).
    `min_distance_m=None`: the longest bound instead (no energy cost, no regulariser)."""
    from trajopt.ocp.sequence.phases import bound as bound_phases

    rear, front = front_and_rear(robot, contacts)
    phases = bound_phases(rear, front, strides, knots, flight_accel=flight_accel, max_stand_s=max_stand_s)
    own = [Term("lateral_takeoff_velocity", lower=0.0, upper=0.0)]
    if min_distance_m is None:
        own.append(Term("distance", weight=-1.0))
        seed = ()
    else:
        own += [Term(cost, weight=1.0), Term("distance", lower=min_distance_m)]
        seed = energy_seed(cost)
    if max_touchdown_tilt_deg is not None:
        own += [Term("touchdown_attitude", upper=math.radians(max_touchdown_tilt_deg), phase=ph.name,
                     label=f"{ph.name}_touchdown_attitude") for ph in phases if ph.flight]
    if min_body_height_fraction is not None:
        from trajopt.model.posture import nominal_configuration
        from trajopt.ocp.sequence.replay import body_heights

        start_m = float(body_heights(robot, [nominal_configuration(robot)])[0])
        own.append(Term("body_height", lower=min_body_height_fraction * start_m))
    if swing_clearance_m is not None:
        own.append(Term("swing_clearance", lower=0.0, params={"height_m": swing_clearance_m}))
    if smoothing_weight is not None and min_distance_m is not None:
        own.append(Term("joint_acceleration", weight=smoothing_weight))
    return SequenceProblem(
        robot, phases, own + list(terms), gravity=gravity, limits=limits or SequenceLimits(),
        name=f"bound_{strides}", takeoff_angle_guess_deg=45.0, takeoff_speed_guess_m_s=1.0,
        seed_costs=seed,
    )
