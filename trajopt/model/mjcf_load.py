"""Read an MJCF file (MuJoCo's format) into a Pinocchio model and description elements.

Pinocchio 4 reads the kinematic tree and the `<equality><connect>` loop closures
(`pin.buildModelAndLegacyConstraintsFromMJCF`); this module adds what it leaves out and works
around what it gets wrong:

- closures: each `<connect site1 site2>` becomes a closure between the two site frames (checked
  against Pinocchio's own constraint model); the `body1 body2 anchor` form, which MuJoCo defines
  as closed at qpos0, gets two frames placed where Pinocchio puts its anchors;
- actuators: each `<motor joint=..>`; the peak torque is the smaller of max |forcerange| and
  max |ctrlrange| * |gear|; the joint's armature is kept (rotor inertia = armature / gear^2);
- springs: a `<spatial>` tendon between two sites with a stiffness (`springlength="0 L"`: a
  tension-only cord of natural length L, as :mod:`trajopt.model.mjcf` writes it);
- contacts: the colliding spheres of moving bodies (at a site where one coincides);
- the base: a free joint on the top body = free_flyer, slide z = rail, slide x + slide z +
  hinge y = planar, otherwise fixed.

What MJCF cannot say (torque-speed envelopes, the planes of planar closures, a nominal posture)
comes from a `<custom><text name="trajopt_description">` JSON mapping with side-file keys (what
the exporter writes) and from a YAML side file, merged in that order over the MJCF's own
elements (by joint for actuators, frame for contacts, name otherwise).

Pinocchio reads a rewritten copy of the file (:mod:`trajopt.model.mjcf_prepare`: its MJCF
parser drops all but the first top body, among other things).
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from trajopt.model.description import (
    Element,
    RobotDescription,
    RobotDescriptionError,
    apply_base_and_posture,
    merge_elements,
    side_elements,
    xml_where,
)
from trajopt.model.mjcf_prepare import floats, is_free, joints_of, prepare_for_pinocchio
from trajopt.model.urdf_checks import parse_xml

EMBEDDED_TEXT = "trajopt_description"
GROUND_TYPES = ("Halfspace", "Plane")


def parse_mjcf(src: str, text: str):
    """The lxml root of an MJCF text; errors name the file and line."""
    root = parse_xml(src, text, "mujoco")
    if root.find("worldbody") is None or root.find("worldbody").find("body") is None:
        raise RobotDescriptionError(src, "<worldbody>", "has no <body>")
    return root


def detected_base_type(root) -> str:
    """The base type the MJCF's top body says (see the module docstring)."""
    tops = root.find("worldbody").findall("body")
    if len(tops) != 1:
        return "fixed"
    joints = joints_of(tops[0])
    if len(joints) == 1 and is_free(joints[0]):
        return "free_flyer"
    kinds = []
    for j in joints:
        axis = np.array(floats(j.get("axis"), [0.0, 0.0, 1.0]))
        axis = axis / np.linalg.norm(axis)
        k = int(np.argmax(np.abs(axis)))
        if not np.isclose(abs(axis[k]), 1.0) or axis[k] < 0:
            return "fixed"
        kinds.append((j.get("type", "hinge"), "xyz"[k]))
    if kinds == [("slide", "z")]:
        return "rail"
    if kinds == [("slide", "x"), ("slide", "z"), ("hinge", "y")]:
        return "planar"
    return "fixed"


def _site_names(model: pin.Model, renamed: dict[str, str]) -> dict[str, str]:
    """{renamed site: frame name to use}: the body's or joint's own frame where the site
    coincides with it (the usual case: a site at a link's origin), else the renamed site."""
    use = {}
    for orig, new in renamed.items():
        site = model.frames[model.getFrameId(new)]
        other = next((f for f in model.frames if f.name == orig), None)
        same = (
            other is not None
            and other.parentJoint == site.parentJoint
            and (other.placement.inverse() * site.placement).isIdentity(1e-12)
        )
        use[new] = orig if same else new
    return use


