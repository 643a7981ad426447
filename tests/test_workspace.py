"""Leg workspace: forward sweep vs exact IK membership, known extents, volume, 3-D mapping."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from trajopt.model import convention as cv
from trajopt.model import workspace as ws
from trajopt.model.closure import project_closure
from trajopt.model.fivebar import FiveBar
from trajopt.model.load import load_robot

ROOT = Path(__file__).resolve().parents[1]
G = FiveBar(0.09, 0.18, 0.18, 0.30, 0.30)
LIMITS = ws.LegLimits.paper()
CELL = 4e-3  # m, coarse raster keeps the tests fast


@pytest.fixture(scope="module")
def region() -> ws.Slice:
    return ws.leg_plane_slice(G, LIMITS, CELL)


def test_forward_sweep_lies_in_the_ik_region() -> None:
    sweep = ws.fk_sweep(G, LIMITS, math.radians(2.0))
    assert 0 < sweep.ok.sum() < sweep.ok_crossing.sum() <= sweep.closes.sum()
    # exact membership (no raster): every admissible forward pose is found again by IK
    assert ws.reachable(G, LIMITS, sweep.paw_x[sweep.ok], sweep.paw_z[sweep.ok]).all()
    assert ws.reachable(
        G,
        LIMITS,
        sweep.paw_x[sweep.ok_crossing],
        sweep.paw_z[sweep.ok_crossing],
        allow_crossing=True,
    ).all()


def test_unrestricted_region_is_the_intersection_of_two_annuli() -> None:
    """No limits, crossing allowed, either assembly mode: reach = both chains' annuli."""
    g = FiveBar(0.07, 0.15, 0.21, 0.33, 0.26)
    free = ws.LegLimits((-math.pi, math.pi), (-math.pi, math.pi))
    rng = np.random.default_rng(0)
    x, z = rng.uniform(-0.6, 0.6, (2, 20000))
    reach = ws.reachable(g, free, x, z, 1, True) | ws.reachable(g, free, x, z, -1, True)
    d1 = np.hypot(x - 0.5 * g.l0, z)
    d2 = np.hypot(x + 0.5 * g.l0, z)
    annuli = (
        (abs(g.l1 - g.l3) <= d1)
        & (d1 <= g.l1 + g.l3)
        & (abs(g.l2 - g.l4) <= d2)
        & (d2 <= g.l2 + g.l4)
    )
    assert 0.1 < annuli.mean() < 0.9
    assert np.array_equal(reach, annuli)


def test_extents_area_and_marks(region: ws.Slice) -> None:
    ext = region.extent()
    reach_x = G.l1 + G.l3 - 0.5 * G.l0  # one chain straight out horizontally
    deepest = math.sqrt((G.l1 + G.l3) ** 2 - (0.5 * G.l0) ** 2)  # both chains straight down
    assert ext["x"] == pytest.approx([-reach_x, reach_x], abs=CELL)
    assert ext["z"][0] == pytest.approx(-deepest, abs=CELL)
    finer = ws.leg_plane_slice(G, LIMITS, CELL / 2)
    assert abs(finer.area - region.area) < 0.005 * region.area  # raster converged to 0.5 %
    for theta in (cv.NOMINAL_THETA, cv.MAX_SQUAT):
        x, z = G.paw(-theta, theta)
        assert ws.reachable(G, LIMITS, np.array([x]), np.array([z])).all()
    assert ws.leg_plane_slice(G, LIMITS, CELL, allow_crossing=True).area > region.area


def _crosses(a, b, c, d) -> np.ndarray:
    """Segments ab, cd cross: solve a + s (b - a) = c + t (d - c) for s, t in (0, 1)."""
    out = []
    for i in range(len(a[0])):
        A = np.array(
            [[b[0][i] - a[0][i], c[0][i] - d[0][i]], [b[1][i] - a[1][i], c[1][i] - d[1][i]]]
        )
        rhs = np.array([c[0][i] - a[0][i], c[1][i] - a[1][i]])
        if abs(np.linalg.det(A)) < 1e-14:
            out.append(False)
            continue
        s, t = np.linalg.solve(A, rhs)
        out.append(0 < s < 1 and 0 < t < 1)
    return np.array(out)


