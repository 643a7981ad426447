"""The transcription's builders used on their own, as `trajopt.crosscheck.backends` uses them:
written through `NlpContext.with_opti` into another Opti, they leave the transcription's NLP
alone and pose the same physics (the static equilibrium against Pinocchio's LP)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from trajopt.ocp.library import vertical_jump
from trajopt.ocp.solve import holding_torque
from trajopt.ocp.transcription import JumpTranscription, standing_q
from trajopt.ocp.transcription.contact import static_equilibrium
from trajopt.ocp.transcription.limits import torque_limits


@pytest.mark.parametrize("squat_deg", [40.0, 90.0])
def test_static_equilibrium_written_elsewhere_is_the_lp_holding_torque(squat_deg):
    """Least max |tau| of `static_equilibrium` at a standing squat, in a fresh Opti, equals
    `solve.holding_torque` (an LP on Pinocchio's gravity, spring and Jacobians) at the same
    friction cone; the transcription's own NLP keeps its size."""
    problem = vertical_jump(gravity="mars", knots=20).with_(paw_contact="rigid")
    tr = JumpTranscription(problem)
    nx, ng = tr.opti.nx, tr.opti.ng
    opti = ca.Opti()
    ctx = tr.ctx.with_opti(opti)
    q = standing_q(tr.robot, tr.fns, np.radians(squat_deg))
    statics = static_equilibrium(ctx, ca.DM(q))
    peak = opti.variable()
    opti.subject_to(opti.bounded(-peak, statics.tau, peak))
    opti.minimize(peak)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "tol": 1e-10})
    sol = opti.solve()
    lim = problem.limits
    mu = lim.friction_coefficient * lim.friction_use
    expected = holding_torque(tr.fns, q, mu)
    assert 0.1 < expected < lim.torque_limit_nm  # a posture the motors can hold
    assert abs(sol.value(peak) - expected) < 1e-6 * expected
    assert (tr.opti.nx, tr.opti.ng) == (nx, ng)
    assert opti.nx == tr.fns.na + tr.fns.nc + 2 * tr.fns.n_paws + 1


def test_torque_speed_envelope_rows_are_the_motor_lines():
    """`torque_limits` at speed w allows tau up to k (w0 - w), k = peak / (w0 - w1), and down
    to -limit: maximised and minimised in a fresh Opti, the bounds are those lines."""
    tr = JumpTranscription(vertical_jump(knots=20).with_(paw_contact="rigid"))
    act = tr.fns.actuators[0]
    w0, w1, peak = act.no_load_speed_rad_s, act.full_torque_speed_rad_s, act.peak_torque_nm
    limit = tr.problem.limits.torque_limit_nm
    w = 0.5 * (w0 + w1)  # beyond the full-torque speed: the envelope binds
    v = np.zeros((tr.fns.nv, 1))
    v[act.idx_v, 0] = w
    for sign, expected in ((1.0, min(limit, peak / (w0 - w1) * (w0 - w))), (-1.0, -limit)):
        opti = ca.Opti()
        tau = opti.variable(tr.fns.na, 1)
        torque_limits(tr.ctx.with_opti(opti), tau, ca.DM(v))
        opti.minimize(-sign * tau[0])
        opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "tol": 1e-10})
        assert abs(opti.solve().value(tau[0]) - expected) < 1e-6 * limit
