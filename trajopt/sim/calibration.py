"""Least-squares fit of the unknown loss parameters to the paper's four jump experiments.

The paper tuned "joint friction and motor damping" of its Simscape model until it matched
its experiments and gives no values; we do the same, openly: at most three LossModel fields
(`FIT_PARAMETERS`) are fitted, with the protocol's PID gains fixed (`PAPER_GAINS`: kp 85 Nm/rad,
kd 2 Nms/rad, ki 400 Nm/(rad s)), by
``scipy.optimize.least_squares`` on the relative errors of the body apex heights of the four
experiments (biped on the vertical rail, hips locked, k = 435 N/m; run on the equivalent
one-leg rig). A fit that does not converge raises; it is never saved as a calibration.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from trajopt.sim.controllers import PAPER_GAINS
from trajopt.sim.losses import LOSS_FIT_FILE, LossModel
from trajopt.sim.protocol import paper_params, simulate_paper_jump
from trajopt.trajectory import provenance


@dataclass(frozen=True)
class Experiment:
    """One of the paper's measured jumps (Earth, rail-free, k = 435 N/m equivalent)."""

    torque_limit_nm: float
    squat_deg: float
    apex_body_height_m: float
    paw_clearance_m: float | None = None

    @property
    def label(self) -> str:
        return f"[{self.torque_limit_nm:g} Nm, {self.squat_deg:g} deg]"


EXPERIMENTS = (
    Experiment(14.4, 90.0, 0.92),
    Experiment(18.0, 90.0, 1.01),
    Experiment(21.6, 90.0, 1.07),
    Experiment(18.0, 115.0, 1.141, paw_clearance_m=0.70),
)
EXPERIMENT_SPRING_N_PER_M = 435.0
FIT_PARAMETERS = ("motor_damping_nms_per_rad", "motor_friction_nm", "knee_friction_nm")
UPPER_BOUNDS = {"motor_damping_nms_per_rad": 1.0, "motor_friction_nm": 3.0, "knee_friction_nm": 3.0}


class CalibrationError(RuntimeError):
    """The fit did not converge (status and message included)."""


def predict(loss: LossModel, experiments=EXPERIMENTS) -> list[dict]:
    """Simulated metrics of each experiment under `loss` (raises if a run fails)."""
    out = []
    for e in experiments:
        m = simulate_paper_jump(
            paper_params(EXPERIMENT_SPRING_N_PER_M), e.torque_limit_nm, e.squat_deg, "earth", loss
        )
        if not m["ok"]:
            raise CalibrationError(f"experiment {e.label} failed in simulation: {m['failure']}")
        out.append(m)
    return out


def residuals(loss: LossModel, experiments=EXPERIMENTS) -> np.ndarray:
    """Relative apex errors (simulated / measured - 1), one per experiment."""
    sims = predict(loss, experiments)
    return np.array(
        [
            m["apex_body_height_m"] / e.apex_body_height_m - 1.0
            for m, e in zip(sims, experiments, strict=True)
        ]
    )


def fit(
    base: LossModel | None = None,
    parameters: tuple[str, ...] = FIT_PARAMETERS,
    x0: tuple[float, ...] | None = None,
    experiments=EXPERIMENTS,
    verbose: bool = True,
) -> dict:
    """Fit `parameters` (at most 3 LossModel fields) of `base`; returns the fit record."""
    if not 1 <= len(parameters) <= 3:
        raise ValueError(f"fit at most 3 parameters, got {len(parameters)}")
    base = base or LossModel()
    x0 = np.array(x0 if x0 is not None else [0.02] * len(parameters), dtype=float)
    upper = np.array([UPPER_BOUNDS.get(p, 10.0) for p in parameters])
    history = []
    t0 = time.perf_counter()

    def model_at(x) -> LossModel:
        return base.with_(**{p: float(v) for p, v in zip(parameters, x, strict=True)})

    def fun(x):
        r = residuals(model_at(x), experiments)
        history.append((x.tolist(), r.tolist()))
        if verbose:
            vals = ", ".join(f"{p}={v:.4g}" for p, v in zip(parameters, x, strict=True))
            print(f"  fit eval {len(history):3d}: {vals}  rel. errors {np.round(100 * r, 2)} %")
        return r

    res = least_squares(
        fun,
        x0,
        bounds=(np.zeros(len(x0)), upper),
        diff_step=0.05,
        xtol=1e-4,
        ftol=1e-6,
        max_nfev=60,
    )
    if res.status <= 0:
        raise CalibrationError(f"loss fit did not converge: status {res.status}, {res.message}")
    loss = model_at(res.x)
    sims = predict(loss, experiments)
    record = {
        "description": "LossModel fitted to the paper's four experiments (trajopt.sim.calibration)",
        "fitted_parameters": dict(zip(parameters, res.x.tolist(), strict=True)),
        "loss_model": loss.to_dict(),
        "gains": asdict(PAPER_GAINS),
        "spring_n_per_m": EXPERIMENT_SPRING_N_PER_M,
        "experiments": [
            {
                "torque_limit_nm": e.torque_limit_nm,
                "squat_deg": e.squat_deg,
                "paper_apex_body_height_m": e.apex_body_height_m,
                "simulated_apex_body_height_m": m["apex_body_height_m"],
                "relative_error": m["apex_body_height_m"] / e.apex_body_height_m - 1.0,
                "paper_paw_clearance_m": e.paw_clearance_m,
                "simulated_paw_clearance_m": m["paw_clearance_m"],
            }
            for e, m in zip(experiments, sims, strict=True)
        ],
        "solver": {
            "method": "scipy.optimize.least_squares (trf), relative apex errors",
            "status": int(res.status),
            "message": str(res.message),
            "nfev": int(res.nfev),
            "cost": float(res.cost),
            "rms_relative_error": float(np.sqrt(np.mean(res.fun**2))),
            "wall_time_s": time.perf_counter() - t0,
        },
        "provenance": provenance(),
    }
    return record


def write_fit(record: dict, path: str | Path = LOSS_FIT_FILE) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    return path
