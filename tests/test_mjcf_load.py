"""MJCF loading: an export loads back as the same robot; a hand-written MJCF closed chain loads."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from trajopt.model.closure import closure_residual
from trajopt.model.extent import standing_height
from trajopt.model.load import load_robot
from trajopt.model.mjcf import to_mjcf
from trajopt.model.olympus import OlympusParams, build_robot
from trajopt.model.posture import nominal_configuration

ROBOTS = {
    "biped": OlympusParams(),
    "quadruped": OlympusParams(name="olympus_quadruped", legs=4),
    "leg_rail": OlympusParams(name="olympus_leg", legs=1, base="rail"),
    "planar": OlympusParams(base="planar"),
    "fixed": OlympusParams(base="fixed"),
}


def _round_trip(params, tmp_path):
    robot = build_robot(params)
    path = tmp_path / f"{params.name}.xml"
    path.write_text(to_mjcf(robot))
    return robot, load_robot(path)


def _random_state(robot, rng):
    model = robot.model
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -1.0)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, 1.0)
    q = pin.randomConfiguration(model, np.maximum(lo, -3.0), np.minimum(hi, 3.0))
    return q, rng.normal(size=robot.nv)


@pytest.mark.parametrize("which", list(ROBOTS))
def test_export_loads_back_with_the_same_dynamics(which, tmp_path):
    robot, back = _round_trip(ROBOTS[which], tmp_path)
    a, b = robot.model, back.model
    assert list(b.names) == list(a.names)
    assert (b.nq, b.nv) == (a.nq, a.nv)
    assert back.base_type == robot.base_type and back.base_frame == robot.base_frame
    assert back.total_mass_kg == pytest.approx(robot.total_mass_kg, abs=1e-12)
    for i in range(a.njoints):
        ia, ib = a.inertias[i], b.inertias[i]
        assert ib.mass == pytest.approx(ia.mass, abs=1e-9), a.names[i]
        np.testing.assert_allclose(ib.lever, ia.lever, atol=1e-9, err_msg=a.names[i])
        np.testing.assert_allclose(ib.inertia, ia.inertia, atol=1e-9, err_msg=a.names[i])
    np.testing.assert_allclose(b.armature, a.armature, atol=1e-15)
    np.testing.assert_allclose(b.damping, a.damping, atol=1e-15)
    rng = np.random.default_rng(7)
    da, db = a.createData(), b.createData()
    for _ in range(3):
        q, v = _random_state(robot, rng)
        ma, mb = pin.crba(a, da, q), pin.crba(b, db, q)
        ma, mb = np.triu(ma) + np.triu(ma, 1).T, np.triu(mb) + np.triu(mb, 1).T
        assert np.abs(ma).max() > 1e-3  # not a vacuous comparison
        np.testing.assert_allclose(mb, ma, atol=1e-9)
        np.testing.assert_allclose(
            pin.nonLinearEffects(b, db, q, v), pin.nonLinearEffects(a, da, q, v), atol=1e-9
        )
        tau = rng.normal(size=robot.nv)
        np.testing.assert_allclose(pin.aba(b, db, q, v, tau), pin.aba(a, da, q, v, tau), atol=1e-8)
        # the same closures: equal residuals at an open posture (planar rows included)
        ra, rb = closure_residual(robot, q), closure_residual(back, q)
        assert np.abs(ra).max() > 1e-3
        np.testing.assert_allclose(rb, ra, atol=1e-12)


@pytest.mark.parametrize("which", ["biped", "quadruped"])
def test_export_loads_back_with_the_same_elements(which, tmp_path):
    robot, back = _round_trip(ROBOTS[which], tmp_path)

    def strip(items):  # frame/joint ids may differ (the MJCF model has sites as frames)
        return [
            {k: v for k, v in vars(x).items() if not k.endswith("_id") and "placement" not in k}
            for x in items
        ]

    for kind in ("closures", "actuators", "springs", "contacts"):
        assert strip(getattr(back, kind)) == strip(getattr(robot, kind)), kind
    for ca, cb in zip(robot.closures, back.closures, strict=True):
        assert (cb.placement1.inverse() * ca.placement1).isIdentity(1e-12)
        assert (cb.placement2.inverse() * ca.placement2).isIdentity(1e-12)
    assert back.nominal_posture == robot.nominal_posture
    assert back.legs == []  # OLYMPUS's closed-form metadata is not part of the description
    assert back.warnings == []
    q = nominal_configuration(back)
    assert np.abs(closure_residual(back, q)).max() < 1e-10
    assert np.abs(closure_residual(robot, q)).max() < 1e-10
    np.testing.assert_allclose(q, nominal_configuration(robot), atol=1e-9)
    # the visual geometry is exported too: the same standing height (0.485 m for the biped)
    assert standing_height(back, q) == pytest.approx(standing_height(robot, q), abs=1e-12)
    # MJCF draws every geom: the robot's visuals plus the contact spheres
    n_visual = len(robot.visual_model.geometryObjects) + len(robot.contacts)
    assert len(back.visual_model.geometryObjects) == n_visual


FOUR_BAR = """<mujoco model="four_bar">
  <compiler angle="radian" inertiafromgeom="false"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="crank" pos="0 0 0.5">
      <inertial pos="0.05 0 0" mass="0.4" diaginertia="0.001 0.002 0.0015"/>
      <joint name="crank_joint" type="hinge" axis="0 1 0" range="-3 3"/>
      <body name="coupler" pos="0.1 0 0">
        <inertial pos="0.15 0 0" mass="0.6" diaginertia="0.001 0.006 0.0055"/>
        <joint name="coupler_joint" type="hinge" axis="0 1 0" range="-3 3"/>
        <site name="coupler_tip" pos="0.3 0 0"/>
        <geom name="toe" type="sphere" size="0.02" pos="0.15 0 -0.05" contype="1" conaffinity="1"/>
      </body>
    </body>
    <body name="rocker" pos="0.25 0 0.5">
      <inertial pos="0 0 -0.1" mass="0.5" diaginertia="0.003 0.003 0.0005"/>
      <joint name="rocker_joint" type="hinge" axis="0 1 0" range="-3 3"/>
      <site name="rocker_tip" pos="0 0 -0.2"/>
    </body>
  </worldbody>
  <equality>
    <connect name="four_bar_loop" site1="coupler_tip" site2="rocker_tip"/>
  </equality>
  <actuator>
    <motor name="crank_motor" joint="crank_joint" gear="6" ctrlrange="-2 2" forcerange="-15 15"/>
  </actuator>
