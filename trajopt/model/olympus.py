"""Parametric OLYMPUS URDF: diamond (or non-symmetric) 5-bar legs with knee springs.

The generator is the only place where the robot's numbers live; the URDF it writes is the
single source of truth for every other layer (loop closures, springs and motors are declared
in custom elements that Pinocchio ignores, see docs/robot-description.md). Units are SI.

Geometry (zero joint angles = every link straight down; +y rotations swing a link backwards):

    body --{leg}_hip (about +x / -x, abduction)--> {leg}_hip_link
      --{leg}_motor_front (+y, at +l0/2)--> thigh_front (l1) --{leg}_knee_front--> calf (l3)
      --{leg}_motor_rear  (+y, at -l0/2)--> thigh_rear  (l2) --{leg}_knee_rear-->  calf (l4)
    the calf tips {leg}_paw_front and {leg}_paw_rear meet at the paw (the loop closure).

The body frame's origin is on the 5-bar motor axes: the paper's body reference for jump height.
"""

from __future__ import annotations

import math
import os
import typing
from dataclasses import asdict, dataclass, field, fields, is_dataclass, replace
from pathlib import Path

import numpy as np
from lxml import etree

from trajopt.units import deg, rpm_to_rad_s

BASE_TYPES = ("fixed", "rail", "planar", "free_flyer")


@dataclass(frozen=True)
class LegGeometry:
    """5-bar link lengths in metres (paper notation); l1 = l2 and l3 = l4 is the diamond."""

    l0: float = 0.09  # motor spacing (paper, fixed in the grid search)
    l1: float = 0.18  # front thigh, aluminium (paper table II)
    l2: float = 0.18  # rear thigh
    l3: float = 0.30  # front calf, carbon tube with the spring inside (paper table II)
    l4: float = 0.30  # rear calf

    @property
    def symmetric(self) -> bool:
        return math.isclose(self.l1, self.l2) and math.isclose(self.l3, self.l4)

    def knee_distance(self, theta_rad: float) -> float:
        """Knee-to-knee distance when the thighs open symmetrically by theta from vertical."""
        return self.l0 + (self.l1 + self.l2) * math.sin(theta_rad)


@dataclass(frozen=True)
class MotorModel:
    """CubeMars AK70-10 (output-side values unless named rotor)."""

    peak_torque_nm: float = 24.8  # paper
    gear_ratio: float = 10.0  # paper: 10:1 planetary
    rotor_inertia_kg_m2: float = 4.14e-5  # authors' later simulators; datasheet 414 g cm^2
    full_torque_speed_rpm: float = 225.0  # authors' data: full torque up to 225 rpm (output)
    no_load_speed_rpm: float = 382.0  # authors' data: torque reaches zero at 382 rpm
    torque_constant_nm_per_a: float = 24.8 / 20.5  # paper: ~20.5 A at the 24.8 Nm peak
    phase_resistance_ohm: float = 0.13  # assumption: datasheet order; only for copper losses
    mass_kg: float = 0.521  # AK70-10 datasheet mass
    radius_m: float = 0.040  # housing radius (80 mm diameter), inertia only
    width_m: float = 0.045  # housing width along the axis, inertia only


@dataclass(frozen=True)
class SpringModel:
    """One equivalent tension-only spring between the knees (the paper's simulation model).

    The robot has two 870 N/m springs in series per leg, 435 N/m equivalent. The natural length
    defaults to the knee distance at the nominal posture (17.5 deg): the paper's "200 mm" is that
    length rounded, and spring engagement starts exactly at nominal.
    """

    stiffness_n_per_m: float = 435.0
    natural_length_m: float | None = None  # None: knee distance at the nominal posture
    damping_ns_per_m: float = 0.0
    nominal_theta_deg: float = 17.5


