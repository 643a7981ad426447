"""The CasADi twin against Pinocchio, and loop closures against finite differences.

Tolerances: twin vs Pinocchio 1e-10 relative to max(1, |reference|) (errors seen ~1e-13);
closure Jacobian and drift vs central differences (h = 1e-6) 1e-7; design-parameter overrides
vs a Pinocchio model edited the same way 1e-10.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from trajopt.dynamics.twin import BACKENDS, CasadiTwin, make_twin
from trajopt.model.robot import LoopClosure

TOL = 1e-10
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
URDF = Path(__file__).resolve().parents[1] / "urdf" / "olympus_biped.urdf"


def close(actual, expected, tol: float = TOL) -> float:
    """Max error of a CasADi/numpy value against a reference, asserted relative to its size."""
    actual = np.asarray(ca.DM(actual) if not isinstance(actual, np.ndarray) else actual)
    expected = np.asarray(expected, dtype=float)
    actual = actual.reshape(expected.shape)
    err = float(np.max(np.abs(actual - expected))) if expected.size else 0.0
    assert err <= tol * max(1.0, float(np.max(np.abs(expected), initial=0.0))), err
    return err


# ----------------------------------------------------------------------------- test models
def _random_body(model: pin.Model, joint: int, rng: np.random.Generator, name: str) -> None:
    mass = rng.uniform(0.2, 2.0)
    a = rng.normal(size=(3, 3))
    inertia = a @ a.T * 0.05 + 0.01 * np.eye(3)
    model.appendBodyToJoint(
        joint, pin.Inertia(mass, rng.normal(size=3) * 0.1, inertia), pin.SE3.Identity()
    )
    placement = pin.SE3(pin.rpy.rpyToMatrix(*rng.normal(size=3)), rng.normal(size=3) * 0.2)
    model.addFrame(pin.Frame(f"{name}_tip", joint, placement, pin.FrameType.OP_FRAME))


def _unit(rng: np.random.Generator) -> np.ndarray:
    x = rng.normal(size=3)
    return x / np.linalg.norm(x)


def chain(joints: list, seed: int = 0) -> pin.Model:
    """A serial chain of the given joint models under random (rotated) placements."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    parent = 0
    for k, jm in enumerate(joints):
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rng.normal(size=3)), rng.normal(size=3) * 0.3)
        parent = model.addJoint(parent, jm, placement, f"j{k}")
        _random_body(model, parent, rng, f"j{k}")
    model.armature[:] = rng.uniform(0.0, 0.1, model.nv)
    return model


