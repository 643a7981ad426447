"""The evaluation interface of design studies: a function of (design, protocol) -> record.

An evaluator returns a dict with the heights in `METRICS` (metres above the ground plane, the
body at its reference on the 5-bar motor axes, the paw at its lowest point), the booleans in
`FLAGS` and `status` ("ok" or the failure's reason), optionally the numbers in `EXTRAS`. A failed design carries NaN, never zero,
in the heights it could not measure. Evaluators are named in `EVALUATORS` so that worker
processes and Dask workers resolve them by name (nothing but names and dataclasses is pickled).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

from trajopt.design.space import Design, design_params
from trajopt.units import gravity_m_s2

METRICS = ("body_max_m", "body_min_m", "body_nominal_m", "paw_max_m", "paw_min_m")
FLAGS = ("squatted", "lifted_off", "landed")
EXTRAS = ("squat_reached_deg", "liftoff_velocity_m_s", "peak_motor_speed_rad_s")  # optional


@dataclass(frozen=True)
class JumpProtocol:
    """The paper's PID jump protocol: squat to `squat_deg`, push back to nominal saturated.

    Defaults: the authors' data (21.6 Nm, 120 deg); the paper's text says 22.5 Nm.
    `spring_natural_length`: the knee spring's natural length in m for every design (default
    0.2, the paper's text: "the spring natural length is set to 200 mm"), or "nominal": each
    design's knee distance at `nominal_deg`, so the spring engages at nominal for every design
    (the two coincide at l1 = 0.18). `housing_contact`: the motor housings and the body meet
    the ground (a deep squat sits on them), as the real robot would.
    """

    gravity: str = "earth"  # earth | mars | moon | a number in m/s^2
    torque_limit_nm: float = 21.6
    squat_deg: float = 120.0
    nominal_deg: float = 17.5
    loss_model: str = "default"  # simulator losses: default | calibrated (trajopt/sim/loss_fit.json)
    spring_natural_length: float | str = 0.2  # m, or "nominal"
    housing_contact: bool = True

    def __post_init__(self) -> None:
        length = self.spring_natural_length
        if isinstance(length, str) and length != "nominal":
            try:
                object.__setattr__(self, "spring_natural_length", float(length))
            except ValueError:
                raise ValueError(
                    f"spring_natural_length must be a length in m or 'nominal', got {length!r}"
                ) from None
        length = self.spring_natural_length
        if length != "nominal" and not (0.0 < length < 1.0):
            raise ValueError(f"spring_natural_length must be in (0, 1) m, got {length}")
        gravity_m_s2(self.gravity)  # validates
        if not (0.0 < self.torque_limit_nm <= 24.8):
            raise ValueError(
                f"torque_limit_nm must be in (0, 24.8] Nm (AK70-10 peak), got {self.torque_limit_nm}"
            )
        if not (self.nominal_deg < self.squat_deg < 180.0):
            raise ValueError(
                f"squat_deg must be in ({self.nominal_deg}, 180) deg, got {self.squat_deg}"
            )
        if self.loss_model not in ("default", "calibrated"):
            raise ValueError(f"loss_model must be default or calibrated, got {self.loss_model!r}")
        if not (0.0 <= self.nominal_deg < 90.0):
            raise ValueError(f"nominal_deg must be in [0, 90) deg, got {self.nominal_deg}")

    @property
    def gravity_m_s2(self) -> float:
        return gravity_m_s2(self.gravity)

    @property
    def gravity_name(self) -> str:
        g = str(self.gravity).strip().lower()
        return g if g.isalpha() else f"g{self.gravity_m_s2:g}"

    @property
    def spring_natural_length_m(self) -> float | None:
        """The fixed natural length, or None for the nominal rule."""
        length = self.spring_natural_length
        return None if length == "nominal" else float(length)

    def robot_params(self, design: Design):
        """OlympusParams of `design` under this protocol's spring rule (see `design_params`)."""
        return design_params(design, spring_natural_length_m=self.spring_natural_length_m)

    def as_dict(self) -> dict:
        return asdict(self)


Evaluator = Callable[[Design, JumpProtocol], dict]

EVALUATORS = {
    "sim": "trajopt.design.sim_jump:simulated_jump",
    "energy-bound": "trajopt.design.energy_bound:energy_bound_jump",
    "ocp": "trajopt.design.ocp_grid:ocp_design_jump",
}


def resolve_evaluator(name: str) -> Evaluator:
    """The evaluator registered as `name` (see `EVALUATORS`)."""
    if name not in EVALUATORS:
        raise ValueError(f"unknown evaluator {name!r}: use one of {sorted(EVALUATORS)}")
    module, func = EVALUATORS[name].split(":")
    return getattr(importlib.import_module(module), func)


def failed(status: str, **known) -> dict:
    """A record of a design that failed for `status`; unknown heights are NaN."""
    rec = {m: math.nan for m in METRICS}
    rec.update({f: False for f in FLAGS})
    rec.update(known)
    rec["status"] = status
    return rec


def check_record(rec: dict) -> dict:
    """Complete and validate an evaluator's record (missing keys are a bug, named)."""
    missing = [k for k in (*METRICS, *FLAGS, "status") if k not in rec]
    if missing:
        raise KeyError(f"evaluator record lacks {missing}")
    status = str(rec["status"])
    if not status or "," in status or "\n" in status:
        raise ValueError(f"status must be one word without commas or newlines, got {status!r}")
    out = {m: float(rec[m]) for m in METRICS}
    out.update({f: bool(rec[f]) for f in FLAGS})
    out.update({e: float(rec.get(e, math.nan)) for e in EXTRAS})
    out["status"] = status
    if status == "ok":
        bad = [m for m in METRICS if not math.isfinite(out[m])]
        if bad:
            raise ValueError(f"record with status ok has non-finite {bad}")
    out["jump_height_m"] = out["body_max_m"] - out["body_nominal_m"]
    if status in ("ok", "partial_squat") and out["jump_height_m"] <= 0.0:
        # A hop out of the squat that never gets back to the standing height is no jump (the
        # paper: a squat "that inhibits the motors' ability to revert to a standing position").
        out["status"] = "apex_below_nominal"
    return out