def _connects(src: str, root) -> list:
    """The `<connect>` elements, checked (a name Pinocchio cannot find would crash it)."""
    eq = root.find("equality")
    if eq is None:
        return []
    sites = {el.get("name") for el in root.iter("site")}
    bodies = {el.get("name") for el in root.iter("body")}
    out = []
    for el in eq:
        if not isinstance(el.tag, str):
            continue
        if el.tag != "connect":
            raise RobotDescriptionError(
                src, xml_where(el), "only <connect> equality constraints are supported"
            )
        if el.get("site1") is not None or el.get("site2") is not None:
            for key in ("site1", "site2"):
                if el.get(key) not in sites:
                    raise RobotDescriptionError(
                        src, xml_where(el), f"{key}={el.get(key)!r} names no <site>"
                    )
        else:
            for key in ("body1", "body2"):
                if el.get(key) not in bodies:
                    raise RobotDescriptionError(
                        src, xml_where(el), f"{key}={el.get(key)!r} names no <body>"
                    )
        out.append(el)
    return out


def _embedded(src: str, root) -> dict:
    for el in root.iter("text"):
        if el.get("name") == EMBEDDED_TEXT and el.getparent().tag == "custom":
            try:
                data = json.loads(el.get("data", ""))
            except json.JSONDecodeError as exc:
                raise RobotDescriptionError(
                    src, xml_where(el), f"data is not JSON: {exc.msg}"
                ) from None
            if not isinstance(data, dict):
                raise RobotDescriptionError(src, xml_where(el), "data must be a JSON object")
            return data
    return {}


def _site_frame(model: pin.Model, name: str) -> int:
    """Frame id of the site `name` (Pinocchio adds sites as OP_FRAMEs)."""
    for i, f in enumerate(model.frames):
        if f.name == name and f.type == pin.FrameType.OP_FRAME:
            return i
    return model.getFrameId(name) if model.existFrame(name) else -1


def _frame_at(model: pin.Model, name: str, joint: int, placement: pin.SE3) -> str:
    """`name` if its frame is on `joint` at `placement`, else a new frame there (`name`,
    suffixed if taken); returns the frame's name."""
    if model.existFrame(name):
        f = model.frames[model.getFrameId(name)]
        if f.parentJoint == joint and (f.placement.inverse() * placement).isIdentity(1e-12):
            return name
        name = f"{name}__at_joint_{model.names[joint]}"
        if model.existFrame(name):
            return name
    parent_frame = model.getFrameId(model.names[joint], pin.FrameType.JOINT) if joint > 0 else 0
    model.addFrame(pin.Frame(name, joint, parent_frame, placement, pin.FrameType.OP_FRAME))
    return name


def _closure_elements(src, connects, constraints, model, aliases, warnings) -> list[Element]:
    if len(constraints) != len(connects):
        raise RobotDescriptionError(
            src, "<equality>", f"Pinocchio read {len(constraints)} of {len(connects)} <connect>"
        )
    out = []
    for i, (el, cm) in enumerate(zip(connects, constraints, strict=True)):
        name = el.get("name") or f"connect_{i}"
        if el.get("site1") is not None:
            names = [aliases.get(el.get(k), el.get(k)) for k in ("site1", "site2")]
        else:
            names = [f"{name}_1", f"{name}_2"]
            warnings.append(
                f"{src}: {xml_where(el)}: the body1/body2 form closes the loop where it is at "
                "qpos0 (MuJoCo's definition); sites (site1/site2) state the anchors explicitly"
            )
        frames = [
            _frame_at(model, n, j, p)
            for n, j, p in zip(
                names,
                (cm.joint1_id, cm.joint2_id),
                (cm.joint1_placement, cm.joint2_placement),
                strict=True,
            )
        ]
        for n, f in zip(names, frames, strict=True):
            if n != f and el.get("site1") is not None:
                warnings.append(
                    f"{src}: {xml_where(el)}: frame {n!r} is not where the site is; the closure "
                    f"uses the added frame {f!r}"
                )
        attrs = {"name": name, "frame1": frames[0], "frame2": frames[1], "type": "point"}
        out.append(Element("closure", attrs, xml_where(el)))
    return out