def tree(seed: int = 1) -> pin.Model:
    """A branching model: free-flyer root and two revolute-prismatic branches."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Random(), "root")
    _random_body(model, root, rng, "root")
    for side in ("a", "b"):
        parent = root
        for k, jm in enumerate(
            [pin.JointModelRY(), pin.JointModelPrismaticUnaligned(_unit(rng)), pin.JointModelRX()]
        ):
            parent = model.addJoint(parent, jm, pin.SE3.Random(), f"{side}{k}")
            _random_body(model, parent, rng, f"{side}{k}")
    return model


def _models() -> dict[str, pin.Model]:
    rng = np.random.default_rng(7)
    revolute_prismatic = [
        pin.JointModelRX(),
        pin.JointModelRY(),
        pin.JointModelRZ(),
        pin.JointModelRevoluteUnaligned(_unit(rng)),
        pin.JointModelPX(),
        pin.JointModelPY(),
        pin.JointModelPZ(),
        pin.JointModelPrismaticUnaligned(_unit(rng)),
        pin.JointModelRUBY(),
    ]
    models = {
        "fixed_chain": chain(revolute_prismatic),
        "free_flyer": chain([pin.JointModelFreeFlyer(), pin.JointModelRY(), pin.JointModelPZ()]),
        "rail_planar_base": chain(
            [pin.JointModelPX(), pin.JointModelPZ(), pin.JointModelRY(), pin.JointModelRY()]
        ),
        "planar_spherical": chain(
            [pin.JointModelPlanar(), pin.JointModelSpherical(), pin.JointModelTranslation()]
        ),
        "tree": tree(),
        "manipulator": pin.buildSampleModelManipulator(),
    }
    humanoid = pin.buildSampleModelHumanoidRandom()
    humanoid.armature[:] = rng.uniform(0.0, 0.1, humanoid.nv)
    models["humanoid"] = humanoid
    return models


MODELS = _models()


def random_state(model: pin.Model, rng: np.random.Generator):
    """Seeded random (q, v, a); q = neutral (+) uniform(-1.5, 1.5) in every direction."""
    q = pin.integrate(model, pin.neutral(model), rng.uniform(-1.5, 1.5, model.nv))
    return q, rng.normal(size=model.nv), rng.normal(size=model.nv)


# ----------------------------------------------------------------------------- twin vs pinocchio
def check_against_pinocchio(twin: CasadiTwin, model: pin.Model, q, v, a, frames) -> dict:
    """Compare every twin quantity with Pinocchio at (q, v, a); return the max errors."""
    data = model.createData()
    err = {}
    m_pin = pin.crba(model, data, q)
    err["M"] = close(twin.mass_matrix(q), np.triu(m_pin) + np.triu(m_pin, 1).T)
    err["rnea"] = close(twin.rnea(q, v, a), pin.rnea(model, data, q, v, a))
    err["nle"] = close(twin.nonlinear_effects(q, v), pin.nonLinearEffects(model, data, q, v))
    err["g"] = close(twin.gravity_torque(q), pin.computeGeneralizedGravity(model, data, q))
    err["com"] = close(twin.com(q), pin.centerOfMass(model, data, q))
    err["integrate"] = close(twin.integrate(q, 0.3 * v), pin.integrate(model, q, 0.3 * v))
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    for key in ("frame", "J", "vel", "acc", "classical"):
        err[key] = 0.0
    for f in frames:
        rot, pos = twin.frame_placement(q, f)
        e = max(close(rot, data.oMf[f].rotation), close(pos, data.oMf[f].translation))
        err["frame"] = max(err["frame"], e)
        err["J"] = max(
            err["J"], close(twin.frame_jacobian(q, f), pin.getFrameJacobian(model, data, f, LWA))
        )
        err["vel"] = max(
            err["vel"],
            close(twin.frame_velocity(q, v, f), pin.getFrameVelocity(model, data, f, LWA).linear),
        )
        err["acc"] = max(
            err["acc"],
            close(
                twin.frame_acceleration(q, v, f),
                pin.getFrameAcceleration(model, data, f, LWA).vector,
            ),
        )
        classical = pin.getFrameClassicalAcceleration(model, data, f, LWA).linear
        err["classical"] = max(
            err["classical"], close(twin.frame_classical_acceleration(q, v, f), classical)
        )
    # with an acceleration: frame acceleration after forwardKinematics(q, v, a)
    pin.forwardKinematics(model, data, q, v, a)
    pin.updateFramePlacements(model, data)
    f = frames[-1]
    close(
        twin.frame_classical_acceleration(q, v, f, a),
        pin.getFrameClassicalAcceleration(model, data, f, LWA).linear,
    )
    return err


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", list(MODELS))
def test_twin_matches_pinocchio(name: str, backend: str) -> None:
    model = MODELS[name]
    twin = make_twin(model, backend)
    rng = np.random.default_rng(42)
    frames = list(range(1, len(model.frames)))
    if len(frames) > 12:
        frames = sorted(rng.choice(frames, 12, replace=False).tolist())
    for _ in range(3):
        check_against_pinocchio(twin, model, *random_state(model, rng), frames)


@pytest.mark.parametrize("backend", BACKENDS)
def test_point_forces_in_rnea(backend: str) -> None:
    model = MODELS["tree"]
    twin = make_twin(model, backend)
    data = model.createData()
    rng = np.random.default_rng(3)
    q, v, a = random_state(model, rng)
    frames = [model.getFrameId("a2_tip"), model.getFrameId("b1_tip")]
    forces = [rng.normal(size=3) for _ in frames]
    pin.framesForwardKinematics(model, data, q)
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    for f, force in zip(frames, forces, strict=True):
        frame = model.frames[f]
        rot = data.oMi[frame.parentJoint].rotation
        local = pin.Force(rot.T @ force, np.zeros(3))
        fext[frame.parentJoint] += pin.SE3(np.eye(3), frame.placement.translation).act(local)
    expected = pin.rnea(model, data, q, v, a, fext)
    close(twin.rnea(q, v, a, point_forces=list(zip(frames, forces, strict=True))), expected)


@pytest.mark.parametrize("backend", BACKENDS)
def test_compiled_functions_accept_numbers_and_mx(backend: str) -> None:
    model = MODELS["free_flyer"]
    twin = make_twin(model, backend)
    data = model.createData()
    q, v, a = random_state(model, np.random.default_rng(5))
    funcs = twin.functions()
    assert set(funcs) == {"M", "rnea", "nle", "g", "com", "integrate", "difference"}
    close(funcs["rnea"](q, v, a), pin.rnea(model, data, q, v, a))
    # MX graph calling the compiled function, as an OCP transcription does
    qs, vs, as_ = ca.MX.sym("q", model.nq), ca.MX.sym("v", model.nv), ca.MX.sym("a", model.nv)
    wrapped = ca.Function("w", [qs, vs, as_], [funcs["rnea"](qs, vs, as_) + 0])
    close(wrapped(q, v, a), pin.rnea(model, data, q, v, a))
    # the twin methods also build MX expressions directly
    direct = ca.Function("d", [qs], [twin.mass_matrix(qs)])
    m_pin = pin.crba(model, data, q)
    close(direct(q), np.triu(m_pin) + np.triu(m_pin, 1).T)
    tip = model.nframes - 1
    pos = twin.function("frame_position", tip)
    pin.framesForwardKinematics(model, data, q)
    close(pos(q), data.oMf[tip].translation)
    assert pos.name_in() == ["q"]
    assert twin.function("frame_classical_acceleration", tip).name_in() == ["q", "v"]


def test_integrate_near_zero_rotation_is_smooth() -> None:
    """Taylor branches of the exponential maps: exact values and finite derivatives at 0."""
    model = MODELS["planar_spherical"]
    twin = CasadiTwin(model)
    q = pin.integrate(model, pin.neutral(model), np.linspace(-1.0, 2.0, model.nv))
    f = twin.function("integrate")
    qs, vs = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nv)
    jac = ca.Function("j", [qs, vs], [ca.jacobian(f(qs, vs), vs)])
    for scale in (0.0, 1e-5, 1e-3, 0.5):
        v = scale * np.random.default_rng(1).normal(size=model.nv)
        close(f(q, v), pin.integrate(model, q, v), 1e-12)
        assert np.all(np.isfinite(np.asarray(jac(q, v))))


# ----------------------------------------------------------------------------- design parameters
def test_design_parameter_overrides_match_edited_model() -> None:
    model = MODELS["free_flyer"]
    length, mass = ca.SX.sym("length"), ca.SX.sym("mass")
    nominal = model.jointPlacements[2]
    body = model.inertias[3]
    tip = model.nframes - 1
    twin = CasadiTwin(
        model,
        placements={"j1": (None, ca.vertcat(nominal.translation[0], length, 0.1))},
        inertias={3: (mass, None, None)},
        frame_placements={tip: (None, ca.vertcat(0.0, 0.0, -length))},
        parameters=ca.vertcat(length, mass),
    )
    edited = model.copy()
    edited.jointPlacements[2] = pin.SE3(
        nominal.rotation, np.array([nominal.translation[0], 0.4, 0.1])
    )
    edited.inertias[3] = pin.Inertia(2.5, body.lever, body.inertia)
    fp = edited.frames[tip].placement
    edited.frames[tip].placement = pin.SE3(fp.rotation, np.array([0.0, 0.0, -0.4]))
    data = edited.createData()
    rnea, mass_matrix = twin.function("rnea"), twin.function("M")
    assert rnea.name_in() == ["q", "v", "a", "p"]
    p = [0.4, 2.5]
    q, v, a = random_state(model, np.random.default_rng(11))
    close(rnea(q, v, a, p), pin.rnea(edited, data, q, v, a))
    m_pin = pin.crba(edited, data, q)
    close(mass_matrix(q, p), np.triu(m_pin) + np.triu(m_pin, 1).T)
    pin.framesForwardKinematics(edited, data, q)
    close(twin.function("frame_position", tip)(q, p), data.oMf[tip].translation)
    # gradient with respect to the design parameters exists and is not zero
    ps = ca.SX.sym("p", 2)
    grad = ca.Function("g", [ps], [ca.jacobian(rnea(q, v, a, ps), ps)])(p)
    assert np.linalg.norm(np.asarray(grad)) > 1e-3


def test_parameters_are_found_without_explicit_list() -> None:
    length = ca.SX.sym("length")
    twin = CasadiTwin(MODELS["fixed_chain"], placements={1: (None, ca.vertcat(length, 0, 0))})
    assert twin.parameters.numel() == 1
    assert twin.function("com").name_in() == ["q", "p"]


# ----------------------------------------------------------------------------- loop closures
def five_bar(base: str, thigh: float = 0.3, calf: float = 0.35, hip_gap: float = 0.1):
    """A planar 5-bar leg in x-z (joints about y): two thighs, two calves, two tip frames.

    Returns (model, closure, q0) with q0 an assembled configuration.
    """
    model = pin.Model()
    if base == "free_flyer":
        root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    else:
        root = model.addJoint(0, pin.JointModelPZ(), pin.SE3.Identity(), "base")
    model.appendBodyToJoint(root, pin.Inertia.FromBox(3.0, 0.2, 0.1, 0.1), pin.SE3.Identity())
    body = model.addFrame(pin.Frame("body", root, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    tips = []
    for side, x in (("front", hip_gap / 2), ("rear", -hip_gap / 2)):
        hip = model.addJoint(
            root, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([x, 0, 0])), f"{side}_hip"
        )
        model.appendBodyToJoint(
            hip,
            pin.Inertia.FromCylinder(0.4, 0.02, thigh),
            pin.SE3(np.eye(3), np.array([0, 0, -thigh / 2])),
        )
        knee = model.addJoint(
            hip, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0, 0, -thigh])), f"{side}_knee"
        )
        model.appendBodyToJoint(
            knee,
            pin.Inertia.FromCylinder(0.2, 0.015, calf),
            pin.SE3(np.eye(3), np.array([0, 0, -calf / 2])),
        )
        tips.append(
            model.addFrame(
                pin.Frame(
                    f"{side}_tip",
                    knee,
                    pin.SE3(np.eye(3), np.array([0, 0, -calf])),
                    pin.FrameType.OP_FRAME,
                )
            )
        )
    closure = LoopClosure(
        "paw",
        "front_tip",
        "rear_tip",
        plane_frame="body",
        frame1_id=tips[0],
        frame2_id=tips[1],
        plane_frame_id=body,
    )
    # assembled pose: front leg bent, rear leg solved by Newton on the Pinocchio tip distance
    q0 = pin.neutral(model)
    data = model.createData()
    front, rear = model.getJointId("front_hip"), model.getJointId("rear_hip")
    q0[model.joints[front].idx_q : model.joints[front].idx_q + 2] = [0.5, -1.0]
    iq = model.joints[rear].idx_q
    q0[iq : iq + 2] = [-0.5, 1.0]

    def gap(x: np.ndarray) -> np.ndarray:
        qq = q0.copy()
        qq[iq : iq + 2] = x
        pin.framesForwardKinematics(model, data, qq)
        return (data.oMf[tips[0]].translation - data.oMf[tips[1]].translation)[[0, 2]]

    x = q0[iq : iq + 2].copy()
    for _ in range(30):
        jac = np.column_stack([(gap(x + 1e-7 * e) - gap(x - 1e-7 * e)) / 2e-7 for e in np.eye(2)])
        x -= np.linalg.solve(jac, gap(x))
    q0[iq : iq + 2] = x
    if base == "free_flyer":
        q0[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.2, 0.3, -0.1)).coeffs()
    return model, closure, q0


def _fd_columns(fun, model: pin.Model, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central differences of fun along q (+) h e_i, one column per velocity direction."""
    cols = []
    for i in range(model.nv):
        e = np.zeros(model.nv)
        e[i] = h
        cols.append((fun(pin.integrate(model, q, e)) - fun(pin.integrate(model, q, -e))) / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("base", ["rail", "free_flyer"])
def test_five_bar_closure(base: str, backend: str) -> None:
    model, closure, q0 = five_bar(base)
    twin = make_twin(model, backend)
    data = model.createData()
    res = twin.function("closure_residual", [closure])
    jac = twin.function("closure_jacobian", [closure])
    drift = twin.function("closure_drift", [closure])
    assert res.size1_out(0) == closure.rows == 2
    close(res(q0), np.zeros(2), 1e-12)  # the constructed pose is assembled
    rng = np.random.default_rng(9)
    for trial in range(3):
        q = q0 if trial == 0 else pin.integrate(model, q0, 0.3 * rng.normal(size=model.nv))
        v = rng.normal(size=model.nv)
        pin.framesForwardKinematics(model, data, q)
        rot = data.oMf[closure.plane_frame_id].rotation
        d_world = data.oMf[closure.frame1_id].translation - data.oMf[closure.frame2_id].translation
        d_plane = rot.T @ d_world
        close(res(q), d_plane[[0, 2]])
        assert abs(d_plane[1]) < 1e-12  # the out-of-plane row that is dropped is identically 0
        fun_r = lambda x: np.asarray(res(x)).ravel()  # noqa: E731
        close(jac(q), _fd_columns(fun_r, model, q), 1e-7)
        # against Pinocchio Jacobians: R^T (J1 - J2 + [d]x Jw_plane)
        pin.computeJointJacobians(model, data, q)
        j1 = pin.getFrameJacobian(model, data, closure.frame1_id, LWA)[:3]
        j2 = pin.getFrameJacobian(model, data, closure.frame2_id, LWA)[:3]
        jw = pin.getFrameJacobian(model, data, closure.plane_frame_id, LWA)[3:]
        close(jac(q), (rot.T @ (j1 - j2 + pin.skew(d_world) @ jw))[[0, 2]])
        # drift: d/dt (J(q(t)) v) along q(t) = q (+) t v
        h = 1e-6
        fd = (jac(pin.integrate(model, q, h * v)) - jac(pin.integrate(model, q, -h * v))) @ v
        close(drift(q, v), np.asarray(fd).ravel() / (2 * h), 1e-7)


def test_world_closure_keeps_three_rows() -> None:
    model, closure, q0 = five_bar("free_flyer")
    world = LoopClosure("paw", "front_tip", "rear_tip")  # ids resolved by name
    twin = CasadiTwin(model)
    data = model.createData()
    q = pin.integrate(model, q0, 0.2 * np.ones(model.nv))
    v = np.random.default_rng(2).normal(size=model.nv)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    f1, f2 = closure.frame1_id, closure.frame2_id
    close(twin.closure_residual(q, [world]), data.oMf[f1].translation - data.oMf[f2].translation)
    close(
        twin.closure_jacobian(q, [world]),
        pin.getFrameJacobian(model, data, f1, LWA)[:3]
        - pin.getFrameJacobian(model, data, f2, LWA)[:3],
    )
    acc = [pin.getFrameClassicalAcceleration(model, data, f, LWA).linear for f in (f1, f2)]
    close(twin.closure_drift(q, v, [world]), acc[0] - acc[1])
    both = twin.closure_residual(q, [closure, world])
    assert both.shape == (5, 1)


# ----------------------------------------------------------------------------- OLYMPUS
BASES = ["fixed", "rail", "planar", "free_flyer"]


def _olympus(base: str):
    olympus = pytest.importorskip("trajopt.model.olympus", reason="OLYMPUS generator not there")
    return olympus.build_robot(olympus.OlympusParams(base=base))


@pytest.mark.parametrize("base", BASES)
def test_olympus_twin_matches_pinocchio(base: str) -> None:
    robot = _olympus(base)
    model = robot.model
    twin = CasadiTwin(model)
    rng = np.random.default_rng(17)
    frames = sorted(
        {f for c in robot.closures for f in (c.frame1_id, c.frame2_id, c.plane_frame_id)}
        | {f for s in robot.springs for f in (s.frame1_id, s.frame2_id)}
    )
    q, v, a = random_state(model, rng)
    check_against_pinocchio(twin, model, q, v, a, frames)
    # closure Jacobian consistent with the residual, drift with the Jacobian
    res = twin.function("closure_residual", robot.closures)
    jac = twin.function("closure_jacobian", robot.closures)
    drift = twin.function("closure_drift", robot.closures)
    assert res.size1_out(0) == sum(c.rows for c in robot.closures)
    fun_r = lambda x: np.asarray(res(x)).ravel()  # noqa: E731
    close(jac(q), _fd_columns(fun_r, model, q), 1e-7)
    h = 1e-6
    jv = lambda x: np.asarray(jac(x)).dot(v)  # noqa: E731
    fd = (jv(pin.integrate(model, q, h * v)) - jv(pin.integrate(model, q, -h * v))) / (2 * h)
    close(drift(q, v), fd, 1e-7)


def test_olympus_committed_urdf_loads_into_twin() -> None:
    if not URDF.is_file():
        pytest.skip(f"{URDF} not generated yet")
    load = pytest.importorskip("trajopt.model.load", reason="URDF loader not there")
    robot = load.load_robot(URDF)
    twin = CasadiTwin(robot.model)
    q, v, a = random_state(robot.model, np.random.default_rng(23))
    data = robot.model.createData()
    close(twin.function("rnea")(q, v, a), pin.rnea(robot.model, data, q, v, a))


def test_mx_overrides_and_errors() -> None:
    model = MODELS["fixed_chain"]
    length = ca.MX.sym("length")
    with pytest.raises(ValueError, match="parameters"):
        CasadiTwin(model, placements={1: (None, ca.vertcat(length, 0, 0))})
    twin = CasadiTwin(model, placements={1: (None, ca.vertcat(length, 0, 0))}, parameters=length)
    edited = model.copy()
    edited.jointPlacements[1] = pin.SE3(model.jointPlacements[1].rotation, np.array([0.2, 0, 0]))
    q = random_state(model, np.random.default_rng(0))[0]
    close(twin.function("com")(q, 0.2), pin.centerOfMass(edited, edited.createData(), q))
    helical = pin.Model()
    helical.addJoint(0, pin.JointModelHX(0.1), pin.SE3.Identity(), "screw")
    with pytest.raises(NotImplementedError, match="screw"):
        CasadiTwin(helical)
    with pytest.raises(ValueError, match="backend"):
        make_twin(model, "nope")


def test_spatial_inertia_overrides_match_edited_model() -> None:
    """Origin-form (m, h = m c, J about the joint origin) overrides: the same body as
    (m, c, I_c), and the twin's rnea / M / com equal Pinocchio's on the edited model."""
    model = MODELS["free_flyer"]
    m = ca.SX.sym("m")
    mass, lever = 1.7, np.array([0.03, -0.02, 0.11])
    inertia_c = np.diag([0.02, 0.03, 0.015])
    j_origin = inertia_c + mass * (lever @ lever * np.eye(3) - np.outer(lever, lever))
    twin = CasadiTwin(
        model,
        spatial_inertias={3: (m, m * ca.DM(lever), ca.DM(j_origin) * m / mass)},
        parameters=m,
    )
    edited = model.copy()
    edited.inertias[3] = pin.Inertia(mass, lever, inertia_c)
    data = edited.createData()
    q, v, a = random_state(model, np.random.default_rng(5))
    close(twin.function("rnea")(q, v, a, mass), pin.rnea(edited, data, q, v, a))
    m_pin = pin.crba(edited, data, q)
    close(twin.function("M")(q, mass), np.triu(m_pin) + np.triu(m_pin, 1).T)
    close(twin.function("com")(q, mass), pin.centerOfMass(edited, data, q))
    with pytest.raises(ValueError, match="inertias or spatial_inertias"):
        CasadiTwin(model, inertias={3: (m, None, None)}, spatial_inertias={3: (m, m, m)})


# ----------------------------------------------------------------------------- Lie group
@pytest.mark.parametrize("name", ["free_flyer", "planar_spherical", "humanoid"])
def test_difference_matches_pinocchio_and_inverts_integrate(name: str) -> None:
    """`difference` equals `pin.difference` to 1e-12 on random pairs (rotations up to ~pi),
    and integrate(q0, difference(q0, q1)) returns q1 (quaternions up to sign)."""
    model = MODELS[name]
    twin = CasadiTwin(model)
    diff, integ = twin.function("difference"), twin.function("integrate")
    rng = np.random.default_rng(7)
    for _ in range(20):
        q0 = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        q1 = pin.integrate(model, q0, rng.uniform(-1.4, 1.4, model.nv))
        d = np.asarray(diff(q0, q1)).ravel()
        close(d, pin.difference(model, q0, q1), 1e-12)
        back = np.asarray(integ(q0, d)).ravel()
        close(pin.difference(model, q1, back), np.zeros(model.nv), 1e-12)


def test_difference_near_identity_is_smooth() -> None:
    """Series branches of the log maps: exact values and finite Jacobians at q1 = q0."""
    model = MODELS["planar_spherical"]
    twin = CasadiTwin(model)
    q0s, q1s = ca.SX.sym("q0", model.nq), ca.SX.sym("q1", model.nq)
    jac = ca.Function("j", [q0s, q1s], [ca.jacobian(twin.difference(q0s, q1s), q1s)])
    q0 = pin.integrate(model, pin.neutral(model), np.linspace(-1.0, 2.0, model.nv))
    for scale in (0.0, 1e-6, 1e-3, 0.5):
        v = scale * np.random.default_rng(2).normal(size=model.nv)
        q1 = pin.integrate(model, q0, v)
        close(twin.difference(q0, q1), pin.difference(model, q0, q1), 1e-12)
        assert np.all(np.isfinite(np.asarray(jac(q0, q1))))
