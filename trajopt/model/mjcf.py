"""Export a `RobotModel` to MJCF, so MuJoCo can act as an independent second physics engine.

The export walks the Pinocchio model (not the URDF), so MuJoCo sees exactly the bodies, masses
and inertias the rest of trajopt uses: one MJCF body per Pinocchio joint, carrying that joint's
inertia (Pinocchio has already merged the fixed links, e.g. the paws, into it), placed at
`jointPlacements[i]`, with the joint's axis, range, damping, Coulomb friction (`frictionloss`)
and armature. What URDF cannot say is exported from the RobotModel's own elements:

- loop closures: `<equality><connect site1 site2>` between sites at the two calf tips. The
  site form is used (recent MuJoCo; tested with 4.0.1): the `body1/body2 + anchor` form would compute
  the second anchor at qpos0, where our legs are open, and pin the loop in a wrong shape;
- knee springs: a spatial tendon between the knee sites with a dead band
  `springlength="0 L0"`. Inside the dead band MuJoCo applies no spring force, above L0 it pulls
  with k (L - L0): exactly our tension-only cord, and it is a native passive force, so MuJoCo's
  implicit integrators treat it like any other spring. (A tendon with one springlength would
  push when slack.) Difference: tendon damping acts in the dead band too, ours only when taut;
  the generated robots have zero spring damping, and the export refuses a nonzero one unless
  `allow_slack_spring_damping` is set;
- actuators: one `<motor>` per actuated joint, `ctrlrange` = +-peak torque. MuJoCo has no
  torque-speed envelope; a replay applies `Actuator.torque_bound(speed)` itself before writing
  `ctrl` (see `trajopt.crosscheck.mujoco_replay`);
- contacts (`RobotModel.contacts`, the paws): a sphere of the contact's radius at its frame,
  named after the contact, the only colliding geometry, against a ground plane at z = 0, with
  contact softness from :class:`MjcfContact`;
- what MJCF cannot say (torque-speed envelopes, gear ratios and rotor inertias, closure planes,
  the base frame, the nominal posture): side-file data as JSON in
  `<custom><text name="trajopt_description">`, which :mod:`trajopt.model.mjcf_load` reads
  back, so an export loads back as the same robot.

Base types map to MuJoCo joints: rail = slide z, planar = slide x, slide z, hinge y in one body
(Pinocchio's massless intermediate base links are merged), free flyer = freejoint. Coordinates
are in the same order as Pinocchio's except the free flyer's quaternion (MuJoCo w, x, y, z) and
its linear velocity (MuJoCo world frame, Pinocchio body frame): use :func:`qpos_from_q` and
friends.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from lxml import etree

from trajopt.model.mjcf_load import EMBEDDED_TEXT
from trajopt.model.robot import RobotModel
from trajopt.model.side_file import description_data

GROUND_GEOM = "ground"


@dataclass(frozen=True)
class MjcfContact:
    """Paw-ground contact in MuJoCo's terms (soft constraint, see MuJoCo's `solref`).

    `stiffness_n_per_m` > 0 selects MuJoCo's direct form solref = (-k/m, -b/m) with the
    contact's effective mass `effective_mass_kg`, i.e. a spring-damper of k N/m and b Ns/m on
    that mass; otherwise `timeconst_s` and `dampratio` give solref = (timeconst, dampratio).
    """

    friction_coefficient: float = 1.0
    timeconst_s: float = 0.005
    dampratio: float = 1.0
    stiffness_n_per_m: float = 0.0
    damping_ns_per_m: float = 0.0
    effective_mass_kg: float = 1.0
    impedance: tuple[float, float, float] = (0.99, 0.99, 0.001)  # solimp d0, dwidth, width

    def solref(self) -> tuple[float, float]:
        if self.stiffness_n_per_m > 0.0:
            m = self.effective_mass_kg
            return (-self.stiffness_n_per_m / m, -self.damping_ns_per_m / m)
        return (self.timeconst_s, self.dampratio)


@dataclass(frozen=True)
class MjcfOptions:
    """Simulation options written into the MJCF (`<option>` and the closures' softness)."""

    timestep_s: float = 5e-4
    integrator: str = "implicitfast"  # Euler | implicit | implicitfast | RK4
    contact: MjcfContact = MjcfContact()
    ground: bool = True
    closure_timeconst_s: float | None = None  # None: 2 * timestep, MuJoCo's stiffest stable
    closure_dampratio: float = 1.0
    closure_impedance: tuple[float, float, float] = (0.9999, 0.9999, 0.001)
    allow_slack_spring_damping: bool = False

    def __post_init__(self) -> None:
        if not (0.0 < self.timestep_s <= 0.05):
            raise ValueError(f"timestep_s must be in (0, 0.05] s, got {self.timestep_s}")
        if self.integrator not in ("Euler", "implicit", "implicitfast", "RK4"):
            raise ValueError(
                f"integrator must be Euler, implicit, implicitfast or RK4, got {self.integrator!r}"
            )
        if self.contact.friction_coefficient < 0.0:
            raise ValueError(
                f"friction_coefficient must be >= 0, got {self.contact.friction_coefficient}"
            )


def _fmt(x: float) -> str:
    return repr(float(x)) if x != 0.0 else "0"


def _vec(v) -> str:
    return " ".join(_fmt(x) for x in np.asarray(v, dtype=float).ravel())


def _quat_wxyz(rotation: np.ndarray) -> np.ndarray:
    xyzw = pin.Quaternion(rotation).coeffs()
    return np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]])


