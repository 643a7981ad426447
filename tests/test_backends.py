"""The stage-wise vertical-jump NLP: FATROP's structure, and every backend at the OCP's optimum."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from trajopt.crosscheck.backends import (
    build_stagewise,
    implicit_euler,
    rigid_paw,
    solve_backend,
    transcription_nlp,
)
from trajopt.ocp import library
from trajopt.ocp.library import forward_jump
from trajopt.ocp.solve import solve


def vertical_jump(**options):
    """The library's vertical jump on the rigid stance paw (what the stage-wise NLP writes)."""
    return rigid_paw(library.vertical_jump(**options))


SAME_OPTIMUM_RTOL = 1e-6


def _stage_of_columns(structure: dict) -> np.ndarray:
    stage = []
    for k in range(structure["N"] + 1):
        stage += [k] * (structure["nx"][k] + structure["nu"][k])
    return np.array(stage)


@pytest.mark.parametrize("scheme", ["rattle", "implicit-euler"])
def test_stage_order_is_what_fatrop_needs(scheme):
    """Variables x0, u0, x1, ...; the rows of stage k are nx_{k+1} gap-closing rows
    x_{k+1} - F(x_k, u_k) (identity on x_{k+1}, nothing later) then ng_k path rows that
    touch stage k only; the Lagrangian's Hessian has no block between stages (FATROP's
    interface would drop it). Checked on the sparsity and values of the derivatives."""
    nlp = build_stagewise(vertical_jump(knots=6).with_(scheme=scheme))
    e = nlp.expanded()
    st = nlp.structure
    x, g = e["nlp"]["x"], e["nlp"]["g"]
    assert sum(st["nx"]) + sum(st["nu"]) == x.numel()
    assert sum(st["ng"]) + sum(st["nx"][1:]) == g.numel()
    jac = ca.Function("constraint_jacobian", [x], [ca.jacobian(g, x)])(e["x0"]).sparse()
    jac = np.asarray(jac.todense())
    stage = _stage_of_columns(st)
    offsets = np.cumsum([0] + [st["nx"][k] + st["nu"][k] for k in range(st["N"] + 1)])
    row = 0
    for k in range(st["N"] + 1):
        if k < st["N"]:
            nxt = st["nx"][k + 1]
            gap = jac[row : row + nxt]
            cols = np.flatnonzero(np.any(gap != 0.0, axis=0))
            assert set(stage[cols]) <= {k, k + 1}
            x_next = gap[:, offsets[k + 1] : offsets[k + 1] + nxt]
            np.testing.assert_array_equal(x_next, np.eye(nxt))
            row += nxt
        path = jac[row : row + st["ng"][k]]
        cols = np.flatnonzero(np.any(path != 0.0, axis=0))
        assert set(stage[cols]) == {k}, f"stage {k} path rows reach stages {set(stage[cols])}"
        row += st["ng"][k]
    assert row == g.numel()
    lam = ca.SX.sym("lam", g.numel())
    hessian = ca.hessian(e["nlp"]["f"] + ca.dot(lam, g), x)[0]
    rows, cols = hessian.sparsity().get_triplet()
    assert np.array_equal(stage[np.array(rows)], stage[np.array(cols)])


@pytest.fixture(scope="module")
def rattle_jump():
    problem = vertical_jump(knots=20)
    assert problem.scheme == "rattle"  # the project's default, what `trajopt solve` runs
    return build_stagewise(problem), solve(problem)


@pytest.mark.parametrize("backend", ["ipopt", "fatrop"])
def test_stagewise_backends_reach_the_ocp_optimum(rattle_jump, backend):
    """The stage-ordered NLP is the transcription's RATTLE NLP: IPOPT and FATROP on it,
    from the transcription's initial guess, reach the body apex of `trajopt.ocp.solve`
    (IPOPT on the Opti transcription) within 1e-6 relative."""
    nlp, reference = rattle_jump
    assert reference.success
    result = solve_backend(nlp, backend)
    assert result.success, result.status
    expected = reference.metrics["apex_body_height_m"]
    assert result.apex_body_height_m == pytest.approx(expected, rel=SAME_OPTIMUM_RTOL)
    duration = reference.metrics["stance_duration_s"]
    assert result.stance_duration_s == pytest.approx(duration, rel=SAME_OPTIMUM_RTOL)


