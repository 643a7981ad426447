"""Load a robot description (URDF with custom elements, URDF or MJCF + YAML side file) into a
`RobotModel`.

Pinocchio reads the kinematic tree; :mod:`trajopt.model.description` reads what Pinocchio
ignores (loop closures, springs, actuators, contacts, the base, a nominal posture) from either
form, and this module validates and assembles both into one `RobotModel`. The tree is checked
first (:mod:`trajopt.model.urdf_checks`), because Pinocchio accepts some broken files silently
(a link with two parents loses a joint).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pinocchio as pin

from trajopt.model.description import (
    BASE_TYPES,
    Element,
    RobotDescription,
    RobotDescriptionError,
    from_urdf_elements,
    read_side_file,
)
from trajopt.model.robot import Actuator, Contact, JointLimit, LoopClosure, RobotModel, Spring
from trajopt.model.urdf_checks import body_link, check_tree, parse_urdf

CLOSURE_TYPES = ("point",)
SIDE_FILE_SUFFIXES = (".yaml", ".yml")
MJCF_SUFFIXES = (".xml", ".mjcf")

__all__ = ["RobotDescriptionError", "load_robot", "CLOSURE_TYPES", "BASE_TYPES"]


def _number(src: str, el: Element, key: str, *, positive=False, nonneg=False, default=None):
    raw = el.attrs.get(key, default)
    if raw is None:
        raise RobotDescriptionError(src, el.where, f"missing {key!r}")
    if isinstance(raw, bool):
        raise RobotDescriptionError(src, f"{el.where}.{key}", f"{raw!r} is not a number")
    try:
        value = float(raw)
    except (TypeError, ValueError):
        raise RobotDescriptionError(src, el.where, f"{key}={raw!r} is not a number") from None
    if not math.isfinite(value):
        raise RobotDescriptionError(src, el.where, f"{key}={raw!r} is not finite")
    if positive and value <= 0.0:
        raise RobotDescriptionError(src, el.where, f"{key} must be > 0, got {value}")
    if nonneg and value < 0.0:
        raise RobotDescriptionError(src, el.where, f"{key} must be >= 0, got {value}")
    return value


def _flag(src: str, el: Element, key: str, default: bool) -> bool:
    raw = el.attrs.get(key, default)
    if isinstance(raw, bool):
        return raw
    if str(raw).lower() in ("true", "1"):
        return True
    if str(raw).lower() in ("false", "0"):
        return False
    raise RobotDescriptionError(src, el.where, f"{key}={raw!r} is not true or false")


def frame_id(model: pin.Model, name: str) -> int:
    """Id of the frame `name`; the first one where several share it (an MJCF joint named like
    its body: both frames sit at the joint)."""
    try:
        return model.getFrameId(name)
    except ValueError:
        return next(i for i, f in enumerate(model.frames) if f.name == name)


class _Assembler:
    """Turns a description's elements into validated model objects (names checked against
    the Pinocchio model)."""

    def __init__(self, desc: RobotDescription, model: pin.Model):
        self.src, self.desc, self.model = desc.source, desc, model

    def frame(self, el: Element, key: str, required: bool = True) -> int:
        name = el.attrs.get(key)
        if name is None:
            if not required:
                return -1
            raise RobotDescriptionError(self.src, el.where, f"missing {key!r}")
        if not isinstance(name, str) or not self.model.existFrame(name):
            raise RobotDescriptionError(
                self.src, el.where, f"{key}={name!r} names no frame of the robot"
            )
        return frame_id(self.model, name)

    def joint(self, el: Element, key: str) -> int:
        name = el.attrs.get(key)
        if not isinstance(name, str) or not self.model.existJointName(name):
            raise RobotDescriptionError(
                self.src, el.where, f"{key}={name!r} names no joint of the robot"
            )
        return self.model.getJointId(name)

    def closure(self, el: Element) -> LoopClosure:
        kind = el.attrs.get("type", "point")
        if kind not in CLOSURE_TYPES:
            raise RobotDescriptionError(self.src, el.where, f"type {kind!r} not in {CLOSURE_TYPES}")
        f1, f2 = self.frame(el, "frame1"), self.frame(el, "frame2")
        fp = self.frame(el, "plane_frame", required=False)
        fr1, fr2 = self.model.frames[f1], self.model.frames[f2]
        if fr1.parentJoint == fr2.parentJoint:
            raise RobotDescriptionError(
                self.src,
                el.where,
                f"{fr1.name!r} and {fr2.name!r} move with the same joint: no loop",
            )
        return LoopClosure(
            name=str(el.attrs.get("name") or f"{fr1.name}-{fr2.name}"),
            frame1=fr1.name,
            frame2=fr2.name,
            type=kind,
            plane_frame=self.model.frames[fp].name if fp >= 0 else None,
            frame1_id=f1,
            frame2_id=f2,
            plane_frame_id=fp,
            joint1_id=fr1.parentJoint,
            joint2_id=fr2.parentJoint,
            placement1=fr1.placement.copy(),
            placement2=fr2.placement.copy(),
        )

    def spring(self, el: Element) -> Spring:
        f1, f2 = self.frame(el, "frame1"), self.frame(el, "frame2")
        return Spring(
            name=str(el.attrs.get("name") or f"spring_{len(self.desc.of_kind('spring'))}"),
            frame1=self.model.frames[f1].name,
            frame2=self.model.frames[f2].name,
            stiffness_n_per_m=_number(self.src, el, "stiffness_n_per_m", nonneg=True),
            natural_length_m=_number(self.src, el, "natural_length_m", nonneg=True),
            damping_ns_per_m=_number(self.src, el, "damping_ns_per_m", nonneg=True, default=0.0),
            tension_only=_flag(self.src, el, "tension_only", True),
            frame1_id=f1,
            frame2_id=f2,
        )

    def actuator(self, el: Element) -> Actuator:
        """A motor; peak torque and speed default to the tree's <limit effort velocity>."""
        jid = self.joint(el, "joint")
        jm = self.model.joints[jid]
        if jm.nv != 1:
            raise RobotDescriptionError(
                self.src, el.where, "actuated joints must have one degree of freedom"
            )
        effort = float(self.model.effortLimit[jm.idx_v])
        speed = float(self.model.velocityLimit[jm.idx_v])
        tree_peak = effort if 0.0 < effort < 1e10 else None
        tree_speed = speed if 0.0 < speed < 1e10 else None
        if el.attrs.get("peak_torque_nm") is None and tree_peak is None:
            raise RobotDescriptionError(
                self.src,
                el.where,
                f"joint {el.attrs['joint']!r}: no peak_torque_nm and the tree's effort limit is "
                f"{effort:g} (unset): declare peak_torque_nm",
            )
        no_load = _number(self.src, el, "no_load_speed_rad_s", positive=True, default=tree_speed)
        full = _number(self.src, el, "full_torque_speed_rad_s", positive=True, default=no_load)
        if no_load < full:
            raise RobotDescriptionError(
                self.src,
                el.where,
                f"no_load_speed_rad_s ({no_load}) must be >= full_torque_speed_rad_s ({full})",
            )
        optional = {}
        for key in ("torque_constant_nm_per_a", "phase_resistance_ohm"):
            if el.attrs.get(key) is not None:
                optional[key] = _number(
                    self.src, el, key, positive=key.startswith("torque"), nonneg=True
                )
        return Actuator(
            name=str(el.attrs.get("name") or el.attrs["joint"]),
            joint=str(el.attrs["joint"]),
            peak_torque_nm=_number(
                self.src, el, "peak_torque_nm", positive=True, default=tree_peak
            ),
            gear_ratio=_number(self.src, el, "gear_ratio", positive=True, default=1.0),
            rotor_inertia_kg_m2=_number(
                self.src, el, "rotor_inertia_kg_m2", nonneg=True, default=0.0
            ),
            full_torque_speed_rad_s=full,
            no_load_speed_rad_s=no_load,
            joint_id=jid,
            idx_q=jm.idx_q,
            idx_v=jm.idx_v,
            **optional,
        )

    def contact(self, el: Element) -> Contact:
        fid = self.frame(el, "frame")
        return Contact(
            name=str(el.attrs.get("name") or self.model.frames[fid].name),
            frame=self.model.frames[fid].name,
            radius_m=_number(self.src, el, "radius_m", nonneg=True, default=0.0),
            frame_id=fid,
        )

    def paw(self, el: Element) -> tuple[Contact, dict]:
        """A contact at the paw of a 5-bar leg, and the leg's closed-form data (`legs`)."""
        contact = self.contact(
            Element("contact", {**el.attrs, "name": el.attrs.get("leg")}, el.where)
        )
        leg: dict[str, Any] = {
            "name": el.attrs.get("leg"),
            "paw_frame": contact.frame,
            "paw_radius_m": _number(self.src, el, "radius_m", positive=True),
        }
        for key in ("hip_joint", "motor_front", "motor_rear", "knee_front", "knee_rear"):
            if key == "hip_joint" and not el.attrs.get(key):
                leg[key] = None  # hips locked: the hip is a fixed joint
                continue
            self.joint(el, key)
            leg[key] = el.attrs[key]
        for key in ("l0", "l1", "l2", "l3", "l4"):
            leg[key] = _number(self.src, el, key, positive=True)
        if leg["l3"] + leg["l4"] <= leg["l0"]:
            raise RobotDescriptionError(
                self.src,
                el.where,
                f"5-bar cannot close: l3 + l4 = {leg['l3'] + leg['l4']:.4f} m <= l0 = {leg['l0']:.4f} m",
            )
        return contact, leg

    def nominal_posture(self) -> dict[str, float]:
        posture = {}
        for name, raw in self.desc.nominal_posture.items():
            where = f"{self.desc.nominal_where}.{name}"
            if not isinstance(name, str) or not self.model.existJointName(name):
                raise RobotDescriptionError(
                    self.src, where, f"{name!r} names no joint of the robot"
                )
            jm = self.model.joints[self.model.getJointId(name)]
            if jm.nq != 1:
                raise RobotDescriptionError(self.src, where, "only 1-dof joints have a posture")
            value = _number(self.src, Element("nominal", {name: raw}, where), name)
            lo, hi = (
                self.model.lowerPositionLimit[jm.idx_q],
                self.model.upperPositionLimit[jm.idx_q],
            )
            if not lo - 1e-9 <= value <= hi + 1e-9:
                raise RobotDescriptionError(
                    self.src, where, f"{value} rad is outside the joint range [{lo:g}, {hi:g}]"
                )
            posture[name] = value
        return posture


