"""Closed-form 5-bar kinematics: eqs 1-4 against an independent solve, IK, Jacobian, convention."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import fsolve

from trajopt.model import convention as cv
from trajopt.model.fivebar import FiveBar, paper_fk, paper_fk_atan2

DIAMOND = FiveBar(0.09, 0.18, 0.18, 0.30, 0.30)
SKEWED = FiveBar(0.07, 0.15, 0.21, 0.33, 0.26)  # non-symmetric lengths
GEOMETRIES = pytest.mark.parametrize("g", [DIAMOND, SKEWED], ids=["diamond", "skewed"])
TOL = 1e-10  # m / rad, closed form vs closed form or a converged numeric solve


def _motor_samples(g: FiveBar, n: int = 60, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Random motor angles inside the paper ranges where the loop closes (away from singular)."""
    rng = np.random.default_rng(seed)
    r = cv.joint_ranges()
    qf = rng.uniform(*r["motor_front"], 20 * n)
    qr = rng.uniform(*r["motor_rear"], 20 * n)
    d = g.knee_distance(qf, qr)
    keep = (d > abs(g.l3 - g.l4) + 0.02) & (d < g.l3 + g.l4 - 0.02)
    return qf[keep][:n], qr[keep][:n]


def _numeric_loop(g: FiveBar, th1: float, th2: float, guess: tuple[float, float]):
    """theta3, theta4 solving eq. 1 (the loop equation) with scipy, independent of eqs 2-4."""

    def loop(t):
        t3, t4 = t
        return [
            g.l1 * math.cos(th1)
            + g.l3 * math.cos(t3)
            - g.l0
            - g.l2 * math.cos(th2)
            - g.l4 * math.cos(t4),
            g.l1 * math.sin(th1) + g.l3 * math.sin(t3) - g.l2 * math.sin(th2) - g.l4 * math.sin(t4),
        ]

    sol, info, _, msg = fsolve(loop, guess, full_output=True, xtol=1e-13)
    assert np.max(np.abs(info["fvec"])) < 1e-12, msg  # converged, whatever fsolve's flag
    return sol


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


@GEOMETRIES
@pytest.mark.parametrize("sign", [1, -1])
def test_paper_equations_match_numeric_loop_solve(g: FiveBar, sign: int) -> None:
    qf, qr = _motor_samples(g, n=25, seed=1)
    th1, th2 = cv.paper_from_joints(qf, qr)
    t3, t4, xp, zp = paper_fk_atan2(th1, th2, g, sign)
    lit3, lit4, litx, litz = paper_fk(th1, th2, g, sign)
    checked = 0
    for i in range(qf.size):
        # start the numeric solve 0.2 rad off the closed form: it must come back to it
        n3, n4 = _numeric_loop(g, th1[i], th2[i], (t3[i] + 0.2, t4[i] - 0.2))
        assert abs(_wrap(n3 - t3[i])) < TOL and abs(_wrap(n4 - t4[i])) < TOL
        # eq. 2 as printed gives the same theta4 (mod 2 pi) with the same +- sign
        assert abs(_wrap(lit4[i] - t4[i])) < TOL
        # eq. 4 (arcsin) is right wherever cos(theta3) >= 0
        if math.cos(t3[i]) > 1e-6:
            assert abs(_wrap(lit3[i] - t3[i])) < TOL
            assert abs(litx[i] - xp[i]) < TOL and abs(litz[i] - zp[i]) < TOL
            checked += 1
    assert checked >= 5


@GEOMETRIES
@pytest.mark.parametrize("branch", [1, -1])
def test_our_frame_matches_paper_frame(g: FiveBar, branch: int) -> None:
    qf, qr = _motor_samples(g, seed=2)
    pose = g.fk(qf, qr, branch)
    th1, th2 = cv.paper_from_joints(qf, qr)
    t3, t4, xp, zp = paper_fk_atan2(th1, th2, g, branch)  # sign +1 is branch +1
    x, z = cv.hip_link_point(xp, zp, g)
    np.testing.assert_allclose(pose.paw[0], x, atol=TOL)
    np.testing.assert_allclose(pose.paw[1], z, atol=TOL)
    kf, kr = cv.knees_from_paper(th1, th2, t3, t4)
    np.testing.assert_allclose(_wrap(pose.knee_front_angle - kf), 0.0, atol=TOL)
    np.testing.assert_allclose(_wrap(pose.knee_rear_angle - kr), 0.0, atol=TOL)
    # the calves really have their lengths and meet at the paw
    for (kx, kz), length in ((pose.knee_front, g.l3), (pose.knee_rear, g.l4)):
        np.testing.assert_allclose(np.hypot(pose.paw[0] - kx, pose.paw[1] - kz), length, atol=TOL)


def test_branch_plus_one_is_paw_below() -> None:
    th = np.radians(np.linspace(0.0, 120.0, 13))
    below = DIAMOND.fk(-th, th, 1)
    above = DIAMOND.fk(-th, th, -1)
    assert np.all(below.paw[1] < below.knee_front[1]) and np.all(above.paw[1] > above.knee_front[1])


