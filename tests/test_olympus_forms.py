"""The OLYMPUS generator's two description forms, and mirrored joint axes (as CAD exports
write them): the same robot whatever the form and the axis signs."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

from trajopt.model.closure import closed_form_legs, closure_residual, project_closure
from trajopt.model.load import load_robot
from trajopt.model.olympus import OlympusParams, generate_urdf, write_description
from trajopt.model.posture import nominal_configuration, posture_from
from trajopt.model.side_file import CUSTOM_TAGS

QUADRUPED = OlympusParams(name="olympus_quadruped", legs=4, base="free_flyer")
MIRRORED_ROLES = ("motor_front", "motor_rear", "knee_front", "knee_rear")


@pytest.fixture(scope="module")
def forms(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("forms")
    elements = load_robot(write_description(QUADRUPED, tmp / "elements", "elements"))
    side = write_description(QUADRUPED, tmp / "side", "side_file", mirror_right_axes=True)
    return elements, load_robot(side), side


def _sign(robot) -> np.ndarray:
    """+-1 per velocity coordinate: -1 on the right legs' 5-bar joints (the mirrored ones)."""
    s = np.ones(robot.nv)
    for leg in ("front_right", "rear_right"):
        for role in MIRRORED_ROLES:
            s[robot.idx_v(f"{leg}_{role}")] = -1.0
    return s


def _mirror_q(robot, q, sign):
    """q of the mirrored robot (free flyer: its 7 coordinates first, then one per joint)."""
    q = np.array(q, copy=True)
    q[7:] = sign[6:] * q[7:]
    return q


def test_side_file_form_is_a_plain_urdf_and_the_documented_keys(forms):
    elements, mirrored, side = forms
    urdf_text = side.with_suffix(".urdf").read_text()
    for tag in CUSTOM_TAGS:
        assert f"<{tag} " not in urdf_text and f"<{tag}>" not in urdf_text, tag
    assert urdf_text.count('axis xyz="0 -1 0"') == 8  # the right legs' 5-bar joints
    assert mirrored.side_file == side.resolve()
    assert mirrored.legs == []  # closed-form metadata is not part of the side file
    assert len(mirrored.closures) == 4 and len(mirrored.actuators) == 12
    assert mirrored.base_type == "free_flyer" and mirrored.base_frame == "body"
    assert sorted(c.name for c in mirrored.contacts) == sorted(c.name for c in elements.contacts)
    assert mirrored.warnings == []


def test_mirrored_side_file_form_has_the_element_forms_dynamics(forms):
    elements, mirrored, _ = forms
    assert list(mirrored.model.names) == list(elements.model.names)
    sign = _sign(elements)
    assert (sign < 0).sum() == 8
    rng = np.random.default_rng(3)
    de, dm = elements.model.createData(), mirrored.model.createData()
    for _ in range(4):
        q = pin.randomConfiguration(elements.model)
        v = rng.normal(size=elements.nv)
        qm, vm = _mirror_q(elements, q, sign), sign * v
        me = pin.crba(elements.model, de, q)
        mm = pin.crba(mirrored.model, dm, qm)
        me, mm = np.triu(me) + np.triu(me, 1).T, np.triu(mm) + np.triu(mm, 1).T
        # M_mirrored = S M S with S = diag(sign): same kinetic energy in the mirrored coordinates
        np.testing.assert_allclose(mm, sign[:, None] * me * sign[None, :], atol=1e-10)
        assert np.abs(mm - me).max() > 1e-3  # the mirror does change the coordinates
        np.testing.assert_allclose(
            pin.nonLinearEffects(mirrored.model, dm, qm, vm),
            sign * pin.nonLinearEffects(elements.model, de, q, v),
            atol=1e-10,
        )
        # same closures: the same residual rows at matched configurations (open ones too)
        np.testing.assert_allclose(
            closure_residual(mirrored, qm), closure_residual(elements, q), atol=1e-12
        )
    for name, limit in elements.joint_limits.items():
        lm = mirrored.joint_limits[name]
        s = sign[limit.idx_v]
        lo, hi = sorted((s * limit.lower, s * limit.upper))
        assert (lm.lower, lm.upper) == pytest.approx((lo, hi), abs=1e-9), name


def test_mirrored_nominal_posture_closes_with_every_paw_below_the_body(forms):
    elements, mirrored, _ = forms
    q = nominal_configuration(mirrored)
    assert np.abs(closure_residual(mirrored, q)).max() < 1e-10
    np.testing.assert_allclose(
        q, _mirror_q(elements, nominal_configuration(elements), _sign(elements)), atol=1e-9
    )
    pin.framesForwardKinematics(mirrored.model, mirrored.data, q)
    body_z = mirrored.data.oMf[mirrored.base_frame_id].translation[2]
    for c in mirrored.contacts:
        paw = mirrored.data.oMf[c.frame_id].translation
        assert paw[2] < body_z - 0.3, c.name  # 0.455 m below the motor axes at 17.5 deg
        assert paw[2] - c.radius_m == pytest.approx(0.0, abs=1e-9), c.name  # all four stand


def test_closed_form_seeding_skips_a_mirrored_leg(tmp_path):
    """A `<paw>` (closed-form metadata, +y convention) on a mirrored leg is not used to seed the
    closure: the knees come from Gauss-Newton, and the loop still closes below the body."""
    p = OlympusParams()
    plain = generate_urdf(p)
    right_paw = re.search(r"<paw name=\"right_paw\"[^>]*/>", plain).group(0)
    text = re.sub(r"<contact name=\"right\"[^>]*/>", right_paw, generate_urdf(p, True))
    robot = load_robot("<mirrored>", text=text)
    assert len(robot.legs) == 2
    assert [leg["name"] for leg in closed_form_legs(robot)] == ["left"]
    q = project_closure(robot, posture_from(robot, robot.nominal_posture))
    assert np.abs(closure_residual(robot, q)).max() < 1e-12
    reference = load_robot("<plain>", text=plain)
    q_ref = project_closure(reference, posture_from(reference, reference.nominal_posture))
    for role in MIRRORED_ROLES:
        assert q[robot.idx_q(f"right_{role}")] == pytest.approx(
            -q_ref[reference.idx_q(f"right_{role}")], abs=1e-9
        )