def _placement(el, m: pin.SE3) -> None:
    if np.linalg.norm(m.translation) > 0.0:
        el.set("pos", _vec(m.translation))
    if not np.allclose(m.rotation, np.eye(3), atol=0.0, rtol=0.0):
        el.set("quat", _vec(_quat_wxyz(m.rotation)))


def _joint_axis(model: pin.Model, data: pin.Data, i: int) -> tuple[str, np.ndarray]:
    """('hinge' | 'slide' | 'free', axis in the joint frame) from the motion subspace."""
    jm = model.joints[i]
    if jm.shortname() == "JointModelFreeFlyer":
        return "free", np.zeros(3)
    if jm.nv != 1 or jm.nq != 1:
        raise ValueError(
            f"joint {model.names[i]!r} ({jm.shortname()}, nq={jm.nq}, nv={jm.nv}): the MJCF "
            "export supports 1-dof revolute/prismatic joints and the free flyer"
        )
    s = np.asarray(data.joints[i].S).ravel()
    linear, angular = s[:3], s[3:]
    if np.linalg.norm(angular) > 0.0 and np.linalg.norm(linear) == 0.0:
        return "hinge", angular / np.linalg.norm(angular)
    if np.linalg.norm(linear) > 0.0 and np.linalg.norm(angular) == 0.0:
        return "slide", linear / np.linalg.norm(linear)
    raise ValueError(f"joint {model.names[i]!r}: screw joints cannot be exported to MJCF")


def _children(model: pin.Model) -> dict[int, list[int]]:
    kids: dict[int, list[int]] = {i: [] for i in range(model.njoints)}
    for i in range(1, model.njoints):
        kids[model.parents[i]].append(i)
    return kids


def _body_name(model: pin.Model, i: int) -> str:
    """The child link of joint i: the first BODY frame attached to it."""
    for f in model.frames:
        if f.parentJoint == i and f.type == pin.FrameType.BODY:
            return f.name
    return model.names[i]


def _site_frames(robot: RobotModel) -> set[str]:
    """Frames exported as sites: every link, plus the closure, spring and paw frames."""
    names = {f.name for f in robot.model.frames if f.type == pin.FrameType.BODY}
    for c in robot.closures:
        names |= {c.frame1, c.frame2}
    for s in robot.springs:
        names |= {s.frame1, s.frame2}
    names |= {c.frame for c in robot.contacts}
    names.discard("universe")
    return names


def _merged_into_child(model: pin.Model, kids: dict[int, list[int]], i: int) -> bool:
    """A massless joint body whose only child joint sits at its origin (planar base links)."""
    if i == 0 or model.inertias[i].mass > 0.0 or len(kids[i]) != 1:
        return False
    child = kids[i][0]
    return model.jointPlacements[child].isIdentity() and model.joints[i].nv == 1


