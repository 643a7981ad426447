"""The standard jump problems (the scripts in `problems/` and `trajopt solve` build these).

Symmetry (vertical jumps on the rail): the biped with locked hips and both legs doing the same
thing moves exactly like the one-leg rig `OlympusParams(name="olympus_leg", legs=1,
base="rail", lock_hips=True)`, which carries one leg and half the electronics: every body of
the rig is half of the biped's (same positions), so M, gravity, spring and motor forces all
halve and the accelerations are the same (a test checks this against the biped). Heights are
the biped's; forces are per leg. Forward jumps use the planar one-leg rig (base_x, base_z,
base_pitch) by the same argument: both legs coincide in the sagittal plane and the pitch
inertia of every body halves too.
"""

from __future__ import annotations

import inspect
from dataclasses import replace

from trajopt.model.olympus import OlympusParams, SpringModel
from trajopt.ocp.phases import Flight, Landing, Stance
from trajopt.ocp.problem import JumpLimits, JumpProblem

SHORT_NAMES = ("vertical-jump", "forward-jump", "jump-and-land")
PAPER_TAKEOFF_ANGLE_DEG = 30.0  # paper: forward jumps at 30 deg from vertical
LEAN_MIN_S, LEAN_MAX_S = 0.02, 1.0  # forward jumps' lean durations (the stance bound adds 0.2 s for the push)
LEAN_BAND_GANTRY = 0.5  # forward jumps' lean load band (share of the weight), on the gantry
LEAN_BAND_FREE_PITCH = 0.25  # and free in pitch (see forward_jump)
# A transcribed forward flight (see forward_jump): its release grid and velocity-step bound
FLIGHT_RELEASE_KNOTS, FLIGHT_VELOCITY_STEP_RAD_S = 10, 10.0
FREE_PITCH_FLIGHT_KNOTS = 50  # a forward jump free in pitch transcribes its flight
# A forward jump's stance knots (see forward_jump): the push's, and the lean's (free in pitch
# with the flight transcribed, where the lean over the paw is unstable, resolved finer)
PUSH_KNOTS, LEAN_KNOTS, LEAN_KNOTS_FREE_PITCH = 80, 40, 80


def leg_rig(base: str = "rail", spring_n_per_m: float = 435.0) -> OlympusParams:
    """The one-leg rig that jumps like the biped (see the module docstring)."""
    if not (0.0 <= spring_n_per_m <= 1e5):
        raise ValueError(f"spring stiffness must be in [0, 1e5] N/m, got {spring_n_per_m}")
    return OlympusParams(
        name="olympus_leg",
        legs=1,
        base=base,
        lock_hips=True,
        spring=SpringModel(stiffness_n_per_m=spring_n_per_m),
    )


def vertical_jump(
    gravity: str | float = "earth",
    torque_limit_nm: float = 24.8,
    squat_deg: float = 120.0,
    spring_n_per_m: float = 435.0,
    base: str = "rail",
    flight_posture: str = "nominal",
    objective: str = "body-apex",
    knots: int = 60,
    losses="urdf",
    target_height_m: float | None = None,
) -> JumpProblem:
    """Highest vertical jump from a standing squat (rail: like the paper's grid search).

    `knots` 60: the compliant paw's step bound (<= 2.2 ms, `Stance`) then leaves the push its
    natural length, where at 40 knots the bound itself would end the push early
    (problems/vertical_jump.py -> results/ocp/vertical_jump.md lists the push durations)."""
    if base not in ("rail", "planar"):
        raise ValueError(f"base must be 'rail' or 'planar' for a vertical jump, got {base!r}")
    return JumpProblem(
        name=f"vertical_jump_{base}",
        robot=leg_rig(base, spring_n_per_m),
        phases=(Stance(knots=knots), Flight()),
        gravity=gravity,
        limits=JumpLimits(torque_limit_nm=torque_limit_nm, squat_deg=squat_deg),
        objective=objective,
        flight_posture=flight_posture,
        takeoff_angle_deg=0.0 if base == "planar" else None,
        losses=losses,
        target_height_m=target_height_m,
    )


