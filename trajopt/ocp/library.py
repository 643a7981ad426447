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
LEAN_MIN_S, LEAN_MAX_S = 0.02, 1.0  # forward jumps' lean durations (the push: <= 0.2 s more)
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

    `knots` 60: the compliant paw's step bound (<= 2.2 ms) then leaves the push its natural
    length (Mars: 0.089 s against the bound's 0.133 s; at 40 knots the bound is reached)."""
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
    step resolves the compliant paw (<= 2.2 ms: PUSH_KNOTS = 80 push knots allow 0.18 s; the
    pushes take 0.09-0.16 s). `lean_knots` None: 80 (12.5 ms steps over a 1 s lean) free in
    pitch with the flight transcribed, else 40 (25 ms). Free in pitch the lean over the paw is
    unstable (time constant ~0.2 s on Earth) and amplifies the scheme's error, which the
    replays from rest measure (with the closed-form flight their error is the flight's
    anyway). On the
    free-pitch forward jumps (1 s lean, flight transcribed) the feedforward + PD replay's COM
    is 1.5-2.7 mm behind the OCP's over the paw at the lean's end with 40 lean knots, and the
    push turns that into -9.1 to -0.4 % of distance and +1.9 to +5.1 % of apex (0 of 4 within
    2 %); with 80, solved from the 40-knot optimum (`continuation`), it is within 0.32 mm and
    the replays within -0.8..+1.9 % and -0.2..+0.7 % (4 of 4; `python
    problems/lean_study.py`), at the same optima (to 0.002 %) in 1.5-2.0 x the time.
    `knots` None: `lean_knots` + PUSH_KNOTS (120 with `lean_knots=0`: one uniform grid, the
    whole stance within knots x 2.2 ms). (`Stance` checks the lean's knots, durations and
    band.)
    `lean_load_fraction`: the lean's load band (a share of the weight,
    `Stance.lean_load_fraction`); None: half on the gantry, a quarter free in pitch (at half,
    a tracked replay's paw unloads in the drop and the robot hops mid-stance; `continuation`
    reaches a quarter from half). `lean_max_s`: the lean's longest duration (the distance is
    flat in it: `trajopt solve forward-jump --lean-max-s 2` gives 2.6309 m with a 1.96 s
    lean, 2.6310 m with a 0.99 s one at the default 1 s).
    `flight_knots` 0: the closed-form flight (the legs in the apex posture from lift-off, the
    body turning at L / I: exact on the gantry); > 0: a transcribed flight to touchdown
    (RATTLE, the legs moving under their torque limits, the body turning with them: the
    free-pitch landing pitch the simulator sees), solved cold (see `continuation`); None:
    FREE_PITCH_FLIGHT_KNOTS free in pitch, 0 on the gantry (the closed form's free-pitch
    landing is 2.7-20 deg more pitched in the simulator than it says). Its first
    min(10, flight_knots // 2) knots are the release (`Flight.release_knots`, up to 0.2 s),
    and a leg's velocity changes by at most 10 rad/s a step (`Flight.max_velocity_step_rad_s`):
    at 50 knots a simulator tracking the flight from the OCP's take-off lands within 0.22 % of
    its distance and 0.05-1.1 deg of its pitch, 1.9 deg on the Mars free angle
    (problems/forward_jump.py's optima; the 30-knot flight without them: 0.1-15 deg).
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
    bound caps the push: 2.46 m on Mars) and solves from a cold start on Earth and Mars at
    40-80 knots (`python problems/jump_and_land.py`, 60 knots: Mars 3.979 m in 188 iterations,
    3.0 s); replayed on the simulator's compliant paw it reaches 0.4-0.9 % below the OCP's apex
    but rests 0.6 mm (Mars) / 2.1 mm (Earth) lower, the paw's static compression (the OCP's
    landing is rigid), where the rigid push's replay on its own paw rests within 0.2 mm: the
    rigid paw stays the default. (The cold compliant Mars solves that ended
    Infeasible_Problem_Detected at 30-80 knots stalled on the landing's rest knot, whose
    position rows repeated knot N-1's: `transcription.schemes.implicit_euler_dynamics(at_rest=True)`.)"""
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
    """The problems to solve in turn, each warm-starting the next, the last being `problem`
    (solved from a cold start when there is only it). A lean finer than LEAN_KNOTS is first
    solved at LEAN_KNOTS and then refined from there (`JumpTranscription.lean_refined_x`; no
    design variables): cold at 80 lean knots the Mars 30 deg jump free in pitch (flight
    transcribed) took 258 iterations (12.4 s) to an optimum 0.25 % shorter, refined 138 + 70
    (7.8 s) to the 40-knot one. A lean band tighter than the gantry's
    is first solved at the gantry's (a cold start at a quarter of the weight hits the iteration
    limit on the Mars forward jump free in pitch); a free take-off angle first at the paper's
    30 deg (a feasible point of the free-angle problem: its optimum is at least as long). A
    forward jump whose flight is transcribed solves cold, at its own band and angle: the four
    of problems/forward_jump.py at 40 lean knots in 83-138 iterations (2.6-5.0 s; at
    19de71b, with IPOPT's monotone barrier, 139-363), where the closed-form optimum's seed
    (`JumpTranscription.set_flight_seed`, `solve(flight_seed=)`) reached the monotone
    barrier's optima in 315-543 (now Mars 30 deg is 0.26 % longer cold; on the Mars free
    angle the seeded optimum is 0.006 % longer). A rigid-paw jump-and-land is
    seeded by its closed-form twin (Earth, Mars, 30 knots, calibrated losses: 1.6883 /
    3.9978 m in 0.5-0.6 s for both solves, where `problem` alone takes 0.8-1.0 s and stops
    lower, at 1.6882 / 3.9721 m). A compliant-paw jump-and-land starts cold: it reaches the
    seeded optimum at 40-50 knots and a higher one at 60-80 (on Mars the closed-form twin, and
    so the seeded solve, stops 1.3-2.5 cm lower), in 1.2-3.3 s at 40-60 knots (Earth seeded:
    slower, 1.7-3.5 s)."""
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