MAX_LINKS = 1000  # OLYMPUS has 19; larger files are refused before Pinocchio parses them
MAX_GEOMETRIES = 1000  # <visual> + <collision> (19 here); Pinocchio's time grows superlinearly


def _check_size(src: str, root) -> None:
    links = root.findall("link")
    if len(links) > MAX_LINKS:
        raise RobotDescriptionError(
            src, "<robot>", f"{len(links)} links, more than the {MAX_LINKS} trajopt loads"
        )
    geometries = sum(len(link.findall("visual")) + len(link.findall("collision")) for link in links)
    if geometries > MAX_GEOMETRIES:
        raise RobotDescriptionError(
            src,
            "<robot>",
            f"{geometries} <visual>/<collision> elements, more than the {MAX_GEOMETRIES} "
            "trajopt loads",
        )


def _build_tree(desc: RobotDescription, warnings: list[str], repair_tolerance: float):
    """Pinocchio model and visual geometry of the description's URDF (checked, repaired)."""
    from trajopt.model.geometry import build_visuals

    src = desc.source
    tree_src = str(desc.tree_path) if desc.tree_path is not None else src
    root = parse_urdf(tree_src, desc.tree_text)
    _check_size(tree_src, root)
    if desc.side_file is None:
        from_urdf_elements(desc, root)
    text = check_tree(tree_src, root, warnings, repair_tolerance)
    if desc.base_type not in BASE_TYPES:
        raise RobotDescriptionError(
            src, desc.base_type_where, f"base type {desc.base_type!r} not in {BASE_TYPES}"
        )
    try:
        if desc.base_type == "free_flyer":
            model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
        else:
            model = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as exc:
        raise RobotDescriptionError(
            tree_src, "<robot>", f"Pinocchio cannot build the model: {exc}"
        ) from None
    if desc.base_frame is None:
        desc.base_frame = body_link(root)
    visuals = build_visuals(model, root, desc, warnings)
    return model, visuals, root.get("name", "robot")