def _actuator_elements(src, root, model, warnings) -> list[Element]:
    act = root.find("actuator")
    if act is None:
        return []
    out = []
    for el in act:
        if not isinstance(el.tag, str):
            continue
        if el.tag != "motor":
            warnings.append(f"{src}: {xml_where(el)} is not a torque <motor>: not an actuator")
            continue
        joint = el.get("joint")
        if joint is None:
            raise RobotDescriptionError(
                src, xml_where(el), "only joint transmissions (joint=..) are supported"
            )
        if not model.existJointName(joint):
            raise RobotDescriptionError(src, xml_where(el), f"joint={joint!r} names no joint")
        gear = abs(floats(el.get("gear"), [1.0])[0])
        if gear == 0.0:
            raise RobotDescriptionError(src, xml_where(el), "gear must not be 0")
        limits = []
        if el.get("forcerange") and el.get("forcelimited", "auto") != "false":
            limits.append(max(abs(x) for x in floats(el.get("forcerange"), [])))
        if el.get("ctrlrange") and el.get("ctrllimited", "auto") != "false":
            limits.append(gear * max(abs(x) for x in floats(el.get("ctrlrange"), [])))
        jm = model.joints[model.getJointId(joint)]
        attrs = {
            "name": el.get("name") or joint,
            "joint": joint,
            "gear_ratio": gear,
            "rotor_inertia_kg_m2": float(model.armature[jm.idx_v]) / gear**2,
        }
        if limits:
            attrs["peak_torque_nm"] = min(limits)
        out.append(Element("actuator", attrs, xml_where(el)))
    return out


def _spring_elements(src, root, aliases, warnings) -> list[Element]:
    out = []
    for el in root.iter("spatial"):
        sites = [
            aliases.get(s.get("site"), s.get("site"))
            for s in el
            if isinstance(s.tag, str) and s.tag == "site"
        ]
        stiffness = float(el.get("stiffness", 0.0))
        if stiffness <= 0.0:
            continue
        if len(sites) != 2 or len(el) != 2:
            warnings.append(f"{src}: {xml_where(el)}: only two-site spring tendons are loaded")
            continue
        lengths = floats(el.get("springlength"), [])
        if len(lengths) == 2 and lengths[0] <= 0.0:
            natural, tension_only = lengths[1], True
        elif len(lengths) == 1 and lengths[0] >= 0.0:
            natural, tension_only = lengths[0], False
        else:
            raise RobotDescriptionError(
                src, xml_where(el), f"springlength={el.get('springlength')!r}: give L or '0 L'"
            )
        attrs = {
            "name": el.get("name") or f"{sites[0]}-{sites[1]}",
            "frame1": sites[0],
            "frame2": sites[1],
            "stiffness_n_per_m": stiffness,
            "natural_length_m": natural,
            "damping_ns_per_m": float(el.get("damping", 0.0)),
            "tension_only": tension_only,
        }
        out.append(Element("spring", attrs, xml_where(el)))
    return out


def _contact_elements(src, model, collision, aliases, warnings) -> list[Element]:
    """Colliding spheres on moving bodies; the frame is a site at the sphere's centre if any."""
    out, skipped = [], []
    if collision is None:
        return out
    for obj in collision.geometryObjects:
        if obj.parentJoint == 0:
            continue
        if type(obj.geometry).__name__ != "Sphere":
            skipped.append(obj.name)
            continue
        frame = None
        for f in model.frames:
            if (
                f.parentJoint == obj.parentJoint
                and f.type == pin.FrameType.OP_FRAME
                and np.allclose(f.placement.translation, obj.placement.translation, atol=1e-12)
            ):
                frame = aliases.get(f.name, f.name)
                break
        if frame is None:
            frame = _frame_at(model, f"{obj.name}_centre", obj.parentJoint, obj.placement)
        attrs = {"name": obj.name, "frame": frame, "radius_m": float(obj.geometry.radius)}
        out.append(Element("contact", attrs, f"<geom name={obj.name!r}>"))
    if skipped:
        warnings.append(
            f"{src}: {len(skipped)} colliding geom(s) that are not spheres (first: {skipped[0]!r})"
            " are not contacts (declare contacts in a side file)"
        )
    return out


def _geometry(model, path: Path, kind, src: str, warnings: list[str]):
    try:
        geom = pin.buildGeomFromMJCF(model, str(path), kind)
    except (RuntimeError, ValueError) as exc:
        warnings.append(f"{src}: {kind} geometry not built ({exc})")
        return None
    keep = pin.GeometryModel()
    for obj in geom.geometryObjects:
        if obj.parentJoint == 0 and type(obj.geometry).__name__ in GROUND_TYPES:
            continue  # the ground plane is not part of the robot
        keep.addGeometryObject(obj)
    return keep


