"""`trajopt model` on robot files that are not OLYMPUS: a parallelogram-leg hopper as plain URDF
+ YAML side file, its MJCF export, and bad files (exit 2, one line naming file, key, value)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
THIGH_M, SHIN_M, HALF_SPAN_M, FOOT_RADIUS_M = 0.2, 0.25, 0.03, 0.02
NOMINAL_RAD = 0.3

HOPPER_URDF = f"""<robot name="parallelogram_hopper">
  <link name="body">
    <inertial><mass value="1.5"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.006"/></inertial>
    <visual><geometry><box size="0.12 0.08 0.04"/></geometry></visual>
  </link>
  <link name="thigh_front">
    <inertial><origin xyz="0 0 -0.1"/><mass value="0.1"/>
      <inertia ixx="4e-4" ixy="0" ixz="0" iyy="4e-4" iyz="0" izz="1e-5"/></inertial>
  </link>
  <link name="thigh_rear">
    <inertial><origin xyz="0 0 -0.1"/><mass value="0.1"/>
      <inertia ixx="4e-4" ixy="0" ixz="0" iyy="4e-4" iyz="0" izz="1e-5"/></inertial>
  </link>
  <link name="shin">
    <inertial><origin xyz="0 0 -0.1"/><mass value="0.15"/>
      <inertia ixx="8e-4" ixy="0" ixz="0" iyy="8e-4" iyz="0" izz="2e-5"/></inertial>
    <visual><origin xyz="0 0 -0.125"/><geometry><cylinder radius="0.01" length="0.25"/></geometry></visual>
  </link>
  <link name="shin_rear_pin"/>
  <link name="foot"/>
  <joint name="hip_front" type="revolute">
    <origin xyz="{HALF_SPAN_M} 0 0"/><parent link="body"/><child link="thigh_front"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="8" velocity="30"/>
  </joint>
  <joint name="hip_rear" type="revolute">
    <origin xyz="-{HALF_SPAN_M} 0 0"/><parent link="body"/><child link="thigh_rear"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="0" velocity="100"/>
  </joint>
  <joint name="knee" type="revolute">
    <origin xyz="0 0 -{THIGH_M}"/><parent link="thigh_front"/><child link="shin"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="0" velocity="100"/>
  </joint>
  <joint name="shin_rear_pin_joint" type="fixed">
    <origin xyz="-{2 * HALF_SPAN_M} 0 0"/><parent link="shin"/><child link="shin_rear_pin"/>
  </joint>
  <link name="thigh_rear_tip"/>
  <joint name="thigh_rear_tip_joint" type="fixed">
    <origin xyz="0 0 -{THIGH_M}"/><parent link="thigh_rear"/><child link="thigh_rear_tip"/>
  </joint>
  <joint name="ankle" type="fixed">
    <origin xyz="0 0 -{SHIN_M}"/><parent link="shin"/><child link="foot"/>
  </joint>
</robot>
"""

HOPPER_SIDE = f"""urdf: hopper.urdf
base: {{type: free_flyer, frame: body}}
closures:
  - {{name: knee_parallelogram, frame1: shin_rear_pin, frame2: thigh_rear_tip, type: point,
     plane_frame: body}}
actuators:
  - {{joint: hip_front, peak_torque_nm: 8.0}}
contacts:
  - {{name: foot, frame: foot, radius_m: {FOOT_RADIUS_M}}}
