"""The meshcat replay: what the recorded scene and animation hold, checked against the model.

The animation is decoded from the same msgpack commands the static page embeds, and its
keyframes are compared with the trajectory's base coordinate, the closed-form knee distance
and the phases; the live test reads the scene back from meshcat's own server.
"""

from __future__ import annotations

import numpy as np
import pytest
import umsgpack

from trajopt.cli import main
from trajopt.model.fivebar import FiveBar
from trajopt.model.olympus import BIPED, LEG_RIG, build_robot
from trajopt.viz.kinematic_jump import KinematicJump, kinematic_jump
from trajopt.viz.recorder import recording_visualizer
from trajopt.viz.replay import LiveReplay, build_scene, write_html
from trajopt.viz.scene import SPRING_BINS, ReplayOptions


@pytest.fixture(scope="module")
def leg():
    robot = build_robot(LEG_RIG)
    return robot, kinematic_jump(robot, KinematicJump(landing_s=0.1))


def recorded(traj, **kw):
    vis = recording_visualizer()
    scene = build_scene(vis, traj, **kw)
    commands = [umsgpack.unpackb(c) for c in vis.window.commands()]
    return scene, commands


def animation_tracks(commands) -> dict[str, dict[str, list]]:
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    out = {}
    for item in anim["animations"]:
        out[item["path"]] = {t["name"]: t["keys"] for t in item["clip"]["tracks"]}
    return out


def test_scene_holds_every_visual_of_the_urdf(leg):
    robot, traj = leg
    _, commands = recorded(traj)
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    for geom in robot.visual_model.geometryObjects:
        assert f"/meshcat/result0/robot/visuals/{geom.name}" in objects
    for name in ("ground", "result0/trails/paw_leg", "result0/trails/body", "result0/apex/label"):
        assert f"/meshcat/{name}" in objects
    for phase in ("stance", "flight", "landing"):
        assert f"/meshcat/result0/phase/{phase}" in objects
    for k in range(len(SPRING_BINS)):
        assert f"/meshcat/result0/springs/leg_knee_spring/{k}" in objects


@pytest.mark.parametrize("speed", [1.0, 0.5])
def test_keyframes_follow_the_trajectory_at_the_speed_factor(leg, speed):
    """Body keyframe height = base_z at t = k * speed / fps, plus the body box's fixed offset."""
    robot, traj = leg
    fps = 30.0
    scene, commands = recorded(traj, options=ReplayOptions(speed=speed, fps=fps))
    tracks = animation_tracks(commands)["/meshcat/result0/robot/visuals/body_0"]
    keys = tracks[".position"]
    assert len(keys) == int(np.ceil(traj.duration_s / speed * fps)) + 1
    box = robot.visual_model.geometryObjects[robot.visual_model.getGeometryId("body_0")]
    offset_z = box.placement.translation[2]
    iz = robot.idx_q("base_z")
    for key in keys:
        t = traj.t[0] + key["time"] / fps * speed
        expected = np.interp(t, traj.t, traj.q[:, iz]) + offset_z
        assert key["value"][2] == pytest.approx(expected, abs=2e-4)  # linear vs manifold interp
    # The apex is reached in the animation at (t_apex - t0) / speed wall-clock seconds.
    top = max(keys, key=lambda k: k["value"][2])
    assert top["time"] / fps == pytest.approx(
        (traj.events["apex"] - traj.t[0]) / speed, abs=1.01 / fps
    )


def test_spring_drawn_between_the_knees_with_its_tension(leg):
    """Spring length keyframes = closed-form knee distance; the taut bins show in the squat."""
    robot, traj = leg
    fps = 30.0
    scene, commands = recorded(traj, options=ReplayOptions(fps=fps))
    tracks = animation_tracks(commands)
    five = FiveBar.from_leg(robot.legs[0])
    qf, qr = robot.idx_q("leg_motor_front"), robot.idx_q("leg_motor_rear")
    spring = robot.springs[0]
    visible = np.array(
        [
            [k["value"] for k in tracks[f"/meshcat/result0/springs/{spring.name}/{b}"][".visible"]]
            for b in range(len(SPRING_BINS))
        ]
    )
    assert np.all(visible.sum(axis=0) == 1), "exactly one colour bin is shown per frame"
    scale = tracks[f"/meshcat/result0/springs/{spring.name}/0"][".scale"]
    for j, key in enumerate(scale):
        t = traj.t[0] + key["time"] / fps
        d = five.knee_distance(
            np.interp(t, traj.t, traj.q[:, qf]), np.interp(t, traj.t, traj.q[:, qr])
        )
        assert key["value"][1] == pytest.approx(float(d), abs=2e-3)
        phase = "flight" if traj.events["liftoff"] < t < traj.events["touchdown"] else "ground"
        if phase == "flight":  # legs at nominal: the cord is at its natural length, slack
            assert visible[0, j]
        if t < traj.metadata["kinematic_jump"]["squat_hold_s"]:  # deep squat: the red bin
            assert visible[-1, j]
            assert d - spring.natural_length_m > 0.2


