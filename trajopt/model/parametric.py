"""The generated robot's numbers as exact polynomials of its design variables (for co-design).

Co-design puts link lengths and the spring stiffness into the trajectory NLP, so the model's
numbers (joint and frame placements, body inertias, the spring's stiffness and natural
length) must be CasADi expressions of the design vector x. The URDF generator
(:mod:`trajopt.model.olympus`) stays the single source of truth: :class:`ParametricModel`
samples it at random designs in the box, and fits every number of the loaded Pinocchio model
that varies as a polynomial of total degree <= 3 in the (scaled) design variables. This is
exact, not an approximation, for the OLYMPUS generator: lengths enter placements linearly,
link masses scale linearly with length (:class:`~trajopt.model.olympus.MassModel`), so a
body's mass, first moment m c and rotational inertia about its joint origin (tubes:
m (3 r^2 + l^2) / 12 + m d^2, m ~ l) are polynomials of degree 1, 2 and 3, and the natural
length (knee distance at the nominal angle, l0 + (l1 + l2) sin 17.5 deg) is linear. Inertias
are fitted in that origin form because the centre of mass of a composite link is a ratio.

The fit is verified on fresh designs: every number must match the generator to `tolerance`
(relative to its range; the URDF prints 10 significant digits), and everything the fit does
not cover (rotations, joint limits, armature, damping, the structure) must not vary. A
generator change that breaks either raises instead of giving a co-design a wrong robot.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from trajopt.model.olympus import LegGeometry, OlympusParams, build_robot
from trajopt.model.robot import RobotModel, Spring

LENGTHS = ("l0_m", "l1_m", "l2_m", "l3_m", "l4_m")
DESIGN_PARAMETERS = (*LENGTHS, "k_n_per_m")


@dataclass(frozen=True)
class DesignVariables:
    """Which design numbers are decision variables of a co-design, and their box.

    Names are from `DESIGN_PARAMETERS`. With `symmetric` (the paper's diamond) the rear chain
    follows the front one: l2 = l1 and l4 = l3 unless l2 / l4 are variables themselves.
    Defaults: the paper's grid, l1 in [0.10, 0.30] m, l3 in [0.15, 0.45] m, k in [600, 1000].
    """

    names: tuple[str, ...] = ("l1_m", "l3_m", "k_n_per_m")
    lower: tuple[float, ...] = (0.10, 0.15, 600.0)
    upper: tuple[float, ...] = (0.30, 0.45, 1000.0)
    symmetric: bool = True

    def __post_init__(self) -> None:
        unknown = [n for n in self.names if n not in DESIGN_PARAMETERS]
        if unknown:
            raise ValueError(f"unknown design variables {unknown}; allowed: {DESIGN_PARAMETERS}")
        if len(set(self.names)) != len(self.names) or not self.names:
            raise ValueError(f"design variables must be distinct and non-empty, got {self.names}")
        if not (len(self.lower) == len(self.upper) == len(self.names)):
            raise ValueError(
                f"design variables {self.names}: need one lower and one upper bound each, got "
                f"{len(self.lower)} and {len(self.upper)}"
            )
        for name, lo, hi in zip(self.names, self.lower, self.upper, strict=True):
            if not (0.0 < lo < hi and math.isfinite(hi)):
                raise ValueError(f"design variable {name}: bounds must satisfy 0 < {lo} < {hi}")

    @property
    def size(self) -> int:
        return len(self.names)

    def apply(self, params: OlympusParams, x) -> OlympusParams:
        """`params` with the design variables set to the numbers x."""
        x = np.asarray(x, dtype=float).ravel()
        if x.size != self.size:
            raise ValueError(
                f"design vector must have {self.size} entries {self.names}, got {x.size}"
            )
        value = dict(zip(self.names, x.tolist(), strict=True))
        g = params.geometry
        lengths = {n[:2]: value.get(n, getattr(g, n[:2])) for n in LENGTHS}
        if self.symmetric:
            lengths["l2"] = value.get("l2_m", lengths["l1"])
            lengths["l4"] = value.get("l4_m", lengths["l3"])
        spring = params.spring
        if "k_n_per_m" in value:
            spring = replace(spring, stiffness_n_per_m=value["k_n_per_m"])
        return params.with_(geometry=LegGeometry(**lengths), spring=spring)

    def values(self, params: OlympusParams) -> np.ndarray:
        """The design variables' values in `params`."""
        g = params.geometry
        return np.array(
            [
                params.spring.stiffness_n_per_m if n == "k_n_per_m" else getattr(g, n[:2])
                for n in self.names
            ]
        )

    def check_inside(self, x) -> None:
        x = np.asarray(x, dtype=float).ravel()
        for name, lo, hi, xi in zip(self.names, self.lower, self.upper, x, strict=True):
            if not (lo - 1e-12 <= xi <= hi + 1e-12):
                raise ValueError(f"design variable {name} = {xi:g} outside its bounds [{lo}, {hi}]")

    def as_dict(self, x) -> dict[str, float]:
        return dict(zip(self.names, (float(v) for v in np.ravel(x)), strict=True))


def _numbers(robot: RobotModel) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """(numbers the co-design may vary, numbers that must stay fixed) of a loaded robot."""
    m = robot.model
    vary, fixed = {}, {}
    for i in range(1, m.njoints):
        name = m.names[i]
        vary[f"joint/{name}/translation"] = m.jointPlacements[i].translation.copy()
        fixed[f"joint/{name}/rotation"] = m.jointPlacements[i].rotation.copy()
        inertia = m.inertias[i]
        c = inertia.lever
        vary[f"inertia/{name}/mass"] = np.array([inertia.mass])
        vary[f"inertia/{name}/first_moment"] = inertia.mass * c
        vary[f"inertia/{name}/about_origin"] = inertia.inertia + inertia.mass * (
            np.dot(c, c) * np.eye(3) - np.outer(c, c)
        )
    for k, frame in enumerate(m.frames):
        vary[f"frame/{k}/translation"] = frame.placement.translation.copy()
        fixed[f"frame/{k}/rotation"] = frame.placement.rotation.copy()
    for s in robot.springs:
        vary[f"spring/{s.name}/stiffness"] = np.array([s.stiffness_n_per_m])
        vary[f"spring/{s.name}/natural_length"] = np.array([s.natural_length_m])
        fixed[f"spring/{s.name}/damping"] = np.array([s.damping_ns_per_m])
    for attr in ("armature", "damping", "friction", "effortLimit", "velocityLimit"):
        fixed[f"model/{attr}"] = np.asarray(getattr(m, attr), dtype=float).copy()
    fixed["model/limits"] = np.concatenate(
        [np.asarray(m.lowerPositionLimit), np.asarray(m.upperPositionLimit)]
    )
    fixed["model/gravity"] = np.asarray(m.gravity.vector, dtype=float).copy()
    return vary, fixed


def _monomials(n_vars: int, degree: int) -> list[tuple[int, ...]]:
    return [e for e in itertools.product(range(degree + 1), repeat=n_vars) if sum(e) <= degree]


class ParametricModel:
    """A generated robot whose numbers are polynomials of the design vector x (module doc).

    `robot` is the model at `params` (its structure, names and fixed numbers hold for every
    x in the box); `expressions(x)` gives the varying numbers as CasADi expressions of x (SX
    or MX), in the override format of :class:`~trajopt.dynamics.twin.CasadiTwin`.
    """

    def __init__(
        self,
        params: OlympusParams,
        variables: DesignVariables,
        degree: int = 3,
        samples: int | None = None,
        tolerance: float = 1e-6,
        seed: int = 0,
    ) -> None:
        self.params, self.variables, self.degree = params, variables, int(degree)
        self.robot = build_robot(params)
        lo, hi = np.array(variables.lower), np.array(variables.upper)
        self._centre, self._half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        self.exponents = np.array(_monomials(variables.size, self.degree))
        n_mono = len(self.exponents)
        rng = np.random.default_rng(seed)
        n_fit = samples or 2 * n_mono + 4
        x_fit = lo + rng.random((n_fit, variables.size)) * (hi - lo)
        x_check = lo + rng.random((max(8, n_fit // 4), variables.size)) * (hi - lo)
        ref_vary, ref_fixed = _numbers(self.robot)
        fit, check = [self._sample(x, ref_vary, ref_fixed) for x in (x_fit, x_check)]
        keys = list(ref_vary)
        self.keys, self.shapes = keys, {k: ref_vary[k].shape for k in keys}
        ends = np.cumsum([ref_vary[k].size for k in keys])
        self._slices = {
            k: slice(int(e - ref_vary[k].size), int(e)) for k, e in zip(keys, ends, strict=True)
        }
        y = np.stack([np.concatenate([s[k].ravel() for k in keys]) for s in fit])
        basis = self._basis(x_fit)
        coeffs, *_ = np.linalg.lstsq(basis, y, rcond=None)
        y_check = np.stack([np.concatenate([s[k].ravel() for k in keys]) for s in check])
        # Errors relative to each entry's range over the box, floored at 1e-3 of the largest
        # entry of its block: rounding noise in entries that are zero (off-diagonal inertia
        # terms) or nearly constant is not a failure of the fit.
        y_all = np.vstack([y, y_check])
        block = np.concatenate(
            [np.full(ref_vary[k].size, np.abs(y_all[:, self._slices[k]]).max()) for k in keys]
        )
        scale = np.maximum(np.ptp(y_all, axis=0), 1e-3 * block)
        scale = np.maximum(scale, 1e-12)
        error = np.abs(self._basis(x_check) @ coeffs - y_check) / scale
        self.identification_error = float(error.max())
        if self.identification_error > tolerance:
            worst = int(error.max(axis=0).argmax())
            key = next(k for k in keys if self._slices[k].start <= worst < self._slices[k].stop)
            raise ValueError(
                f"{params.name}: {key} is not a polynomial of degree {self.degree} in "
                f"{variables.names} (relative error {self.identification_error:.2e} > "
                f"{tolerance:.0e}); raise `degree` or fix the generator's design dependence"
            )
        coeffs[np.abs(coeffs) < 1e-12 * np.maximum(np.abs(y).max(0), 1e-9)] = 0.0
        self.coefficients = coeffs
        self._varies = np.ptp(y, axis=0) > 1e-12 * np.maximum(np.abs(y).max(0), 1.0)

    def _sample(self, x, ref_vary, ref_fixed) -> list[dict[str, np.ndarray]]:
        out = []
        for xi in x:
            robot = build_robot(self.variables.apply(self.params, xi))
            vary, fixed = _numbers(robot)
            if vary.keys() != ref_vary.keys() or fixed.keys() != ref_fixed.keys():
                raise ValueError(
                    f"{self.params.name}: the model's structure changes with the design"
                )
            for k, v in fixed.items():
                if v.shape != ref_fixed[k].shape or not np.allclose(
                    v, ref_fixed[k], rtol=1e-12, atol=1e-12
                ):
                    raise ValueError(
                        f"{self.params.name}: {k} changes with the design variables "
                        f"{self.variables.names}; co-design only covers placements, inertias "
                        "and the spring"
                    )
            out.append(vary)
        return out

    def _basis(self, x: np.ndarray) -> np.ndarray:
        u = (np.atleast_2d(x) - self._centre) / self._half
        return np.prod(u[:, None, :] ** self.exponents[None, :, :], axis=2)

    def evaluate(self, x) -> dict[str, np.ndarray]:
        """The fitted numbers at design x (numpy), keyed as in `keys`."""
        flat = (self._basis(np.asarray(x, dtype=float)) @ self.coefficients).ravel()
        return self._split(flat)

    def _split(self, flat) -> dict:
        return {key: flat[self._slices[key]] for key in self.keys}

    def expressions(self, x) -> dict:
        """Twin overrides and spring numbers as CasADi expressions of the design vector x.

        Returns {"placements", "frame_placements", "spatial_inertias", "springs"}: joint name
        -> (None, translation), frame id -> (None, translation), joint name -> (mass, h, J),
        and the robot's springs with symbolic stiffness and natural length. Numbers that do not
        vary are constants.
        """
        u = (x - ca.DM(self._centre)) / ca.DM(self._half)
        monos = ca.vertcat(
            *[
                ca.DM(1.0)
                if not any(e)
                else math.prod(u[j] ** int(p) for j, p in enumerate(e) if p)
                for e in self.exponents
            ]
        )
        coeffs = self.coefficients.copy()
        coeffs[:, ~self._varies] = 0.0
        constant = self._basis(self._centre)[0] @ self.coefficients
        flat = ca.mtimes(ca.DM(coeffs).T, monos)
        flat = ca.vertcat(
            *[flat[i] if self._varies[i] else ca.DM(constant[i]) for i in range(flat.numel())]
        )
        parts = self._split(flat)
        placements, frames, inertias = {}, {}, {}
        m = self.robot.model
        for i in range(1, m.njoints):
            name = m.names[i]
            placements[name] = (None, parts[f"joint/{name}/translation"])
            inertias[name] = (
                parts[f"inertia/{name}/mass"],
                parts[f"inertia/{name}/first_moment"],
                ca.reshape(parts[f"inertia/{name}/about_origin"], 3, 3).T,
            )
        for k in range(len(m.frames)):
            frames[k] = (None, parts[f"frame/{k}/translation"])
        springs: list[Spring] = [
            replace(
                s,
                stiffness_n_per_m=parts[f"spring/{s.name}/stiffness"],
                natural_length_m=parts[f"spring/{s.name}/natural_length"],
            )
            for s in self.robot.springs
        ]
        return {
            "placements": placements,
            "frame_placements": frames,
            "spatial_inertias": inertias,
            "springs": springs,
        }


__all__ = ["DESIGN_PARAMETERS", "DesignVariables", "ParametricModel"]
