"""The simulator's integration schemes (SimOptions.scheme / flight_scheme / quiet_scheme):
each asserts a measured numerical fact against an independent value."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trajopt.sim.controllers import JointPD
from trajopt.sim.losses import LossModel
from trajopt.sim.protocol import (
    build_sim_robot,
    leg_rig_params,
    paper_params,
    simulate_jump,
    standing_q,
)
from trajopt.sim.simulator import SCHEMES, STAGES, SimOptions, Simulator


@pytest.mark.parametrize("scheme", SCHEMES)
def test_ballistic_flight_is_integrated_exactly(scheme):
    """Thrown up with the legs held at nominal, the rig is a rigid body under gravity: z(t) =
    z0 + v0 t - g t^2 / 2. RK4 and the midpoint rule are exact for constant acceleration."""
    robot = build_sim_robot(leg_rig_params(paper_params(435.0)))
    q = standing_q(robot, math.radians(17.5), 1.0)
    v = np.zeros(robot.nv)
    v[robot.idx_v("base_z")] = 3.0
    sim = Simulator(robot, LossModel(), "earth", SimOptions(scheme=scheme))
    traj = sim.run(JointPD(q), q, v, duration_s=0.5, full_series=False)
    t, z = traj.t, traj.q[:, robot.idx_q("base_z")]
    exact = q[robot.idx_q("base_z")] + 3.0 * t - 0.5 * sim.gravity_m_s2 * t * t
    assert np.max(np.abs(z - exact)) < 1e-9
    assert traj.metrics["integration_steps"] == len(t) - 1  # one step per period in flight
    assert traj.metrics["rhs_evaluations"] == STAGES[scheme] * (len(t) - 1)


@pytest.fixture(scope="module")
def converged_apex():
    """The paper's best experiment on the rig, every period near the ground in 8 RK4 steps."""
    options = SimOptions(contact_substeps=8, flight_substeps=4, quiet_speed=0.0)
    return _jump(options).metrics["apex_body_height_m"]


def _jump(options):
    return simulate_jump(
        paper_params(435.0), 18.0, 115.0, "earth", LossModel(), use_symmetry=True,
        options=options, full_series=False,
    )  # fmt: skip


@pytest.mark.parametrize(
    "options, tolerance",
    [
        (SimOptions(), 2e-4),  # measured 4.4e-5
        (SimOptions(flight_scheme="midpoint"), 2e-4),  # measured 3.5e-5
        (SimOptions(quiet_scheme="midpoint"), 2e-4),  # measured 4.2e-5
        (SimOptions(scheme="midpoint"), 6e-3),  # measured 2.0e-3: first choice only at 1 %
    ],
)
def test_schemes_reach_the_converged_apex(converged_apex, options, tolerance):
    traj = _jump(options)
    m = traj.metrics
    assert abs(m["apex_body_height_m"] - converged_apex) / converged_apex < tolerance
    assert m["max_closure_residual_m"] < 1e-5
    per_scheme = m["integration_steps"]
    assert per_scheme >= m["control_periods"] - m["ballistic_periods"] - 1
    if options.scheme == "rk4" and options.flight_scheme is None and options.quiet_scheme is None:
        assert m["rhs_evaluations"] == 4 * m["rk4_steps"] == 4 * per_scheme
    else:  # the midpoint steps cost two right-hand sides: fewer than RK4 everywhere
        assert m["rhs_evaluations"] < 4 * per_scheme


@pytest.mark.parametrize("name", ["scheme", "flight_scheme", "quiet_scheme"])
def test_unknown_scheme_is_an_error_naming_the_parameter(name):
    with pytest.raises(ValueError, match=name):
        SimOptions(**{name: "euler"})