@dataclass(frozen=True)
class MassModel:
    """How the 3.3 kg of a leg and the 1.3 kg of electronics are distributed (assumptions).

    The paper gives the leg (3.3 kg, with its three motors) and electronics + battery (1.3 kg).
    Link masses below are engineering estimates for aluminium thighs and carbon calves with the
    springs inside near the paw; the hip housing (which carries both 5-bar motors) takes the rest
    of the leg's mass, so the totals are exact whatever the estimates.
    """

    leg_mass_kg: float = 3.3  # paper, with its three motors
    electronics_mass_kg: float = 1.3  # paper, electronics + battery, on the body
    thigh_mass_kg: float = 0.20  # aluminium link 0.18 m with POM knee half (estimate)
    calf_tube_mass_kg: float = 0.10  # carbon tube 0.30 m with POM ends (estimate)
    calf_spring_mass_kg: float = 0.07  # one 870 N/m spring + cord, inside the calf near the paw
    spring_position: float = 0.75  # spring's centre, as a fraction of the calf from the knee
    paw_mass_kg: float = 0.05  # TPU paw, split between the two calf tips
    link_radius_m: float = 0.012  # tube radius for thigh and calf inertias
    body_size_m: tuple[float, float, float] = (0.16, 0.20, 0.05)  # electronics box, inertia
    housing_size_m: tuple[float, float, float] = (0.16, 0.06, 0.09)  # hip housing, inertia
    mass_per_length_scaling: bool = True  # link masses scale with length (design studies)
    reference_l1_m: float = 0.18  # lengths at which the link masses above hold
    reference_l3_m: float = 0.30


@dataclass(frozen=True)
class JointRanges:
    """Joint ranges in degrees, in the generator's joint convention (see module docstring)."""

    motor_front_deg: tuple[float, float] = (-157.0, 160.0)  # paper Motor 1
    motor_rear_deg: tuple[float, float] = (-160.0, 157.0)  # paper Motor 2 [20, 337] - 180
    hip_deg: tuple[float, float] = (-70.0, 180.0)  # paper Motor 3, + = abduction (outwards)
    knee_deg: tuple[float, float] = (-175.0, 175.0)  # POM knee, mechanical stop (estimate)
    knee_damping_nms_per_rad: float = 0.1  # authors' later simulators
    knee_friction_nm: float = 0.0
    motor_damping_nms_per_rad: float = 0.0
    motor_friction_nm: float = 0.0


@dataclass(frozen=True)
class OlympusParams:
    """Everything the generator needs; defaults reproduce the paper's biped."""

    name: str = "olympus_biped"
    geometry: LegGeometry = field(default_factory=LegGeometry)
    motor: MotorModel = field(default_factory=MotorModel)
    spring: SpringModel = field(default_factory=SpringModel)
    mass: MassModel = field(default_factory=MassModel)
    ranges: JointRanges = field(default_factory=JointRanges)
    legs: int = 2  # 1: test rig, 2: biped, 4: quadruped
    base: str = "free_flyer"  # fixed | rail | planar | free_flyer
    lock_hips: bool = False  # hips as fixed joints (the paper's rail simulations locked them)
    hip_lateral_offset_m: float = 0.12  # hip axes at y = +-0.12 m from the body centre
    hip_longitudinal_offset_m: float = 0.25  # quadruped only: front/rear hips at x = +-0.25
    paw_radius_m: float = 0.015  # TPU paw tip radius; the paw point is the sphere's centre
    fixed_base_height_m: float = 0.6  # fixed base only: height of the body reference

    def with_(self, **changes) -> OlympusParams:
        return replace(self, **changes)


def leg_names(n_legs: int) -> list[tuple[str, float, float]]:
    """Leg names with their hip (x, y) in the body frame, as fractions of the offsets."""
    if n_legs == 1:
        return [("leg", 0.0, 0.0)]
    if n_legs == 2:
        return [("left", 0.0, 1.0), ("right", 0.0, -1.0)]
    if n_legs == 4:
        return [
            ("front_left", 1.0, 1.0),
            ("front_right", 1.0, -1.0),
            ("rear_left", -1.0, 1.0),
            ("rear_right", -1.0, -1.0),
        ]
    raise ValueError(f"legs must be 1, 2 or 4, got {n_legs}")


# --------------------------------------------------------------------------------------------
# Inertia helpers (about the body's centre of mass, in its frame)


def cylinder_inertia(mass: float, radius: float, length: float, axis: str) -> np.ndarray:
    """Solid cylinder; `axis` is its symmetry axis."""
    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    axial = mass * radius**2 / 2.0
    i = {"x": 0, "y": 1, "z": 2}[axis]
    diag = [transverse] * 3
    diag[i] = axial
    return np.diag(diag)


def box_inertia(mass: float, size: tuple[float, float, float]) -> np.ndarray:
    a, b, c = size
    return np.diag([mass * (b * b + c * c), mass * (a * a + c * c), mass * (a * a + b * b)]) / 12.0