@GEOMETRIES
@pytest.mark.parametrize("branch", [1, -1])
def test_fk_ik_round_trip(g: FiveBar, branch: int) -> None:
    qf, qr = _motor_samples(g, seed=3)
    pose = g.fk(qf, qr, branch)
    front, rear = g.knee_sides(qf, qr, branch)
    for s_f in (1, -1):
        for s_r in (1, -1):
            sel = (front == s_f) & (rear == s_r)
            if not np.any(sel):
                continue
            q1, q2 = g.ik(pose.paw[0][sel], pose.paw[1][sel], s_f, s_r)
            np.testing.assert_allclose(_wrap(q1 - qf[sel]), 0.0, atol=TOL)
            np.testing.assert_allclose(_wrap(q2 - qr[sel]), 0.0, atol=TOL)


def test_ik_default_is_the_diamond() -> None:
    th = math.radians(40.0)
    x, z = DIAMOND.paw(-th, th)
    q1, q2 = DIAMOND.ik(x, z)
    assert abs(q1 + th) < TOL and abs(q2 - th) < TOL


@GEOMETRIES
@pytest.mark.parametrize("branch", [1, -1])
def test_jacobian_matches_finite_differences(g: FiveBar, branch: int) -> None:
    qf, qr = _motor_samples(g, n=20, seed=4)
    h = 1e-6
    J = g.jacobian(qf, qr, branch)  # (2, 2, n)
    for j, (df, dr) in enumerate(((h, 0.0), (0.0, h))):
        plus = g.paw(qf + df, qr + dr, branch)
        minus = g.paw(qf - df, qr - dr, branch)
        for i in range(2):
            fd = (plus[i] - minus[i]) / (2 * h)
            np.testing.assert_allclose(J[i, j], fd, atol=1e-7, rtol=1e-6)


def test_casadi_dispatch_matches_numpy() -> None:
    q = ca.SX.sym("q", 2)
    lengths = ca.SX.sym("l", 5)
    g_sym = FiveBar(*(lengths[i] for i in range(5)))
    f = ca.Function(
        "f", [q, lengths], [ca.vertcat(*g_sym.fk(q[0], q[1]).paw), g_sym.jacobian(q[0], q[1])]
    )
    qv = (-0.4, 0.9)
    paw, J = f(qv, SKEWED.lengths)
    np.testing.assert_allclose(np.array(paw).ravel(), SKEWED.paw(*qv), atol=1e-14)
    np.testing.assert_allclose(np.array(J), SKEWED.jacobian(*qv), atol=1e-13)


def test_nominal_knee_distance_is_spring_length() -> None:
    assert abs(cv.nominal_knee_distance(DIAMOND) - 0.198) < 1e-3
    th = cv.NOMINAL_THETA
    assert abs(cv.nominal_knee_distance(DIAMOND) - (0.09 + 2 * 0.18 * math.sin(th))) < 1e-14
    knees = cv.leg_joint_angles(th, DIAMOND)
    expected = math.asin((0.045 + 0.18 * math.sin(th)) / 0.30) + th  # the brief's closed form
    assert abs(knees["knee_front"] - expected) < TOL and abs(knees["knee_rear"] + expected) < TOL
    assert knees["motor_front"] == -th and knees["motor_rear"] == th


def test_motor_frame_mapping_is_mirror_symmetric() -> None:
    r = cv.joint_ranges()
    assert r["motor_rear"] == pytest.approx((-r["motor_front"][1], -r["motor_front"][0]), abs=1e-12)
    q = cv.joints_from_motor_frames(20.0, 337.0, 180.0)
    assert np.allclose(np.degrees(q), (20.0, 157.0, 180.0))
    assert np.allclose(cv.motor_frames_from_joints(*q), (20.0, 337.0, 180.0))


@pytest.mark.parametrize(
    "lengths",
    [(0.09, -0.18, 0.18, 0.3, 0.3), (0.09, 0.18, 0.18, 0.0, 0.3), (0.09, 0.02, 0.02, 0.01, 0.01)],
)
def test_bad_geometry_raises(lengths) -> None:
    with pytest.raises(ValueError, match=r"l0=.*l4="):
        FiveBar(*lengths)


def test_open_pose_raises_with_the_numbers() -> None:
    g = FiveBar(0.09, 0.18, 0.18, 0.12, 0.12)  # calves too short for wide-open thighs
    with pytest.raises(ValueError, match=r"cannot close at q_front=-1.5.*knee distance"):
        g.fk(-1.5, 1.5)
    pose = g.fk(np.array([0.0, -1.5]), np.array([0.0, 1.5]), strict=False)
    assert np.isfinite(pose.paw[0][0]) and np.isnan(pose.paw[0][1])
    with pytest.raises(ValueError, match="out of reach of the front chain"):
        g.ik(0.5, 0.0)