def load_robot(
    source: str | Path, *, text: str | None = None, inertia_repair_tolerance: float = 0.05
) -> RobotModel:
    """Load a robot file into a `RobotModel`.

    `source`: a URDF (``.urdf``, custom elements inside), a YAML side file (``.yaml``) naming a
    plain URDF or MJCF, or an MJCF (``.xml``). `text`: URDF text, with `source` naming it in
    errors. Near-miss inertias (relative miss below `inertia_repair_tolerance`) are repaired to
    the nearest valid one with a warning in `RobotModel.warnings`.
    """
    src = str(source)
    path = Path(source)
    warnings: list[str] = []
    if text is not None:
        desc = RobotDescription(source=src, tree_format="urdf", tree_path=None, tree_text=text)
    elif path.suffix.lower() in SIDE_FILE_SUFFIXES:
        desc = read_side_file(path)
    else:
        if path.is_dir():
            raise RobotDescriptionError(src, "file", "is a folder, not a robot file")
        if not path.is_file():
            raise RobotDescriptionError(src, "file", "no such file")
        try:
            body = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise RobotDescriptionError(src, "file", "not UTF-8 text (a binary file?)") from None
        fmt = "mjcf" if path.suffix.lower() in MJCF_SUFFIXES else "urdf"
        desc = RobotDescription(src, fmt, path.resolve(), body)
    if desc.tree_format == "mjcf":
        from trajopt.model.mjcf_load import build_mjcf_tree

        model, visuals, name = build_mjcf_tree(desc, warnings)
    else:
        model, visuals, name = _build_tree(desc, warnings, inertia_repair_tolerance)
    return assemble(desc, model, visuals, name, warnings)


