"""Bring your own closed-chain robot: a hopper unlike OLYMPUS, and the OLYMPUS quadruped.

The hopper (examples/robots/fourbar_hopper.urdf + .yaml, the tutorial's robot) is a plain URDF
plus a YAML side file: a torso on a vertical rail,
an actuated hip, and a knee that is a four-bar linkage (a motor on the thigh turns one crank;
the other crank and the shank close one planar point loop), one foot. Nothing in it is named
like OLYMPUS (no frame `body`, no base_x / base_z joints, no 5-bar legs), and the knee motor's
axis points along -y, so no sign convention of the OLYMPUS generator holds.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from trajopt.model.closure import closure_residual
from trajopt.model.load import load_robot
from trajopt.model.posture import nominal_configuration
from trajopt.model.robot import Contact
from trajopt.sim.generic_protocols import squat_posture, stand
from trajopt.sim.losses import LossModel
from trajopt.sim.simulator import SimOptions, Simulator

MARS = 3.71
ROBOTS = Path(__file__).resolve().parents[1] / "examples" / "robots"


def write_hopper(directory: Path) -> Path:
    """The tutorial's four-bar hopper (examples/robots), copied into `directory`."""
    for name in ("fourbar_hopper.urdf", "fourbar_hopper.yaml"):
        shutil.copy(ROBOTS / name, directory / name)
    return directory / "fourbar_hopper.yaml"


@pytest.fixture(scope="module")
def hopper_file(tmp_path_factory) -> Path:
    return write_hopper(tmp_path_factory.mktemp("hopper"))


@pytest.fixture(scope="module")
def hopper(hopper_file):
    return load_robot(hopper_file)


@pytest.fixture(scope="module")
def hopper_stand(hopper):
    return stand(hopper, MARS, drop_height_m=0.03, duration_s=1.5, loss=LossModel())


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "trajopt.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_the_hopper_is_described_by_trajopt_model(hopper_file):
    out = run_cli("model", str(hopper_file), "--json")
    assert out.returncode == 0, out.stderr
    facts = json.loads(out.stdout)
    assert facts["base_frame"] == "torso"
    assert [c["name"] for c in facts["contacts"]] == ["foot"]
    assert facts["closure_residual_m"] < 1e-10
    assert facts["name"] == "fourbar_hopper"
    assert facts["base_type"] == "rail"
    assert (facts["nq"], facts["nv"]) == (5, 5)  # slider, hip, crank, shank pivot, rocker
    assert facts["loop_closures"] == 1
    assert facts["actuated_joints"] == ["hip", "crank_drive"]
    assert facts["total_mass_kg"] == pytest.approx(4.1, abs=1e-12)


def test_the_hopper_loads_without_olympus_names(hopper):
    assert hopper.base_frame == "torso" and not hopper.model.existFrame("body")
    assert hopper.legs == []
    assert [c.name for c in hopper.contacts] == ["foot"]
    # the hip's peak torque comes from the URDF's <limit effort>, the crank's from the side file
    assert [a.peak_torque_nm for a in hopper.actuators] == [30.0, 18.0]


def test_the_four_bar_closes_at_the_nominal_posture(hopper):
    q = nominal_configuration(hopper)
    assert np.max(np.abs(closure_residual(hopper, q))) < 1e-10
    # the loop really moved: the passive joints left zero to close it at crank -0.35 rad
    assert (
        abs(q[hopper.idx_q("shank_pivot")]) > 0.05 and abs(q[hopper.idx_q("rocker_pivot")]) > 0.05
    )
    # independent check of the closure: the two pins coincide in the world (Pinocchio frames)
    data = hopper.model.createData()
    pin.framesForwardKinematics(hopper.model, data, q)
    gap = (
        data.oMf[hopper.frame_id("rocker_tip")].translation
        - data.oMf[hopper.frame_id("shank_pin")].translation
    )
    assert np.linalg.norm(gap) < 1e-10
    # standing on the ground: the foot sphere's lowest point at z = 0
    assert data.oMf[hopper.frame_id("foot")].translation[2] - 0.02 == pytest.approx(0.0, abs=1e-12)


def test_the_simulator_runs_a_robot_without_a_body_frame(hopper):
    sim = Simulator(hopper, LossModel(), MARS)
    assert sim.body_frame_id == hopper.frame_id("torso")
    # the passive loop joints carry the joint losses of OLYMPUS's knees
    passive = sorted(hopper.idx_v(j) for j in ("shank_pivot", "rocker_pivot"))
    assert sim.knee_v.tolist() == passive
    assert sim._translational_base and sim._base_v[2] == hopper.idx_v("slider")


