"""Loading real (CAD-exported) files: near-miss inertias repaired with a warning, far-off ones
refused, missing meshes drawn as primitives, present meshes resolved and measured."""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.model.description import RobotDescriptionError
from trajopt.model.extent import standing_height
from trajopt.model.load import load_robot
from trajopt.model.posture import nominal_configuration

FOOT_RADIUS_M = 0.02
LEG_M = 0.3
BASE_MASS_KG, LEG_MASS_KG = 2.0, 0.5


def _urdf(leg_moments=(4e-3, 4e-3, 1e-3)) -> str:
    ixx, iyy, izz = leg_moments
    return f"""<robot name="cad_hopper">
  <link name="base_link">
    <inertial><origin xyz="0 0 0"/><mass value="{BASE_MASS_KG}"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0.05"/>
      <geometry><mesh filename="package://my_robot/meshes/tower.stl"/></geometry></visual>
    <collision><origin xyz="0 0 0.02"/><geometry><box size="0.2 0.1 0.04"/></geometry></collision>
  </link>
  <link name="leg">
    <inertial><origin xyz="0 0 -0.15"/><mass value="{LEG_MASS_KG}"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>
    <visual><geometry><mesh filename="package://my_robot/meshes/leg.stl"/></geometry></visual>
  </link>
  <link name="foot"/>
  <joint name="hip" type="revolute">
    <origin xyz="0 0 -0.05"/><parent link="base_link"/><child link="leg"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="5" velocity="20"/>
  </joint>
  <joint name="ankle" type="fixed">
    <origin xyz="0 0 -{LEG_M}"/><parent link="leg"/><child link="foot"/>
  </joint>
</robot>
"""


def _write(tmp_path, urdf: str, package_dirs: list[str] | None = None):
    robot_dir = tmp_path / "robot"
    robot_dir.mkdir(exist_ok=True)
    (robot_dir / "hopper.urdf").write_text(urdf)
    side = (
        "urdf: hopper.urdf\n"
        "base: {type: free_flyer, frame: base_link}\n"
        f"contacts: [{{name: foot, frame: foot, radius_m: {FOOT_RADIUS_M}}}]\n"
        "actuators: [{joint: hip}]\n"
    )
    if package_dirs is not None:
        side += f"package_dirs: {package_dirs}\n"
    (robot_dir / "hopper.yaml").write_text(side)
    return robot_dir / "hopper.yaml"


def _meshes(tmp_path):
    """package my_robot under tmp/pkgs (not beside the URDF): a 0.1 x 0.1 x 0.2 m tower whose
    base is at its origin, and a leg bar."""
    trimesh = pytest.importorskip("trimesh")
    folder = tmp_path / "pkgs" / "my_robot" / "meshes"
    folder.mkdir(parents=True)
    tower = trimesh.creation.box(extents=(0.1, 0.1, 0.2))
    tower.apply_translation((0.0, 0.0, 0.1))
    tower.export(folder / "tower.stl")
    leg = trimesh.creation.box(extents=(0.02, 0.02, LEG_M))
    leg.apply_translation((0.0, 0.0, -LEG_M / 2))
    leg.export(folder / "leg.stl")
    return tmp_path / "pkgs"


def _leg_moments(robot) -> np.ndarray:
    return np.linalg.eigvalsh(robot.model.inertias[robot.joint_id("hip")].inertia)


@pytest.fixture(autouse=True)
def _no_ros_path(monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)


def test_inertia_missing_the_triangle_inequality_by_1_percent_is_repaired(tmp_path):
    # 2.02e-3 > 1e-3 + 1e-3: the miss is 0.02e-3 / 2.02e-3 = 0.99 % of the largest moment
    robot = load_robot(_write(tmp_path, _urdf((1e-3, 1e-3, 2.02e-3))))
    [warning] = [w for w in robot.warnings if "repaired" in w]
    assert "<link name='leg'>" in warning and "triangle inequality by 0.99 %" in warning
    # the nearest valid moments (Euclidean): each moved by the miss / 3 onto a + b = c
    d = 0.02e-3 / 3
    np.testing.assert_allclose(
        _leg_moments(robot), [1e-3 + d, 1e-3 + d, 2.02e-3 - d], rtol=0, atol=1e-15
    )
    a, b, c = _leg_moments(robot)
    assert a + b >= c * (1 - 1e-12)
    assert robot.model.inertias[robot.joint_id("hip")].mass == LEG_MASS_KG


