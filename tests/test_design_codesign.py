"""Co-design (nested): bounds mapping, multistart bookkeeping, never below its start."""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.design.codesign import DesignBounds, codesign, top_designs
from trajopt.design.evaluate import JumpProtocol
from trajopt.design.space import make_design


def test_unit_cube_maps_to_the_grid_box_and_back():
    b = DesignBounds()
    d = b.design(np.array([0.4, 0.5, 0.5]))
    assert (d.l1_m, d.l3_m, d.k_n_per_m) == (0.18, 0.30, 800.0)
    assert np.allclose(b.unit(d), [0.4, 0.5, 0.5])
    clipped = b.design(np.array([-1.0, 2.0, 0.0]))
    assert (clipped.l1_m, clipped.l3_m, clipped.k_n_per_m) == (0.10, 0.45, 600.0)
    with pytest.raises(ValueError, match="l3_m"):
        DesignBounds(l3_m=(0.4, 0.2))


def test_top_designs_are_distinct_basins():
    rows = [
        {"status": "ok", "body_max_m": h, "l1_m": l1, "l3_m": l3, "k_n_per_m": 800.0, "l0_m": 0.09}
        for h, l1, l3 in [(4.0, 0.20, 0.30), (3.99, 0.201, 0.30), (3.5, 0.12, 0.40)]
    ]
    starts = top_designs(rows, 2)
    assert [(s.l1_m, s.l3_m) for s in starts] == [(0.20, 0.30), (0.12, 0.40)]


def test_codesign_improves_on_its_start_and_reports_every_solve():
    p = JumpProtocol(gravity="mars")
    start = make_design(0.18, 0.30, 800.0)
    result = codesign(p, [start], max_evaluations=5)
    s = result.starts[0]
    assert result.apex_body_height_m >= s["start_apex_body_height_m"] > 3.5
    assert result.evaluations == len(result.history) >= 5
    best = max(h["apex_body_height_m"] for h in result.history)
    assert result.apex_body_height_m == best
    assert result.raw is not None
