"""The compiled simulator (SimOptions.dynamics="compiled") against the Pinocchio path: the same
acceleration at random states, and the same simulated jump."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from trajopt.model.closure import project_state
from trajopt.sim.losses import LossModel
from trajopt.sim.protocol import (
    build_sim_robot,
    leg_rig_params,
    paper_params,
    simulate_jump,
    standing_q,
)
from trajopt.sim.simulator import SimOptions, Simulator

# Measured: 1e-13 .. 1e-12 relative (the Pinocchio proximal solve converges to the KKT solution
# the compiled code solves exactly; the rest is summation order).
ACCELERATION_RTOL = 1e-9
LOSSES = LossModel(
    motor_damping_nms_per_rad=0.03,
    motor_friction_nm=0.2,  # Coulomb friction on: the tanh branch is compared too
    knee_friction_nm=0.05,
)


@pytest.fixture(scope="module")
def sims():
    robot = build_sim_robot(paper_params(435.0))  # the biped on the rail: two closures, paws
    options = SimOptions(dynamics="compiled")
    return Simulator(robot, LOSSES, "earth", options), Simulator(robot, LOSSES, "earth")


def _random_states(sim: Simulator, n: int, seed: int, closed: bool):
    """States around the stance: squat 10-130 deg, paws from 15 mm deep to 5 cm up, joint
    speeds up to 40 rad/s (motors past their full-torque speed), torques up to 1.5x peak."""
    rng = np.random.default_rng(seed)
    robot = sim.robot
    peak = np.array([a.peak_torque_nm for a in robot.actuators])
    for _ in range(n):
        q = standing_q(robot, math.radians(rng.uniform(10.0, 130.0)), rng.uniform(-0.015, 0.05))
        v = rng.uniform(-40.0, 40.0, robot.nv)
        v[robot.idx_v("base_z")] = rng.uniform(-3.0, 3.0)
        if closed:
            q, v = project_state(robot, q, v, tol=1e-13)
        else:  # off the closure by up to ~10 um (and v off it): the Baumgarte terms act
            q = q + rng.uniform(-1e-5, 1e-5, robot.nq)
        yield q, v, rng.uniform(-1.5, 1.5) * peak


@pytest.mark.parametrize("closed", [True, False])
def test_compiled_acceleration_equals_pinocchio(sims, closed):
    compiled, reference = sims
    peak = np.array([a.peak_torque_nm for a in reference.robot.actuators])
    contacts = taut = tapered = 0
    for q, v, tau in _random_states(reference, 40, seed=1 if closed else 2, closed=closed):
        for paw in reference.paws:
            paw.anchor = None  # a fresh simulator: paws in contact stick where they are
        expected = reference.acceleration(q, v, tau)
        got = compiled.compiled.acceleration(q, v, tau)
        scale = max(1.0, float(np.abs(expected).max()))
        assert np.abs(got - expected).max() <= ACCELERATION_RTOL * scale
        contacts += int(np.any(reference.paw_heights(q) < 0.0))
        pin.framesForwardKinematics(reference.model, reference.data, q)
        for spring, f1, f2 in reference.springs:
            d = reference.data.oMf[f1].translation - reference.data.oMf[f2].translation
            taut += int(np.linalg.norm(d) > spring.natural_length_m)
        delivered = reference.motor_torque(tau, v[reference.actuated_v])
        tapered += int(np.any(np.abs(delivered) < np.minimum(np.abs(tau), peak) - 1e-9))
    assert contacts >= 10 and taut >= 10 and tapered >= 10  # every law was exercised


def test_compiled_friction_anchor_equals_pinocchio(sims):
    """A paw sliding away from its stick point: the friction spring, then the Coulomb limit."""
    compiled, reference = sims
    q = standing_q(reference.robot, math.radians(60.0), -0.004)  # 6 mm deep
    v = np.zeros(reference.model.nv)
    tau = np.zeros(len(reference.robot.actuators))
    pin.framesForwardKinematics(reference.model, reference.data, q)
    paws = [reference.data.oMf[p.frame_id].translation[:2].copy() for p in reference.paws]
    for slide_m in (1e-4, 3e-3):  # within and beyond mu f_n / k_t (about 0.6 mm here)
        anchors = np.array([[x - slide_m, y] for x, y in paws])
        for paw, anchor in zip(reference.paws, anchors, strict=True):
            paw.anchor = anchor.tolist()
        expected = reference.acceleration(q, v, tau)
        got = compiled.compiled.acceleration(q, v, tau, anchors)
        assert np.abs(got - expected).max() <= ACCELERATION_RTOL * np.abs(expected).max()
        fresh = compiled.compiled.acceleration(q, v, tau)  # no anchor: no slide force
        assert np.abs(got - fresh).max() > 1.0  # the anchor matters (m/s^2)


@pytest.mark.parametrize(
    "options, one_leg",
    [
        (SimOptions(), True),  # the default setting
        # one substep, midpoint in flight and quiet stance, closures projected beyond 10 um:
        # projections between the record and the period (the compiled "resume" path); the
        # biped, with the ballistic fast-forward of the flight
        (SimOptions(flight_scheme="midpoint", quiet_scheme="midpoint", contact_substeps=1,
                    closure_projection_m=1e-5), False),
    ],
)  # fmt: skip
def test_compiled_jump_equals_pinocchio(options, one_leg):
    """The paper's best experiment: same apex, lift-off, trajectory and step counts."""

    def jump(dynamics):
        return simulate_jump(
            paper_params(435.0), 18.0, 115.0, "earth", use_symmetry=one_leg,
            options=replace(options, dynamics=dynamics), full_series=False,
            ballistic_flight=not one_leg,
        )  # fmt: skip

    ours, ref = jump("compiled"), jump("pinocchio")
    apex, apex_ref = ours.metrics["apex_body_height_m"], ref.metrics["apex_body_height_m"]
    assert abs(apex - apex_ref) / apex_ref < 1e-9  # measured 1e-14 .. 5e-13
    assert ours.q.shape == ref.q.shape
    assert np.abs(ours.q - ref.q).max() < 1e-8
    assert abs(ours.events["liftoff"] - ref.events["liftoff"]) < 1e-12
    for key in ("closure_projections", "rhs_evaluations", "integration_steps",
                "ballistic_periods"):  # fmt: skip
        assert ours.metrics[key] == ref.metrics[key], key
    assert ref.metrics["closure_projections"] > 0  # the projection path ran
    assert (ref.metrics["ballistic_periods"] > 0) == (not one_leg)


