"""`trajopt model`: the facts it reports, measured, and its errors."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from trajopt.cli import main


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "trajopt.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_model_json_reports_the_biped():
    out = run_cli("model", "--json")
    assert out.returncode == 0, out.stderr
    facts = json.loads(out.stdout)
    assert facts["name"] == "olympus_biped"
    assert facts["total_mass_kg"] == pytest.approx(7.9, abs=1e-9)
    assert facts["loop_closures"] == 2
    assert facts["closure_residual_m"] < 1e-10
    assert facts["standing_height_m"] == pytest.approx(0.472, abs=0.02)
    expected_knee = 0.09 + 2 * 0.18 * np.sin(np.radians(17.5))
    assert facts["knee_distance_at_nominal_m"] == pytest.approx(expected_knee, abs=1e-9)
    assert len(facts["actuated_joints"]) == 6
    assert (facts["nq"], facts["nv"]) == (17, 16)


def test_model_of_the_leg_rig(capsys):
    assert main(["model", "urdf/olympus_leg.urdf", "--json"]) == 0
    facts = json.loads(capsys.readouterr().out)
    assert facts["loop_closures"] == 1 and facts["base_type"] == "rail"


@pytest.mark.parametrize("args", [["model", "missing.urdf"], ["model", "--no-such-option"], []])
def test_bad_input_exits_2_with_one_line(args):
    out = run_cli(*args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:")


def test_malformed_urdf_is_reported(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    out = run_cli("model", str(bad))
    assert out.returncode == 2
    assert "bad.urdf" in out.stderr and "malformed" in out.stderr
