"""The robot description: generator, committed URDFs, loader, and its errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from trajopt.model.load import RobotDescriptionError, load_robot
from trajopt.model.olympus import (
    COMMITTED,
    LegGeometry,
    MassModel,
    OlympusParams,
    SpringModel,
    build_robot,
    generate_urdf,
)

ROOT = Path(__file__).resolve().parents[1]
BIPED = ROOT / "urdf" / "olympus_biped.urdf"


@pytest.mark.parametrize("filename", sorted(COMMITTED))
def test_committed_urdf_is_what_the_generator_writes(filename):
    assert (ROOT / "urdf" / filename).read_text() == generate_urdf(COMMITTED[filename])


def test_biped_masses_match_the_paper():
    robot = load_robot(BIPED)
    assert robot.total_mass_kg == pytest.approx(7.9, abs=1e-9)
    # A leg with its three motors is 3.3 kg: everything from the hip down plus the hip stator.
    model = robot.model
    leg_joints = [j for j in range(1, model.njoints) if model.names[j].startswith("left_")]
    moving = sum(model.inertias[j].mass for j in leg_joints)
    assert moving + 0.521 == pytest.approx(3.3, abs=1e-9)
    assert len(robot.closures) == 2
    assert len(robot.springs) == 2
    assert sorted(a.joint for a in robot.actuators) == sorted(
        f"{s}_{j}" for s in ("left", "right") for j in ("hip", "motor_front", "motor_rear")
    )


@pytest.mark.parametrize(
    "base,nq,nv", [("fixed", 10, 10), ("rail", 11, 11), ("planar", 13, 13), ("free_flyer", 17, 16)]
)
def test_every_base_type_loads(base, nq, nv):
    robot = build_robot(OlympusParams(base=base))
    assert (robot.nq, robot.nv, robot.base_type) == (nq, nv, base)
    assert robot.total_mass_kg == pytest.approx(7.9, abs=1e-9)


def test_inertias_are_physical():
    robot = load_robot(BIPED)
    for inertia in robot.model.inertias[1:]:
        if inertia.mass == 0.0:
            continue
        principal = np.linalg.eigvalsh(inertia.inertia)
        assert principal.min() > 0.0
        a, b, c = np.sort(principal)
        assert a + b >= c * (1 - 1e-12)


def test_armature_is_the_reflected_rotor_inertia():
    robot = load_robot(BIPED)
    for act in robot.actuators:
        assert robot.model.armature[act.idx_v] == pytest.approx(4.14e-5 * 10.0**2)


def test_torque_speed_envelope():
    act = load_robot(BIPED).actuators[0]
    w225, w382 = 225 * 2 * np.pi / 60, 382 * 2 * np.pi / 60
    assert act.torque_bound(0.0) == pytest.approx(24.8)
    assert act.torque_bound(-w225) == pytest.approx(24.8)
    assert act.torque_bound(0.5 * (w225 + w382)) == pytest.approx(12.4)
    assert act.torque_bound(w382 + 1.0) == 0.0


def test_yourdfpy_forward_kinematics_agree_with_pinocchio():
    urdf = yourdfpy.URDF.load(str(BIPED), build_scene_graph=True, load_meshes=False)
    robot = load_robot(BIPED)
    model, data = robot.model, robot.data
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = pin.neutral(model)
        q[7:] = rng.uniform(-1.0, 1.0, model.nq - 7)
        cfg = {model.names[j]: q[model.joints[j].idx_q] for j in range(2, model.njoints)}
        urdf.update_cfg(cfg)
        pin.framesForwardKinematics(model, data, q)
        for name in ("left_paw_front", "right_paw_rear", "left_knee_front", "right_calf_rear"):
            frame = model.frames[model.getFrameId(name)]
            link = name if frame.type == pin.FrameType.BODY else urdf.joint_map[name].child
            T = urdf.get_transform(link, "body")  # body is the free-flyer root, at identity
            assert np.allclose(T[:3, 3], data.oMf[model.getFrameId(link)].translation, atol=1e-12)


def _broken(old: str, new: str) -> str:
    text = BIPED.read_text()
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    "old,new,expect",
    [
        ("<robot", "<robot<", "malformed"),
        ('frame1="left_paw_front"', 'frame1="left_paw_nowhere"', "left_paw_nowhere"),
        ('<mass value="', '<mass value="-', "mass must be positive"),
        ("ixx=", 'ixx="1e3" ignored=', "triangle inequality"),
        ('stiffness_n_per_m="435"', 'stiffness_n_per_m="-1"', "stiffness_n_per_m must be >= 0"),
        ('joint="left_motor_front"', 'joint="left_motor_sideways"', "left_motor_sideways"),
    ],
)
def test_bad_input_names_file_and_element(old, new, expect):
    with pytest.raises(RobotDescriptionError) as err:
        load_robot("broken.urdf", text=_broken(old, new))
    assert "broken.urdf" in str(err.value)
    assert expect in str(err.value)


def test_a_loop_encoded_as_urdf_joint_is_rejected():
    extra = (
        '<joint name="closing" type="revolute"><parent link="left_calf_rear"/>'
        '<child link="left_paw_front"/><axis xyz="0 1 0"/>'
        '<limit lower="-1" upper="1" effort="0" velocity="1"/></joint></robot>'
    )
    with pytest.raises(RobotDescriptionError, match="left_paw_front.*already has parent"):
        load_robot("loop.urdf", text=_broken("</robot>", extra))


def test_non_physical_inertia_is_rejected():
    text = _broken('ixx="', 'ixx="-')
    with pytest.raises(RobotDescriptionError, match="positive definite|triangle"):
        load_robot("neg.urdf", text=text)


def test_geometry_that_cannot_close_is_rejected():
    with pytest.raises(ValueError, match="cannot close"):
        generate_urdf(OlympusParams(geometry=LegGeometry(l0=0.5, l1=0.1, l2=0.1, l3=0.2, l4=0.2)))
    with pytest.raises(ValueError, match="positive length"):
        generate_urdf(OlympusParams(geometry=LegGeometry(l1=0.0)))
    with pytest.raises(ValueError, match="raise leg_mass_kg"):
        generate_urdf(OlympusParams(mass=MassModel(leg_mass_kg=1.0)))


def test_spring_natural_length_is_the_knee_distance_at_nominal():
    robot = load_robot(BIPED)
    expected = 0.09 + 2 * 0.18 * np.sin(np.radians(17.5))
    assert robot.springs[0].natural_length_m == pytest.approx(expected, abs=1e-9)
    assert expected == pytest.approx(0.198, abs=1e-3)
    custom = build_robot(OlympusParams(spring=SpringModel(natural_length_m=0.2)))
    assert custom.springs[0].natural_length_m == 0.2


def test_one_leg_rig_is_half_the_biped():
    rig = load_robot(ROOT / "urdf" / "olympus_leg.urdf")
    assert rig.total_mass_kg == pytest.approx(7.9 / 2, abs=1e-9)
    assert len(rig.closures) == 1 and rig.base_type == "rail"


def test_locked_hips_posture():
    from trajopt.model.closure import closure_residual
    from trajopt.model.convention import NOMINAL_THETA, posture_q

    robot = build_robot(OlympusParams(base="rail", lock_hips=True))
    assert robot.nq == 9 and len(robot.actuators) == 4
    q = posture_q(robot, NOMINAL_THETA)
    assert np.max(np.abs(closure_residual(robot, q))) < 1e-10
    with pytest.raises(ValueError, match="locked hip"):
        posture_q(robot, NOMINAL_THETA, hip_rad=0.1)


def test_constraint_models_close_at_a_closed_posture():
    """Pinocchio's own constraint residual (3D point, LOCAL) vanishes where ours does."""
    from trajopt.model.closure import project_closure
    from trajopt.model.convention import posture_q

    robot = load_robot(BIPED)
    models = robot.constraint_models()
    datas = pin.StdVec_RigidConstraintData()
    for cm in models:
        datas.append(cm.createData())
    q = project_closure(robot, posture_q(robot, np.radians(60.0), hip_rad=0.3))
    pin.initConstraintDynamics(robot.model, robot.data, models, datas)
    v = np.zeros(robot.nv)
    tau = pin.rnea(robot.model, robot.data, q, v, np.zeros(robot.nv))  # hold still: a = 0 ...
    a = pin.constraintDynamics(
        robot.model, robot.data, q, v, tau, models, datas, pin.ProximalSettings(1e-12, 1e-8, 20)
    )
    for cd in datas:
        assert np.linalg.norm(cd.c1Mc2.translation) < 1e-10  # the paws coincide
    # ... up to the closure forces, which gravity compensation leaves without work to do.
    assert np.max(np.abs(a)) < 1e-6
    q_open = q.copy()  # an open posture is seen as open
    q_open[robot.idx_q("left_knee_front")] += 0.2
    pin.constraintDynamics(
        robot.model,
        robot.data,
        q_open,
        v,
        tau,
        models,
        datas,
        pin.ProximalSettings(1e-12, 1e-8, 20),
    )
    assert np.linalg.norm(datas[0].c1Mc2.translation) > 1e-2