def test_chain_crossing_rule() -> None:
    th = math.radians(30.0)
    assert not ws.chains_cross(G, G.fk(-th, th))
    assert ws.chains_cross(G, G.fk(th, -th))  # thighs swapped: the knees passed each other
    rng = np.random.default_rng(1)
    qf, qr = rng.uniform(-math.pi, math.pi, (2, 3000))
    pose = G.fk(qf, qr)
    zero = np.zeros(qf.size)
    mf, mr = (zero + G.motor_front[0], zero), (zero + G.motor_rear[0], zero)
    kf, kr, p = pose.knee_front, pose.knee_rear, pose.paw
    pairs = [_crosses(mf, kf, mr, kr), _crosses(mf, kf, kr, p), _crosses(kf, p, mr, kr)]
    for pair in pairs:  # each pair alone occurs, so each is really tested
        others = np.logical_or.reduce([q for q in pairs if q is not pair])
        assert np.any(pair & ~others)
    np.testing.assert_array_equal(ws.chains_cross(G, pose), np.logical_or.reduce(pairs))


def test_admissible_applies_each_limit() -> None:
    lim = ws.LegLimits((-2.0, 1.0), (-0.5, 2.5), (-1.0, 2.0), (-2.2, 0.8))
    rng = np.random.default_rng(2)
    qf, qr = rng.uniform(-math.pi, math.pi, (2, 4000))
    pose = G.fk(qf, qr)
    expected = (
        (-2.0 <= qf)
        & (qf <= 1.0)
        & (-0.5 <= qr)
        & (qr <= 2.5)
        & (-1.0 <= pose.knee_front_angle)
        & (pose.knee_front_angle <= 2.0)
        & (-2.2 <= pose.knee_rear_angle)
        & (pose.knee_rear_angle <= 0.8)
    )
    np.testing.assert_array_equal(
        ws.admissible(G, qf, qr, pose, lim, allow_crossing=True), expected
    )


def test_assembly_mode_is_respected() -> None:
    only_inverted = (np.array([0.305]), np.array([-0.055]))  # found by rasterising both modes
    assert not ws.reachable(G, LIMITS, *only_inverted, branch=1, allow_crossing=True)[0]
    assert ws.reachable(G, LIMITS, *only_inverted, branch=-1)[0]
    sweep = ws.fk_sweep(G, LIMITS, math.radians(3.0), branch=-1)
    assert ws.reachable(G, LIMITS, sweep.paw_x[sweep.ok], sweep.paw_z[sweep.ok], branch=-1).all()


def test_swept_volume_of_known_shapes() -> None:
    c = (np.arange(-50, 50) + 0.5) * 0.01
    X, Z = np.meshgrid(c, c)
    half = ws.Slice(c, c, (X >= 0) & (Z < 0), 0.01)  # unit square below the axis, x in [0, 0.5]
    span = math.radians(250.0)
    # integral of r dr dx over [0, 0.5] x [0, 0.5] times the swept angle
    assert ws.swept_volume(half, (0.0, span)) == pytest.approx(span * 0.5 * 0.125, rel=1e-3)
    full = ws.Slice(c, c, X >= 0, 0.01)  # both sides: 250 deg + its mirror cover the circle
    assert ws.swept_volume(full, (0.0, span)) == pytest.approx(2 * math.pi * 0.5 * 0.125, rel=1e-3)


def test_leg_plane_mapping_matches_pinocchio() -> None:
    robot = load_robot(ROOT / "urdf/olympus_leg.urdf")
    leg = robot.legs[0]
    for hip_deg in (-70.0, 35.0, 180.0):
        q = cv.posture_q(robot, math.radians(60.0), math.radians(hip_deg))
        q = project_closure(robot, q)
        pin.framesForwardKinematics(robot.model, robot.data, q)
        oMf = robot.data.oMf
        paw = oMf[robot.frame_id("body")].actInv(oMf[robot.frame_id(leg["paw_frame"])].translation)
        M = ws.leg_plane_to_frame(robot, leg, math.radians(hip_deg))
        xz = np.array([G.paw(-math.radians(60.0), math.radians(60.0))])
        np.testing.assert_allclose(ws.plane_points_3d(M, xz)[0], paw, atol=1e-12)


def test_urdf_limits_are_the_paper_ranges() -> None:
    robot = load_robot(ROOT / "urdf/olympus_biped.urdf")
    for leg in robot.legs:
        lim = ws.LegLimits.from_robot(robot, leg)
        for key in ("motor_front", "motor_rear", "hip"):
            assert getattr(lim, key) == pytest.approx(getattr(LIMITS, key), abs=1e-8)