def forward_jump(
    gravity: str | float = "earth",
    torque_limit_nm: float = 24.8,
    squat_deg: float = 120.0,
    spring_n_per_m: float = 435.0,
    takeoff_angle_deg: float | None = PAPER_TAKEOFF_ANGLE_DEG,
    flight_posture: str = "nominal",
    objective: str = "distance",
    knots: int | None = None,
    losses="urdf",
    target_distance_m: float | None = None,
    gantry: bool = True,
    lean_knots: int | None = None,
    lean_load_fraction: float | None = None,
    lean_max_s: float = LEAN_MAX_S,
    flight_knots: int | None = None,
) -> JumpProblem:
    """Longest forward jump (planar rig), at a take-off angle from vertical or a free one.

    `gantry` (default): the body pitch locked (the simulator's forward-jump gantry, the
    counterpart of the vertical rail); otherwise the pitch is free and must be within 20 deg
    at touchdown (open-loop unstable in pitch: the simulator replay then falls over).
    Forward jumps prepare before they push (they rise, pitch the body and drop into a
    countermovement: ~1 s): `lean_knots` of the `knots` stance knots are this lean (the paw
    held under a near-standing load, `Stance.lean_load_fraction`), the rest the push, whose
    step resolves the compliant paw (<= 2.2 ms: PUSH_KNOTS = 80 push knots leave room for
    pushes of up to 0.18 s, longer than the optima's). `lean_knots` None: 80 (12.5 ms steps over
    a 1 s lean) free in pitch with the flight transcribed, else 40 (25 ms). Free in pitch the
    lean over the paw is unstable (time constant sqrt(l / g)) and amplifies the scheme's error,
    which the replays from rest measure (with the closed-form flight their error is the
    flight's anyway): with 40 lean knots the feedforward + PD replay's COM drifts behind the
    OCP's over the paw and the push turns that drift into a few % of distance and apex; with
    80, solved from the 40-knot optimum (`continuation`), the OCP reaches the same optimum and
    the replays stay close to it, at the cost of a longer solve (problems/lean_study.py ->
    results/ocp/lean_study.md measures both).
    `knots` None: `lean_knots` + PUSH_KNOTS (120 with `lean_knots=0`: one uniform grid, the
    whole stance within knots x 2.2 ms). (`Stance` checks the lean's knots, durations and
    band.)
    `lean_load_fraction`: the lean's load band (a share of the weight,
    `Stance.lean_load_fraction`); None: half on the gantry, a quarter free in pitch (at half,
    a tracked replay's paw unloads in the drop and the robot hops mid-stance; `continuation`
    reaches a quarter from half). `lean_max_s`: the lean's longest duration (the distance is
    nearly flat in it: compare `trajopt solve forward-jump --lean-max-s 2` with the default;
    problems/lean_study.py sweeps shorter bounds).
    `flight_knots` 0: the closed-form flight (the legs in the apex posture from lift-off, the
    body turning at L / I: exact on the gantry); > 0: a transcribed flight to touchdown
    (RATTLE, the legs moving under their torque limits, the body turning with them: the
    free-pitch landing pitch the simulator sees), solved cold (see `continuation`); None:
    FREE_PITCH_FLIGHT_KNOTS free in pitch, 0 on the gantry (free in pitch the simulator's legs,
    driven to the apex posture by PD, turn the body further than the closed form says). Its
    first min(10, flight_knots // 2) knots are the release (`Flight.release_knots`, their own
    grid of up to 0.2 s), and a leg's velocity changes by at most 10 rad/s a step
    (`Flight.max_velocity_step_rad_s`): without them the legs whip within a step and a
    simulator tracking the flight lands off its pitch; with them it lands near the OCP's
    distance and pitch (problems/forward_jump.py -> results/ocp/forward_jump.md replays the
    flights alone from the OCP's take-off).
    """
    if lean_load_fraction is None:
        lean_load_fraction = LEAN_BAND_GANTRY if gantry else LEAN_BAND_FREE_PITCH
    if flight_knots is None:
        flight_knots = 0 if gantry else FREE_PITCH_FLIGHT_KNOTS
    if lean_knots is None:
        lean_knots = LEAN_KNOTS_FREE_PITCH if not gantry and flight_knots else LEAN_KNOTS
    if knots is None:
        knots = (lean_knots or LEAN_KNOTS) + PUSH_KNOTS
    if lean_knots and not lean_max_s > LEAN_MIN_S:
        raise ValueError(
            f"lean_max_s must be > {LEAN_MIN_S} s (the shortest lean), got {lean_max_s}"
        )
    stance = (
        Stance(knots=knots, lean_knots=lean_knots, duration_s=(0.05, lean_max_s + 0.2),
               lean_duration_s=(LEAN_MIN_S, lean_max_s), lean_load_fraction=lean_load_fraction)
        if lean_knots
        else Stance(knots=knots)
    )  # fmt: skip
    return JumpProblem(
        name="forward_jump",
        robot=leg_rig("planar", spring_n_per_m),
        phases=(stance, _forward_flight(flight_knots)),
        gravity=gravity,
        limits=JumpLimits(torque_limit_nm=torque_limit_nm, squat_deg=squat_deg),
        objective=objective,
        flight_posture=flight_posture,
        takeoff_angle_deg=takeoff_angle_deg,
        losses=losses,
        target_distance_m=target_distance_m,
        lock_pitch=gantry,
        level_start=True,
    )


