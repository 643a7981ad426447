"""The design space of the paper's grid search: 5-bar link lengths and knee-spring stiffness.

A `Design` is one leg geometry plus one spring; a `GridSpec` enumerates designs in a fixed
order (l1 outer, then l3, then k innermost), the order of every output file.

Layouts:

* ``symmetric`` (the paper's diamond): l2 = l1 and l4 = l3.
* ``parallel`` (non-symmetric, SpaceBok-like; our definition, the authors' files are not
  available offline): the rear chain has a short thigh l2 = r * l1 and a long calf
  l4 = l3 + (1 - r) * l1, so both chains reach the same length l1 + l3 when straight down and
  the leg is the same size as the symmetric one with the same (l1, l3). r is
  `rear_thigh_ratio` (0.5 by default).

Mass model (the same for grid and co-design): :class:`trajopt.model.olympus.MassModel` with
`mass_per_length_scaling=True`: thigh and calf-tube masses scale linearly with their length
from the reference design (0.20 kg per 0.18 m thigh, 0.10 kg per 0.30 m calf tube), their
inertias are those of tubes of the new length; springs (0.07 kg) and paw (0.05 kg) are fixed;
the hip housing takes the remainder so every leg stays 3.3 kg and the biped 7.9 kg, as in the
paper's table, which fixes the leg mass while the lengths vary.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from trajopt.model.olympus import LegGeometry, OlympusParams, SpringModel

LAYOUTS = ("symmetric", "parallel")
MAX_SWEEP_VALUES = 1000  # per sweep (the paper's: 41, 61, 5)
MAX_DESIGNS = 100_000  # per grid (the paper's 12,505): larger grids are refused, not run for days


@dataclass(frozen=True)
class Design:
    """One design point: 5-bar lengths (m) and the equivalent knee-spring stiffness (N/m)."""

    l0_m: float
    l1_m: float
    l2_m: float
    l3_m: float
    l4_m: float
    k_n_per_m: float
    layout: str = "symmetric"

    @property
    def key(self) -> tuple[str, ...]:
        """Canonical text key (0.1 mm, 0.1 N/m): the identity of a row in the result files."""
        return design_key(self)

    @property
    def ratio(self) -> float:
        """Thigh-to-calf ratio l1 / l3 (the paper's ~0.63)."""
        return self.l1_m / self.l3_m

    def as_dict(self) -> dict:
        return asdict(self)


KEY_COLUMNS = ("layout", "l0_m", "l1_m", "l2_m", "l3_m", "l4_m", "k_n_per_m")


def _len(x: float) -> str:
    return f"{x:.4f}"


def design_key(d: Design) -> tuple[str, ...]:
    return (
        d.layout,
        _len(d.l0_m),
        _len(d.l1_m),
        _len(d.l2_m),
        _len(d.l3_m),
        _len(d.l4_m),
        f"{d.k_n_per_m:.1f}",
    )


@dataclass(frozen=True)
class Sweep:
    """A closed range start..stop in steps of `step` (stop must lie on the grid)."""

    start: float
    stop: float
    step: float

    def values(self, name: str) -> list[float]:
        for label, v in (("start", self.start), ("stop", self.stop), ("step", self.step)):
            if not math.isfinite(v):
                raise ValueError(f"{name} {label} must be finite, got {v}")
        if self.stop < self.start:
            raise ValueError(f"{name}: stop {self.stop} must be >= start {self.start}")
        if self.stop == self.start:
            return [self.start]
        if self.step <= 0.0:
            raise ValueError(f"{name}: step must be > 0, got {self.step}")
        n = (self.stop - self.start) / self.step
        if n + 1 > MAX_SWEEP_VALUES:
            raise ValueError(
                f"{name}: {self.start}..{self.stop} in steps of {self.step} has {n + 1:.0f} "
                f"values, more than {MAX_SWEEP_VALUES} (a larger step)"
            )
        if abs(n - round(n)) > 1e-6:
            raise ValueError(
                f"{name}: stop {self.stop} is not start {self.start} plus a whole number of"
                f" steps {self.step}"
            )
        return [round(self.start + i * self.step, 9) for i in range(int(round(n)) + 1)]


@dataclass(frozen=True)
class GridSpec:
    """The grid: thigh l1, calf l3 and stiffness k sweeps, motor spacing l0 and the layout.

    Defaults are the paper's 41 x 61 x 5 = 12,505 designs.
    """

    l1: Sweep = Sweep(0.10, 0.30, 0.005)
    l3: Sweep = Sweep(0.15, 0.45, 0.005)
    k: Sweep = Sweep(600.0, 1000.0, 100.0)
    l0_m: float = 0.09
    layout: str = "symmetric"
    rear_thigh_ratio: float = 0.5  # parallel layout only: l2 = r * l1

    def __post_init__(self) -> None:
        if self.layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {LAYOUTS}, got {self.layout!r}")
        if not (0.0 < self.rear_thigh_ratio < 1.0):
            raise ValueError(f"rear_thigh_ratio must be in (0, 1), got {self.rear_thigh_ratio}")
        if not (0.0 < self.l0_m < 1.0):
            raise ValueError(f"l0_m must be in (0, 1) m, got {self.l0_m}")
        for name, sweep, lo, hi in (
            ("l1", self.l1, 0.01, 1.0),
            ("l3", self.l3, 0.01, 1.5),
            ("k", self.k, 0.0, 1e5),
        ):
            vals = sweep.values(name)
            if vals[0] < lo or vals[-1] > hi:
                raise ValueError(
                    f"{name} range must lie in [{lo}, {hi}], got {vals[0]}..{vals[-1]}"
                )
        n_designs = math.prod(self.shape())
        if n_designs > MAX_DESIGNS:
            raise ValueError(f"the grid has {n_designs} designs, more than {MAX_DESIGNS}")

    def designs(self) -> list[Design]:
        """All designs, l1 outermost, k innermost (the order of the result files)."""
        out = []
        for l1 in self.l1.values("l1"):
            for l3 in self.l3.values("l3"):
                for k in self.k.values("k"):
                    out.append(
                        make_design(l1, l3, k, self.l0_m, self.layout, self.rear_thigh_ratio)
                    )
        return out

    def shape(self) -> tuple[int, int, int]:
        return (len(self.l1.values("l1")), len(self.l3.values("l3")), len(self.k.values("k")))

    def as_dict(self) -> dict:
        return asdict(self)


def make_design(
    l1_m: float,
    l3_m: float,
    k_n_per_m: float,
    l0_m: float = 0.09,
    layout: str = "symmetric",
    rear_thigh_ratio: float = 0.5,
) -> Design:
    """The design with front thigh l1 and front calf l3 in `layout` (see the module doc)."""
    if layout == "symmetric":
        l2, l4 = l1_m, l3_m
    elif layout == "parallel":
        l2 = round(rear_thigh_ratio * l1_m, 9)
        l4 = round(l3_m + l1_m - l2, 9)
    else:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    return Design(l0_m, l1_m, l2, l3_m, l4, k_n_per_m, layout)


def design_params(
    design: Design,
    base: OlympusParams | None = None,
    spring_natural_length_m: float | None = None,
) -> OlympusParams:
    """OlympusParams of `design`: the biped on the vertical rail with locked hips by default.

    The spring's natural length is `spring_natural_length_m` for every design, or with None
    `base`'s rule (default: the knee distance at the nominal 17.5 deg of this design, so the
    spring engages at nominal for every design); the mass model scales link masses with
    length (module doc).
    """
    base = base or OlympusParams(base="rail", lock_hips=True)
    geometry = LegGeometry(design.l0_m, design.l1_m, design.l2_m, design.l3_m, design.l4_m)
    spring = SpringModel(
        stiffness_n_per_m=design.k_n_per_m,
        natural_length_m=(
            base.spring.natural_length_m
            if spring_natural_length_m is None
            else float(spring_natural_length_m)
        ),
        damping_ns_per_m=base.spring.damping_ns_per_m,
        nominal_theta_deg=base.spring.nominal_theta_deg,
    )
    if not base.mass.mass_per_length_scaling:
        raise ValueError("design studies need MassModel(mass_per_length_scaling=True)")
    return base.with_(geometry=geometry, spring=spring)
