"""Co-design: the one-NLP optimum against fixed-design solves, and the nested search.

Facts: the NLP's optimum is the fixed-design OCP's optimum at that design (re-solved to 1e-6),
below the design's energy bound, and the simulator reproduces it within 2 %;
it is a local maximum in the interior variable (fixed designs either side jump lower); it is
at least as high as the best design of the committed OCP grid; the nested search never ends
below its start.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from trajopt.design.codesign import (
    DesignBounds,
    as_design,
    codesign,
    design_variables,
    top_designs,
    validate,
)
from trajopt.design.codesign_nested import codesign_nested
from trajopt.design.evaluate import JumpProtocol
from trajopt.design.ocp_grid import ocp_problem
from trajopt.design.space import make_design
from trajopt.design.store import read_grid_csv
from trajopt.ocp.solve import fixed_design_warm_start, solve

MARS = JumpProtocol(gravity="mars")
GRID = Path(__file__).resolve().parents[1] / "results" / "grid_mars_ocp.csv"


@pytest.fixture(scope="module")
def optimum():
    return codesign(MARS, [make_design(0.18, 0.30, 800.0)])


def test_nlp_optimum_is_the_fixed_design_optimum(optimum) -> None:
    r = optimum.result
    assert r.success and optimum.method == "nlp" and optimum.evaluations == 1
    x = r.metrics["design"]
    assert x["l1_m"] == pytest.approx(0.30, abs=1e-6)  # on the thigh's upper bound
    assert 0.16 < x["l3_m"] < 0.44  # interior
    check = validate(optimum, MARS)  # fixed-design re-solve, energy bound, simulator
    apex = check["ocp_apex_body_height_m"]
    assert apex == pytest.approx(optimum.apex_body_height_m, rel=1e-6)
    assert apex < check["energy_bound_apex_m"]
    assert abs(check["sim_feedforward_pd_relative_error"]) < 0.02
    paper = solve(ocp_problem(make_design(0.18, 0.30, 800.0), MARS))
    assert optimum.apex_body_height_m > paper.metrics["apex_body_height_m"] + 1.0
    # a local maximum in l3: fixed designs 1 cm either side (warm-started) jump lower
    for dl3 in (-0.01, 0.01):
        d = as_design({**x, "l3_m": x["l3_m"] + dl3}, optimum.design)
        side = solve(ocp_problem(d, MARS), warm_start=fixed_design_warm_start(r.raw))
        assert side.success
        assert side.metrics["apex_body_height_m"] < apex - 1e-4


def test_nlp_optimum_beats_the_best_grid_design(optimum) -> None:
    rows = [r for r in read_grid_csv(GRID) if r["status"] == "ok"]
    best = max(r["body_max_m"] for r in rows if math.isfinite(r["body_max_m"]))
    assert optimum.apex_body_height_m >= best - 1e-6


def test_variables_and_starts_are_checked() -> None:
    dv = design_variables(("l1_m", "l3_m"), {"l3_m": (0.2, 0.4)})
    assert dv.lower == (0.10, 0.2) and dv.upper == (0.30, 0.4)
    with pytest.raises(ValueError, match="unknown design variables"):
        design_variables(("l9_m",))
    with pytest.raises(ValueError, match="at least one start"):
        codesign(MARS, [])


def test_unit_cube_maps_to_the_grid_box_and_back():
    b = DesignBounds()
    d = b.design(np.array([0.4, 0.5, 0.5]))
    assert (d.l1_m, d.l3_m, d.k_n_per_m) == (0.18, 0.30, 800.0)
    assert np.allclose(b.unit(d), [0.4, 0.5, 0.5])
    clipped = b.design(np.array([-1.0, 2.0, 0.0]))
    assert (clipped.l1_m, clipped.l3_m, clipped.k_n_per_m) == (0.10, 0.45, 600.0)


def test_top_designs_are_distinct_basins():
    rows = [
        {"status": "ok", "body_max_m": h, "l1_m": l1, "l3_m": l3, "k_n_per_m": 800.0, "l0_m": 0.09}
        for h, l1, l3 in [(4.0, 0.20, 0.30), (3.99, 0.201, 0.30), (3.5, 0.12, 0.40)]
    ]
    starts = top_designs(rows, 2)
    assert [(s.l1_m, s.l3_m) for s in starts] == [(0.20, 0.30), (0.12, 0.40)]


def test_nested_search_improves_on_its_start_and_reports_every_solve():
    start = make_design(0.18, 0.30, 800.0)
    result = codesign_nested(MARS, [start], max_evaluations=5)
    s = result.starts[0]
    assert result.apex_body_height_m >= s["start_apex_body_height_m"] > 3.5
    assert result.evaluations == len(result.history) >= 5
    best = max(h["apex_body_height_m"] for h in result.history)
    assert result.apex_body_height_m == best
    assert result.raw is not None