def test_the_hopper_drops_and_stands(hopper_stand, hopper):
    m = hopper_stand.metrics
    assert hopper_stand.events["first_contact"] > 0.05  # it fell 3 cm before touching
    weight = hopper.total_mass_kg * MARS
    assert m["weight_n"] == pytest.approx(weight)
    assert m["contact_force_sum_n"] == pytest.approx(weight, rel=0.01)
    assert m["body_height_range_m"] < 1e-3
    assert m["stands"]
    assert m["max_closure_residual_m"] < 1e-6
    # the PID holds the nominal posture: the torso stands where the nominal posture puts it
    data = hopper.model.createData()
    q_nom = nominal_configuration(hopper)
    pin.framesForwardKinematics(hopper.model, data, q_nom)
    nominal_height = data.oMf[hopper.base_frame_id].translation[2]
    assert m["body_height_m"] == pytest.approx(nominal_height, abs=5e-3)  # contact compression


def test_the_compiled_twin_simulates_the_hopper_alike(hopper):
    """A second implementation of the dynamics (the CasADi twin, compiled) on the same drop:
    the four-bar's constraint forces, the contact and the motors agree to round-off."""
    runs = [
        stand(
            hopper, MARS, 0.03, 0.4, LossModel(), options=SimOptions(dynamics=d), full_series=False
        )
        for d in ("pinocchio", "compiled")
    ]
    assert runs[0].events["first_contact"] == runs[1].events["first_contact"]
    assert np.max(np.abs(runs[0].q - runs[1].q)) < 1e-10
    f = [r.series["contact_force"] for r in runs]
    assert np.max(np.abs(f[0] - f[1])) < 1e-8 * np.max(np.abs(f[0]))


def test_the_squat_direction_is_measured_not_assumed(hopper):
    posture = squat_posture(hopper, 0.4)
    # the crank's axis points along -y: its squat direction is measured from the body height
    data = hopper.model.createData()
    for a, d in zip(hopper.actuators, posture.direction, strict=True):
        if d == 0:
            continue
        lim = hopper.joint_limits[a.joint]
        assert posture.squat_rad[hopper.actuators.index(a)] == pytest.approx(
            posture.nominal_rad[hopper.actuators.index(a)]
            + 0.4
            * ((lim.upper if d > 0 else lim.lower) - posture.nominal_rad[hopper.actuators.index(a)])
        )
    heights = []
    for q in (posture.q_nominal, posture.q_squat):
        pin.framesForwardKinematics(hopper.model, data, q)
        foot = data.oMf[hopper.frame_id("foot")].translation[2]
        heights.append(data.oMf[hopper.base_frame_id].translation[2] - foot)
    assert heights[1] < heights[0] - 0.01


def test_simulate_cli_stands_the_hopper(hopper_file, tmp_path):
    out = run_cli(
        "simulate", "--robot", str(hopper_file), "--protocol", "stand", "--gravity", "mars",
        "--duration", "1.2", "--json", "--out", str(tmp_path / "stand"),
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    facts = json.loads(out.stdout)
    assert facts["stands"]
    assert facts["contact_force_weight_ratio"] == pytest.approx(1.0, abs=0.01)
    assert facts["max_closure_residual_m"] < 1e-6 and facts["wall_time_s"] > 0.0
    assert Path(facts["description_file"]) == hopper_file.resolve()
    meta = json.loads((tmp_path / "stand.json").read_text())
    assert meta["metadata"]["description_file"] == str(hopper_file.resolve())


def test_replay_cli_reloads_the_hopper_from_its_side_file(hopper_stand, tmp_path):
    saved = hopper_stand.save(tmp_path / "stand")
    out = run_cli("replay", str(saved), "--html", str(tmp_path / "stand.html"), "--json")
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "stand.html").stat().st_size > 10_000
    # the side file gone: the replay says which file it needs (the URDF text alone has no loop)
    meta_file = tmp_path / "stand.json"
    data = json.loads(meta_file.read_text())
    data["metadata"]["description_file"] = str(tmp_path / "gone.yaml")
    meta_file.write_text(json.dumps(data))
    out = run_cli("replay", str(saved), "--html", str(tmp_path / "again.html"))
    assert out.returncode == 2
    assert "gone.yaml" in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_simulate_cli_refuses_olympus_options_for_another_robot(hopper_file):
    out = run_cli("simulate", "--robot", str(hopper_file), "--protocol", "paper")
    assert out.returncode == 2 and "stand or squat-jump" in out.stderr
    out = run_cli("simulate", "--robot", str(hopper_file), "--squat-deg", "90")
    assert out.returncode == 2 and "--squat-deg" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.browser