def to_mjcf(robot: RobotModel, options: MjcfOptions | None = None) -> str:
    """MJCF text of `robot` (see the module docstring for what maps to what)."""
    opt = options or MjcfOptions()
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    for s in robot.springs:
        if s.damping_ns_per_m > 0.0 and not opt.allow_slack_spring_damping:
            raise ValueError(
                f"spring {s.name!r}: damping_ns_per_m = {s.damping_ns_per_m} would act on the "
                "MuJoCo tendon when slack too; set allow_slack_spring_damping=True to accept"
            )
    kids = _children(model)
    sites = _site_frames(robot)
    contacts = {c.frame: c for c in robot.contacts}

    root = etree.Element("mujoco", model=robot.name)
    root.append(
        etree.Comment(
            " Generated by trajopt.model.mjcf.to_mjcf from the Pinocchio model: regenerate, "
            "do not edit. "
        )
    )
    etree.SubElement(root, "compiler", angle="radian", inertiafromgeom="false")
    custom = etree.SubElement(root, "custom")
    etree.SubElement(custom, "text", name=EMBEDDED_TEXT, data=json.dumps(description_data(robot)))
    g = np.asarray(model.gravity.linear)
    etree.SubElement(
        root, "option", timestep=_fmt(opt.timestep_s), gravity=_vec(g), integrator=opt.integrator
    )
    c = opt.contact
    default = etree.SubElement(root, "default")
    etree.SubElement(
        default,
        "geom",
        contype="0",
        conaffinity="0",
        condim="3",
        friction=f"{_fmt(c.friction_coefficient)} 0.005 0.0001",
        solref=_vec(c.solref()),
        solimp=_vec(c.impedance),
    )
    assets = etree.SubElement(root, "asset")
    world = etree.SubElement(root, "worldbody")
    drawn: set[str] = set()
    if opt.ground:
        etree.SubElement(
            world,
            "geom",
            name=GROUND_GEOM,
            type="plane",
            size="0 0 1",
            contype="1",
            conaffinity="2",
            rgba="0.8 0.8 0.8 1",
        )

    def add_sites(parent_el, joint_ids: list[int]) -> None:
        for f in model.frames:
            if f.parentJoint in joint_ids and f.name in sites and f.type != pin.FrameType.JOINT:
                _site(parent_el, f)
        for f in model.frames:  # joint frames (knees) named as sites for springs/closures
            if f.parentJoint in joint_ids and f.name in sites and f.type == pin.FrameType.JOINT:
                _site(parent_el, f)
            if f.parentJoint in joint_ids and f.name in contacts and f.name not in drawn:
                drawn.add(f.name)  # once: a frame name may be a joint's and a link's
                geom = etree.SubElement(
                    parent_el,
                    "geom",
                    name=contacts[f.name].name,
                    type="sphere",
                    size=_fmt(max(contacts[f.name].radius_m, 1e-4)),
                    contype="2",
                    conaffinity="1",
                    rgba="0.2 0.7 0.3 1",
                )
                _placement(geom, f.placement)

    def _site(parent_el, f) -> None:
        el = etree.SubElement(parent_el, "site", name=f.name, size="0.005")
        _placement(el, f.placement)

    # Joint 0 (the universe) is the world: a fixed base's body mass sits on a static body.
    if model.inertias[0].mass > 0.0:
        static = etree.SubElement(world, "body", name=f"{robot.name}_static")
        _inertial(static, model.inertias[0])
        add_sites(static, [0])
        _visuals(static, robot, 0, assets)
    else:
        add_sites(world, [0])
        _visuals(world, robot, 0, assets)

    def emit(parent_el, i: int) -> None:
        chain = [i]
        while _merged_into_child(model, kids, chain[-1]):
            chain.append(kids[chain[-1]][0])
        last = chain[-1]
        body = etree.SubElement(parent_el, "body", name=_body_name(model, last))
        _placement(body, model.jointPlacements[i])
        _inertial(body, model.inertias[last])
        for j in chain:
            _joint(body, j)
        add_sites(body, [last])
        _visuals(body, robot, last, assets)
        for k in kids[last]:
            emit(body, k)

    def _joint(body, j: int) -> None:
        kind, axis = _joint_axis(model, data, j)
        name = model.names[j]
        if kind == "free":
            etree.SubElement(body, "freejoint", name=name)
            return
        iv = model.joints[j].idx_v
        iq = model.joints[j].idx_q
        el = etree.SubElement(body, "joint", name=name, type=kind, axis=_vec(axis))
        lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
        if np.isfinite(lo) and np.isfinite(hi) and lo < hi:
            el.set("limited", "true")
            el.set("range", f"{_fmt(lo)} {_fmt(hi)}")
        for attr, value in (
            ("damping", model.damping[iv]),
            ("frictionloss", model.friction[iv]),
            ("armature", model.armature[iv]),
        ):
            if value != 0.0:
                el.set(attr, _fmt(value))

    for k in kids[0]:
        emit(world, k)

    if robot.springs:
        tendon = etree.SubElement(root, "tendon")
        for s in robot.springs:
            t = etree.SubElement(
                tendon,
                "spatial",
                name=s.name,
                stiffness=_fmt(s.stiffness_n_per_m),
                springlength=(
                    f"0 {_fmt(s.natural_length_m)}" if s.tension_only else _fmt(s.natural_length_m)
                ),
                width="0.002",
            )
            if s.damping_ns_per_m > 0.0:
                t.set("damping", _fmt(s.damping_ns_per_m))
            etree.SubElement(t, "site", site=s.frame1)
            etree.SubElement(t, "site", site=s.frame2)
    if robot.closures:
        eq = etree.SubElement(root, "equality")
        tc = opt.closure_timeconst_s if opt.closure_timeconst_s else 2.0 * opt.timestep_s
        for cl in robot.closures:
            etree.SubElement(
                eq,
                "connect",
                name=cl.name,
                site1=cl.frame1,
                site2=cl.frame2,
                solref=f"{_fmt(tc)} {_fmt(opt.closure_dampratio)}",
                solimp=_vec(opt.closure_impedance),
            )
    if robot.actuators:
        act = etree.SubElement(root, "actuator")
        for a in robot.actuators:
            etree.SubElement(
                act,
                "motor",
                name=a.name,
                joint=a.joint,
                gear="1",
                ctrllimited="true",
                ctrlrange=f"{_fmt(-a.peak_torque_nm)} {_fmt(a.peak_torque_nm)}",
            )
    if not len(assets):
        root.remove(assets)
    return etree.tostring(root, pretty_print=True, encoding="unicode")


