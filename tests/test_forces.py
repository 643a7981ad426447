"""Spring and friction laws: generalised force vs the energy, tension-only, numeric = symbolic.

Tolerances: tau vs a central difference (h = 1e-6) of the energy 1e-6 relative to |tau|;
symbolic vs numeric 1e-12 relative.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from trajopt.dynamics.forces import (
    friction_torque,
    spring_energy,
    spring_energy_numeric,
    spring_generalized_force,
    spring_generalized_force_numeric,
    spring_length,
)
from trajopt.dynamics.twin import CasadiTwin
from trajopt.model.robot import Spring


def two_legs(free_flyer: bool) -> pin.Model:
    """A base (free-flyer or fixed) with two 2-link legs and a knee frame on each thigh."""
    model = pin.Model()
    root = 0
    if free_flyer:
        root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
        model.appendBodyToJoint(root, pin.Inertia.FromBox(2.0, 0.2, 0.1, 0.1), pin.SE3.Identity())
    for side, x in (("front", 0.05), ("rear", -0.05)):
        hip = model.addJoint(
            root, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([x, 0, 0])), f"{side}_hip"
        )
        model.appendBodyToJoint(hip, pin.Inertia.FromCylinder(0.3, 0.02, 0.2), pin.SE3.Identity())
        model.addFrame(
            pin.Frame(
                f"{side}_knee",
                hip,
                pin.SE3(np.eye(3), np.array([0, 0, -0.2])),
                pin.FrameType.OP_FRAME,
            )
        )
    return model


def spring_for(model: pin.Model, **kw) -> Spring:
    args = dict(stiffness_n_per_m=435.0, natural_length_m=0.2, damping_ns_per_m=0.0)
    args.update(kw)
    return Spring("knee_spring", "front_knee", "rear_knee", **args)


def splayed(model: pin.Model, angle: float) -> np.ndarray:
    """Hips opened by angle: knees 0.1 + 0.4 sin(angle) apart."""
    q = pin.neutral(model)
    if model.joints[1].nq == 7:
        q[:7] = [0.1, 0.0, 0.5, *pin.Quaternion(pin.rpy.rpyToMatrix(0.1, -0.3, 0.2)).coeffs()]
    q[model.joints[model.getJointId("front_hip")].idx_q] = -angle
    q[model.joints[model.getJointId("rear_hip")].idx_q] = angle
    return q


def energy_gradient(fun, model: pin.Model, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    grad = np.zeros(model.nv)
    for i in range(model.nv):
        e = np.zeros(model.nv)
        e[i] = h
        grad[i] = (fun(pin.integrate(model, q, e)) - fun(pin.integrate(model, q, -e))) / (2 * h)
    return grad


@pytest.mark.parametrize("stretch_m", [0.056, 0.002])
@pytest.mark.parametrize("smoothing_m", [None, 0.005])
@pytest.mark.parametrize("free_flyer", [False, True])
def test_spring_force_is_minus_energy_gradient(free_flyer: bool, smoothing_m, stretch_m) -> None:
    model = two_legs(free_flyer)
    twin = CasadiTwin(model)
    data = model.createData()
    spring = spring_for(model)
    q = splayed(model, np.arcsin((spring.natural_length_m + stretch_m - 0.1) / 0.4))
    length = float(spring_length(twin, q, spring))
    assert length == pytest.approx(spring.natural_length_m + stretch_m, abs=1e-12)  # taut
    tau = np.asarray(spring_generalized_force(twin, q, None, spring, smoothing_m)).ravel()
    fd = energy_gradient(
        lambda x: spring_energy_numeric(model, data, x, spring, smoothing_m), model, q
    )
    assert np.linalg.norm(tau + fd) <= 1e-6 * np.linalg.norm(tau)
    assert np.linalg.norm(tau) > 0.1
    numeric = spring_generalized_force_numeric(model, data, q, None, spring, smoothing_m)
    np.testing.assert_allclose(numeric, tau, rtol=1e-12, atol=1e-12)
    energy = float(spring_energy(twin, q, spring, smoothing_m))
    assert energy == pytest.approx(
        spring_energy_numeric(model, data, q, spring, smoothing_m), rel=1e-12
    )


def test_tension_only_spring_is_slack_when_short() -> None:
    model = two_legs(False)
    twin = CasadiTwin(model)
    data = model.createData()
    spring = spring_for(model, damping_ns_per_m=5.0)
    q = splayed(model, 0.0)  # knees 0.1 m apart, natural length 0.2 m
    assert float(spring_length(twin, q, spring)) == pytest.approx(0.1, abs=1e-12)
    v = np.array([1.0, -1.0])
    tau = np.asarray(spring_generalized_force(twin, q, v, spring)).ravel()
    np.testing.assert_array_equal(tau, 0.0)
    assert float(spring_energy(twin, q, spring)) == 0.0
    np.testing.assert_array_equal(spring_generalized_force_numeric(model, data, q, v, spring), 0.0)
    # a two-sided spring pushes instead
    push = spring_for(model, tension_only=False)
    tau_push = np.asarray(spring_generalized_force(twin, q, None, push)).ravel()
    assert tau_push[0] < 0 < tau_push[1]  # opens the hips (front -, rear +) towards L0


def test_smooth_spring_converges_and_is_differentiable() -> None:
    model = two_legs(False)
    twin = CasadiTwin(model)
    spring = spring_for(model)
    qs = ca.SX.sym("q", model.nv)
    for angle in (0.0, 0.3):
        q = splayed(model, angle)
        exact = np.asarray(spring_generalized_force(twin, q, None, spring)).ravel()
        smooth = np.asarray(spring_generalized_force(twin, q, None, spring, 1e-4)).ravel()
        assert np.max(np.abs(smooth - exact)) < 1e-2 * max(1.0, np.max(np.abs(exact)))
    # the smooth energy has a finite Hessian at the natural length
    hess = ca.Function("h", [qs], [ca.hessian(spring_energy(twin, qs, spring, 0.005), qs)[0]])
    angle = np.arcsin((spring.natural_length_m - 0.1) / 0.4)  # knees exactly L0 apart
    assert np.all(np.isfinite(np.asarray(hess(splayed(model, angle)))))


def test_damping_dissipates_only_when_taut() -> None:
    model = two_legs(False)
    twin = CasadiTwin(model)
    data = model.createData()
    spring = spring_for(model, damping_ns_per_m=8.0, stiffness_n_per_m=0.0)
    q = splayed(model, 0.4)
    v = np.array([0.7, -0.2])
    tau = np.asarray(spring_generalized_force(twin, q, v, spring)).ravel()
    assert tau @ v < 0  # power of the damper is negative
    pin.framesForwardKinematics(model, data, q)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    f1, f2 = model.getFrameId("front_knee"), model.getFrameId("rear_knee")
    d = data.oMf[f1].translation - data.oMf[f2].translation
    rate = (
        d
        / np.linalg.norm(d)
        @ (
            pin.computeFrameJacobian(model, data, q, f1, lwa)[:3]
            - pin.computeFrameJacobian(model, data, q, f2, lwa)[:3]
        )
        @ v
    )
    assert tau @ v == pytest.approx(-8.0 * rate**2, rel=1e-12)
    np.testing.assert_allclose(
        spring_generalized_force_numeric(model, data, q, v, spring), tau, rtol=1e-12
    )


def test_friction_exact_and_smooth() -> None:
    v = np.array([-2.0, -1e-3, 0.0, 1e-3, 2.0])
    exact = friction_torque(v, 0.1, 0.5)
    np.testing.assert_allclose(exact, [0.7, 0.5001, 0.0, -0.5001, -0.7])
    smooth = friction_torque(v, 0.1, 0.5, smoothing_rad_s=1e-2)
    assert np.all(np.abs(smooth) <= np.abs(exact) + 1e-15)
    assert smooth[0] == pytest.approx(exact[0], rel=1e-12)
    vs = ca.SX.sym("v")
    sym = ca.Function("f", [vs], [friction_torque(vs, 0.1, 0.5, 1e-2, xp=ca)])
    np.testing.assert_allclose(np.asarray(sym.map(v.size)(v)).ravel(), smooth, rtol=1e-14)


@pytest.mark.parametrize("base", ["rail", "free_flyer"])
def test_olympus_knee_springs(base: str) -> None:
    olympus = pytest.importorskip("trajopt.model.olympus", reason="OLYMPUS generator not there")
    robot = olympus.build_robot(olympus.OlympusParams(base=base))
    model, data = robot.model, robot.model.createData()
    twin = CasadiTwin(model)
    rng = np.random.default_rng(4)
    assert robot.springs
    for spring in robot.springs:
        for _ in range(50):  # seeded random poses, keep one where the cord is taut
            q = pin.integrate(model, pin.neutral(model), rng.uniform(-1.0, 1.0, model.nv))
            if float(spring_length(twin, q, spring)) > spring.natural_length_m + 1e-3:
                break
        else:
            pytest.fail("no taut pose found")
        v = rng.normal(size=model.nv)
        tau = np.asarray(spring_generalized_force(twin, q, v, spring)).ravel()
        numeric = spring_generalized_force_numeric(model, data, q, v, spring)
        np.testing.assert_allclose(numeric, tau, rtol=1e-12, atol=1e-12)
        fd = energy_gradient(lambda x, s=spring: spring_energy_numeric(model, data, x, s), model, q)
        static = np.asarray(spring_generalized_force(twin, q, None, spring)).ravel()
        assert np.linalg.norm(static + fd) <= 1e-6 * np.linalg.norm(static)
