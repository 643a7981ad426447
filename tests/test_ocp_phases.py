"""Forward jump and jump-and-land on small instances, and the `trajopt solve` command.

Facts: the planar take-off direction is the requested 30 deg from vertical (1e-6 deg); the
NLP's distance and touchdown pitch equal Pinocchio's recomputation with its centroidal
momentum (independent of the NLP's momentum formula, 1e-6); the plastic touchdown impulse
dissipates kinetic energy and leaves the paw at rest; the landing ends at rest within the
torque limit.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from trajopt.ocp.library import forward_jump, jump_and_land
from trajopt.ocp.solve import solve
from trajopt.ocp.transcription import JumpTranscription
from trajopt.trajectory import Trajectory


def test_forward_jump_at_30_deg():
    problem = forward_jump(
        gravity="earth", knots=20, lean_knots=0, gantry=False, flight_knots=0
    ).with_(paw_contact="rigid")
    result = solve(problem)
    assert result.success, result.status
    m = result.metrics
    assert abs(m["takeoff_angle_deg"] - 30.0) < 1e-6
    # the NLP's distance is the level closed form's; the pitching flight's lands within 2 %
    assert abs(m["unpitched_distance_m"] - m["nlp_distance"]) < 1e-6
    assert abs(m["distance_m"] / m["unpitched_distance_m"] - 1.0) < 0.02
    assert abs(math.radians(m["pitch_touchdown_deg"]) - m["nlp_pitch_touchdown"]) < 1e-6
    assert abs(m["pitch_touchdown_deg"]) <= problem.limits.max_landing_pitch_deg + 1e-6
    # ballistic check: distance ~ v_x * flight time, flight > 2 v_z / g (lands below take-off)
    vx, vz = m["takeoff_com_velocity_m_s"]
    assert m["flight_time_s"] > 0.9 * 2 * vz / 9.81
    assert 0.8 < m["distance_m"] / (vx * m["flight_time_s"]) < 1.3


@pytest.fixture(scope="module")
def landing():
    problem = jump_and_land()
    result = solve(problem)
    assert result.success, result.status
    return problem, result


def test_touchdown_impulse_dissipates_and_stops_the_paw(landing):
    problem, result = landing
    tr = JumpTranscription(problem)
    fns = tr.fns
    traj = result.trajectory
    k = problem.stance.knots + problem.flight.knots  # touchdown knot (v-), then k+1 (v+)
    q, v_minus, v_plus = traj.q[k], traj.v[k], traj.v[k + 1]
    assert np.allclose(traj.q[k + 1], q)
    m = pin.crba(fns.model, fns.data, q)
    m = np.triu(m) + np.triu(m, 1).T
    ke_minus, ke_plus = 0.5 * v_minus @ m @ v_minus, 0.5 * v_plus @ m @ v_plus
    assert ke_minus > 1.0 and 0.0 <= ke_plus < ke_minus
    pin.computeJointJacobians(fns.model, fns.data, q)
    pin.updateFramePlacements(fns.model, fns.data)
    fid = fns.model.getFrameId(fns.paw_frames[0])
    jp = pin.getFrameJacobian(fns.model, fns.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    assert np.max(np.abs(jp[:3] @ v_plus)) < 1e-6  # IPOPT tolerance on ~30 rad/s speeds
    assert abs(traj.series["contact_force"][k, 0, 2]) < 1e-9  # no contact force in flight


def test_landing_ends_at_rest_within_limits(landing):
    problem, result = landing
    traj = result.trajectory
    assert np.max(np.abs(traj.v[-1])) < 1e-8
    assert np.max(np.abs(traj.series["tau"])) <= problem.limits.torque_limit_nm + 1e-6
    assert "touchdown" in traj.events and traj.events["rest"] > traj.events["touchdown"]


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "trajopt.cli", "solve", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_cli_vertical_jump_mars_json(tmp_path):
    out = tmp_path / "vj"
    proc = _cli("vertical-jump", "--gravity", "mars", "--json", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    for key in (
        "status",
        "success",
        "apex_body_height_m",
        "paw_clearance_m",
        "stance_duration_s",
        "solve_time_s",
        "iterations",
        "sim_apex_body_height_m",
        "result_file",
    ):
        assert key in data
    assert data["success"] is True
    # the OCP's stance paw is the simulator's compliant paw: open loop and FF+PD within 1.5 %
    assert abs(data["sim_apex_body_height_m"] / data["apex_body_height_m"] - 1) < 0.015
    assert abs(data["sim_pd_apex_relative_error"]) < 0.015
    assert "sim_rigid_paw_apex_relative_error" not in data  # only for a --rigid-paw OCP
    assert abs(data["numerical_dissipation_j"]) < 0.005 * data["motor_work_j"]
    assert data["max_closure_residual_m"] < 1e-8
    assert (tmp_path / "vj.json").is_file() and (tmp_path / "vj.npz").is_file()


@pytest.mark.parametrize(
    "args,needle",
    [
        (["nonsense-jump"], "unknown problem"),
        (["vertical-jump", "--torque-limit", "40"], "--torque-limit"),
        (["vertical-jump", "--gravity", "venusish"], "gravity"),
        (["vertical-jump", "--torque-limit", "0.4", "--no-sim"], "cannot lift"),
        (["vertical-jump", "--takeoff-angle", "30"], "does not take --takeoff-angle"),
        (["vertical-jump", "--codesign", "l1,l9"], "--codesign: unknown 'l9'"),
        (["vertical-jump", "--codesign", "l1,k"], "set the start with --spring"),
        (["forward-jump", "--codesign", "l1,l3"], "need --free-pitch"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(args, needle):
    proc = _cli(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr


def test_cli_failed_compliant_solve_names_the_step_bound():
    """A failed compliant-paw solve (here stopped after 3 iterations): exit 1, nothing saved,
    and the message names the step bound's cap on the push (30 knots: 66 ms, the optimum
    pushes for ~90 ms) and the flags that lift it."""
    proc = _cli("vertical-jump", "--knots", "30", "--max-iter", "3", "--json")
    assert proc.returncode == 1
    data = json.loads(proc.stdout)
    assert data["success"] is False and data["result_file"] is None
    assert data["status"] == "Maximum_Iterations_Exceeded"
    assert "caps the push at 30 knots x 2.21 ms = 66 ms" in data["message"], data["message"]
    assert "--knots" in data["message"] and "--rigid-paw" in data["message"]


def test_landing_pitch_warning_names_the_replays_beyond_the_bound():
    from trajopt.cli.solve import landing_pitch_warning

    out = {
        "distance_m": 2.47,
        "pitch_touchdown_deg": 20.0,
        "sim_distance_m": -0.02,  # open loop from rest: fell off the lean
        "sim_pitch_touchdown_deg": -237.4,
        "sim_pd_distance_m": 2.49,
        "sim_pd_pitch_touchdown_deg": 12.0,
        "sim_push_distance_m": 2.51,
        "sim_push_pitch_touchdown_deg": 39.6,
        "sim_lqr_distance_m": 2.53,
        "sim_lqr_pitch_touchdown_deg": -20.5,
    }
    msg = landing_pitch_warning(out, 20.0)
    assert "sim_push 39.6 deg" in msg and "sim_lqr -20.5 deg" in msg and "OCP 20.0 deg" in msg
    assert "sim_pd" not in msg and "-237" not in msg
    assert landing_pitch_warning({**out, "sim_push_pitch_touchdown_deg": 19.9,
                                  "sim_lqr_pitch_touchdown_deg": 0.0}, 20.0) is None  # fmt: skip
    assert landing_pitch_warning({"apex_body_height_m": 1.0}, 20.0) is None  # a gantry, a rail
    assert "--flight-knots" in msg  # the closed form's flight: the cause and the remedy
    assert "re-plans" in landing_pitch_warning(out, 20.0, transcribed=True)
    replanned = {
        **out,
        "sim_lqr_replan_distance_m": 2.5,
        "sim_lqr_replan_pitch_touchdown_deg": 19.6,
    }
    msg = landing_pitch_warning(replanned, 20.0, transcribed=True)
    assert "sim_lqr_replan lands at 19.6 deg" in msg and "sim_lqr_replan 19.6" not in msg


def test_cli_codesign_moves_the_design_and_saves_the_optimal_robot(tmp_path):
    out = tmp_path / "cd"
    proc = _cli("vertical-jump", "--gravity", "mars", "--spring", "800", "--codesign",
                "l1,l3,k", "--knots", "25", "--rigid-paw", "--no-sim", "--json", "--out",
                str(out))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["success"] is True
    d = data["design"]
    assert d["l1_m"] == pytest.approx(0.30, abs=1e-6) and 0.16 < d["l3_m"] < 0.44
    assert data["max_closure_residual_m"] < 1e-8  # audited on the optimal design's robot
    saved = json.loads((tmp_path / "cd.json").read_text())
    params = saved["metadata"]["robot_params"]["geometry"]
    assert params["l1"] == pytest.approx(d["l1_m"]) and params["l3"] == pytest.approx(d["l3_m"])
    assert saved["metadata"]["co_design"]["design_variables"]["names"] == [
        "l1_m",
        "l3_m",
        "k_n_per_m",
    ]


def test_landing_replays_in_the_simulator(landing):
    """Feedforward + PD with an event-triggered landing on the OCP's (near-rigid) paw: the
    same apex within 2 %, and it comes to rest at the OCP's rest height."""
    from trajopt.ocp.validate import replay_landing

    _, result = landing
    rep = replay_landing(result)
    assert abs(rep["sim_apex_body_height_m"] / result.metrics["apex_body_height_m"] - 1) < 0.02
    assert rep["sim_final_body_speed_m_s"] < 0.01
    assert abs(rep["sim_final_body_height_m"] - rep["ocp_rest_body_height_m"]) < 2e-3


