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


@dataclass(frozen=True)
class Stance:
    """Paws `contacts` (None: every paw) fixed on the ground while the motors push.

    The phase ends at lift-off: the normal force of every paw is zero at its last knot.
    """

    knots: int = 40
    duration_s: tuple[float, float] = (0.05, 0.8)
    contacts: tuple[str, ...] | None = None
    name: str = "stance"

    def __post_init__(self) -> None:
        _check_common(self.name, self.knots, self.duration_s, 4)


@dataclass(frozen=True)
class Flight:
    """No contact. `knots = 0`: closed-form ballistic flight to the apex (the COM is ballistic,
    the legs reach the apex posture); `knots > 0`: transcribed flight ending at touchdown
    (a paw reaches the ground), needed before a `Landing`."""

    knots: int = 0
    duration_s: tuple[float, float] = (0.05, 4.0)
    name: str = "flight"

    def __post_init__(self) -> None:
        _check_common(self.name, self.knots if self.knots else 4, self.duration_s, 4)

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
