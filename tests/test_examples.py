"""The examples run as a user would run them."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_softest_landing_reaches_its_apex_with_a_user_cost(tmp_path: Path) -> None:
    run = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "softest_landing.py"), "1.5"],
        cwd=tmp_path, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    m = re.search(r"Solve_Succeeded: apex ([0-9.]+) m, peak landing force ([0-9.]+) x weight", run.stdout)
    assert m, run.stdout
    assert float(m.group(1)) >= 1.5 - 1e-4
    assert 1.0 < float(m.group(2)) < 50.0  # it carries the robot: more than its weight