def test_landing_rest_is_held_by_the_static_torque_not_the_last_knots(landing):
    """The rest is a static equilibrium of its own (`rest_holding_torque_nm`): the paw carries
    the weight there, while the landing's last interval still decelerates the body (its
    normal force is several weights). The simulator, started at rest at the OCP's rest
    posture on that torque, stays there (holding the last knot's torque it rose 38 mm)."""
    from trajopt.ocp.transcription import problem_robot
    from trajopt.ocp.validate import loss_model_for, near_rigid_paw
    from trajopt.sim.simulator import SimOptions, Simulator

    problem, result = landing
    m, traj = result.metrics, result.trajectory
    assert m["rest_contact_force_n"][1] == pytest.approx(
        result.metrics["initial_normal_force_n"], rel=1e-6
    )  # both carry the weight
    robot = problem_robot(problem)
    loss = near_rigid_paw(loss_model_for(problem))
    sim = Simulator(robot, loss, problem.gravity_m_s2, SimOptions(contact_substeps=4))
    iq = [a.idx_q for a in robot.actuators]
    iv = [a.idx_v for a in robot.actuators]
    q_rest = traj.q[-1].copy()
    tau_rest = np.asarray(m["rest_holding_torque_nm"])
    q0 = q_rest.copy()
    q0[robot.idx_q("base_z")] -= m["rest_contact_force_n"][1] / loss.contact.stiffness_n_per_m

    class Hold:
        def reset(self, sim, q, v):
            pass

        def __call__(self, t, q, v, contact):
            return tau_rest + 85.0 * (q_rest[iq] - q[iq]) - 2.0 * v[iv]

        def settings(self):
            return {}

    held = sim.run(Hold(), q0, duration_s=0.3, full_series=False)
    assert np.max(np.abs(held.q[:, iq] - q_rest[iq])) < 5e-3
    assert abs(held.q[-1, robot.idx_q("base_z")] - q0[robot.idx_q("base_z")]) < 1e-3