nominal_posture: {{hip_front: {NOMINAL_RAD}}}
"""


def trajopt(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "trajopt.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )


def _hopper(tmp_path, side: str = HOPPER_SIDE, urdf: str = HOPPER_URDF) -> Path:
    (tmp_path / "hopper.urdf").write_text(urdf)
    (tmp_path / "hopper.yaml").write_text(side)
    return tmp_path / "hopper.yaml"


def test_model_describes_a_parallelogram_hopper_from_a_side_file(tmp_path):
    out = trajopt("model", str(_hopper(tmp_path)), "--json")
    assert out.returncode == 0, out.stderr
    facts = json.loads(out.stdout)
    assert facts["name"] == "parallelogram_hopper"
    assert (facts["nq"], facts["nv"]) == (10, 9)
    assert facts["base_type"] == "free_flyer" and facts["base_frame"] == "body"
    assert facts["contacts"] == [{"name": "foot", "frame": "foot", "radius_m": FOOT_RADIUS_M}]
    assert facts["warnings"] == []
    assert facts["legs"] == 0 and "nominal_theta_deg" not in facts  # no OLYMPUS keys
    assert facts["total_mass_kg"] == pytest.approx(1.85, abs=1e-12)
    assert facts["loop_closures"] == 1 and facts["closure_residual_m"] < 1e-10
    assert facts["actuated_joints"] == ["hip_front"]
    # a parallelogram keeps the shin vertical (knee = -hip): the foot is THIGH cos + SHIN
    # below the hip axis, the body box top 0.02 above it
    expected = 0.02 + THIGH_M * np.cos(NOMINAL_RAD) + SHIN_M + FOOT_RADIUS_M
    assert facts["standing_height_m"] == pytest.approx(expected, abs=1e-9)


def test_hopper_nominal_posture_is_the_parallelogram(tmp_path):
    from trajopt.model.closure import closure_residual
    from trajopt.model.load import load_robot
    from trajopt.model.posture import nominal_configuration

    robot = load_robot(_hopper(tmp_path))
    q = nominal_configuration(robot)
    assert np.abs(closure_residual(robot, q)).max() < 1e-10
    assert q[robot.idx_q("hip_rear")] == pytest.approx(NOMINAL_RAD, abs=1e-9)
    assert q[robot.idx_q("knee")] == pytest.approx(-NOMINAL_RAD, abs=1e-9)


def test_hopper_exports_to_mjcf_and_loads_back(tmp_path):
    out_xml = tmp_path / "hopper.xml"
    exported = trajopt("export-mjcf", "--robot", str(_hopper(tmp_path)), "--out", str(out_xml))
    assert exported.returncode == 0, exported.stderr
    again = trajopt("model", str(out_xml), "--json")
    assert again.returncode == 0, again.stderr
    first = json.loads(trajopt("model", str(tmp_path / "hopper.yaml"), "--json").stdout)
    facts = json.loads(again.stdout)
    for key in ("nq", "nv", "base_type", "base_frame", "loop_closures", "actuated_joints"):
        assert facts[key] == first[key], key
    assert facts["contacts"] == first["contacts"]
    assert facts["total_mass_kg"] == pytest.approx(first["total_mass_kg"], abs=1e-12)
    assert facts["standing_height_m"] == pytest.approx(first["standing_height_m"], abs=1e-12)
    assert facts["closure_residual_m"] < 1e-10


def _one_error_line(out: subprocess.CompletedProcess, *needles: str) -> str:
    assert out.returncode == 2, (out.stdout, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert "Traceback" not in out.stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


BAD_SIDE_FILES = {
    "missing_frame": (
        HOPPER_SIDE.replace("frame: foot,", "frame: toe,"),
        ("hopper.yaml", "contacts[0]", "frame='toe'", "names no frame"),
    ),
    "missing_joint": (
        HOPPER_SIDE.replace("joint: hip_front,", "joint: hip_middle,"),
        ("hopper.yaml", "actuators[0]", "'hip_middle'", "names no joint"),
    ),
    "posture_joint": (
        HOPPER_SIDE.replace("{hip_front: 0.3}", "{ankle_pitch: 0.3}"),
        ("hopper.yaml", "nominal_posture.ankle_pitch", "'ankle_pitch'", "names no joint"),
    ),
    "missing_urdf": (
        HOPPER_SIDE.replace("urdf: hopper.urdf", "urdf: vendor/hopper.urdf"),
        ("hopper.yaml", "urdf", "'vendor/hopper.urdf'", "no such file"),
    ),
    "not_a_mapping": (
        "- urdf: hopper.urdf\n- base: fixed\n",
        ("hopper.yaml", "top level", "must be a mapping", "list"),
    ),
    "unknown_key": (
        HOPPER_SIDE + "wheels: 4\n",
        ("hopper.yaml", "wheels", "unknown key", "value 4"),
    ),
    "unknown_element_key": (
        HOPPER_SIDE.replace("radius_m: 0.02", "radius_mm: 20"),
        ("hopper.yaml", "contacts[0].radius_mm", "unknown key", "value 20"),
    ),
    "not_a_number": (
        HOPPER_SIDE.replace("peak_torque_nm: 8.0", "peak_torque_nm: lots"),
        ("hopper.yaml", "actuators[0]", "peak_torque_nm='lots'", "not a number"),
    ),
    "cannot_close": (  # the shin's pin is 0.06 m from the knee, the knee 0.19 m from the body
        HOPPER_SIDE.replace("frame2: thigh_rear_tip", "frame2: body"),
        ("hopper.yaml", "nominal_posture", "knee_parallelogram", "cannot close"),
    ),
}


@pytest.mark.parametrize("case", list(BAD_SIDE_FILES))
def test_bad_side_files_exit_2_with_one_line(case, tmp_path):
    side, needles = BAD_SIDE_FILES[case]
    _one_error_line(trajopt("model", str(_hopper(tmp_path, side))), *needles)


def test_a_missing_robot_file_exits_2(tmp_path):
    _one_error_line(trajopt("model", str(tmp_path / "nope.yaml")), "nope.yaml", "no such file")
    _one_error_line(trajopt("model", str(tmp_path / "nope.xml")), "nope.xml", "no such file")


def test_a_bad_mjcf_exits_2_naming_the_element(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text(
        "<mujoco model='m'><worldbody><body name='a'>"
        "<inertial pos='0 0 0' mass='1' diaginertia='1 1 1'/><joint name='j'/>"
        "<site name='s'/></body></worldbody>\n"
        "<equality><connect name='loop' site1='s' site2='nope'/></equality></mujoco>"
    )
    _one_error_line(
        trajopt("model", str(bad)), "bad.xml", "<connect name='loop'> (line 2)", "'nope'"
    )


def test_describing_a_non_olympus_robot_imports_no_olympus_module(tmp_path):
    side = _hopper(tmp_path)
    code = (
        "import sys; from trajopt.cli.model import describe; describe(sys.argv[1]); "
        "print(sorted(m for m in sys.modules if m in "
        "('trajopt.model.convention', 'trajopt.model.olympus', 'trajopt.model.fivebar')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(side)], capture_output=True, text=True, cwd=ROOT
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
