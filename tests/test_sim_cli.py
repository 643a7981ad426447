"""`trajopt simulate`: bad options exit 2 with one line; --json prints the documented keys."""

from __future__ import annotations

import json

import pytest

from trajopt.cli import main
from trajopt.trajectory import Trajectory


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--torque-limit", "-1"], "--torque-limit"),
        (["--torque-limit", "30"], "--torque-limit"),
        (["--squat-deg", "130"], "--squat-deg"),
        (["--squat-deg", "10"], "--squat-deg"),
        (["--gravity", "jupiter"], "unknown gravity"),
        (["--spring", "-5"], "--spring"),
        (["--forward-deg", "70"], "--forward-deg"),
        (["--protocol", "best"], "invalid choice"),
    ],
)
def test_bad_options_exit_2(argv, needle, capsys):
    assert main(["simulate", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_json_output_and_saved_trajectory(tmp_path, capsys):
    out = tmp_path / "jump"
    argv = ["simulate", "--torque-limit", "18", "--squat-deg", "115", "--one-leg", "--json"]
    assert main([*argv, "--out", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in (
        "apex_body_height_m",
        "paw_clearance_m",
        "liftoff_time_s",
        "max_closure_residual_m",
        "wall_time_s",
    ):
        assert isinstance(data[key], float), key
    assert 1.0 < data["apex_body_height_m"] < 1.3  # the paper measured 1.141 m
    assert data["max_closure_residual_m"] < 1e-6
    traj = Trajectory.load(data["trajectory"])
    assert traj.metrics["apex_body_height_m"] == data["apex_body_height_m"]