def combine(
    parts: list[tuple[float, np.ndarray, np.ndarray]],
) -> tuple[float, np.ndarray, np.ndarray]:
    """Combine (mass, com, inertia about own com) parts into one body (parallel-axis theorem)."""
    mass = sum(m for m, _, _ in parts)
    com = sum(m * np.asarray(c) for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, i in parts:
        d = np.asarray(c) - com
        inertia += i + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LinkMasses:
    """Masses of every moving part of one leg and of the body, as the generator uses them."""

    body: float
    housing: float
    thigh_front: float
    thigh_rear: float
    calf_tube_front: float
    calf_tube_rear: float
    calf_spring: float
    paw_half: float


def link_masses(p: OlympusParams) -> LinkMasses:
    """Distribute the paper's masses over the links (see `MassModel`)."""
    m, g, mo = p.mass, p.geometry, p.motor
    n_legs = p.legs
    s1 = g.l1 / m.reference_l1_m if m.mass_per_length_scaling else 1.0
    s2 = g.l2 / m.reference_l1_m if m.mass_per_length_scaling else 1.0
    s3 = g.l3 / m.reference_l3_m if m.mass_per_length_scaling else 1.0
    s4 = g.l4 / m.reference_l3_m if m.mass_per_length_scaling else 1.0
    moving_links = (
        m.thigh_mass_kg * (s1 + s2)
        + m.calf_tube_mass_kg * (s3 + s4)
        + 2.0 * m.calf_spring_mass_kg
        + m.paw_mass_kg
    )
    # The hip motor's stator is on the body; the leg's 3.3 kg includes it.
    housing = m.leg_mass_kg - mo.mass_kg - moving_links
    if housing <= 2.0 * mo.mass_kg:
        raise ValueError(
            f"mass model: links of {moving_links:.3f} kg leave {housing:.3f} kg for the hip housing,"
            f" less than its two motors ({2 * mo.mass_kg:.3f} kg); raise leg_mass_kg"
        )
    # A one-legged rig carries half the electronics: it jumps like half of the biped.
    body = m.electronics_mass_kg * n_legs / 2.0 + n_legs * mo.mass_kg
    return LinkMasses(
        body=body,
        housing=housing,
        thigh_front=m.thigh_mass_kg * s1,
        thigh_rear=m.thigh_mass_kg * s2,
        calf_tube_front=m.calf_tube_mass_kg * s3,
        calf_tube_rear=m.calf_tube_mass_kg * s4,
        calf_spring=m.calf_spring_mass_kg,
        paw_half=m.paw_mass_kg / 2.0,
    )


def natural_length(p: OlympusParams) -> float:
    if p.spring.natural_length_m is not None:
        return p.spring.natural_length_m
    return p.geometry.knee_distance(deg(p.spring.nominal_theta_deg))


def housing_contact_spheres(p: OlympusParams) -> tuple[tuple[str, float], ...]:
    """(frame, radius) spheres of the parts a deep squat can put on the ground.

    Each leg's two 5-bar motor housings (AK70-10, 40 mm radius) are centred on the motor axes,
    the origins of the thigh frames (a sphere there is the housing's lowest point whatever the
    thigh's angle); the body box's bottom is `body_size_m[2] - BODY_TOP_ABOVE_AXES_M` (35 mm)
    below the axes, a sphere of that radius at the body frame (exact for a level body). The
    housings reach 5 mm lower than the body, so on the level rail they touch first.
    """
    body_bottom = p.mass.body_size_m[2] - BODY_TOP_ABOVE_AXES_M
    spheres = [("body", body_bottom)]
    for name, _fx, _fy in leg_names(p.legs):
        for end in ("front", "rear"):
            spheres.append((f"{name}_thigh_{end}", p.motor.radius_m))
    return tuple(spheres)


def check_closable(g: LegGeometry) -> None:
    """The calves must reach each other across the knees over some thigh opening."""
    for name in ("l0", "l1", "l2", "l3", "l4"):
        value = getattr(g, name)
        if not (value > 0.0 and math.isfinite(value)):
            raise ValueError(
                f"leg geometry: {name} must be a positive length in metres, got {value}"
            )
    # Thighs straight down: the knees are l0 apart, and the calves must span that gap.
    if g.l3 + g.l4 <= g.l0:
        raise ValueError(
            f"leg geometry cannot close: l3 + l4 = {g.l3 + g.l4:.4f} m must exceed l0 = {g.l0:.4f} m"
        )
    if g.l1 + g.l3 <= g.l0 / 2.0 or g.l2 + g.l4 <= g.l0 / 2.0:
        raise ValueError(
            f"leg geometry cannot close: l1 + l3 = {g.l1 + g.l3:.4f} m and l2 + l4 = "
            f"{g.l2 + g.l4:.4f} m must exceed l0 / 2 = {g.l0 / 2:.4f} m"
        )


def _fmt(x: float) -> str:
    return f"{x:.10g}"


def _vec(v) -> str:
    return " ".join(_fmt(float(x)) for x in v)


class _Urdf:
    """A small writer for URDF elements, in a stable order so regenerated files are identical."""

    def __init__(self, name: str):
        self.root = etree.Element("robot", name=name)

    def comment(self, text: str) -> None:
        self.root.append(etree.Comment(f" {text} "))

    def link(
        self, name: str, mass: float = 0.0, com=(0, 0, 0), inertia=None, visuals=(), collisions=()
    ):
        link = etree.SubElement(self.root, "link", name=name)
        if mass > 0.0:
            inert = etree.SubElement(link, "inertial")
            etree.SubElement(inert, "origin", xyz=_vec(com), rpy="0 0 0")
            etree.SubElement(inert, "mass", value=_fmt(mass))
            i = np.asarray(inertia)
            etree.SubElement(
                inert,
                "inertia",
                ixx=_fmt(i[0, 0]),
                ixy=_fmt(i[0, 1]),
                ixz=_fmt(i[0, 2]),
                iyy=_fmt(i[1, 1]),
                iyz=_fmt(i[1, 2]),
                izz=_fmt(i[2, 2]),
            )
        for tag, items in (("visual", visuals), ("collision", collisions)):
            for geom in items:
                el = etree.SubElement(link, tag)
                etree.SubElement(
                    el, "origin", xyz=_vec(geom["xyz"]), rpy=_vec(geom.get("rpy", (0, 0, 0)))
                )
                g = etree.SubElement(el, "geometry")
                kind = geom["kind"]
                if kind == "box":
                    etree.SubElement(g, "box", size=_vec(geom["size"]))
                elif kind == "cylinder":
                    etree.SubElement(
                        g, "cylinder", radius=_fmt(geom["radius"]), length=_fmt(geom["length"])
                    )
                elif kind == "sphere":
                    etree.SubElement(g, "sphere", radius=_fmt(geom["radius"]))
                if tag == "visual" and "rgba" in geom:
                    mat = etree.SubElement(el, "material", name=geom["material"])
                    etree.SubElement(mat, "color", rgba=_vec(geom["rgba"]))
        return link

    def joint(self, name, kind, parent, child, xyz=(0, 0, 0), axis=None, limit=None, dynamics=None):
        j = etree.SubElement(self.root, "joint", name=name, type=kind)
        etree.SubElement(j, "origin", xyz=_vec(xyz), rpy="0 0 0")
        etree.SubElement(j, "parent", link=parent)
        etree.SubElement(j, "child", link=child)
        if axis is not None:
            etree.SubElement(j, "axis", xyz=_vec(axis))
        if limit is not None:
            etree.SubElement(j, "limit", **{k: _fmt(v) for k, v in limit.items()})
        if dynamics is not None:
            etree.SubElement(j, "dynamics", **{k: _fmt(v) for k, v in dynamics.items()})
        return j

    def custom(self, tag: str, **attrs):
        return etree.SubElement(
            self.root, tag, **{k: v if isinstance(v, str) else _fmt(v) for k, v in attrs.items()}
        )

    def text(self) -> str:
        return etree.tostring(
            self.root, pretty_print=True, xml_declaration=True, encoding="utf-8"
        ).decode()


ALUMINIUM = {"material": "aluminium", "rgba": (0.75, 0.76, 0.78, 1.0)}
CARBON = {"material": "carbon", "rgba": (0.15, 0.15, 0.17, 1.0)}
MOTOR = {"material": "motor", "rgba": (0.10, 0.35, 0.75, 1.0)}
BODY = {"material": "body", "rgba": (0.85, 0.45, 0.10, 1.0)}
PAW = {"material": "tpu", "rgba": (0.20, 0.70, 0.30, 1.0)}

# Motors are drawn at a 15 mm radius, not the housings' true 40 mm: the drawn robot then stands
# at the paper's 0.472 m (within 2 cm) with its highest point on the body box.
MOTOR_DRAWN_RADIUS_M = 0.015
BODY_TOP_ABOVE_AXES_M = 0.015


def generate_urdf(p: OlympusParams | None = None, mirror_right_axes: bool = False) -> str:
    """Build the URDF text of an OLYMPUS robot described by `p` (defaults: the paper's biped).

    `mirror_right_axes`: the right legs' 5-bar motor and knee joints turn about -y (their
    angles, ranges and nominal posture negated: the same robot), as CAD exports of mirrored
    parts do. Their paws are then plain `<contact>`s: the closed-form `<paw>` metadata is for
    the +y convention."""
    p = p or OlympusParams()
    if p.base not in BASE_TYPES:
        raise ValueError(f"base must be one of {BASE_TYPES}, got {p.base!r}")
    g = p.geometry
    check_closable(g)
    if p.spring.stiffness_n_per_m < 0.0:
        raise ValueError(f"spring stiffness must be >= 0 N/m, got {p.spring.stiffness_n_per_m}")
    if p.paw_radius_m <= 0.0:
        raise ValueError(f"paw_radius_m must be positive, got {p.paw_radius_m}")
    masses = link_masses(p)
    mo, mm = p.motor, p.mass
    u = _Urdf(p.name)
    u.comment(
        "Generated by trajopt.model.olympus.generate_urdf: do not edit, regenerate "
        "(python -m trajopt.model.olympus). Custom elements: see README, 'Robot description'."
    )
    u.custom("trajopt_base", type=p.base, frame="body")

    # Base: virtual massless links carry the rail / planar coordinates.
    if p.base == "fixed":
        u.link("world")
        u.joint("base_fixed", "fixed", "world", "body", xyz=(0, 0, p.fixed_base_height_m))
    elif p.base == "rail":
        u.link("world")
        u.joint(
            "base_z",
            "prismatic",
            "world",
            "body",
            axis=(0, 0, 1),
            limit={"lower": -10.0, "upper": 100.0, "effort": 0.0, "velocity": 100.0},
        )
    elif p.base == "planar":
        u.link("world")
        u.link("base_x_link")
        u.link("base_z_link")
        big = {"lower": -1000.0, "upper": 1000.0, "effort": 0.0, "velocity": 100.0}
        u.joint("base_x", "prismatic", "world", "base_x_link", axis=(1, 0, 0), limit=big)
        u.joint("base_z", "prismatic", "base_x_link", "base_z_link", axis=(0, 0, 1), limit=big)
        u.joint(
            "base_pitch",
            "revolute",
            "base_z_link",
            "body",
            axis=(0, 1, 0),
            limit={"lower": -100.0, "upper": 100.0, "effort": 0.0, "velocity": 100.0},
        )

    body_size = (mm.body_size_m[0], mm.body_size_m[1] * max(1, p.legs // 2), mm.body_size_m[2])
    body_top = BODY_TOP_ABOVE_AXES_M
    body_centre = (0.0, 0.0, body_top - body_size[2] / 2.0)
    legs = leg_names(p.legs)
    # Body: electronics box plus the hip motors' stators, one per leg, at the hips.
    hip_xy = [(fx * p.hip_longitudinal_offset_m, fy * p.hip_lateral_offset_m) for _, fx, fy in legs]
    parts = [
        (
            masses.body - p.legs * mo.mass_kg,
            np.array(body_centre),
            box_inertia(masses.body - p.legs * mo.mass_kg, body_size),
        )
    ]
    for hx, hy in hip_xy:
        hip_motor_at = np.array([hx - g.l0 / 2.0 - 0.06, hy, 0.0])  # behind the 5-bar (Motor 3)
        parts.append(
            (mo.mass_kg, hip_motor_at, cylinder_inertia(mo.mass_kg, mo.radius_m, mo.width_m, "x"))
        )
    mb, cb, ib = combine(parts)
    body_visuals = [{"kind": "box", "xyz": body_centre, "size": body_size, **BODY}]
    for hx, hy in hip_xy:
        body_visuals.append(
            {
                "kind": "cylinder",
                "xyz": (hx - g.l0 / 2.0 - 0.06, hy, 0.0),
                "rpy": (0, math.pi / 2, 0),
                "radius": MOTOR_DRAWN_RADIUS_M,
                "length": mo.width_m,
                **MOTOR,
            }
        )
    u.link("body", mb, cb, ib, visuals=body_visuals)

    rest_length = natural_length(p)
    for leg, (name, _fx, fy) in zip(hip_xy, legs, strict=True):
        hx, hy = leg
        side = 1.0 if fy >= 0.0 else -1.0
        _leg(u, p, name, hx, hy, side, masses, rest_length, mirror_right_axes and side < 0)

    # Motors: one <actuator> per driven joint.
    for name, _fx, _fy in legs:
        driven = (f"{name}_motor_front", f"{name}_motor_rear")
        for joint in driven if p.lock_hips else (f"{name}_hip", *driven):
            u.custom(
                "actuator",
                name=f"{joint}_actuator",
                joint=joint,
                peak_torque_nm=mo.peak_torque_nm,
                gear_ratio=mo.gear_ratio,
                rotor_inertia_kg_m2=mo.rotor_inertia_kg_m2,
                full_torque_speed_rad_s=rpm_to_rad_s(mo.full_torque_speed_rpm),
                no_load_speed_rad_s=rpm_to_rad_s(mo.no_load_speed_rpm),
                torque_constant_nm_per_a=mo.torque_constant_nm_per_a,
                phase_resistance_ohm=mo.phase_resistance_ohm,
            )
    return u.text()


def _leg(
    u: _Urdf,
    p: OlympusParams,
    name: str,
    hx: float,
    hy: float,
    side: float,
    masses: LinkMasses,
    rest_length: float,
    mirrored: bool = False,
) -> None:
    g, mo, mm, r = p.geometry, p.motor, p.mass, p.ranges
    sign = -1.0 if mirrored else 1.0  # the 5-bar joints' axis: +y, or -y when mirrored

    def signed_range(lo: float, hi: float) -> tuple[float, float]:
        return (lo, hi) if not mirrored else (-hi, -lo)

    rad = mm.link_radius_m
    # Hip housing: the two 5-bar motors and their bracket; rotates with abduction about x.
    bracket = masses.housing - 2.0 * mo.mass_kg
    parts = [
        (
            mo.mass_kg,
            np.array([g.l0 / 2.0, 0.0, 0.0]),
            cylinder_inertia(mo.mass_kg, mo.radius_m, mo.width_m, "y"),
        ),
        (
            mo.mass_kg,
            np.array([-g.l0 / 2.0, 0.0, 0.0]),
            cylinder_inertia(mo.mass_kg, mo.radius_m, mo.width_m, "y"),
        ),
        (bracket, np.zeros(3), box_inertia(bracket, mm.housing_size_m)),
    ]
    mh, ch, ih = combine(parts)
    housing_visuals = [
        {
            "kind": "cylinder",
            "xyz": (x, 0.0, 0.0),
            "rpy": (math.pi / 2, 0, 0),
            "radius": MOTOR_DRAWN_RADIUS_M,
            "length": mo.width_m,
            **MOTOR,
        }
        for x in (g.l0 / 2.0, -g.l0 / 2.0)
    ]
    u.link(f"{name}_hip_link", mh, ch, ih, visuals=housing_visuals)
    hip_lo, hip_hi = (deg(a) for a in r.hip_deg)
    effort = mo.peak_torque_nm
    speed = rpm_to_rad_s(mo.no_load_speed_rpm)
    motor_dyn = {"damping": r.motor_damping_nms_per_rad, "friction": r.motor_friction_nm}
    knee_dyn = {"damping": r.knee_damping_nms_per_rad, "friction": r.knee_friction_nm}
    if p.lock_hips:
        u.joint(f"{name}_hip", "fixed", "body", f"{name}_hip_link", xyz=(hx, hy, 0.0))
    else:
        u.joint(
            f"{name}_hip",
            "revolute",
            "body",
            f"{name}_hip_link",
            xyz=(hx, hy, 0.0),
            axis=(side, 0, 0),
            limit={"lower": hip_lo, "upper": hip_hi, "effort": effort, "velocity": speed},
            dynamics=motor_dyn,
        )

    for end, x0, lt, lc, mt, mc, rng in (
        (
            "front",
            g.l0 / 2.0,
            g.l1,
            g.l3,
            masses.thigh_front,
            masses.calf_tube_front,
            r.motor_front_deg,
        ),
        (
            "rear",
            -g.l0 / 2.0,
            g.l2,
            g.l4,
            masses.thigh_rear,
            masses.calf_tube_rear,
            r.motor_rear_deg,
        ),
    ):
        thigh, calf = f"{name}_thigh_{end}", f"{name}_calf_{end}"
        u.link(
            thigh,
            mt,
            (0, 0, -lt / 2.0),
            cylinder_inertia(mt, rad, lt, "z"),
            visuals=[
                {
                    "kind": "cylinder",
                    "xyz": (0, 0, -lt / 2.0),
                    "radius": rad,
                    "length": lt,
                    **ALUMINIUM,
                }
            ],
        )
        lo, hi = signed_range(*(deg(a) for a in rng))
        u.joint(
            f"{name}_motor_{end}",
            "revolute",
            f"{name}_hip_link",
            thigh,
            xyz=(x0, 0.0, 0.0),
            axis=(0, sign, 0),
            limit={"lower": lo, "upper": hi, "effort": effort, "velocity": speed},
            dynamics=motor_dyn,
        )
        # Calf: carbon tube, spring near the paw, half the paw at the tip.
        mc_total, cc, ic = combine(
            [
                (mc, np.array([0, 0, -lc / 2.0]), cylinder_inertia(mc, rad, lc, "z")),
                (
                    masses.calf_spring,
                    np.array([0, 0, -mm.spring_position * lc]),
                    cylinder_inertia(masses.calf_spring, rad, 0.08, "z"),
                ),
                (
                    masses.paw_half,
                    np.array([0, 0, -lc]),
                    (2.0 / 5.0) * masses.paw_half * p.paw_radius_m**2 * np.eye(3),
                ),
            ]
        )
        visuals = [
            {
                "kind": "cylinder",
                "xyz": (0, 0, -lc / 2.0),
                "radius": rad * 0.8,
                "length": lc,
                **CARBON,
            }
        ]
        collisions = []
        if end == "front":
            visuals.append({"kind": "sphere", "xyz": (0, 0, -lc), "radius": p.paw_radius_m, **PAW})
            collisions.append({"kind": "sphere", "xyz": (0, 0, -lc), "radius": p.paw_radius_m})
        u.link(calf, mc_total, cc, ic, visuals=visuals, collisions=collisions)
        klo, khi = signed_range(*(deg(a) for a in r.knee_deg))
        u.joint(
            f"{name}_knee_{end}",
            "revolute",
            thigh,
            calf,
            xyz=(0, 0, -lt),
            axis=(0, sign, 0),
            limit={"lower": klo, "upper": khi, "effort": 0.0, "velocity": 100.0},
            dynamics=knee_dyn,
        )
        u.link(f"{name}_paw_{end}")
        u.joint(f"{name}_paw_{end}_joint", "fixed", calf, f"{name}_paw_{end}", xyz=(0, 0, -lc))

    u.custom(
        "loop_closure",
        name=f"{name}_paw_closure",
        frame1=f"{name}_paw_front",
        frame2=f"{name}_paw_rear",
        type="point",
        plane_frame=f"{name}_hip_link",
    )
    u.custom(
        "spring",
        name=f"{name}_knee_spring",
        frame1=f"{name}_knee_front",
        frame2=f"{name}_knee_rear",
        stiffness_n_per_m=p.spring.stiffness_n_per_m,
        natural_length_m=rest_length,
        damping_ns_per_m=p.spring.damping_ns_per_m,
        tension_only="true",
    )
    if mirrored:
        u.custom("contact", name=name, frame=f"{name}_paw_front", radius_m=p.paw_radius_m)
    else:
        u.custom(
            "paw",
            name=f"{name}_paw",
            frame=f"{name}_paw_front",
            radius_m=p.paw_radius_m,
            leg=name,
            hip_joint="" if p.lock_hips else f"{name}_hip",
            motor_front=f"{name}_motor_front",
            motor_rear=f"{name}_motor_rear",
            knee_front=f"{name}_knee_front",
            knee_rear=f"{name}_knee_rear",
            l0=g.l0,
            l1=g.l1,
            l2=g.l2,
            l3=g.l3,
            l4=g.l4,
        )
    for joint, value in nominal_leg_posture(p, name).items():
        u.custom("nominal_posture", joint=joint, position_rad=sign * value)


NOMINAL_THETA_DEG = 17.5  # paper: the stance and flight setpoint, where the spring engages


def nominal_leg_posture(p: OlympusParams, name: str) -> dict[str, float]:
    """Joint angles (rad) of leg `name` at the paper's nominal squat of 17.5 deg: the thighs
    open symmetrically (motor_front = -theta, motor_rear = +theta), knees closed by the
    closed form (outward assembly) where the leg closes there."""
    from trajopt.model.fivebar import FiveBar

    g = p.geometry
    theta = math.radians(NOMINAL_THETA_DEG)
    posture = {f"{name}_motor_front": -theta, f"{name}_motor_rear": theta}
    try:
        pose = FiveBar(g.l0, g.l1, g.l2, g.l3, g.l4).fk(-theta, theta, 1)
    except ValueError:  # a design that cannot close at 17.5 deg: its knees are left to the
        return posture  # closure projection, which names the open loop if asked to close it
    posture[f"{name}_knee_front"] = float(pose.knee_front_angle)
    posture[f"{name}_knee_rear"] = float(pose.knee_rear_angle)
    return posture


def params_dict(p: OlympusParams) -> dict:
    """Plain-dict view of the parameters (for metadata)."""
    return asdict(p)


def params_from_dict(data: dict, cls: type = OlympusParams):
    """Inverse of :func:`params_dict` for the (nested, frozen) OlympusParams dataclasses.

    JSON turns the dataclasses' tuples into lists; they are turned back. Unknown keys raise,
    so a file written by a newer generator is not half-read.
    """
    hints = typing.get_type_hints(cls)
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"robot_params: {cls.__name__} has no field(s) {unknown}")
    kwargs = {}
    for name, value in data.items():
        hint = hints[name]
        if is_dataclass(hint) and isinstance(value, dict):
            kwargs[name] = params_from_dict(value, hint)
        elif isinstance(value, list):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)


BIPED = OlympusParams()
LEG_RIG = OlympusParams(name="olympus_leg", legs=1, base="rail")
QUADRUPED = OlympusParams(name="olympus_quadruped", legs=4, base="free_flyer", lock_hips=False)
COMMITTED = {
    "olympus_biped.urdf": BIPED,
    "olympus_leg.urdf": LEG_RIG,
    "olympus_quadruped.urdf": QUADRUPED,
}


def write_committed(directory: str | Path = "urdf") -> list[Path]:
    """Regenerate the committed URDF files (the biped, the one-leg rail rig, the quadruped)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for filename, params in COMMITTED.items():
        path = directory / filename
        path.write_text(generate_urdf(params))
        written.append(path)
    return written


CHECKOUT_URDF_DIR = Path(__file__).resolve().parents[2] / "urdf"


def committed_path(filename: str) -> Path:
    """The committed description `filename` (a key of `COMMITTED`): the checkout's `urdf/`
    file when the package runs from a checkout, else the generator's identical output written
    once into ``$TRAJOPT_CACHE/urdf`` (default ``~/.cache/trajopt/urdf``), so that an installed
    package finds its default robots without the repository."""
    if filename not in COMMITTED:
        raise ValueError(f"no committed OLYMPUS description {filename!r}: one of {sorted(COMMITTED)}")
    checkout = CHECKOUT_URDF_DIR / filename
    if checkout.is_file():
        return checkout
    cache = Path(os.environ.get("TRAJOPT_CACHE", Path.home() / ".cache" / "trajopt")) / "urdf"
    path = cache / filename
    if not path.is_file() or path.read_text() != generate_urdf(COMMITTED[filename]):
        write_committed(cache)
    return path


if __name__ == "__main__":
    for path in write_committed(CHECKOUT_URDF_DIR):
        print(path)


def build_robot(p: OlympusParams | None = None):
    """Generate the URDF for `p` and load it: the way every study builds a design variant."""
    from trajopt.model.load import load_robot

    p = p or OlympusParams()
    robot = load_robot(f"<generated {p.name}>", text=generate_urdf(p))
    robot.parameters = params_dict(p)
    return robot


DESCRIPTION_FORMS = ("elements", "side_file")


def write_description(
    p: OlympusParams | None = None,
    directory: str | Path = "urdf",
    form: str = "elements",
    mirror_right_axes: bool = False,
) -> Path:
    """Write the robot's description into `directory` and return the file to load.

    `form` "elements": NAME.urdf with trajopt's custom elements; "side_file": a plain
    NAME.urdf (no custom elements, what a CAD exporter writes) and NAME.yaml, the side file
    naming it. `mirror_right_axes`: see :func:`generate_urdf`."""
    from trajopt.model.load import load_robot
    from trajopt.model.side_file import write_side_file

    p = p or OlympusParams()
    if form not in DESCRIPTION_FORMS:
        raise ValueError(f"form must be one of {DESCRIPTION_FORMS}, got {form!r}")
    text = generate_urdf(p, mirror_right_axes=mirror_right_axes)
    directory = Path(directory)
    if form == "elements":
        directory.mkdir(parents=True, exist_ok=True)
        path = directory / f"{p.name}.urdf"
        path.write_text(text)
        return path
    robot = load_robot(f"<generated {p.name}>", text=text)
    return write_side_file(robot, text, directory, p.name)[1]