</mujoco>
"""


def test_a_hand_written_mjcf_four_bar_with_a_side_file(tmp_path):
    """Two top bodies (Pinocchio reads only the first: wrapped), a site connect, a geared motor;
    the side file adds the envelope and the nominal posture. The mass matrix is MuJoCo's."""
    (tmp_path / "four_bar.xml").write_text(FOUR_BAR)
    (tmp_path / "four_bar.yaml").write_text(
        "mjcf: four_bar.xml\n"
        "actuators:\n  - {joint: crank_joint, no_load_speed_rad_s: 30.0}\n"
        "nominal_posture: {crank_joint: 0.3, coupler_joint: -0.2, rocker_joint: 0.1}\n"
    )
    robot = load_robot(tmp_path / "four_bar.yaml")
    assert robot.nq == 3 and robot.base_type == "fixed"
    assert robot.base_frame == "crank"
    [closure] = robot.closures
    assert (closure.name, closure.frame1, closure.frame2) == (
        "four_bar_loop",
        "coupler_tip",
        "rocker_tip",
    )
    [motor] = robot.actuators
    # peak torque: min(max |forcerange|, max |ctrlrange| * gear) = min(15, 12)
    assert motor.peak_torque_nm == 12.0 and motor.gear_ratio == 6.0
    assert motor.no_load_speed_rad_s == 30.0
    [toe] = robot.contacts
    assert toe.radius_m == 0.02
    q = nominal_configuration(robot, clearance_m=None)
    assert np.abs(closure_residual(robot, q)).max() < 1e-10
    assert q[robot.idx_q("crank_joint")] == 0.3  # the actuated joint is kept
    # independent check of the loop: the rocker tip from planar trigonometry
    pin.framesForwardKinematics(robot.model, robot.data, q)
    tip = robot.data.oMf[robot.frame_id("rocker_tip")].translation
    a = q[robot.idx_q("rocker_joint")]  # about +y: the tip (0, 0, -0.2) swings to -x
    np.testing.assert_allclose(
        tip, [0.25 - 0.2 * np.sin(a), 0.0, 0.5 - 0.2 * np.cos(a)], atol=1e-12
    )
    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "four_bar.xml"))
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    mass = pin.crba(robot.model, robot.data, q)
    np.testing.assert_allclose(full, np.triu(mass) + np.triu(mass, 1).T, atol=1e-12)
    np.testing.assert_allclose(
        d.site_xpos[1], robot.data.oMf[robot.frame_id("rocker_tip")].translation, atol=1e-12
    )