MESH_SUFFIXES = (".stl", ".obj", ".msh")


def _visuals(body, robot: RobotModel, joint: int, assets) -> None:
    """The visual geometry on `joint` as non-colliding geoms (massless: inertiafromgeom is
    off), so an export is drawn, and stands as tall, as the robot."""
    if robot.visual_model is None:
        return
    contact_names = {c.name for c in robot.contacts}
    for obj in robot.visual_model.geometryObjects:
        if obj.parentJoint != joint:
            continue
        g = obj.geometry
        kind = type(g).__name__
        attrs = {}
        if kind == "Box":
            attrs = {"type": "box", "size": _vec(g.halfSide)}
        elif kind == "Sphere":
            attrs = {"type": "sphere", "size": _fmt(g.radius)}
        elif kind in ("Cylinder", "Capsule"):
            attrs = {"type": kind.lower(), "size": f"{_fmt(g.radius)} {_fmt(g.halfLength)}"}
        elif obj.meshPath and obj.meshPath.lower().endswith(MESH_SUFFIXES):
            mesh = f"{obj.name}_mesh"
            etree.SubElement(
                assets, "mesh", name=mesh, file=obj.meshPath, scale=_vec(obj.meshScale)
            )
            attrs = {"type": "mesh", "mesh": mesh}
        else:
            body.append(etree.Comment(f" visual {obj.name!r} ({kind}) not exported "))
            continue
        name = obj.name if obj.name not in contact_names else f"{obj.name}_visual"
        geom = etree.SubElement(body, "geom", name=name, **attrs)
        geom.set("rgba", _vec(obj.meshColor))
        _placement(geom, obj.placement)


def _inertial(body, inertia: pin.Inertia) -> None:
    if inertia.mass <= 0.0:
        return
    i = np.asarray(inertia.inertia)
    etree.SubElement(
        body,
        "inertial",
        pos=_vec(inertia.lever),
        mass=_fmt(inertia.mass),
        fullinertia=_vec([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]),
    )


# ------------------------------------------------------------------ coordinate conversion
def _free_flyer(robot: RobotModel) -> tuple[int, int] | None:
    for i in range(1, robot.model.njoints):
        if robot.model.joints[i].shortname() == "JointModelFreeFlyer":
            return robot.model.joints[i].idx_q, robot.model.joints[i].idx_v
    return None


def qpos_from_q(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """MuJoCo qpos of Pinocchio configuration q (free-flyer quaternion x,y,z,w -> w,x,y,z)."""
    qpos = np.array(q, dtype=float, copy=True)
    ff = _free_flyer(robot)
    if ff is not None:
        iq = ff[0]
        qpos[iq + 3 : iq + 7] = np.roll(q[iq + 3 : iq + 7], 1)
    return qpos


def q_from_qpos(robot: RobotModel, qpos: np.ndarray) -> np.ndarray:
    """Pinocchio configuration of MuJoCo qpos (inverse of :func:`qpos_from_q`)."""
    q = np.array(qpos, dtype=float, copy=True)
    ff = _free_flyer(robot)
    if ff is not None:
        iq = ff[0]
        q[iq + 3 : iq + 7] = np.roll(qpos[iq + 3 : iq + 7], -1)
    return q


def _root_rotation(robot: RobotModel, q: np.ndarray, iq: int) -> np.ndarray:
    x, y, z, w = q[iq + 3 : iq + 7]
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


def qvel_from_v(robot: RobotModel, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """MuJoCo qvel of Pinocchio velocity v at q (free-flyer linear velocity to the world)."""
    qvel = np.array(v, dtype=float, copy=True)
    ff = _free_flyer(robot)
    if ff is not None:
        iq, iv = ff
        qvel[iv : iv + 3] = _root_rotation(robot, q, iq) @ v[iv : iv + 3]
    return qvel


def v_from_qvel(robot: RobotModel, q: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """Pinocchio velocity of MuJoCo qvel at Pinocchio configuration q."""
    v = np.array(qvel, dtype=float, copy=True)
    ff = _free_flyer(robot)
    if ff is not None:
        iq, iv = ff
        v[iv : iv + 3] = _root_rotation(robot, q, iq).T @ qvel[iv : iv + 3]
    return v
