"""Where the robot loses energy: joint friction and damping, and the paw's contact compliance.

One `LossModel` describes these for the simulator and the OCP alike, so both see the same
robot. The paper gives no values ("tuned to match the experiments"); the calibrated model is
fitted by :mod:`trajopt.sim.calibration` to the paper's four experiments and stored in
``trajopt/sim/loss_fit.json``; :meth:`LossModel.calibrated` loads it (and raises if it is missing:
no silent fallback to defaults).

Joint friction on each motor and knee joint: tau_f = -(b v + tau_c tanh(v / v_eps)). The
Coulomb part is regularised over `coulomb_velocity_rad_s` (documented, not a stiff sign): at
lower speeds it acts as viscous damping tau_c / v_eps.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from trajopt.jsonfile import read_json
from trajopt.sim.contact import ContactModel

LOSS_FIT_FILE = Path(__file__).with_name("loss_fit.json")  # package data, written by the fit


@dataclass(frozen=True)
class LossModel:
    """Joint friction/damping (motors and knees) and paw contact (see module docstring)."""

    motor_damping_nms_per_rad: float = 0.0
    motor_friction_nm: float = 0.0
    knee_damping_nms_per_rad: float = 0.1  # authors' later simulators
    knee_friction_nm: float = 0.0
    coulomb_velocity_rad_s: float = 0.2
    contact: ContactModel = field(default_factory=ContactModel)

    def __post_init__(self) -> None:
        for name in (
            "motor_damping_nms_per_rad",
            "motor_friction_nm",
            "knee_damping_nms_per_rad",
            "knee_friction_nm",
        ):
            value = getattr(self, name)
            if not value >= 0.0:
                raise ValueError(f"LossModel.{name} must be >= 0, got {value}")
        if not self.coulomb_velocity_rad_s > 0.0:
            raise ValueError(
                f"LossModel.coulomb_velocity_rad_s must be > 0, got {self.coulomb_velocity_rad_s}"
            )

    def with_(self, **changes) -> LossModel:
        """A copy with fields changed; `contact_<field>` names change the contact model."""
        contact = {k[len("contact_") :]: v for k, v in changes.items() if k.startswith("contact_")}
        own = {k: v for k, v in changes.items() if not k.startswith("contact_")}
        if contact:
            own["contact"] = replace(self.contact, **contact)
        return replace(self, **own)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> LossModel:
        data = dict(data)
        contact = ContactModel(**data.pop("contact", {}))
        known = set(cls.__dataclass_fields__)
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"LossModel: unknown fields {sorted(unknown)}")
        return cls(contact=contact, **data)

    @classmethod
    def frictionless(cls) -> LossModel:
        """No joint losses and an undamped contact (energy checks)."""
        return cls(
            knee_damping_nms_per_rad=0.0,
            contact=ContactModel(hunt_crossley_s_per_m=0.0, tangential_damping_ns_per_m=0.0),
        )

    @classmethod
    def calibrated(cls, path: str | Path = LOSS_FIT_FILE) -> LossModel:
        """The model fitted to the paper's experiments (``trajopt/sim/loss_fit.json``)."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(
                f"{path}: no calibrated loss model; run `python problems/paper_reproduction.py "
                "--fit` to produce it"
            )
        data = read_json(path)
        if "loss_model" not in data:
            raise ValueError(f"{path}: no 'loss_model' entry")
        return cls.from_dict(data["loss_model"])


def near_rigid_paw(loss: LossModel, stiffness_n_per_m: float = 1e6) -> LossModel:
    """`loss` with a near-rigid paw contact: the own contact model of a rigid-contact OCP,
    so a replay on it checks that transcription."""
    return loss.with_(
        contact_stiffness_n_per_m=stiffness_n_per_m,
        contact_tangential_stiffness_n_per_m=stiffness_n_per_m,
        contact_tangential_damping_ns_per_m=2500.0 * stiffness_n_per_m / 1e6,
    )