@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (CI installs it)")
def test_a_replay_page_of_the_hopper_is_drawn(hopper_stand, tmp_path):
    from test_browser import robot_and_empty_pages, screenshot

    from trajopt.viz.source import robot_from_metadata

    saved = hopper_stand.save(tmp_path / "stand")
    from trajopt.trajectory import Trajectory

    traj = Trajectory.load(saved)
    robot = robot_from_metadata(traj.metadata)  # reloaded from the side file it names
    assert robot.closures and robot.base_frame == "torso"
    page, empty = robot_and_empty_pages(traj, tmp_path, fps=20.0)
    moment = 1.0
    shot = screenshot(page, moment, tmp_path / "robot.png", tmp_path / "profile_robot")
    bare = screenshot(empty, moment, tmp_path / "empty.png", tmp_path / "profile_empty")
    robot_pixels = np.any(np.abs(shot - bare) > 30, axis=2)
    assert robot_pixels.sum() > 500, "the page draws no robot"


def test_the_jump_figure_draws_the_hopper(hopper_stand, hopper):
    from trajopt.viz.plots import jump_figure

    fig = jump_figure(hopper_stand, hopper)
    lines = {line.get_gid(): line for ax in fig.axes for line in ax.get_lines() if line.get_gid()}
    force = lines["contact_force_z:foot paw"].get_ydata()
    np.testing.assert_array_equal(force, hopper_stand.series["contact_force"][:, 0, 2])
    crank = lines["motor_angle_deg:crank_drive"].get_ydata()
    np.testing.assert_allclose(crank, np.degrees(hopper_stand.q[:, hopper.idx_q("crank_drive")]))
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert "the robot has no springs" in texts


def test_the_simulator_takes_another_body_frame_and_contacts(hopper):
    """The body and the contacts may be named at the simulator: the thigh as the body, and
    only a sphere at the knee pin (far above the ground: a free fall on the rail, ballistic,
    z = -g t^2 / 2 from rest)."""
    knee = Contact("knee", "shank_pin", 0.01, hopper.frame_id("shank_pin"))
    sim = Simulator(hopper, LossModel(), MARS, base_frame="thigh", contacts=[knee])
    assert sim.base_frame == "thigh" and [p.name for p in sim.paws] == ["knee"]
    with pytest.raises(ValueError, match="no contacts"):
        Simulator(hopper, LossModel(), MARS, contacts=[])
    q0 = nominal_configuration(hopper, clearance_m=1.0)
    from trajopt.sim.controllers import JointPD

    traj = sim.run(JointPD(q0), q0, duration_s=0.2, full_series=False)
    z = traj.series["body_position_m"][:, 2]
    np.testing.assert_allclose(z - z[0], -0.5 * MARS * traj.t**2, atol=1e-9)
    assert traj.metadata["base_frame"] == "thigh"


def test_the_sequence_ocp_jumps_the_hopper(hopper):
    """The any-robot OCP on a robot unlike OLYMPUS (a rail hopper with a four-bar knee, a -y
    motor axis, no 'body' frame): converged on Mars, a jump above its standing height, the
    energy balance within 1 % of the motor work, the flight's COM ballistic."""
    from trajopt.ocp.sequence.audit import energy_audit
    from trajopt.ocp.sequence.functions import ContactFunctions
    from trajopt.ocp.sequence.problems import PushGrid, vertical_jump
    from trajopt.ocp.sequence.solve import solve

    # 10 release knots: on 6 the release's discretisation alone left a -0.12 J residue, 1.0 %
    # of the motor work (0.99976 % and 1.12 % on two IPOPT paths to the same 1.246 m apex)
    grid = PushGrid(squat_knots=10, push_knots=25, flight_knots=10, release_knots=10)
    result = solve(vertical_jump(hopper, "mars", grid=grid), max_iter=600)
    assert result.success, result.status
    start = result.phases[0].q[0]
    f = ContactFunctions(hopper, 3.71)
    standing = float(np.ravel(f.base_position(start))[2])
    assert result.terms["body_apex"] > standing + 0.05
    audit = energy_audit(result, f)
    assert audit.motor_work_j > 0.0 and audit.relative_residue < 0.01, audit.as_dict()
    release = result.phase("release_flight")
    vz = float(np.ravel(f.com_velocity(release.q[0], release.v[0]))[2])
    c0 = float(np.ravel(f.com(release.q[0]))[2])
    apex = float(np.ravel(f.com(result.phases[-1].q[-1]))[2])
    assert apex == pytest.approx(c0 + vz**2 / (2 * 3.71), rel=2e-3)
