"""The MJCF export against Pinocchio: masses, inertias, kinematics, dynamics, closures, spring."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from trajopt.dynamics.forces import spring_generalized_force_numeric
from trajopt.model.closure import project_closure
from trajopt.model.mjcf import (
    MjcfOptions,
    q_from_qpos,
    qpos_from_q,
    qvel_from_v,
    to_mjcf,
    v_from_qvel,
)
from trajopt.model.olympus import OlympusParams, build_robot

mujoco = pytest.importorskip("mujoco")

BASES = [("fixed", 2, False), ("rail", 1, False), ("rail", 2, True), ("planar", 2, False)]
BASES += [("free_flyer", 2, False)]


def _export(base: str, legs: int, lock_hips: bool, **options):
    robot = build_robot(OlympusParams(base=base, legs=legs, lock_hips=lock_hips))
    m = mujoco.MjModel.from_xml_string(to_mjcf(robot, MjcfOptions(**options)))
    return robot, m, mujoco.MjData(m)


def _closed_q(robot, theta: float, seed: int = 0) -> np.ndarray:
    """A closed, asymmetric posture with the base moved and (where free) the hips abducted."""
    rng = np.random.default_rng(seed)
    q = pin.neutral(robot.model)
    for k, leg in enumerate(robot.legs):
        q[robot.idx_q(leg["motor_front"])] = -theta + 0.1 * k
        q[robot.idx_q(leg["motor_rear"])] = theta + 0.05
        if leg["hip_joint"]:
            q[robot.idx_q(leg["hip_joint"])] = 0.15 * (k + 1)
    n_base = {"fixed": 0, "rail": 1, "planar": 3, "free_flyer": 3}[robot.base_type]
    q[:n_base] = rng.normal(size=n_base) * 0.3
    if robot.base_type == "free_flyer":
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
    return project_closure(robot, q)


def _site(m, name: str) -> int:
    return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)


@pytest.mark.parametrize(("base", "legs", "lock_hips"), BASES)
def test_masses_and_inertias_match_pinocchio(base, legs, lock_hips):
    robot, m, d = _export(base, legs, lock_hips)
    model = robot.model
    assert m.body_mass.sum() == pytest.approx(robot.total_mass_kg, abs=1e-12)
    mujoco.mj_forward(m, d)
    for i in range(1, model.njoints):
        if model.inertias[i].mass == 0.0:  # merged massless base links
            continue
        frame = next(f for f in model.frames if f.parentJoint == i and f.type == pin.FrameType.BODY)
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, frame.name)
        inertia = model.inertias[i]
        assert m.body_mass[b] == pytest.approx(inertia.mass, abs=1e-12), frame.name
        np.testing.assert_allclose(m.body_ipos[b], inertia.lever, atol=1e-12)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.body_iquat[b])
        rot = rot.reshape(3, 3)
        full = rot @ np.diag(m.body_inertia[b]) @ rot.T
        np.testing.assert_allclose(full, inertia.inertia, atol=1e-12, err_msg=frame.name)


@pytest.mark.parametrize(("base", "legs", "lock_hips"), BASES)
def test_sites_and_closures_at_a_closed_posture(base, legs, lock_hips):
    robot, m, d = _export(base, legs, lock_hips)
    q = _closed_q(robot, np.radians(75.0))
    d.qpos[:] = qpos_from_q(robot, q)
    mujoco.mj_forward(m, d)
    pin.framesForwardKinematics(robot.model, robot.data, q)
    assert m.nsite > 0
    for i in range(m.nsite):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, i)
        expected = robot.data.oMf[robot.frame_id(name)].translation
        np.testing.assert_allclose(d.site_xpos[i], expected, atol=1e-9, err_msg=name)
    for leg in robot.legs:  # paw and knee sites named explicitly: the ones the physics uses
        for role in ("paw_front", "paw_rear", "knee_front", "knee_rear"):
            name = f"{leg['name']}_{role}"
            np.testing.assert_allclose(
                d.site_xpos[_site(m, name)],
                robot.data.oMf[robot.frame_id(name)].translation,
                atol=1e-9,
            )
    # the connect constraints are satisfied (MuJoCo's own residual), one per closure
    assert m.neq == len(robot.closures)
    eq_rows = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    assert eq_rows.sum() == 3 * len(robot.closures)
    assert np.max(np.abs(d.efc_pos[eq_rows])) < 1e-9
    # and an open posture is seen as open: the exported closure is not vacuous
    q_open = q.copy()
    q_open[robot.idx_q(robot.legs[0]["knee_front"])] += 0.2
    d.qpos[:] = qpos_from_q(robot, q_open)
    mujoco.mj_forward(m, d)
    assert np.max(np.abs(d.efc_pos[d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY])) > 1e-2


@pytest.mark.parametrize(("base", "legs", "lock_hips"), BASES)
def test_mass_matrix_and_bias_forces_match_pinocchio(base, legs, lock_hips):
    """MuJoCo's M (armature included) and bias forces equal pin.crba / pin.rnea at a random state."""
    robot, m, d = _export(base, legs, lock_hips)
    rng = np.random.default_rng(1)
    q = _closed_q(robot, np.radians(60.0), seed=2)
    v = rng.normal(size=robot.nv)
    d.qpos[:] = qpos_from_q(robot, q)
    d.qvel[:] = qvel_from_v(robot, q, v)
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    mass = pin.crba(robot.model, robot.data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    if robot.base_type == "free_flyer":  # MuJoCo's free-joint linear velocity is in the world
        t = np.eye(robot.nv)
        t[:3, :3] = pin.Quaternion(q[6], *q[3:6]).normalized().toRotationMatrix()
        full = t.T @ full @ t
    np.testing.assert_allclose(full, mass, atol=1e-9)
    if robot.base_type != "free_flyer":  # same coordinates: compare bias forces directly
        bias = pin.rnea(robot.model, robot.data, q, v, np.zeros(robot.nv))
        np.testing.assert_allclose(d.qfrc_bias, bias, atol=1e-9)
        np.testing.assert_allclose(d.qfrc_damper, -robot.model.damping * v, atol=1e-12)


def test_free_flyer_coordinate_maps_round_trip():
    robot = build_robot(OlympusParams(base="free_flyer"))
    q = _closed_q(robot, 0.5, seed=3)
    v = np.random.default_rng(4).normal(size=robot.nv)
    np.testing.assert_allclose(q_from_qpos(robot, qpos_from_q(robot, q)), q, atol=1e-15)
    np.testing.assert_allclose(v_from_qvel(robot, q, qvel_from_v(robot, q, v)), v, atol=1e-14)
    assert qpos_from_q(robot, q)[3] == pytest.approx(q[6])  # w first in MuJoCo


@pytest.mark.parametrize("theta_deg", [10.0, 15.0, 19.0, 60.0, 110.0])
def test_knee_spring_tendon_is_tension_only_and_matches_ours(theta_deg):
    robot, m, d = _export("rail", 1, True)
    q = _closed_q(robot, np.radians(theta_deg))
    q[0] = 0.5
    d.qpos[:] = qpos_from_q(robot, q)
    mujoco.mj_forward(m, d)
    spring = robot.springs[0]
    ours = spring_generalized_force_numeric(robot.model, robot.data, q, None, spring)
    np.testing.assert_allclose(d.qfrc_spring, ours, atol=1e-9)
    stretched = d.ten_length[0] > spring.natural_length_m
    # _closed_q opens the rear thigh 0.05 rad more: mean opening theta + 1.4 deg
    assert stretched == (theta_deg + np.degrees(0.025) > 17.5)
    assert (np.abs(d.qfrc_spring).max() > 0.1) == stretched


def test_actuators_and_joint_properties():
    robot, m, _ = _export("free_flyer", 2, False)
    assert m.nu == len(robot.actuators)
    for a in robot.actuators:
        k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a.name)
        np.testing.assert_allclose(m.actuator_ctrlrange[k], [-a.peak_torque_nm, a.peak_torque_nm])
        j = m.actuator_trnid[k, 0]
        assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) == a.joint
        assert m.dof_armature[m.jnt_dofadr[j]] == pytest.approx(a.armature_kg_m2, rel=1e-12)
    np.testing.assert_allclose(m.dof_damping, robot.model.damping, atol=1e-15)
    np.testing.assert_allclose(m.dof_armature, robot.model.armature, atol=1e-15)
    for name, lim in robot.joint_limits.items():
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        np.testing.assert_allclose(m.jnt_range[j], [lim.lower, lim.upper], atol=1e-9)
    colliding = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
    assert colliding.sum() == 1 + len(robot.contacts)  # ground + one paw sphere per contact
    assert m.ngeom > colliding.sum()  # and the visual geometry, which does not collide


def test_spring_damping_is_refused_unless_accepted():
    robot = build_robot(OlympusParams(base="rail", legs=1))
    spring = robot.springs[0]
    robot.springs[0] = type(spring)(**{**spring.__dict__, "damping_ns_per_m": 2.0})
    with pytest.raises(ValueError, match="damping_ns_per_m"):
        to_mjcf(robot)
    assert "damping=" in to_mjcf(robot, MjcfOptions(allow_slack_spring_damping=True))


def test_cli_writes_a_loadable_file_and_rejects_bad_input(tmp_path):
    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "leg.xml"
    cmd = [sys.executable, "-m", "trajopt.cli", "export-mjcf"]
    urdf = str(root / "urdf" / "olympus_leg.urdf")
    ok = subprocess.run([*cmd, urdf, "--out", str(out)], capture_output=True, cwd=root)
    assert ok.returncode == 0, ok.stderr
    assert mujoco.MjModel.from_xml_path(str(out)).nq == 6
    bad = subprocess.run(
        [*cmd, "--out", str(out), "--timestep", "-1"], capture_output=True, cwd=root
    )
    assert bad.returncode == 2
    assert b"--timestep" in bad.stderr and len(bad.stderr.decode().strip().splitlines()) == 1
