"""Contact phases and the sequences jumps are made of.

A problem is a list of `ContactPhase`s, each naming its active contacts (all, a subset, none).
A phase's knots and largest duration bound its step, which must resolve the motion in it: a
fast push needs steps of a few ms, while a slow phase (`max_joint_accel`: a squat, a flight
that only holds the legs) can take long steps at no loss of accuracy.
Transitions follow from consecutive contact sets: a contact that is active in one phase and not
in the next lifts off (its force is zero over the phase's last interval), one that
becomes active touches down through a plastic impact (an impulse through the closures and every
contact of the new phase that makes their velocities zero). Each phase's duration is a decision
variable within its bounds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class ContactPhase:
    """A time interval with a fixed set of active contacts (by `Contact.name`)."""

    name: str
    contacts: tuple[str, ...]
    knots: int = 30
    min_duration_s: float = 0.05
    max_duration_s: float = 1.0
    max_joint_accel: float | None = None  # rad/s^2 (m/s^2) of every non-base joint: slow
    max_joint_speed: float | None = None  # rad/s (m/s) of every non-base joint: quasi-static

    def __post_init__(self) -> None:
        if self.knots < 2:
            raise ValueError(f"phase {self.name!r}: knots must be >= 2, got {self.knots}")
        if not 0.0 < self.min_duration_s <= self.max_duration_s:
            raise ValueError(
                f"phase {self.name!r}: durations must satisfy 0 < min <= max, got "
                f"[{self.min_duration_s}, {self.max_duration_s}] s"
            )
        for key in ("max_joint_accel", "max_joint_speed"):
            value = getattr(self, key)
            if value is not None and not value > 0.0:
                raise ValueError(f"phase {self.name!r}: {key} must be > 0, got {value}")

    @property
    def max_step_s(self) -> float:
        return self.max_duration_s / self.knots

    @property
    def flight(self) -> bool:
        return not self.contacts


def touchdowns(phases: Sequence[ContactPhase]) -> list[tuple[int, tuple[str, ...]]]:
    """(phase index, contacts that become active at its start) for every touchdown."""
    out = []
    for i in range(1, len(phases)):
        new = tuple(c for c in phases[i].contacts if c not in phases[i - 1].contacts)
        if new:
            out.append((i, new))
    return out


def check_sequence(phases: Sequence[ContactPhase], contact_names: Sequence[str]) -> None:
    """Raise ValueError naming the phase and contact a sequence cannot be solved with."""
    if not phases:
        raise ValueError("a problem needs at least one phase")
    if phases[0].flight:
        raise ValueError(f"the first phase {phases[0].name!r} must be on the ground (a push)")
    names = set(contact_names)
    for ph in phases:
        unknown = sorted(set(ph.contacts) - names)
        if unknown:
            raise ValueError(
                f"phase {ph.name!r}: contact(s) {unknown} not on the robot (it has {sorted(names)})"
            )
    seen = set()
    for ph in phases:
        if ph.name in seen:
            raise ValueError(f"two phases are named {ph.name!r}")
        seen.add(ph.name)


def bound(rear: Sequence[str], front: Sequence[str], strides: int, knots: int = 15,
          max_phase_s: float = 0.6, flight_accel: float | None = None,
          max_stand_s: float = 1.0) -> list[ContactPhase]:
    """A bound: rear pair, flight, front pair, flight, ... for `strides` strides, from a stance
    on all contacts and back to it; `flight_accel`: the flights' bound on the legs'
    accelerations (rad/s^2); `max_stand_s`: the longest stance on all contacts at either end,
    whose steps must resolve the springs (1 s on 6 knots: one stride's least-copper-loss
    bound left 1.2 J of its 7 J of motor work unexplained by the energy audit, most of it in
    the start; bounding the legs' accelerations there instead did not help)."""
    everyone = (*rear, *front)
    phases = [ContactPhase("start", everyone, knots, 0.1, max_stand_s)]
    for i in range(strides):
        k = i + 1
        phases += [
            ContactPhase(f"rear_{k}", tuple(rear), knots, 0.03, max_phase_s),
            ContactPhase(f"gather_{k}", (), knots, 0.02, max_phase_s, flight_accel),
            ContactPhase(f"front_{k}", tuple(front), knots, 0.03, max_phase_s),
            ContactPhase(f"extend_{k}", (), knots, 0.02, max_phase_s, flight_accel),
        ]
    phases.append(ContactPhase("end", everyone, knots, 0.1, max_stand_s))
    return phases