def test_phase_label_visible_only_in_its_phase(leg):
    robot, traj = leg
    fps = 30.0
    _, commands = recorded(traj, options=ReplayOptions(fps=fps))
    tracks = animation_tracks(commands)
    for name, a, b in traj.phases:
        for key in tracks[f"/meshcat/result0/phase/{name}"][".visible"]:
            t = min(traj.t[0] + key["time"] / fps, traj.t[-1])  # the last frame holds
            if a + 1e-9 < t < b - 1e-9:
                assert key["value"], f"{name} label hidden at t = {t}"
            elif not (a - 1e-9 <= t <= b + 1e-9):
                assert not key["value"], f"{name} label shown at t = {t}"


@pytest.mark.parametrize("layout, dx", [("side", 0.8), ("overlay", 0.0)])
def test_compare_two_results_side_by_side_or_overlaid(leg, layout, dx):
    robot, traj = leg
    biped = build_robot(BIPED)
    other = kinematic_jump(biped, KinematicJump(liftoff_velocity_m_s=2.0))
    scene, commands = recorded(
        traj, compare=other, options=ReplayOptions(layout=layout), labels=("leg", "biped")
    )
    transforms = {
        c["path"]: np.array(c["matrix"]).reshape(4, 4).T
        for c in commands
        if c["type"] == "set_transform"
    }
    x0 = transforms["/meshcat/result0"][0, 3]
    x1 = transforms["/meshcat/result1"][0, 3]
    assert x1 - x0 == pytest.approx(dx)
    objects = {c["path"]: c for c in commands if c["type"] == "set_object"}
    for geom in biped.visual_model.geometryObjects:
        assert f"/meshcat/result1/robot/visuals/{geom.name}" in objects
    # The second robot is tinted translucent blue, the first keeps the URDF colours.
    mat1 = objects["/meshcat/result1/robot/visuals/body_0"]["object"]["materials"][0]
    mat0 = objects["/meshcat/result0/robot/visuals/body_0"]["object"]["materials"][0]
    assert mat1["transparent"] and mat1["opacity"] < 1.0
    assert mat0["color"] != mat1["color"]
    assert [r.label for r in scene.results] == ["leg", "biped"]


def test_write_html_is_self_contained(leg, tmp_path):
    robot, traj = leg
    page = write_html(traj, tmp_path / "jump.html")
    text = page.read_text()
    assert "MeshCat.Viewer" in text and "handle_command_bytearray" in text
    assert "http://" not in text.split("<script>")[0]  # no remote resources in the head
    assert 0.5e6 < len(text) < 5e6
    with pytest.raises(ValueError, match="html"):
        write_html(traj, tmp_path / "jump.png")


def test_robot_rebuilt_from_a_saved_result(leg, tmp_path):
    robot, traj = leg
    traj.save(tmp_path / "jump")
    scene, commands = recorded(tmp_path / "jump.npz")
    assert scene.results[0].robot.nq == robot.nq
    assert scene.results[0].label == "jump"


def test_replay_cli_html_and_bad_input(leg, tmp_path, capsys):
    robot, traj = leg
    traj.save(tmp_path / "jump")
    out = tmp_path / "page.html"
    assert main(["replay", str(tmp_path / "jump.npz"), "--html", str(out), "--speed", "0.5"]) == 0
    assert out.stat().st_size > 0.5e6
    assert main(["replay", str(tmp_path / "jump.npz"), "--html", str(out), "--speed", "0"]) == 2
    assert "speed must be in" in capsys.readouterr().err
    bare = kinematic_jump(robot)
    bare.metadata = {}
    bare.save(tmp_path / "bare")
    assert main(["replay", str(tmp_path / "bare.npz"), "--html", str(out)]) == 2
    assert "names no robot" in capsys.readouterr().err


def server_commands(vis) -> list[tuple[str, str]]:
    """(type, path) of every command in the scene dump of a live meshcat server."""
    import base64
    import re

    page = vis.window.get_scene()
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", page)
    return [(c["type"], c["path"]) for c in (umsgpack.unpackb(base64.b64decode(b)) for b in blobs)]