def test_mjcf_motor_without_a_speed_limit_names_the_fix(tmp_path):
    from trajopt.model.description import RobotDescriptionError

    (tmp_path / "four_bar.xml").write_text(FOUR_BAR)
    with pytest.raises(RobotDescriptionError, match="crank_joint.*no_load_speed_rad_s"):
        load_robot(tmp_path / "four_bar.xml")


def test_mjcf_anchor_form_and_bad_connect(tmp_path):
    from trajopt.model.description import RobotDescriptionError

    text = FOUR_BAR.replace("<motor", "<!-- motor").replace(
        "/>\n  </actuator>", "-->\n  </actuator>"
    )
    anchor = text.replace(
        'site1="coupler_tip" site2="rocker_tip"', 'body1="coupler" body2="rocker" anchor="0.3 0 0"'
    )
    (tmp_path / "anchor.xml").write_text(anchor)
    robot = load_robot(tmp_path / "anchor.xml")
    assert any("qpos0" in w for w in robot.warnings)
    # MuJoCo's definition: the anchor form is closed at qpos0 (here the zero pose is open)
    q0 = pin.neutral(robot.model)
    assert np.abs(closure_residual(robot, q0)).max() < 1e-12
    bad = text.replace('site2="rocker_tip"', 'site2="no_such_site"')
    (tmp_path / "bad.xml").write_text(bad)
    with pytest.raises(RobotDescriptionError, match="site2='no_such_site' names no <site>"):
        load_robot(tmp_path / "bad.xml")


def test_side_file_base_type_over_an_mjcf(tmp_path):
    from trajopt.model.description import RobotDescriptionError

    (tmp_path / "four_bar.xml").write_text(FOUR_BAR)
    side = "mjcf: four_bar.xml\nactuators: [{joint: crank_joint, no_load_speed_rad_s: 30.0}]\n"
    (tmp_path / "free.yaml").write_text(side + "base: {type: free_flyer, frame: crank}\n")
    robot = load_robot(tmp_path / "free.yaml")
    assert robot.base_type == "free_flyer" and (robot.nq, robot.nv) == (10, 9)
    assert robot.model.joints[1].shortname() == "JointModelFreeFlyer"
    (tmp_path / "rail.yaml").write_text(side + "base: {type: rail}\n")
    with pytest.raises(RobotDescriptionError, match="rail.yaml: base.type: base type 'rail'"):
        load_robot(tmp_path / "rail.yaml")


def test_meshes_are_exported_and_stand_as_tall(tmp_path):
    """A URDF with an STL mesh: the MJCF export references the mesh, and the loaded export
    stands as tall as the URDF robot (vertices in single precision)."""
    trimesh = pytest.importorskip("trimesh")
    tower = trimesh.creation.box(extents=(0.1, 0.1, 0.2))
    tower.apply_translation((0.0, 0.0, 0.1))
    tower.export(tmp_path / "tower.stl")
    (tmp_path / "tower.urdf").write_text(
        """<robot name="tower">
  <trajopt_base type="free_flyer" frame="base"/>
  <link name="base"><inertial><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><mesh filename="tower.stl" scale="1 1 1.5"/></geometry></visual>
  </link>
  <link name="leg"><inertial><origin xyz="0 0 -0.1"/><mass value="0.2"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0001"/></inertial></link>
  <link name="foot"/>
  <joint name="hip" type="revolute"><parent link="base"/><child link="leg"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="3" velocity="10"/></joint>
  <joint name="ankle" type="fixed"><origin xyz="0 0 -0.2"/><parent link="leg"/><child link="foot"/></joint>
  <contact name="foot" frame="foot" radius_m="0.01"/>
  <actuator joint="hip"/>
</robot>
"""
    )
    robot = load_robot(tmp_path / "tower.urdf")
    (tmp_path / "tower.xml").write_text(to_mjcf(robot))
    back = load_robot(tmp_path / "tower.xml")
    assert {type(o.geometry).__name__ for o in back.visual_model.geometryObjects} >= {
        "BVHModelOBBRSS"
    }
    q = nominal_configuration(robot)
    expected = 0.01 + 0.2 + 0.05 + 0.2 * 1.5  # foot radius, leg, mesh origin, scaled tower
    assert standing_height(robot, q) == pytest.approx(expected, abs=1e-6)
    assert standing_height(back, nominal_configuration(back)) == pytest.approx(expected, abs=1e-6)