def assemble(
    desc: RobotDescription,
    model: pin.Model,
    visual_model: pin.GeometryModel | None,
    name: str,
    warnings: list[str],
) -> RobotModel:
    """The `RobotModel` of a built Pinocchio model and its description's elements."""
    a = _Assembler(desc, model)
    src = desc.source
    closures = [a.closure(el) for el in desc.of_kind("closure")]
    springs = [a.spring(el) for el in desc.of_kind("spring")]
    actuators = [a.actuator(el) for el in desc.of_kind("actuator")]
    seen: dict[str, str] = {}
    for act, el in zip(actuators, desc.of_kind("actuator"), strict=True):
        if act.joint in seen:
            raise RobotDescriptionError(
                src, el.where, f"joint {act.joint!r} already has an actuator"
            )
        seen[act.joint] = el.where
        model.armature[act.idx_v] = act.armature_kg_m2
    contacts, legs = [], []
    for el in desc.of_kind("paw"):
        contact, leg = a.paw(el)
        contacts.append(contact)
        legs.append(leg)
    contacts += [a.contact(el) for el in desc.of_kind("contact")]
    if desc.base_frame is None or not model.existFrame(desc.base_frame):
        raise RobotDescriptionError(
            src,
            desc.base_frame_where,
            f"base frame {desc.base_frame!r} names no frame of the robot",
        )
    posture = a.nominal_posture()
    closed = {f for c in closures for f in (c.frame1, c.frame2)}
    for leg in legs:
        if leg["paw_frame"] not in closed:
            warnings.append(
                f"{src}: leg {leg['name']!r} declares a 5-bar paw but no loop closure at it: "
                "its calves are open chains"
            )
    limits = {}
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        if j.nq != 1 or j.nv != 1:
            continue
        jname = model.names[jid]
        limits[jname] = JointLimit(
            name=jname,
            lower=float(model.lowerPositionLimit[j.idx_q]),
            upper=float(model.upperPositionLimit[j.idx_q]),
            velocity=float(model.velocityLimit[j.idx_v]),
            effort=float(model.effortLimit[j.idx_v]),
            idx_q=j.idx_q,
            idx_v=j.idx_v,
        )
    return RobotModel(
        name=name,
        urdf_path=desc.tree_path,
        urdf_text=desc.tree_text,
        model=model,
        data=model.createData(),
        base_type=desc.base_type,
        closures=closures,
        springs=springs,
        actuators=actuators,
        joint_limits=limits,
        frames={f.name: i for i, f in enumerate(model.frames)},
        legs=legs,
        parameters={},
        visual_model=visual_model,
        contacts=contacts,
        base_frame=desc.base_frame,
        nominal_posture=posture,
        warnings=warnings,
        source_path=Path(src) if desc.tree_path is not None or desc.side_file else None,
        side_file=desc.side_file,
        package_dirs=list(desc.package_dirs),
    )