def test_live_server_holds_the_robot_and_shuts_down(leg):
    """meshcat's own server (127.0.0.1) holds every link's visual; the recorder agrees with it."""
    robot, traj = leg
    with LiveReplay(traj) as live:
        assert live.url.startswith("http://127.0.0.1:")
        paths = set(live.scene_paths())
        dump = server_commands(live.vis)
        proc = live.vis.window.server_proc
        assert proc.poll() is None
    assert proc.wait(timeout=10) is not None, "the meshcat server is still running"
    _, commands = recorded(traj)
    assert dump == [(c["type"], c["path"]) for c in commands], "recorder and server differ"
    assert ("set_animation", "") in dump
    links = {robot.model.frames[g.parentFrame].name for g in robot.visual_model.geometryObjects}
    assert {"body", "leg_thigh_front", "leg_calf_front", "leg_thigh_rear", "leg_calf_rear"} <= links
    for geom in robot.visual_model.geometryObjects:
        assert f"/meshcat/result0/robot/visuals/{geom.name}" in paths
    _, commands = recorded(traj)
    assert paths == {c["path"] for c in commands if c["type"] == "set_object"}


def test_compare_aligned_at_liftoff(leg):
    """align='liftoff': both robots leave the ground in the same keyframe, each on its own clock."""
    robot, traj = leg
    later = kinematic_jump(robot, KinematicJump(landing_s=0.1, squat_hold_s=0.4))
    fps = 30.0
    scene, commands = recorded(
        traj, compare=later, options=ReplayOptions(fps=fps, align="liftoff"), labels=("a", "b")
    )
    lead = later.events["liftoff"] - later.t[0]
    assert scene.traj_time(0, lead) == pytest.approx(traj.events["liftoff"])
    assert scene.traj_time(1, lead) == pytest.approx(later.events["liftoff"])
    assert scene.traj_time(0, 0.0) == traj.t[0]  # clamped: waits in its first pose
    tracks = animation_tracks(commands)
    box = robot.visual_model.geometryObjects[robot.visual_model.getGeometryId("body_0")]
    iz = robot.idx_q("base_z")
    for i, tr in enumerate((traj, later)):
        for key in tracks[f"/meshcat/result{i}/robot/visuals/body_0"][".position"]:
            t = scene.traj_time(i, key["time"] / fps)
            expected = np.interp(t, tr.t, tr.q[:, iz]) + box.placement.translation[2]
            assert key["value"][2] == pytest.approx(expected, abs=2e-4)
    with pytest.raises(ValueError, match="liftoff"):
        bare = kinematic_jump(robot)
        bare.events = {}
        recorded(traj, compare=bare, options=ReplayOptions(align="liftoff"))


def test_apex_of_a_result_without_flight_samples_is_the_stated_one(leg):
    """An OCP with a closed-form flight ends at lift-off: the marker uses its stated apex."""
    from trajopt.viz.plots import jump_figure, time_slice

    robot, traj = leg
    stance = time_slice(traj, traj.t[0], traj.events["liftoff"])
    scene, commands = recorded(stance)
    mark = scene.results[0].apex
    assert not mark.sampled
    assert mark.height_m == pytest.approx(traj.metrics["apex_body_height_m"])
    assert mark.height_m > stance.q[:, robot.idx_q("base_z")].max() + 0.3
    transforms = {c["path"]: c for c in commands if c["type"] == "set_transform"}
    label = np.array(transforms["/meshcat/result0/apex/label"]["matrix"]).reshape(4, 4).T
    assert label[2, 3] == pytest.approx(mark.height_m + 0.09)
    assert scene.phase_table()[0]["apex_sampled"] is False
    assert recorded(traj)[0].results[0].apex.sampled  # the full preview reaches its apex
    fig = jump_figure(stance)
    assert any("flight is not sampled" in n for n in fig.trajopt_notes)
    (line,) = [x for ax in fig.axes for x in ax.get_lines() if x.get_gid() == "stated_apex_m"]
    assert line.get_ydata()[0] == pytest.approx(traj.metrics["apex_body_height_m"])


def test_replay_cli_serves_live_and_prints_the_url(leg, tmp_path, capsys):
    import json

    robot, traj = leg
    traj.save(tmp_path / "jump")
    assert main(["replay", str(tmp_path / "jump.npz"), "--serve-seconds", "0.3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["url"].startswith("http://127.0.0.1:")
