"""Compliant paw-ground contact: unilateral Hunt-Crossley normal force, elasto-plastic friction.

The paper's Simscape model allowed "virtual ground penetration" for the compliant TPU paw; we
do the same. Ground is the plane z = 0 of the world; the paw is a sphere of radius r centred
at the paw point, so the penetration is delta = r - z_paw.

Normal force (Hunt-Crossley with exponent 1): f_n = max(0, k delta (1 + alpha d(delta)/dt))
for delta > 0, else 0. It is continuous at touchdown (no force jump), never negative (the
clip: a paw leaving faster than 1 / alpha lets go instead of pulling), and its damping grows
with penetration, so a landing dissipates without the sticky pull of a Kelvin-Voigt law.

Friction (Coulomb, regularised elasto-plastically): a tangential spring-damper (the paw's
shear compliance) anchored where the paw first touched, f_t = -k_t (x - x_anchor) - c_t v_t,
limited to |f_t| <= mu f_n; when the limit is reached the anchor slides with the paw (slip).
Unlike a tanh(v / eps) law this stays explicit-integrator friendly: the light "paw sliding
under the body" mode of the 5-bar (~0.1 kg) would need microsecond steps with a stiff tanh.

The laws take an array module `xp` (Python floats by default, casadi for the compiled
simulator; see :mod:`trajopt.scalar_math`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from trajopt.scalar_math import SCALAR_MATH


@dataclass(frozen=True)
class ContactModel:
    """Paw-ground contact parameters (per paw)."""

    stiffness_n_per_m: float = 2.0e4  # TPU 95A paw: ~2 mm under the standing weight
    hunt_crossley_s_per_m: float = 5.0  # damping rate alpha; landing restitution ~0.1
    friction_coefficient: float = 0.8  # TPU on concrete/floor (typical 0.7-1.0)
    tangential_stiffness_n_per_m: float = 2.0e4  # shear compliance of the paw
    tangential_damping_ns_per_m: float = 50.0
    max_penetration_m: float = 0.03  # beyond this the run raises (twice the paw radius)

    def __post_init__(self) -> None:
        for name in (
            "stiffness_n_per_m",
            "friction_coefficient",
            "tangential_stiffness_n_per_m",
            "max_penetration_m",
        ):
            value = getattr(self, name)
            if not value > 0.0:
                raise ValueError(f"ContactModel.{name} must be > 0, got {value}")
        for name in ("hunt_crossley_s_per_m", "tangential_damping_ns_per_m"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"ContactModel.{name} must be >= 0, got {getattr(self, name)}")


def normal_force(
    model: ContactModel, penetration_m, penetration_rate_m_s, xp: Any = SCALAR_MATH
) -> Any:
    """Hunt-Crossley normal force (N, >= 0) for penetration delta and its rate."""
    f = (
        model.stiffness_n_per_m
        * xp.fmax(penetration_m, 0.0)
        * (1.0 + model.hunt_crossley_s_per_m * penetration_rate_m_s)
    )
    return xp.fmax(0.0, f)


def friction_force(
    model: ContactModel, normal_n, slide_m, slide_rate_m_s, xp: Any = SCALAR_MATH
) -> tuple[Any, Any]:
    """Tangential force (N) along one ground axis and whether the paw slips.

    `slide_m` is the paw's tangential displacement from its stick anchor.
    """
    f = -model.tangential_stiffness_n_per_m * slide_m - model.tangential_damping_ns_per_m * (
        slide_rate_m_s
    )
    bound = model.friction_coefficient * normal_n
    return xp.fmin(xp.fmax(f, -bound), bound), xp.fabs(f) > bound


def anchor_after_slip(model: ContactModel, normal_n, paw_m, anchor_m, xp: Any = SCALAR_MATH) -> Any:
    """Anchor position after a step: moved so the tangential spring alone sits at mu f_n."""
    reach = model.friction_coefficient * normal_n / model.tangential_stiffness_n_per_m
    slide = paw_m - anchor_m
    return xp.if_else(
        slide > reach, paw_m - reach, xp.if_else(slide < -reach, paw_m + reach, anchor_m)
    )