def _forward_flight(knots: int) -> Flight:
    """A forward jump's flight: closed form (knots 0) or transcribed to touchdown."""
    if not knots:
        return Flight(duration_s=(0.05, 4.0))
    return Flight(
        knots=knots,
        duration_s=(0.05, 4.0),
        release_knots=min(FLIGHT_RELEASE_KNOTS, knots // 2),
        max_velocity_step_rad_s=FLIGHT_VELOCITY_STEP_RAD_S,
    )


def jump_and_land(
    gravity: str | float = "earth",
    torque_limit_nm: float = 24.8,
    squat_deg: float = 120.0,
    spring_n_per_m: float = 435.0,
    objective: str = "body-apex",
    knots: int = 30,
    flight_knots: int = 30,
    landing_knots: int = 30,
    losses="urdf",
    target_height_m: float | None = None,
    paw_contact: str = "rigid",
) -> JumpProblem:
    """Jump on the rail, fly, touch down (impulse map) and come to rest within the limits.

    `paw_contact` of the push: rigid by default (the landing's impulse map and stance are rigid
    anyway). The compliant paw needs the vertical jump's stance knots (60; at 30 the paw's step
    bound caps the push) and solves from a cold start; replayed on the simulator's compliant
    paw it comes to rest lower than the OCP says by about the paw's static compression (the
    OCP's landing is rigid), where the rigid push's replay on its own paw rests where the OCP
    does: the rigid paw stays the default (problems/jump_and_land.py ->
    results/ocp/jump_and_land.md measures both). The landing's rest knot leaves out the
    position rows that would repeat knot N-1's: with them the cold compliant solves stalled
    there as infeasible (`transcription.schemes.implicit_euler_dynamics(at_rest=True)`)."""
    return JumpProblem(
        name="jump_and_land",
        robot=leg_rig("rail", spring_n_per_m),
        phases=(
            Stance(knots=knots),
            Flight(knots=flight_knots, duration_s=(0.05, 4.0)),
            Landing(knots=landing_knots, duration_s=(0.1, 1.5)),
        ),
        gravity=gravity,
        limits=JumpLimits(torque_limit_nm=torque_limit_nm, squat_deg=squat_deg),
        objective=objective,
        losses=losses,
        target_height_m=target_height_m,
        paw_contact=paw_contact,
    )


def closed_form_twin(problem: JumpProblem) -> JumpProblem:
    """The problem with the same stance and a closed-form flight (`Flight()`, no Landing): its
    NLP is the first part of `problem`'s, its solution the seed of `problem`'s flight
    (`JumpTranscription.set_flight_seed`). A jump-and-land's twin is a vertical jump."""
    closed = Flight(duration_s=problem.flight.duration_s, name=problem.flight.name)
    return problem.with_(phases=(problem.stance, closed))


def continuation(problem: JumpProblem) -> tuple[JumpProblem, ...]:
    """The problems to solve in turn, each warm-starting the next, the last being `problem` (solved
    from a cold start when there is only it). A lean finer than LEAN_KNOTS is first solved at
    LEAN_KNOTS and then refined from there (`JumpTranscription.lean_refined_x`; no design
    variables): a cold start on the fine lean is slower and can stop at a shorter optimum than
    the refined coarse one. A lean band tighter than the gantry's is first solved at the
    gantry's (a cold start at a quarter of the weight can hit the iteration limit free in
    pitch); a free take-off angle first at the paper's 30 deg (a feasible point of the
    free-angle problem: its optimum is at least as long). A forward jump whose flight is transcribed
    solves cold, at its own band and angle: seeding it with the closed-form optimum
    (`JumpTranscription.set_flight_seed`, `solve(flight_seed=)`) was slower and reached
    practically the same optima. A rigid-paw jump-and-land is seeded by its closed-form twin
    (its stance is the twin's; alone from a cold start it is slower and can stop lower). A
    compliant-paw jump-and-land starts cold: the twin, and so the seeded solve, can stop lower
    than the cold solve, and seeding is no faster. The forward and jump-and-land studies
    (problems/forward_jump.py, problems/jump_and_land.py -> results/ocp/) record the iterations
    and solve time of each row."""
    stance = problem.stance
    if stance.lean_knots > LEAN_KNOTS and problem.design_variables is None:
        coarse = replace(stance, knots=stance.push_knots + LEAN_KNOTS, lean_knots=LEAN_KNOTS)
        return (*continuation(problem.with_(phases=(coarse, *problem.phases[1:]))), problem)
    if not problem.flight.closed_form and problem.landing is None:
        return (problem,)
    if not problem.flight.closed_form and problem.paw_contact == "rigid":
        return (*continuation(closed_form_twin(problem)), problem)
    stages = [problem]
    if problem.takeoff_angle_deg is None and problem.objective == "distance":
        stages.insert(0, problem.with_(takeoff_angle_deg=PAPER_TAKEOFF_ANGLE_DEG))
    if stance.lean_knots and stance.lean_load_fraction < LEAN_BAND_GANTRY:
        loose = replace(stance, lean_load_fraction=LEAN_BAND_GANTRY)
        stages.insert(0, stages[0].with_(phases=(loose, *problem.phases[1:])))
    return tuple(stages)


BUILDERS = {
    "vertical-jump": vertical_jump,
    "forward-jump": forward_jump,
    "jump-and-land": jump_and_land,
}
OPTION_FLAGS = {  # keyword -> the `trajopt solve` flag that sets it (for error messages)
    "base": "--base",
    "flight_posture": "--free-flight-posture",
    "objective": "--objective",
    "takeoff_angle_deg": "--takeoff-angle",
    "gantry": "--free-pitch",
    "target_height_m": "--target-height",
    "target_distance_m": "--target-distance",
    "knots": "--knots",
    "lean_knots": "--lean-knots",
    "flight_knots": "--flight-knots",
}


def build_problem(name: str, **options) -> JumpProblem:
    """A standard problem by short name; an option the problem does not take raises a
    ValueError naming its command-line flag (nothing is silently ignored)."""
    if name not in BUILDERS:
        raise ValueError(f"unknown problem {name!r}: use one of {sorted(BUILDERS)}")
    builder = BUILDERS[name]
    accepted = inspect.signature(builder).parameters
    bad = [k for k in options if k not in accepted]
    if bad:
        flags = ", ".join(OPTION_FLAGS.get(k, k) for k in bad)
        raise ValueError(f"{name} does not take {flags}")
    return builder(**options)
