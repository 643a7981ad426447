"""The sampled flight of closed-form OCP results, against physics it was not built from.

Facts asserted (tolerances could fail): the sampled COM follows the ballistic parabola from the
take-off state (1e-9 m, 1e-9 m/s); the highest sampled body point is the stated apex (1 mm) on
the rail and the gantry, where the closed form is exact, and free in pitch the stated apex
and distance are the pitching flight's (its refined peak, 1e-5 m; its touchdown, 1e-12 m),
about 1 cm and up to 1 % off the level closed form's; the loop closures hold at every sample
(1e-9 m); the paws stay above the ground until the touchdown sample, where the lowest paw point
is on it (1e-9 m), at the instant the ballistic formula gives; the saved velocities are the
derivative of the saved configurations (midpoint differences at 5 kHz); the metrics do not
change; the replay's keyframes rise to the apex and the plots no longer call it unsampled.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from trajopt.model.closure import closure_residual
from trajopt.ocp.library import forward_jump, vertical_jump
from trajopt.ocp.objectives import ballistic_flight, flight_metrics
from trajopt.ocp.solve import solve
from trajopt.ocp.transcription import JumpTranscription
from trajopt.trajectory import Trajectory
from trajopt.viz.source import robot_for

CASES = {
    "rail": lambda: vertical_jump(gravity="earth", spring_n_per_m=870.0, knots=30),
    "rail-free": lambda: vertical_jump(gravity="mars", knots=30, flight_posture="free"),
    # 20-knot forward jumps keep the rigid stance paw (flight facts; a compliant paw needs
    # >= 25 knots to resolve its contact mode over the shortest stance)
    "gantry": lambda: forward_jump(gravity="earth", knots=20, lean_knots=0, gantry=True).with_(
        paw_contact="rigid"
    ),
    "pitch": lambda: forward_jump(
        gravity="earth", knots=20, lean_knots=0, gantry=False, flight_knots=0
    ).with_(paw_contact="rigid"),
}
EXACT_APEX = ("rail", "rail-free", "gantry")  # no body pitch: the closed form's apex is exact


@pytest.fixture(scope="module", params=list(CASES))
def solved(request):
    problem = CASES[request.param]()
    result = solve(problem)
    assert result.success, result.status
    return request.param, problem, result, JumpTranscription(problem).fns


def _flight(result):
    traj = result.trajectory
    k0 = traj.metadata["flight_interpolation"]["first_sample"]
    return traj, k0


def _takeoff(problem, result, fns):
    n = problem.stance.knots
    q, v = result.trajectory.q[n], result.trajectory.v[n]
    c = pin.centerOfMass(fns.model, fns.data, q).copy()
    return q, v, c, pin.jacobianCenterOfMass(fns.model, fns.data, q) @ v


def _frame_z(fns, q, names):
    pin.framesForwardKinematics(fns.model, fns.data, q)
    return [float(fns.data.oMf[fns.model.getFrameId(n)].translation[2]) for n in names]


def test_sampled_com_is_ballistic(solved):
    _, problem, result, fns = solved
    traj, k0 = _flight(result)
    _, _, c0, vc0 = _takeoff(problem, result, fns)
    g = fns.gravity_m_s2
    axes = [2] + ([0] if "base_x" in fns.base_idx else [])  # a rail holds x
    for t, q, v in zip(traj.t[k0:], traj.q[k0:], traj.v[k0:], strict=True):
        tau = t - traj.events["liftoff"]
        c = pin.centerOfMass(fns.model, fns.data, q)
        vc = pin.jacobianCenterOfMass(fns.model, fns.data, q) @ v
        ballistic = c0 + vc0 * tau - np.array([0.0, 0.0, 0.5 * g * tau * tau])
        ballistic_v = vc0 - np.array([0.0, 0.0, g * tau])
        for ax in axes:
            assert c[ax] == pytest.approx(ballistic[ax], abs=1e-9)
            assert vc[ax] == pytest.approx(ballistic_v[ax], abs=1e-9)


def test_sampled_apex_is_the_stated_apex(solved):
    name, _, result, fns = solved
    traj, k0 = _flight(result)
    body = np.array([_frame_z(fns, q, ["body"])[0] for q in traj.q])
    stated = result.metrics["apex_body_height_m"]
    k_apex = int(np.argmin(np.abs(traj.t - traj.events["apex"])))
    assert traj.t[k_apex] == pytest.approx(traj.events["apex"], abs=1e-12)  # sampled exactly
    q_apex = np.asarray(traj.metadata["q_apex"])
    legs = [i for i in range(fns.nq) if i not in fns.base_idx.values()]
    np.testing.assert_allclose(traj.q[k_apex, legs], q_apex[legs], atol=1e-8)  # apex posture
    if name in EXACT_APEX:
        assert body.max() == pytest.approx(stated, abs=1e-3)
        assert body[k_apex] == pytest.approx(stated, abs=1e-9)
    else:  # pitching: the stated apex is the sampled flight's refined maximum, the level
        # closed form's (the NLP's) about 1 cm off it
        assert body.max() <= stated + 1e-12 and body.max() == pytest.approx(stated, abs=1e-5)
        assert 1e-4 < abs(result.metrics["unpitched_apex_body_height_m"] - stated) < 0.02
    assert body[:k0].max() < body.max() - 0.1  # the flight rises well above the stance


def test_closures_and_ground_along_the_flight(solved):
    _, problem, result, fns = solved
    traj, k0 = _flight(result)
    closure = max(float(np.max(np.abs(closure_residual(fns.robot, q)))) for q in traj.q[k0:])
    assert closure < 1e-9
    r = fns.paw_radius_m
    lowest = np.array([min(_frame_z(fns, q, fns.paw_frames)) - r for q in traj.q[k0:]])
    assert lowest[:-1].min() > 0.0
    assert lowest[-1] == pytest.approx(0.0, abs=1e-9)
    info = traj.metadata["flight_interpolation"]
    rising = traj.t[k0:] <= traj.events["apex"] + 1e-12
    assert info["min_paw_clearance_to_apex_m"] == pytest.approx(lowest[rising].min(), abs=1e-12)
    assert traj.t[-1] == pytest.approx(traj.events["touchdown"], abs=1e-12)


def test_touchdown_is_the_ballistic_one_on_rigid_postures(solved):
    """Rail and gantry (no pitch): the apex posture is rigid after the apex, so the paw lands when
    the COM reaches the standing COM height: t = (vz + sqrt(vz^2 + 2 g (c0 - c_td))) / g."""
    name, problem, result, fns = solved
    if name not in EXACT_APEX:
        pytest.skip("pitching body: no closed form for the paw's touchdown")
    traj, _ = _flight(result)
    _, _, c0, vc0 = _takeoff(problem, result, fns)
    q_apex = np.asarray(traj.metadata["q_apex"])
    body, paw = _frame_z(fns, q_apex, ["body", fns.paw_frames[0]])
    com_td = (
        fns.paw_radius_m + (body - paw) + (pin.centerOfMass(fns.model, fns.data, q_apex)[2] - body)
    )
    g, vz = fns.gravity_m_s2, float(vc0[2])
    t_td = (vz + math.sqrt(vz * vz + 2 * g * (c0[2] - com_td))) / g
    assert traj.events["touchdown"] - traj.events["liftoff"] == pytest.approx(t_td, abs=1e-9)
    if "flight_time_s" in result.metrics:  # the distance metric lands the paw at the same instant
        assert result.metrics["flight_time_s"] == pytest.approx(t_td, abs=1e-9)


def test_velocities_are_the_derivative_of_q(solved):
    _, problem, result, fns = solved
    q_to, v_to, _, _ = _takeoff(problem, result, fns)
    q_apex = np.asarray(result.trajectory.metadata["q_apex"])
    # 5 kHz over the search horizon (up to ~4 s) is more than the default sample cap
    fl = ballistic_flight(fns, q_to, v_to, q_apex, rate_hz=5000.0, max_samples=50_000)
    dt = np.diff(fl.t)[:, None]
    fd = np.diff(fl.q, axis=0) / dt
    mid = 0.5 * (fl.v[1:] + fl.v[:-1])
    keep = dt[:, 0] > 1e-4  # skip the apex and touchdown instants' short intervals
    speed = np.max(np.abs(fl.v), axis=0)
    assert np.all(np.max(np.abs(fd - mid)[keep], axis=0) <= 1e-4 * speed)  # O(h^2) differences
    assert speed.max() > 1.0  # something moves


def test_flight_is_marked_and_metrics_unchanged(solved, tmp_path):
    _, problem, result, fns = solved
    traj, k0 = _flight(result)
    n = problem.stance.knots
    assert k0 == n + 1 and len(traj) > k0 + 50
    assert traj.metadata["flight_interpolated"] is True
    assert "min-jerk" in traj.metadata["flight_interpolation"]["rule"]
    flag = traj.series["flight_interpolated"]
    assert not flag[:k0].any() and flag[k0:].all()
    assert [p[0] for p in traj.phases] == ["stance", "flight"]
    assert traj.phases[1][1:] == (traj.events["liftoff"], traj.events["touchdown"])
    assert np.all(np.diff(traj.t) > 0.0)
    assert np.all(np.isnan(traj.series["tau"][k0:])) and np.all(
        traj.series["contact_force"][k0:] == 0
    )
    assert np.all(traj.series["phase_index"][k0:] == 1)
    # metrics: the closed form from the take-off state, independent of the samples
    q_to, v_to, _, _ = _takeoff(problem, result, fns)
    again = flight_metrics(fns, problem, traj.q[0], q_to, v_to, np.asarray(traj.metadata["q_apex"]))
    for key, value in again.items():  # a pitching body's keeps the level closed form apart
        stored = result.metrics.get(f"unpitched_{key}", result.metrics[key])
        assert stored == pytest.approx(value, abs=1e-12)
    speeds = traj.v[: n + 1][:, [a.idx_v for a in fns.actuators]]
    assert result.metrics["peak_motor_speed_rad_s"] == pytest.approx(np.max(np.abs(speeds)), abs=0)
    back = Trajectory.load(result.save(tmp_path / "jump"))
    assert robot_for(back).urdf_text == fns.robot.urdf_text  # viewers rebuild this robot
    assert back.metadata["flight_interpolated"] is True
    np.testing.assert_array_equal(back.series["flight_interpolated"], flag)
    np.testing.assert_array_equal(back.q, traj.q)


def test_replay_rises_to_the_apex_and_plots_call_it_sampled(solved):
    name, _, result, fns = solved
    if name != "rail":
        pytest.skip("one viewer check is enough")
    from trajopt.viz.plots import jump_figure
    from trajopt.viz.recorder import recording_visualizer
    from trajopt.viz.replay import build_scene
    from trajopt.viz.series import apex_of, jump_kinematics

    traj = result.trajectory
    robot = fns.robot
    assert apex_of(traj, jump_kinematics(robot, traj)).sampled
    vis = recording_visualizer()
    build_scene(vis, traj)
    commands = [umsgpack.unpackb(c) for c in vis.window.commands()]
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    tracks = {
        a["path"]: {t["name"]: t["keys"] for t in a["clip"]["tracks"]} for a in anim["animations"]
    }
    keys = tracks["/meshcat/result0/robot/visuals/body_0"][".position"]
    box = robot.visual_model.geometryObjects[robot.visual_model.getGeometryId("body_0")]
    top = max(k["value"][2] for k in keys) - box.placement.translation[2]
    assert top == pytest.approx(result.metrics["apex_body_height_m"], abs=5e-3)  # 30 fps frames
    fig = jump_figure(traj, robot)
    assert not any("not sampled" in note for note in fig.trajopt_notes)


def test_params_from_dict_lives_in_the_model_layer():
    import json

    from trajopt.model.olympus import BIPED, params_dict, params_from_dict

    assert params_from_dict(json.loads(json.dumps(params_dict(BIPED)))) == BIPED


def test_transcribed_flight_is_not_resampled():
    """Jump and land: the flight is transcribed (its knots are the plan), nothing is appended."""
    from trajopt.ocp.library import jump_and_land

    problem = jump_and_land(knots=20, flight_knots=15, landing_knots=15).with_(paw_contact="rigid")
    result = solve(problem)
    assert result.success, result.status
    traj = result.trajectory
    assert traj.metadata["flight_interpolated"] is False
    assert not traj.series["flight_interpolated"].any()
    assert len(traj) == 20 + 15 + 15 + 2  # the touchdown knot twice (v- then v+)
    assert np.all(np.isfinite(traj.series["tau"]))


@pytest.mark.parametrize("below_m", [1e-9, 1e-4])
def test_an_apex_on_the_ground_lands_there_within_the_nlp_tolerance(below_m):
    """A take-off state at rest whose paw sits `below_m` under the ground: within the NLP's
    tolerance on the apex clearance (1e-6 m) the flight lands at the apex (no samples after it);
    deeper, the apex posture does not clear and the error says so."""
    problem = vertical_jump(gravity="earth", knots=30)
    tr = JumpTranscription(problem)
    fns, q = tr.fns, np.array(tr.q_nominal_rel, dtype=float)
    z = fns.base_idx["base_z"]
    (paw,) = _frame_z(fns, q, [fns.paw_frames[0]])
    q[z] += fns.paw_radius_m - paw - below_m  # lowest paw point below_m under the ground
    v = np.zeros(fns.model.nv)
    if below_m > 1e-6:
        with pytest.raises(RuntimeError, match="below the ground at the apex"):
            ballistic_flight(fns, q, v, q)
        return
    fl = ballistic_flight(fns, q, v, q)
    assert fl.apex_s == 0.0 and fl.touchdown_s == 0.0
    assert fl.q.shape == (0, fns.model.nq) and fl.v.shape == (0, fns.model.nv)


def test_a_pitching_flight_lands_where_its_samples_do(solved):
    """Free in pitch: the distance is the body's travel to the sampled touchdown (its last
    sample, 1e-12 m) and the apex paw clearance the lowest paw point when the body peaks."""
    name, problem, result, fns = solved
    if name != "pitch":
        pytest.skip("the level closed form is exact without pitch")
    traj, _ = _flight(result)
    pin.framesForwardKinematics(fns.model, fns.data, traj.q[-1])
    x_td = float(fns.data.oMf[fns.model.getFrameId("body")].translation[0])
    pin.framesForwardKinematics(fns.model, fns.data, traj.q[0])
    x0 = float(fns.data.oMf[fns.model.getFrameId("body")].translation[0])
    assert result.metrics["distance_m"] == pytest.approx(x_td - x0, abs=1e-12)
    assert abs(result.metrics["unpitched_distance_m"] - result.metrics["distance_m"]) > 1e-4
    assert result.metrics["apogee_m"] == result.metrics["apex_body_height_m"]
    body = np.array([_frame_z(fns, q, ["body"])[0] for q in traj.q])
    k = int(np.argmax(body))
    lowest = min(_frame_z(fns, traj.q[k], fns.paw_frames)) - fns.paw_radius_m
    assert result.metrics["paw_clearance_m"] == pytest.approx(lowest, abs=2e-3)
