"""`trajopt solve PROBLEM --robot ROBOT`: the contact-sequence OCP from the command line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def trajopt(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "trajopt.cli", *args], cwd=cwd, capture_output=True, text=True, timeout=600
    )


def test_robot_vertical_jump_reports_its_physics(tmp_path: Path) -> None:
    """The rail rig's Mars jump from its URDF: converged, metres high, energy balanced within
    1 %, the result saved where --out says, the robot's name in it."""
    out = tmp_path / "leg.npz"
    run = trajopt("solve", "vertical-jump", "--robot", str(ROOT / "urdf" / "olympus_leg.urdf"),
                  "--gravity", "mars", "--json", "--no-sim", "--out", str(out), cwd=tmp_path)  # fmt: skip
    assert run.returncode == 0, run.stderr
    facts = json.loads(run.stdout)
    assert facts["success"] and facts["robot"] == "olympus_leg"
    assert facts["apex_body_height_m"] > 3.0
    assert facts["energy_residue_relative"] < 0.01
    assert Path(facts["result_file"]) == out and out.exists()
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["metadata"]["robot"] == "olympus_leg"


@pytest.mark.parametrize(
    "args, words",
    [
        (["--cost", "apex_hieght:1"], "unknown term 'apex_hieght'"),
        (["--constraint", "body_apex:2"], "NAME:LOWER:UPPER"),
        (["--cost", "body_apex:x"], "could not convert"),
        (["--hops", "0"], "--hops must be in [1, 10]"),
    ],
)
def test_bad_terms_exit_2_with_one_line(tmp_path: Path, args, words) -> None:
    run = trajopt("solve", "hops", "--robot", str(ROOT / "urdf" / "olympus_leg.urdf"), "--no-sim",
                  *args, cwd=tmp_path)  # fmt: skip
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], run.stderr
    assert "Traceback" not in run.stderr
    assert not (tmp_path / "results").exists()