def test_inertia_just_not_positive_definite_is_repaired(tmp_path):
    robot = load_robot(_write(tmp_path, _urdf((-1e-5, 1e-3, 1e-3))))
    [warning] = [w for w in robot.warnings if "repaired" in w]
    assert "<link name='leg'>" in warning and "not positive definite by 1 %" in warning
    assert _leg_moments(robot).min() > 0.0


def test_inertia_missing_by_50_percent_fails_naming_the_link(tmp_path):
    with pytest.raises(RobotDescriptionError) as err:
        load_robot(_write(tmp_path, _urdf((1e-3, 1e-3, 4e-3))))
    message = str(err.value)
    assert "hopper.urdf" in message and "<link name='leg'>" in message
    assert "triangle inequality" in message and "relative miss 0.5" in message


def test_missing_meshes_warn_once_and_are_drawn_as_primitives(tmp_path):
    robot = load_robot(_write(tmp_path, _urdf()))
    mesh_warnings = [w for w in robot.warnings if "mesh" in w]
    assert len(mesh_warnings) == 1 and "2 mesh file(s) not found" in mesh_warnings[0]
    shapes = {o.name.rsplit("_", 1)[0]: o for o in robot.visual_model.geometryObjects}
    # base_link: its collision box
    box = shapes["base_link"].geometry
    assert type(box).__name__ == "Box"
    np.testing.assert_allclose(np.asarray(box.halfSide), [0.1, 0.05, 0.02], atol=1e-15)
    # leg: no collision geometry, so the box of the leg's mass and inertia:
    # I_x = m (b^2 + c^2) / 12 etc. for the box's full sizes (a, b, c)
    leg = shapes["leg"].geometry
    a, b, c = 2.0 * np.asarray(leg.halfSide)
    box_moments = LEG_MASS_KG / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    rot = shapes["leg"].placement.rotation  # the box's axes in the leg's frame
    np.testing.assert_allclose(
        rot @ np.diag(box_moments) @ rot.T, np.diag([4e-3, 4e-3, 1e-3]), rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(shapes["leg"].placement.translation, [0, 0, -0.15], atol=1e-15)


def _expected_height_with_meshes() -> float:
    """Standing on the foot sphere, leg straight down: the base is 0.05 + 0.3 + r above the
    ground, the tower's top 0.05 + 0.2 above the base."""
    return FOOT_RADIUS_M + LEG_M + 0.05 + 0.05 + 0.2


def test_present_meshes_resolve_through_package_dirs_and_count_in_the_height(tmp_path):
    pkgs = _meshes(tmp_path)
    robot = load_robot(_write(tmp_path, _urdf(), package_dirs=["../pkgs"]))
    assert not [w for w in robot.warnings if "mesh" in w]
    kinds = {type(o.geometry).__name__ for o in robot.visual_model.geometryObjects}
    assert kinds == {"BVHModelOBBRSS"}
    paths = {o.meshPath for o in robot.visual_model.geometryObjects}
    assert str((pkgs / "my_robot" / "meshes" / "tower.stl").resolve()) in paths
    q = nominal_configuration(robot)
    # vertices are stored in single precision
    assert standing_height(robot, q) == pytest.approx(_expected_height_with_meshes(), abs=1e-6)
    # without the meshes the robot is drawn by primitives, lower (collision box top 0.04 m)
    (tmp_path / "bare").mkdir()
    bare = load_robot(_write(tmp_path / "bare", _urdf()))
    assert standing_height(bare, nominal_configuration(bare)) == pytest.approx(
        FOOT_RADIUS_M + LEG_M + 0.05 + 0.04, abs=1e-12
    )


def test_present_meshes_resolve_through_ros_package_path(tmp_path, monkeypatch):
    pkgs = _meshes(tmp_path)
    monkeypatch.setenv("ROS_PACKAGE_PATH", f"/nonexistent:{pkgs}")
    robot = load_robot(_write(tmp_path, _urdf()))
    assert not [w for w in robot.warnings if "mesh" in w]
    q = nominal_configuration(robot)
    assert standing_height(robot, q) == pytest.approx(_expected_height_with_meshes(), abs=1e-6)
