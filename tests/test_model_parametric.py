"""The generated robot's numbers as polynomials of its design (co-design's robot model).

Facts: the identified polynomials reproduce the generator (through Pinocchio and the OCP's
CasADi functions) at designs they were not fitted on, to the URDF's printed precision; a
dependence they cannot represent, and a number they do not cover, raise with its name.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from trajopt.model.convention import posture_q
from trajopt.model.olympus import OlympusParams, build_robot
from trajopt.model.parametric import DesignVariables, ParametricModel
from trajopt.ocp.robot_functions import RobotFunctions

RIG = OlympusParams(name="olympus_leg", legs=1, base="rail", lock_hips=True)
MARS = 3.721


@pytest.fixture(scope="module")
def symmetric() -> ParametricModel:
    return ParametricModel(RIG, DesignVariables())


def test_variables_apply_and_read_back() -> None:
    dv = DesignVariables()
    p = dv.apply(RIG, [0.25, 0.40, 950.0])
    g = p.geometry
    assert (g.l1, g.l2, g.l3, g.l4, g.l0) == (0.25, 0.25, 0.40, 0.40, 0.09)
    assert p.spring.stiffness_n_per_m == 950.0
    assert np.allclose(dv.values(p), [0.25, 0.40, 950.0])
    free = DesignVariables(("l1_m", "l2_m"), (0.1, 0.1), (0.3, 0.3), symmetric=True)
    g = free.apply(RIG, [0.2, 0.15]).geometry
    assert (g.l1, g.l2, g.l3, g.l4) == (0.2, 0.15, 0.30, 0.30)  # l4 follows l3
    with pytest.raises(ValueError, match="unknown design variables"):
        DesignVariables(("l5_m",), (0.1,), (0.2,))
    with pytest.raises(ValueError, match="l1_m: bounds"):
        DesignVariables(("l1_m",), (0.3,), (0.2,))
    with pytest.raises(ValueError, match="k_n_per_m = 1200 outside"):
        dv.check_inside([0.2, 0.3, 1200.0])


def test_polynomials_reproduce_the_generator_at_new_designs(symmetric: ParametricModel) -> None:
    assert symmetric.identification_error < 1e-6
    fp = RobotFunctions(symmetric.robot, MARS, design=symmetric)
    rng = np.random.default_rng(3)
    worst = 0.0
    for x in ([0.27, 0.33, 910.0], [0.12, 0.44, 640.0], [0.18, 0.30, 800.0]):
        robot = build_robot(DesignVariables().apply(RIG, x))
        fixed, bound = RobotFunctions(robot, MARS), fp.at(ca.DM(x))
        for theta in np.radians([25.0, 70.0, 115.0]):
            q = posture_q(robot, theta) + 0.02 * rng.standard_normal(robot.nq)
            v, a = rng.standard_normal(robot.nv), rng.standard_normal(robot.nv)
            tau, lam, f = rng.standard_normal(2), rng.standard_normal(fixed.nc), rng.normal(size=2)
            for name, args in (
                ("dynamics_residual", (q, v, a, tau, lam, f)),
                ("closure", (q,)),
                ("paw_position", (q,)),
                ("com", (q,)),
                ("mass_matrix", (q,)),
                ("spring_force", (q, v)),
            ):
                ref = np.asarray(getattr(fixed, name)(*args))
                got = np.asarray(getattr(bound, name)(*args))
                err = float(np.max(np.abs(got - ref))) / max(1.0, float(np.max(np.abs(ref))))
                worst = max(worst, err)
    assert worst < 1e-7, worst  # the URDF prints 10 significant digits
    # the design really enters: the spring force changes with k at a stretched posture
    q = posture_q(symmetric.robot, np.radians(100.0))
    v = np.zeros(symmetric.robot.nv)
    soft = np.asarray(fp.at(ca.DM([0.18, 0.30, 600.0])).spring_force(q, v))
    stiff = np.asarray(fp.at(ca.DM([0.18, 0.30, 1000.0])).spring_force(q, v))
    assert np.allclose(stiff, soft * 1000.0 / 600.0, rtol=1e-3)


def test_l0_and_a_free_rear_chain_are_exact_too() -> None:
    names = ("l0_m", "l1_m", "l2_m", "l3_m", "l4_m", "k_n_per_m")
    dv = DesignVariables(
        names, (0.06, 0.1, 0.1, 0.15, 0.15, 600), (0.12, 0.3, 0.3, 0.45, 0.45, 1e3)
    )
    pm = ParametricModel(RIG, dv)
    assert pm.identification_error < 1e-6
    x = [0.07, 0.22, 0.16, 0.28, 0.38, 700.0]
    numbers = pm.evaluate(x)
    robot = build_robot(dv.apply(RIG, x))
    knee = robot.model.getJointId("leg_knee_rear")
    assert np.allclose(numbers["joint/leg_knee_rear/translation"],
                       robot.model.jointPlacements[knee].translation, atol=1e-9)  # fmt: skip
    length = numbers["spring/leg_knee_spring/natural_length"][0]
    assert length == pytest.approx(0.07 + (0.22 + 0.16) * np.sin(np.radians(17.5)), abs=1e-9)


def test_a_dependence_of_higher_degree_is_refused() -> None:
    with pytest.raises(
        ValueError, match=r"inertia/leg_\w+/about_origin is not a polynomial of degree 1"
    ):
        ParametricModel(RIG, DesignVariables(), degree=1)