def test_unknown_dynamics_is_an_error_naming_the_option():
    with pytest.raises(ValueError, match="dynamics"):
        SimOptions(dynamics="jit")


def test_missing_compiler_is_an_error_naming_the_option(monkeypatch):
    import trajopt.codegen

    monkeypatch.setattr(trajopt.codegen.shutil, "which", lambda name: None)
    robot = build_sim_robot(leg_rig_params(paper_params(435.0)))
    with pytest.raises(RuntimeError, match="dynamics='compiled'.*gcc"):
        Simulator(robot, options=SimOptions(dynamics="compiled"))


def test_cache_key_follows_everything_the_code_bakes_in():
    """A cached library is reused only for the same model, losses, gravity and options."""
    from trajopt.sim.compiled import cache_key

    robot = build_sim_robot(leg_rig_params(paper_params(435.0)))
    stiffer = build_sim_robot(leg_rig_params(paper_params(870.0)))

    def key(robot=robot, loss=LOSSES, gravity="earth", **options):
        sim = Simulator(robot, loss, gravity, SimOptions(**options))
        return cache_key(sim, sim._variants())

    keys = [
        key(),
        key(robot=stiffer),
        key(loss=LOSSES.with_(contact_stiffness_n_per_m=3e4)),
        key(gravity="mars"),
        key(baumgarte_kp=1000.0),
        key(contact_substeps=3),
        key(flight_scheme="midpoint"),
    ]
    assert len(set(keys)) == len(keys)
    assert key() == keys[0]
    assert key(closure_projection_m=1e-5) == keys[0]  # not in the generated code
