"""The contact-sequence NLP's derivatives built knot by knot equal CasADi's own of the whole NLP."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from trajopt.model.olympus import OlympusParams, build_robot
from trajopt.ocp.sequence.derivatives import add_knot_block, simple_bounds, structured_nlp
from trajopt.ocp.sequence.problems import hops
from trajopt.ocp.sequence.solve import build
from trajopt.robots.olympus import posture_term


def _reference(opti: ca.Opti, rows: np.ndarray, x: np.ndarray, lam_f: float, lam_g: np.ndarray):
    g = opti.g[rows.tolist()]
    jac = ca.Function("j", [opti.x], [ca.jacobian(g, opti.x)]).expand()
    lag = lam_f * opti.f + ca.dot(ca.DM(lam_g), g)
    hess = ca.Function("h", [opti.x], [ca.triu(ca.hessian(lag, opti.x)[0])]).expand()
    return jac(x), hess(x)


@pytest.fixture(scope="module")
def rig_hops():
    """Two hops of the rail rig: stances, flights, touchdown impulses, a landing."""
    rig = build_robot(OlympusParams(legs=1, base="rail", lock_hips=True, name="olympus_leg"))
    tr, _ = build(hops(rig, 2, "mars", terms=[posture_term(rig)]))
    return tr


def test_jacobian_and_hessian_equal_casadis_of_the_whole_nlp(rig_hops):
    opti = rig_hops.opti
    nlp = structured_nlp(opti, rig_hops.blocks)
    assert {r for b in rig_hops.blocks for r in b.rows} <= set(nlp.kept_rows.tolist())
    rng = np.random.default_rng(3)
    x = np.asarray(opti.value(opti.x, opti.initial())).ravel() + 1e-2 * rng.standard_normal(opti.nx)
    lam_g = rng.standard_normal(nlp.kept_rows.size)
    jac_ref, hess_ref = _reference(opti, nlp.kept_rows, x, 0.7, lam_g)
    g, jac = nlp.options["jac_g"](x, ca.DM(0, 1))
    hess = nlp.options["hess_lag"](x, ca.DM(0, 1), 0.7, lam_g)
    g_ref = ca.Function("g", [opti.x], [opti.g[nlp.kept_rows.tolist()]])(x)
    assert float(ca.norm_inf(g - g_ref)) == 0.0
    assert float(ca.norm_inf(jac - jac_ref)) < 1e-10 * float(ca.norm_inf(jac_ref))
    assert float(ca.norm_inf(hess - hess_ref)) < 1e-10 * float(ca.norm_inf(hess_ref))


def test_rows_affine_in_one_variable_become_its_bounds():
    opti = ca.Opti()
    x = opti.variable(3)
    opti.subject_to(opti.bounded(-1.0, 2.0 * x[0] + 1.0, 3.0))  # x0 in [-1, 1]
    opti.subject_to(-4.0 * x[1] <= 8.0)  # x1 >= -2
    opti.subject_to(x[1] <= 5.0)
    opti.subject_to(x[0] * x[2] == 1.0)  # nonlinear: stays a row
    opti.subject_to(x[0] + x[2] >= 0.0)  # two variables: stays a row
    lbx, ubx, rows = simple_bounds(opti, exclude=set())
    np.testing.assert_allclose(lbx, [-1.0, -2.0, -np.inf])
    np.testing.assert_allclose(ubx, [1.0, 5.0, np.inf])
    assert rows.tolist() == [0, 1, 2]


def test_knot_block_rows_hold_its_function_at_every_knot():
    opti = ca.Opti()
    q = opti.variable(2, 4)
    z = ca.SX.sym("z", 2)
    fn = ca.Function("k", [z], [ca.vertcat(z[0] ** 2 - z[1], ca.sin(z[1]))])
    blocks = []
    add_knot_block(opti, blocks, fn, (q,), scale=0.5)
    value = np.arange(8.0).reshape(2, 4)
    g = ca.Function("g", [opti.x], [opti.g])(value.T.ravel())
    expected = 0.5 * np.column_stack([fn(value[:, k]) for k in range(4)]).T.ravel()
    np.testing.assert_allclose(np.asarray(g).ravel()[list(blocks[0].rows)], expected)