def test_free_apex_posture_in_the_last_stage():
    """A free apex posture adds variables and closures to the last stage; maximising the paw
    clearance with it, IPOPT and FATROP reach the transcription's optimum. (This problem is
    strongly multimodal and which local optimum FATROP ends in moves with round-off: measured
    apex of transcription / stage-wise IPOPT / FATROP at N = 20: 1.6666 / 1.6666 / 1.6437 m,
    22: 1.6700 / 1.6700 / 1.6669, 24: 1.6710 / 1.6705 / 1.6705, 30: 1.6748 / 1.6748 / 1.6554;
    at N = 18 all three agree. The benchmarked nominal-posture jump agrees at every N tried.)"""
    problem = vertical_jump(knots=18, flight_posture="free", objective="paw-clearance")
    reference = solve(problem)
    nlp = build_stagewise(problem)
    assert nlp.structure["nu"][-1] > nlp.structure["nu"][-2]  # the posture is stage N's
    for backend in ("ipopt", "fatrop"):
        result = solve_backend(nlp, backend)
        assert reference.success and result.success, (reference.status, result.status)
        assert result.apex_body_height_m == pytest.approx(
            reference.metrics["apex_body_height_m"], rel=SAME_OPTIMUM_RTOL
        )


def test_implicit_euler_stagewise_reaches_the_ocp_optimum():
    problem = implicit_euler(vertical_jump(knots=16))
    reference = solve(problem)
    result = solve_backend(build_stagewise(problem), "ipopt")
    assert reference.success and result.success, (reference.status, result.status)
    assert result.apex_body_height_m == pytest.approx(
        reference.metrics["apex_body_height_m"], rel=SAME_OPTIMUM_RTOL
    )


def test_transcription_nlp_is_what_trajopt_solve_solves():
    """The Opti NLP handed to the IPOPT backends is `solve`'s: same iterations, same optimum."""
    problem = vertical_jump(knots=12)
    reference = solve(problem)
    nlp = transcription_nlp(problem)
    result = solve_backend(nlp, "ipopt")
    assert result.success and result.iterations == reference.iterations
    assert result.apex_body_height_m == pytest.approx(
        reference.metrics["apex_body_height_m"], rel=1e-12
    )
    with pytest.raises(ValueError, match="FATROP needs the stage-wise NLP"):
        solve_backend(nlp, "fatrop")


def test_unsupported_problems_are_rejected():
    with pytest.raises(ValueError, match="rigid stance paw"):
        build_stagewise(library.vertical_jump(knots=8))  # the default compliant paw
    with pytest.raises(ValueError, match="rail vertical jumps"):
        build_stagewise(rigid_paw(forward_jump(knots=8, lean_knots=0)))
    with pytest.raises(ValueError, match="maximises one of"):
        build_stagewise(vertical_jump(knots=8, objective="energy", target_height_m=0.8))
    with pytest.raises(ValueError, match="backend must be one of"):
        solve_backend(build_stagewise(vertical_jump(knots=6)), "snopt")


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["ipopt-codegen", "fatrop-codegen"])
def test_compiled_backends_reach_the_same_optimum(rattle_jump, backend):
    """Generated C (compiled once, ~1 min per solver on a cold cache) gives the same optimum."""
    nlp, reference = rattle_jump
    result = solve_backend(nlp, backend)
    assert result.success, result.status
    assert result.apex_body_height_m == pytest.approx(
        reference.metrics["apex_body_height_m"], rel=SAME_OPTIMUM_RTOL
    )


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["ipopt", "fatrop"])
def test_stagewise_backends_at_40_knots(backend):
    problem = vertical_jump(knots=40)
    reference = solve(problem)
    result = solve_backend(build_stagewise(problem), backend)
    assert result.success, result.status
    assert result.apex_body_height_m == pytest.approx(
        reference.metrics["apex_body_height_m"], rel=SAME_OPTIMUM_RTOL
    )
