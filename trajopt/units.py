"""Units and named constants, converted in one place (SI inside, degrees at the edges)."""

from __future__ import annotations

import math

GRAVITY_M_S2 = {"earth": 9.81, "mars": 3.71, "moon": 1.62}
# The gravities trajopt models: from small moons (Enceladus 0.11 m/s^2) to beyond Jupiter
# (24.8); below, a jump's flight lasts minutes (samples, simulated time), above, no leg lifts.
GRAVITY_RANGE_M_S2 = (0.1, 30.0)


def deg(x: float) -> float:
    """Degrees to radians."""
    return math.radians(x)


def to_deg(x: float) -> float:
    """Radians to degrees."""
    return math.degrees(x)


def rpm_to_rad_s(rpm: float) -> float:
    return rpm * 2.0 * math.pi / 60.0


def gravity_m_s2(gravity: str | float) -> float:
    """Resolve `earth`, `mars`, `moon` or a number in GRAVITY_RANGE_M_S2 (m/s^2) to a magnitude."""
    if isinstance(gravity, str):
        key = gravity.strip().lower()
        if key in GRAVITY_M_S2:
            return GRAVITY_M_S2[key]
        try:
            value = float(key)
        except ValueError:
            raise ValueError(
                f"unknown gravity {gravity!r}: use one of {sorted(GRAVITY_M_S2)} or a number in m/s^2"
            ) from None
    else:
        value = float(gravity)
    lo, hi = GRAVITY_RANGE_M_S2
    if not (lo <= value <= hi):  # NaN fails too
        raise ValueError(f"gravity must be in [{lo:g}, {hi:g}] m/s^2, got {value}")
    return value
