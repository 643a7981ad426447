"""Closure projection on the URDF robots: Pinocchio vs the closed form, velocities, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from trajopt.model import convention as cv
from trajopt.model.closure import (
    ClosureError,
    closure_residual,
    closure_terms,
    passive_joints,
    project_closure,
    project_velocity,
)
from trajopt.model.fivebar import FiveBar
from trajopt.model.load import load_robot
from trajopt.model.olympus import LegGeometry, OlympusParams, build_robot

ROOT = Path(__file__).resolve().parents[1]
URDFS = ["urdf/olympus_leg.urdf", "urdf/olympus_biped.urdf"]
TOL = 1e-10  # m: closure residual and paw agreement, closed form vs Pinocchio


@pytest.fixture(scope="module", params=URDFS, ids=["leg", "biped"])
def robot(request):
    return load_robot(ROOT / request.param)


def _random_q(robot, rng) -> np.ndarray:
    """Random base and hips, motors in the paper ranges, knees anything."""
    q = pin.neutral(robot.model)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    finite = (lo > -1e3) & (hi < 1e3)  # skip the unbounded base coordinates
    q[finite] = rng.uniform(lo[finite], hi[finite])
    if robot.base_type == "free_flyer":
        q[:3] = rng.uniform(-1, 1, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
    return q


def _paw_in_plane(robot, q, leg) -> np.ndarray:
    pin.framesForwardKinematics(robot.model, robot.data, q)
    plane = next(c.plane_frame for c in robot.closures if leg["paw_frame"] in (c.frame1, c.frame2))
    M = robot.data.oMf[robot.frame_id(plane)]
    return M.actInv(robot.data.oMf[robot.frame_id(leg["paw_frame"])].translation)


def test_passive_joints_are_the_knees(robot) -> None:
    names = sorted(robot.model.names[j] for j in passive_joints(robot))
    assert names == sorted(leg[k] for leg in robot.legs for k in ("knee_front", "knee_rear"))


def test_closed_form_closes_pinocchio_and_matches_paw(robot) -> None:
    rng = np.random.default_rng(0)
    worst_r = worst_p = 0.0
    for _ in range(100):
        q0 = _random_q(robot, rng)
        q = project_closure(robot, q0)
        worst_r = max(worst_r, np.max(np.abs(closure_residual(robot, q))))
        for leg in robot.legs:
            g = FiveBar.from_leg(leg)
            paw = _paw_in_plane(robot, q, leg)
            x, z = g.paw(q[robot.idx_q(leg["motor_front"])], q[robot.idx_q(leg["motor_rear"])])
            worst_p = max(worst_p, abs(paw[0] - x), abs(paw[1]), abs(paw[2] - z))
        # only the passive joints moved
        passive = [robot.model.joints[j].idx_q for j in passive_joints(robot)]
        keep = np.setdiff1d(np.arange(robot.nq), passive)
        assert np.array_equal(q[keep], q0[keep])
    assert worst_r < TOL and worst_p < TOL


def test_gauss_newton_alone_closes_from_a_perturbed_guess(robot) -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = project_closure(robot, _random_q(robot, rng))
        guess = q.copy()
        for j in passive_joints(robot):
            guess[robot.model.joints[j].idx_q] += rng.uniform(-0.3, 0.3)
        q_gn = project_closure(robot, guess, closed_form=False)
        assert np.max(np.abs(closure_residual(robot, q_gn))) < TOL
        assert np.allclose(q_gn, q, atol=1e-8)  # same assembly mode: back to the same pose


def test_posture_is_closed_and_branch_selects_the_mode(robot) -> None:
    q = cv.posture_q(robot, cv.MAX_SQUAT)
    assert np.max(np.abs(closure_residual(robot, q))) < TOL
    q_up = project_closure(robot, q, branch=-1)
    assert np.max(np.abs(closure_residual(robot, q_up))) < TOL
    for leg in robot.legs:
        assert _paw_in_plane(robot, q, leg)[2] < _paw_in_plane(robot, q_up, leg)[2]


def test_velocity_projection_annihilates_the_closure_jacobian(robot) -> None:
    rng = np.random.default_rng(2)
    h = 1e-7
    for _ in range(20):
        q = project_closure(robot, _random_q(robot, rng))
        v = project_velocity(robot, q, rng.normal(size=robot.nv))
        _, J = closure_terms(robot, q)
        assert np.linalg.norm(J @ v) < 1e-12
        # moving along v keeps the loops closed to second order
        assert np.max(np.abs(closure_residual(robot, pin.integrate(robot.model, q, h * v)))) < 1e-11


def test_open_loop_raises_naming_the_closure() -> None:
    # calves of 0.2 m cannot span knees 0.45 m apart (thighs horizontal, opened outwards)
    p = OlympusParams(legs=1, base="rail", name="short_calves")
    robot = build_robot(p.with_(geometry=LegGeometry(l3=0.2, l4=0.2)))
    leg = robot.legs[0]
    q = pin.neutral(robot.model)
    q[robot.idx_q(leg["motor_front"])] = -np.pi / 2
    q[robot.idx_q(leg["motor_rear"])] = np.pi / 2
    with pytest.raises(ClosureError, match="leg_paw_closure.*cannot close"):
        project_closure(robot, q)
    with pytest.raises(ClosureError, match="cannot close 'leg_paw_closure'"):
        project_closure(robot, q, closed_form=False)
