"""The robot as every layer sees it: a Pinocchio model plus what URDF cannot say.

`RobotModel` is built only by :func:`trajopt.model.load.load_robot` from a URDF file, so the
simulator, the OCP and the viewer all see the same robot. Following Crocoddyl's split, the
model holds constants; `data` is a Pinocchio data buffer for numerical calls.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class LoopClosure:
    """Two frames whose origins must coincide (the calf tips meeting at the paw).

    `plane_frame` names a frame whose x-z plane contains the closed chain: for a planar
    mechanism only the two in-plane rows of the 3D point constraint are independent, the
    out-of-plane row is identically zero and would make the KKT system singular.
    """

    name: str
    frame1: str
    frame2: str
    type: str = "point"
    plane_frame: str | None = None
    frame1_id: int = -1
    frame2_id: int = -1
    plane_frame_id: int = -1
    joint1_id: int = -1
    joint2_id: int = -1
    placement1: pin.SE3 = field(default_factory=pin.SE3.Identity)
    placement2: pin.SE3 = field(default_factory=pin.SE3.Identity)

    @property
    def rows(self) -> int:
        """Independent constraint rows: 2 for a planar point closure, 3 otherwise."""
        return 2 if self.plane_frame is not None else 3


@dataclass(frozen=True)
class Spring:
    """A linear spring between two frame origins (the cord spring between the knees).

    Tension only: it pulls when longer than `natural_length_m` and is slack when shorter.
    """

    name: str
    frame1: str
    frame2: str
    stiffness_n_per_m: float
    natural_length_m: float
    damping_ns_per_m: float = 0.0
    tension_only: bool = True
    frame1_id: int = -1
    frame2_id: int = -1


@dataclass(frozen=True)
class Actuator:
    """A geared motor driving one joint (output-side quantities unless named `rotor`).

    Torque-speed envelope: full `peak_torque_nm` up to `full_torque_speed_rad_s`, falling
    linearly to zero at `no_load_speed_rad_s` (output side).
    """

    name: str
    joint: str
    peak_torque_nm: float
    gear_ratio: float
    rotor_inertia_kg_m2: float
    full_torque_speed_rad_s: float
    no_load_speed_rad_s: float
    torque_constant_nm_per_a: float | None = None  # None: unknown (no copper losses)
    phase_resistance_ohm: float | None = None
    joint_id: int = -1
    idx_q: int = -1
    idx_v: int = -1

    @property
    def tapered(self) -> bool:
        """True when torque falls linearly above full_torque_speed; False for a hard speed
        limit (no_load_speed == full_torque_speed, what a URDF's <limit velocity> alone says)."""
        return self.no_load_speed_rad_s > self.full_torque_speed_rad_s

    @property
    def armature_kg_m2(self) -> float:
        """Rotor inertia reflected to the output: I_rotor * N^2."""
        return self.rotor_inertia_kg_m2 * self.gear_ratio**2

    def torque_bound(self, speed_rad_s):
        """Largest torque magnitude available at output speed `speed_rad_s` (vectorised)."""
        w = np.abs(np.asarray(speed_rad_s, dtype=float))
        if not self.tapered:
            return np.where(w <= self.no_load_speed_rad_s, self.peak_torque_nm, 0.0)
        taper = (self.no_load_speed_rad_s - w) / (
            self.no_load_speed_rad_s - self.full_torque_speed_rad_s
        )
        return self.peak_torque_nm * np.clip(taper, 0.0, 1.0)


@dataclass(frozen=True)
class Contact:
    """A sphere of `radius_m` centred on `frame` that may touch the ground (a paw, a foot,
    a housing that can hit the ground)."""

    name: str
    frame: str
    radius_m: float
    frame_id: int = -1


@dataclass(frozen=True)
class JointLimit:
    name: str
    lower: float
    upper: float
    velocity: float
    effort: float
    idx_q: int
    idx_v: int


@dataclass
class RobotModel:
    """Everything the layers above need about one robot, from one description file.

    `base_frame` is the body whose height and travel a jump reports; `contacts` the spheres
    that meet the ground; `nominal_posture` joint angles (rad) of a standing robot (others 0,
    passive joints projected onto the closures, see :mod:`trajopt.model.posture`); `legs` the
    closed-form data of 5-bar legs where the description declares them (OLYMPUS's `<paw>`),
    used only to seed closure projections; `warnings` what loading repaired or assumed.
    """

    name: str
    urdf_path: Path | None
    urdf_text: str
    model: pin.Model
    data: pin.Data
    base_type: str
    closures: list[LoopClosure]
    springs: list[Spring]
    actuators: list[Actuator]
    joint_limits: dict[str, JointLimit]
    frames: dict[str, int]
    legs: list[dict]
    parameters: dict
    visual_model: pin.GeometryModel | None = None
    contacts: list[Contact] = field(default_factory=list)
    base_frame: str = "body"
    nominal_posture: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    source_path: Path | None = None  # the file loaded (URDF, side file or MJCF)
    side_file: Path | None = None
    package_dirs: list[Path] = field(default_factory=list)

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def total_mass_kg(self) -> float:
        return float(sum(inertia.mass for inertia in self.model.inertias))

    def constraint_models(
        self, baumgarte_kp: float = 0.0, baumgarte_kd: float = 0.0
    ) -> pin.StdVec_RigidConstraintModel:
        """The loop closures as Pinocchio 4 constraint models (legacy `RigidConstraintModel`).

        Each is a CONTACT_3D between the two closure frames. For a planar 5-bar its
        out-of-plane row is identically zero: solve with a proximal mu > 0
        (`pin.ProximalSettings`), which makes that row harmless, or use the in-plane rows of
        `LoopClosure.rows` as trajopt's own code does (closure residuals, the CasADi twin).
        """
        models = pin.StdVec_RigidConstraintModel()
        for c in self.closures:
            cm = pin.RigidConstraintModel(
                pin.ContactType.CONTACT_3D,
                self.model,
                c.joint1_id,
                c.placement1,
                c.joint2_id,
                c.placement2,
                pin.ReferenceFrame.LOCAL,
            )
            cm.name = c.name
            cm.setBaumgarteCorrectorParameters(
                pin.BaumgarteCorrectorParameters(baumgarte_kp, baumgarte_kd)
            )
            models.append(cm)
        return models

    @property
    def base_frame_id(self) -> int:
        return self.frame_id(self.base_frame)

    @property
    def description_file(self) -> Path | None:
        """The file to load this robot again from (side file, else URDF / MJCF)."""
        return self.side_file or self.urdf_path

    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise KeyError(f"robot {self.name!r} has no frame {name!r}")
        return self.model.getFrameId(name)

    def joint_id(self, name: str) -> int:
        if not self.model.existJointName(name):
            raise KeyError(f"robot {self.name!r} has no joint {name!r}")
        return self.model.getJointId(name)

    def idx_q(self, joint: str) -> int:
        return self.model.joints[self.joint_id(joint)].idx_q

    def idx_v(self, joint: str) -> int:
        return self.model.joints[self.joint_id(joint)].idx_v