def _first_massive_body(root) -> str:
    body = root.find("worldbody").find("body")
    while True:
        inertial = body.find("inertial")
        if inertial is not None and float(inertial.get("mass", 0.0)) > 0.0:
            return body.get("name")
        child = body.find("body")
        if child is None:
            return body.get("name")
        body = child


def build_mjcf_tree(desc: RobotDescription, warnings: list[str]):
    """(Pinocchio model, visual GeometryModel or None, name) of the description's MJCF; adds
    the MJCF's closures, actuators, springs and contacts to `desc.elements` (the embedded and
    side-file elements merged over them) and sets its base."""
    src = str(desc.tree_path) if desc.tree_path is not None else desc.source
    root = parse_mjcf(src, desc.tree_text)
    folder = desc.tree_path.parent if desc.tree_path is not None else Path.cwd()
    embedded = _embedded(src, root)
    detected = detected_base_type(root)
    emb = RobotDescription(source=src, tree_format="mjcf", tree_path=None, tree_text="")
    if embedded:
        unknown = sorted(
            set(embedded)
            - {"base", "nominal_posture", "closures", "actuators", "contacts", "springs"}
        )
        if unknown:
            raise RobotDescriptionError(src, f"{EMBEDDED_TEXT}.{unknown[0]}", "unknown key")
        apply_base_and_posture(emb, src, embedded, f"{EMBEDDED_TEXT}.")
    if desc.base_type_declared:
        base_type, where = desc.base_type, desc.base_type_where
    elif emb.base_type_declared:
        base_type, where = emb.base_type, emb.base_type_where
    else:
        base_type, where = detected, "<worldbody>"
    root_joint = None
    if base_type != detected:
        if base_type == "free_flyer" and detected == "fixed":
            root_joint = pin.JointModelFreeFlyer()
        else:
            raise RobotDescriptionError(
                desc.source,
                where,
                f"base type {base_type!r}, but the MJCF's top body says {detected!r}",
            )
    desc.base_type, desc.base_type_where = base_type, where
    if desc.base_frame is None:
        desc.base_frame = emb.base_frame or _first_massive_body(root)
    if not desc.nominal_posture:
        desc.nominal_where = emb.nominal_where
    desc.nominal_posture = {**emb.nominal_posture, **desc.nominal_posture}

    connects = _connects(src, root)
    renamed = prepare_for_pinocchio(src, root, folder)
    with tempfile.TemporaryDirectory(prefix="trajopt_mjcf_") as tmp:
        path = Path(tmp) / "model.xml"
        path.write_bytes(etree.tostring(root))
        try:
            if root_joint is not None:
                model, constraints = pin.buildModelAndLegacyConstraintsFromMJCF(
                    str(path), root_joint, "root_joint"
                )
            else:
                model, constraints = pin.buildModelAndLegacyConstraintsFromMJCF(str(path))
        except (RuntimeError, ValueError) as exc:
            raise RobotDescriptionError(
                src, "<mujoco>", f"Pinocchio cannot build the model: {exc}"
            ) from None
        visual = _geometry(model, path, pin.GeometryType.VISUAL, src, warnings)
        collision = _geometry(model, path, pin.GeometryType.COLLISION, src, warnings)
    aliases = _site_names(model, renamed)
    derived = _closure_elements(src, connects, constraints, model, aliases, warnings)
    derived += _actuator_elements(src, root, model, warnings)
    derived += _spring_elements(src, root, aliases, warnings)
    derived += _contact_elements(src, model, collision, aliases, warnings)
    if desc.side_file is not None:  # errors name the side file: say where in the MJCF
        name = Path(src).name
        derived = [Element(el.kind, el.attrs, f"{name} {el.where}") for el in derived]
    layers = merge_elements(derived, side_elements(src, embedded, f"{EMBEDDED_TEXT}."))
    desc.elements = merge_elements(layers, desc.elements)
    for el in desc.of_kind("actuator"):
        if el.attrs.get("no_load_speed_rad_s") is None:
            raise RobotDescriptionError(
                desc.source,
                el.where,
                f"joint {el.attrs.get('joint')!r}: MJCF gives no speed limit; declare "
                "no_load_speed_rad_s (and full_torque_speed_rad_s) in a side file's actuators",
            )
    return model, visual, root.get("model", "robot")
