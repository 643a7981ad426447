"""Load a URDF with trajopt's custom elements into a `RobotModel`.

Pinocchio reads the kinematic tree; this module reads what Pinocchio ignores (loop closures,
springs, actuators, paws, the base type) and validates the file first, because Pinocchio
accepts some broken files silently (a link with two parents loses a joint).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from trajopt.model.robot import Actuator, JointLimit, LoopClosure, RobotModel, Spring

BASE_TYPES = ("fixed", "rail", "planar", "free_flyer")
CLOSURE_TYPES = ("point",)


class RobotDescriptionError(ValueError):
    """A robot description that cannot be loaded; the message names the file and element."""

    def __init__(self, source: str, element: str, problem: str):
        self.source, self.element, self.problem = source, element, problem
        super().__init__(f"{source}: {element}: {problem}")


def _where(el) -> str:
    name = el.get("name")
    tag = f"<{el.tag} name={name!r}>" if name else f"<{el.tag}>"
    return f"{tag} (line {el.sourceline})"


def _float(src: str, el, attr: str, *, positive: bool = False, nonneg: bool = False) -> float:
    raw = el.get(attr)
    if raw is None:
        raise RobotDescriptionError(src, _where(el), f"missing attribute {attr!r}")
    try:
        value = float(raw)
    except ValueError:
        raise RobotDescriptionError(
            src, _where(el), f"attribute {attr}={raw!r} is not a number"
        ) from None
    if not math.isfinite(value):
        raise RobotDescriptionError(src, _where(el), f"attribute {attr}={raw!r} is not finite")
    if positive and value <= 0.0:
        raise RobotDescriptionError(src, _where(el), f"{attr} must be > 0, got {value}")
    if nonneg and value < 0.0:
        raise RobotDescriptionError(src, _where(el), f"{attr} must be >= 0, got {value}")
    return value


def _validate_tree(src: str, root) -> None:
    links = {el.get("name"): el for el in root.findall("link")}
    parent_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            raise RobotDescriptionError(src, _where(joint), "a joint needs <parent> and <child>")
        for role, el in (("parent", parent), ("child", child)):
            if el.get("link") not in links:
                raise RobotDescriptionError(
                    src,
                    _where(joint),
                    f"{role} link {el.get('link')!r} is not a <link> of the robot",
                )
        c = child.get("link")
        if c in parent_of:
            raise RobotDescriptionError(
                src,
                _where(joint),
                f"link {c!r} already has parent joint {parent_of[c]!r}: a closed loop must not be a "
                "URDF joint (Pinocchio would silently drop one); declare it as "
                "<loop_closure frame1=.. frame2=.. type='point'/>",
            )
        parent_of[c] = joint.get("name")
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass_el = inertial.find("mass")
        if mass_el is None:
            raise RobotDescriptionError(src, _where(link), "<inertial> without <mass>")
        mass = _float(src, mass_el, "value")
        if mass <= 0.0:
            raise RobotDescriptionError(src, _where(link), f"mass must be positive, got {mass} kg")
        iel = inertial.find("inertia")
        if iel is None:
            raise RobotDescriptionError(src, _where(link), "<inertial> without <inertia>")
        v = {k: _float(src, iel, k) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        inertia = np.array(
            [
                [v["ixx"], v["ixy"], v["ixz"]],
                [v["ixy"], v["iyy"], v["iyz"]],
                [v["ixz"], v["iyz"], v["izz"]],
            ]
        )
        principal = np.linalg.eigvalsh(inertia)
        tol = 1e-12 * max(1.0, float(np.max(np.abs(principal))))
        if principal[0] <= 0.0:
            raise RobotDescriptionError(
                src,
                _where(link),
                f"inertia is not positive definite (principal moments {principal})",
            )
        a, b, c = principal
        if a + b < c - tol:
            raise RobotDescriptionError(
                src,
                _where(link),
                f"inertia violates the triangle inequality: principal moments {a:.3g} + {b:.3g} < {c:.3g}",
            )


def load_robot(source: str | Path, *, text: str | None = None) -> RobotModel:
    """Load a URDF file (or `text`, with `source` naming it in errors) into a `RobotModel`."""
    src = str(source)
    if text is None:
        path = Path(source)
        if not path.is_file():
            raise RobotDescriptionError(src, "file", "no such file")
        text = path.read_text()
        urdf_path: Path | None = path.resolve()
    else:
        urdf_path = None
    try:
        root = etree.fromstring(text.encode())
    except etree.XMLSyntaxError as exc:
        raise RobotDescriptionError(
            src, f"XML (line {exc.lineno})", f"malformed: {exc.msg}"
        ) from None
    if root.tag != "robot":
        raise RobotDescriptionError(src, f"<{root.tag}>", "the root element must be <robot>")
    _validate_tree(src, root)

    base_el = root.find("trajopt_base")
    base_type = base_el.get("type") if base_el is not None else "fixed"
    if base_type not in BASE_TYPES:
        raise RobotDescriptionError(
            src, _where(base_el), f"base type {base_type!r} not in {BASE_TYPES}"
        )
    try:
        if base_type == "free_flyer":
            model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
        else:
            model = pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as exc:
        raise RobotDescriptionError(
            src, "<robot>", f"Pinocchio cannot build the model: {exc}"
        ) from None
    try:
        visual_model = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL)
    except (RuntimeError, ValueError):
        visual_model = None

    def frame(el, attr: str) -> int:
        name = el.get(attr)
        if name is None:
            raise RobotDescriptionError(src, _where(el), f"missing attribute {attr!r}")
        if not model.existFrame(name):
            raise RobotDescriptionError(
                src, _where(el), f"{attr}={name!r} names no frame of the robot"
            )
        return model.getFrameId(name)

    def joint(el, attr: str) -> int:
        name = el.get(attr)
        if name is None or not model.existJointName(name):
            raise RobotDescriptionError(
                src, _where(el), f"{attr}={name!r} names no joint of the robot"
            )
        return model.getJointId(name)

    closures = []
    for el in root.findall("loop_closure"):
        kind = el.get("type", "point")
        if kind not in CLOSURE_TYPES:
            raise RobotDescriptionError(src, _where(el), f"type {kind!r} not in {CLOSURE_TYPES}")
        f1, f2 = frame(el, "frame1"), frame(el, "frame2")
        plane = el.get("plane_frame")
        fp = frame(el, "plane_frame") if plane is not None else -1
        fr1, fr2 = model.frames[f1], model.frames[f2]
        closures.append(
            LoopClosure(
                name=el.get("name"),
                frame1=fr1.name,
                frame2=fr2.name,
                type=kind,
                plane_frame=plane,
                frame1_id=f1,
                frame2_id=f2,
                plane_frame_id=fp,
                joint1_id=fr1.parentJoint,
                joint2_id=fr2.parentJoint,
                placement1=fr1.placement.copy(),
                placement2=fr2.placement.copy(),
            )
        )

    springs = []
    for el in root.findall("spring"):
        f1, f2 = frame(el, "frame1"), frame(el, "frame2")
        springs.append(
            Spring(
                name=el.get("name"),
                frame1=el.get("frame1"),
                frame2=el.get("frame2"),
                stiffness_n_per_m=_float(src, el, "stiffness_n_per_m", nonneg=True),
                natural_length_m=_float(src, el, "natural_length_m", nonneg=True),
                damping_ns_per_m=_float(src, el, "damping_ns_per_m", nonneg=True),
                tension_only=el.get("tension_only", "true").lower() == "true",
                frame1_id=f1,
                frame2_id=f2,
            )
        )

    actuators = []
    for el in root.findall("actuator"):
        jid = joint(el, "joint")
        full = _float(src, el, "full_torque_speed_rad_s", positive=True)
        no_load = _float(src, el, "no_load_speed_rad_s", positive=True)
        if no_load <= full:
            raise RobotDescriptionError(
                src,
                _where(el),
                f"no_load_speed_rad_s ({no_load}) must exceed full_torque_speed_rad_s ({full})",
            )
        act = Actuator(
            name=el.get("name"),
            joint=el.get("joint"),
            peak_torque_nm=_float(src, el, "peak_torque_nm", positive=True),
            gear_ratio=_float(src, el, "gear_ratio", positive=True),
            rotor_inertia_kg_m2=_float(src, el, "rotor_inertia_kg_m2", nonneg=True),
            full_torque_speed_rad_s=full,
            no_load_speed_rad_s=no_load,
            torque_constant_nm_per_a=_float(src, el, "torque_constant_nm_per_a", positive=True),
            phase_resistance_ohm=_float(src, el, "phase_resistance_ohm", nonneg=True),
            joint_id=jid,
            idx_q=model.joints[jid].idx_q,
            idx_v=model.joints[jid].idx_v,
        )
        if model.joints[jid].nv != 1:
            raise RobotDescriptionError(
                src, _where(el), "actuated joints must have one degree of freedom"
            )
        model.armature[act.idx_v] = act.armature_kg_m2
        actuators.append(act)

    legs = []
    for el in root.findall("paw"):
        leg = {
            "name": el.get("leg"),
            "paw_frame": el.get("frame"),
            "paw_radius_m": _float(src, el, "radius_m", positive=True),
        }
        frame(el, "frame")
        for key in ("hip_joint", "motor_front", "motor_rear", "knee_front", "knee_rear"):
            if key == "hip_joint" and not el.get(key):
                leg[key] = None  # hips locked: the hip is a fixed joint
                continue
            joint(el, key)
            leg[key] = el.get(key)
        for key in ("l0", "l1", "l2", "l3", "l4"):
            leg[key] = _float(src, el, key, positive=True)
        if leg["l3"] + leg["l4"] <= leg["l0"]:
            raise RobotDescriptionError(
                src,
                _where(el),
                f"5-bar cannot close: l3 + l4 = {leg['l3'] + leg['l4']:.4f} m <= l0 = {leg['l0']:.4f} m",
            )
        legs.append(leg)

    limits = {}
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        if j.nq != 1 or j.nv != 1:
            continue
        name = model.names[jid]
        limits[name] = JointLimit(
            name=name,
            lower=float(model.lowerPositionLimit[j.idx_q]),
            upper=float(model.upperPositionLimit[j.idx_q]),
            velocity=float(model.velocityLimit[j.idx_v]),
            effort=float(model.effortLimit[j.idx_v]),
            idx_q=j.idx_q,
            idx_v=j.idx_v,
        )
    frames = {f.name: i for i, f in enumerate(model.frames)}
    return RobotModel(
        name=root.get("name", "robot"),
        urdf_path=urdf_path,
        urdf_text=text,
        model=model,
        data=model.createData(),
        base_type=base_type,
        closures=closures,
        springs=springs,
        actuators=actuators,
        joint_limits=limits,
        frames=frames,
        legs=legs,
        parameters={},
        visual_model=visual_model,
    )
