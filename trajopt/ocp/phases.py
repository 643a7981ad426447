"""The phases of a jump as objects: stance (pushing), flight, landing (touchdown, then rest).

A phase says which paws touch the ground, how many knots it has and the bounds on its
duration, which is a decision variable. A `JumpProblem` is a sequence of them:
``Stance() -> Flight()`` is a jump; ``Stance() -> Flight(knots=20) -> Landing()`` a jump and land.
"""

from __future__ import annotations

from dataclasses import dataclass


def _check_common(name: str, knots: int, duration_s: tuple[float, float], min_knots: int) -> None:
    if int(knots) != knots or knots < min_knots:
        raise ValueError(f"{name}: knots must be an integer >= {min_knots}, got {knots}")
    lo, hi = duration_s
    if not (0.0 < lo <= hi < 100.0):
        raise ValueError(
            f"{name}: duration_s must satisfy 0 < min <= max < 100 s, got ({lo}, {hi})"
        )


def _check_sub_grid(phase, what: str, kind: str, knots: int, duration_s) -> None:
    """A phase's first `knots` steps on their own grid (a stance's lean, a flight's release):
    an integer in [0, phase knots - 4], durations valid and the shortest below the phase's
    longest."""
    top = max(0, phase.knots - 4)
    if int(knots) != knots or not (0 <= knots <= top):
        raise ValueError(
            f"{phase.name}: {what}_knots must be an integer in [0, knots - 4] = [0, {top}], "
            f"got {knots}"
        )
    if knots:
        _check_common(f"{phase.name} {what}", knots, duration_s, 1)
        if duration_s[0] >= phase.duration_s[1]:
            raise ValueError(
                f"{phase.name}: the shortest {what} {duration_s[0]} s must be below the longest "
                f"{kind} {phase.duration_s[1]} s"
            )


@dataclass(frozen=True)
class Stance:
    """Paws `contacts` (None: every paw) fixed on the ground while the motors push.

    The phase ends at lift-off: the normal force of every paw is zero at its last knot.

    `lean_knots` > 0 splits the stance in two time grids: the first `lean_knots` steps are the
    lean (the slow motion over the paw before a forward push, duration within
    `lean_duration_s`, its own step), the other `knots - lean_knots` the push. With the
    compliant paw the push resolves the paw's contact mode and the lean holds the paw where it
    stands (compressed by the weight, as the simulator's paw under a slowly varying load): a
    long lean then costs a few knots instead of hundreds of 2 ms steps (with the rigid paw the
    lean is only a second grid). Holding the paw is
    the simulator's paw while the load stays near the standing one: the lean's paw force stays
    within `lean_load_fraction` of the weight per paw of its standing value (normal and
    tangential), so the held paw is off the compliant one by at most that share of the static
    compression (the push, not the lean, does the pushing). And the lean is slow: every
    coordinate's acceleration at its knots, the junction with the push included, stays within
    `lean_max_accel` (rad/s^2 or m/s^2), so its long steps resolve its motion and the push's
    fast start happens on the push's grid (a velocity jump hidden in the junction's long
    half step is a motion the simulator cannot follow).
    """

    knots: int = 40
    duration_s: tuple[float, float] = (0.05, 0.8)
    contacts: tuple[str, ...] | None = None
    name: str = "stance"
    lean_knots: int = 0
    lean_duration_s: tuple[float, float] = (0.02, 1.0)
    lean_load_fraction: float = 0.5
    lean_max_accel: float = 50.0

    def __post_init__(self) -> None:
        _check_common(self.name, self.knots, self.duration_s, 4)
        _check_sub_grid(self, "lean", "stance", self.lean_knots, self.lean_duration_s)
        if not (0.0 < self.lean_load_fraction <= 1.0):
            raise ValueError(
                f"{self.name}: lean_load_fraction must be in (0, 1], got {self.lean_load_fraction}"
            )
        if not (0.0 < self.lean_max_accel < 1e4):
            raise ValueError(
                f"{self.name}: lean_max_accel must be in (0, 1e4) rad/s^2, got "
                f"{self.lean_max_accel}"
            )

    @property
    def push_knots(self) -> int:
        return self.knots - self.lean_knots


@dataclass(frozen=True)
class Flight:
    """No contact. `knots = 0`: closed-form ballistic flight to the apex (the COM is ballistic,
    the legs reach the apex posture); `knots > 0`: transcribed flight ending at touchdown
    (a paw reaches the ground), needed before a `Landing`.

    A transcribed flight that ends the jump (RATTLE) can resolve the legs' motion:
    `release_knots` > 0 gives its first steps their own grid (duration within
    `release_duration_s`), where the legs leave their take-off speed (tens of rad/s, stopped
    by the torque limit in a few tens of ms); `max_velocity_step_rad_s` bounds the change of
    every leg coordinate's velocity from one step to the next, so that each grid resolves the
    motion it carries. Unresolved, the optimiser swung the legs at the grid's own frequency
    (alternating chords, the body pitching back and forth with them) and a simulator tracking
    that flight landed far off its pitch."""

    knots: int = 0
    duration_s: tuple[float, float] = (0.05, 4.0)
    name: str = "flight"
    release_knots: int = 0
    release_duration_s: tuple[float, float] = (0.02, 0.2)
    max_velocity_step_rad_s: float | None = None

    def __post_init__(self) -> None:
        _check_common(self.name, self.knots if self.knots else 4, self.duration_s, 4)
        _check_sub_grid(self, "release", "flight", self.release_knots, self.release_duration_s)
        if self.max_velocity_step_rad_s is not None and not (
            0.0 < self.max_velocity_step_rad_s < 1e3
        ):
            raise ValueError(
                f"{self.name}: max_velocity_step_rad_s must be in (0, 1e3) rad/s or None, got "
                f"{self.max_velocity_step_rad_s}"
            )

    @property
    def closed_form(self) -> bool:
        return self.knots == 0


@dataclass(frozen=True)
class Landing:
    """Touchdown through a plastic impulse map (closures and contacts active, the paws stop),
    then stance until the robot is at rest (zero velocity, statically held) at the last knot."""

    knots: int = 30
    duration_s: tuple[float, float] = (0.1, 1.5)
    contacts: tuple[str, ...] | None = None
    name: str = "landing"

    def __post_init__(self) -> None:
        _check_common(self.name, self.knots, self.duration_s, 4)


Phase = Stance | Flight | Landing
