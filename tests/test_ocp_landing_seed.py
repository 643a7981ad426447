"""A jump-and-land seeded by its closed-form twin (`JumpTranscription.set_flight_seed`), and
the landing's rest knot without dependent rows.

Facts asserted (tolerances could fail): the twin's NLP (same stance, `Flight()`) is the first
part of the jump-and-land's, variable by variable, by construction; at a solution the
equality rows have full row rank and the rows the rest knot leaves out (closures and paw
anchor at knot N, where v_N = 0 makes q_N = q_N-1) depend on them (kept, their multipliers grew
to 1e15 and IPOPT stopped at false points of infeasibility on the compliant Mars jump); the
seeded compliant Mars jump reaches the cold start's apex; a seed of another problem raises a
ValueError naming the problem.
"""

from __future__ import annotations

import re

import casadi as ca
import numpy as np
import pytest

from trajopt.ocp.library import closed_form_twin, continuation, jump_and_land
from trajopt.ocp.solve import solve
from trajopt.ocp.transcription import JumpTranscription


def _small(**kw):
    return jump_and_land(knots=20, flight_knots=10, landing_knots=10, **kw)


def _variables(tr: JumpTranscription) -> list[tuple[str, tuple[int, int]]]:
    """(creation name without the Opti instance prefix, shape) of every NLP variable."""
    return [(re.sub(r"^opti\d+_", "", str(v)), v.shape) for v in ca.symvar(tr.opti.x)]


@pytest.mark.parametrize("paw_contact", ["rigid", "compliant"])
def test_the_closed_form_twin_is_the_first_part_of_the_nlp(paw_contact):
    problem = jump_and_land(knots=40, flight_knots=10, landing_knots=10, paw_contact=paw_contact)
    full, twin = JumpTranscription(problem), JumpTranscription(closed_form_twin(problem))
    ours, theirs = _variables(full), _variables(twin)
    assert ours[: len(theirs)] == theirs and len(ours) > len(theirs)
    assert full.closed_form_nx == twin.opti.nx < full.opti.nx
    # opti.x stacks the variables in creation order
    stacked = ca.vertcat(*[ca.vec(v) for v in ca.symvar(full.opti.x)])
    order = np.array(ca.evalf(ca.jacobian(full.opti.x, stacked)))
    assert np.array_equal(order, np.eye(full.opti.nx))


def test_rest_knot_rows_are_independent_and_the_left_out_ones_implied():
    problem = _small(gravity="earth", paw_contact="rigid")
    result = solve(problem, flight_seed=solve(closed_form_twin(problem)))
    assert result.success, result.status
    tr = JumpTranscription(problem)
    o, x = tr.opti, result.raw["x"]
    g_jac, lbg, ubg = ca.Function("g", [o.x], [ca.jacobian(o.g, o.x), o.lbg, o.ubg])(x)
    eq = np.isclose(np.asarray(lbg).ravel(), np.asarray(ubg).ravel())
    jac_eq = np.asarray(ca.DM(g_jac))[eq]
    landing = tr.phases[2]
    q_rest, paw = landing.q[:, -1], tr.fns.paw_position(landing.q[:, -1])
    left_out = ca.vertcat(
        tr.fns.closure(q_rest), paw[0] - landing.extras["anchor_x"][0], paw[2]
    )  # what knot N would repeat: closures, paw on its anchor on the ground
    jac_out = np.asarray(ca.DM(ca.Function("d", [o.x], [ca.jacobian(left_out, o.x)])(x)))
    kept = np.linalg.svd(jac_eq, compute_uv=False)
    tol = 1e-10 * kept[0]
    assert kept[-1] > 100 * tol  # full row rank, well away from the rank tolerance
    both = np.linalg.svd(np.vstack([jac_eq, jac_out]), compute_uv=False)
    assert int(np.sum(both > tol)) == jac_eq.shape[0]  # the left-out rows add no rank


def test_seeded_compliant_mars_jump_reaches_the_cold_optimum():
    problem = jump_and_land(
        gravity="mars", paw_contact="compliant", knots=40, flight_knots=15, landing_knots=15
    )
    twin = solve(closed_form_twin(problem))
    seeded = solve(problem, flight_seed=twin)
    cold = solve(problem)
    assert seeded.success and cold.success, (seeded.status, cold.status)
    apex = seeded.metrics["apex_body_height_m"]
    assert apex == pytest.approx(cold.metrics["apex_body_height_m"], abs=1e-5)
    assert apex > 3.9  # the Mars jump, not a hop
    assert np.max(np.abs(seeded.trajectory.v[-1])) < 1e-8  # at rest


def test_a_seed_of_another_stance_raises_naming_the_problem():
    problem = _small(gravity="earth", paw_contact="rigid")
    other = solve(closed_form_twin(jump_and_land(knots=24, paw_contact="rigid")))
    assert other.success, other.status
    with pytest.raises(ValueError, match="jump_and_land: the flight seed must be"):
        JumpTranscription(problem).set_flight_seed(other)


def test_continuation_seeds_the_rigid_jump_and_land_only():
    rigid = jump_and_land(paw_contact="rigid")
    assert continuation(rigid) == (closed_form_twin(rigid), rigid)
    compliant = jump_and_land(paw_contact="compliant", knots=50)
    assert continuation(compliant) == (compliant,)