def test_cli_forward_jump_reports_the_open_loop_push(tmp_path):
    """`trajopt solve forward-jump` (gantry, Earth, 30 deg, a lean then the push): the JSON
    adds the open-loop replay from the lean's end (`sim_push_*`), which lands within 2 % of the
    OCP's distance, next to the open-loop replay from rest, which the unstable lean spoils."""
    out = tmp_path / "fj"
    proc = _cli("forward-jump", "--json", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["success"] is True and data["lean_duration_s"] > 0.1
    distance = data["distance_m"]
    assert abs(data["sim_push_distance_m"] / distance - 1) < 0.02
    assert abs(data["sim_push_apex_relative_error"]) < 0.02
    assert abs(data["sim_pd_distance_m"] / distance - 1) < 0.02
    assert data["sim_distance_m"] < 0.9 * distance  # open loop from rest: the lean drifts
    assert not any(k.startswith("unpitched_") for k in data)  # the gantry does not pitch


def test_cli_transcribed_flight_reports_the_closed_form_beside_it(tmp_path):
    """`trajopt solve forward-jump --free-pitch --flight-knots N`: the flight transcribed to
    touchdown (one cold solve), its touchdown pitch within the
    20 deg bound, next to what the closed form says from the same take-off (more pitched), and
    the saved trajectory carries the flight's knots."""
    out = tmp_path / "fjt"
    proc = _cli(
        "forward-jump", "--free-pitch", "--flight-knots", "16", "--knots", "20",
        "--lean-knots", "0", "--rigid-paw", "--json", "--out", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["success"] is True
    assert "continuation" not in data  # one cold solve
    assert abs(data["pitch_touchdown_deg"]) <= 20.0 + 1e-6
    assert abs(data["closed_form_pitch_touchdown_deg"]) > 22.0
    assert data["distance_m"] == pytest.approx(data["closed_form_distance_m"], rel=0.03)
    traj = Trajectory.load(data["result_file"])
    assert int(np.sum(traj.series["phase_index"] == 1)) == 17  # the flight's knots
    plan = data["sim_lqr_replan_plan"]  # re-planned at the lift-off, its verdict reported
    assert plan["success"] == (plan["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level"))


def test_cli_compliant_jump_and_land(tmp_path):
    """`trajopt solve jump-and-land --compliant-paw`: the push on the simulator's paw (cold,
    one solve), landed and replayed on that paw, which comes to rest about its static
    compression below the OCP's rigid landing; --rigid-paw and --compliant-paw exclude each
    other."""
    out = tmp_path / "jal"
    proc = _cli("jump-and-land", "--compliant-paw", "--knots", "40", "--json", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["success"] is True and "continuation" not in data
    traj = Trajectory.load(data["result_file"])
    assert traj.metadata["problem"]["paw_contact"] == "compliant"
    assert abs(data["sim_apex_body_height_m"] / data["apex_body_height_m"] - 1) < 0.02
    offset = data["sim_final_body_height_m"] - data["ocp_rest_body_height_m"]
    assert -4e-3 < offset < 0.0  # the compliant paw compressed under the weight (1.9 mm)
    both = _cli("jump-and-land", "--compliant-paw", "--rigid-paw")
    assert both.returncode != 0 and "not allowed with" in both.stderr
