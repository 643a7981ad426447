"""Optimal jumps across designs: snake order, warm starts, OCP vs the PID protocol."""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.design.energy_bound import energy_bound_jump
from trajopt.design.evaluate import JumpProtocol, check_record
from trajopt.design.ocp_grid import ocp_jump, run_ocp_grid, snake_order
from trajopt.design.sim_jump import simulated_jump
from trajopt.design.space import GridSpec, Sweep, make_design
from trajopt.design.store import read_grid_csv


def test_snake_order_visits_every_design_once_through_neighbours():
    spec = GridSpec(l1=Sweep(0.1, 0.3, 0.05), l3=Sweep(0.2, 0.4, 0.05), k=Sweep(600, 1000, 200))
    designs = spec.designs()
    order = snake_order(spec)
    assert sorted(order) == list(range(len(designs)))
    steps = {"l1_m": 0.05, "l3_m": 0.05, "k_n_per_m": 200.0}
    for a, b in zip(order, order[1:], strict=False):
        moved = [abs(getattr(designs[a], f) - getattr(designs[b], f)) / s for f, s in steps.items()]
        assert sum(moved) == pytest.approx(1.0), "consecutive designs differ by one grid step"


def test_optimal_jump_beats_the_pid_protocol_and_stays_below_the_energy_bound(tmp_path):
    p = JumpProtocol(gravity="mars")
    d = make_design(0.18, 0.30, 800)
    rec, raw, cold = ocp_jump(d, p)
    assert rec["status"] == "ok" and raw is not None
    pid = check_record(simulated_jump(d, p))
    bound = energy_bound_jump(d, p)
    assert pid["body_max_m"] < rec["body_max_m"] < bound["body_max_m"]
    # The legs hold nominal in flight: paw clearance = apex - standing height, by geometry.
    assert rec["paw_max_m"] == pytest.approx(rec["body_max_m"] - rec["body_nominal_m"], abs=2e-3)
    # A neighbour warm-started from this solution reaches the same optimum as from scratch.
    n = make_design(0.19, 0.30, 800)
    warm, _, used_cold = ocp_jump(n, p, raw)
    cold_rec, _, _ = ocp_jump(n, p)
    assert not used_cold
    assert warm["body_max_m"] == pytest.approx(cold_rec["body_max_m"], abs=1e-4)


def test_ocp_grid_streams_a_complete_file(tmp_path):
    spec = GridSpec(l1=Sweep(0.16, 0.18, 0.02), l3=Sweep(0.30, 0.30, 0), k=Sweep(800, 800, 0))
    run = run_ocp_grid(spec, JumpProtocol(gravity="mars"), tmp_path / "o.csv", progress=False)
    assert run.complete and run.evaluated == 2
    rows = read_grid_csv(tmp_path / "o.csv")
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert np.all(np.diff([r["body_max_m"] for r in rows]) > 0)  # longer thigh, higher (Mars)


def test_squat_height_is_the_closed_form_body_height():
    from trajopt.design.ocp_grid import squat_height_m

    d = make_design(0.18, 0.30, 800)
    assert squat_height_m(d, 120.0) == pytest.approx(
        energy_bound_jump(d, JumpProtocol())["body_min_m"]
    )
