"""The jump and comparison figures: valid PNGs that plot the result's own data.

Lines are read back from the Figure objects (by their gid) and compared with the trajectory's
arrays and with independent computations (Pinocchio frame heights, the motor envelope).
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pinocchio as pin
import pytest

from trajopt.cli import main
from trajopt.model.olympus import LEG_RIG, build_robot
from trajopt.viz.kinematic_jump import KinematicJump, kinematic_jump
from trajopt.viz.plots import comparison_figure, jump_figure, save_png


@pytest.fixture(scope="module")
def leg():
    robot = build_robot(LEG_RIG)
    return robot, kinematic_jump(robot, KinematicJump(landing_s=0.1))


def with_forces(robot, traj):
    """The kinematic jump plus made-up torques (N, nv) and contact forces, to fill every panel."""
    out = kinematic_jump(robot, KinematicJump(landing_s=0.1))
    n = len(out)
    out.series["tau"] = 20.0 * np.sin(np.outer(out.t, np.arange(1, robot.nv + 1)))
    force = np.zeros((n, 1, 3))
    force[:, 0, 2] = np.where(out.t < out.events["liftoff"], 150.0, 0.0)
    out.series["contact_force"] = force
    out.series["energy_kinetic_j"] = np.linspace(0.0, 5.0, n)
    out.series["energy_total_j"] = np.full(n, 7.0)
    return out


def lines_by_gid(fig) -> dict:
    return {line.get_gid(): line for ax in fig.axes for line in ax.get_lines() if line.get_gid()}


def png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG signature"
    length, kind = struct.unpack(">I4s", data[8:16])
    assert kind == b"IHDR" and length == 13
    assert zlib.crc32(data[12:29]) == struct.unpack(">I", data[29:33])[0], "IHDR CRC"
    return struct.unpack(">II", data[16:24])


def assert_png_has_content(path) -> None:
    from PIL import Image

    w, h = png_size(path)
    assert w > 500 and h > 500
    pixels = np.asarray(Image.open(path).convert("L"), dtype=float)
    assert pixels.std() > 10.0, "the image is (nearly) blank"
    assert (pixels < 100).mean() > 0.005, "hardly any dark pixels (lines, text)"


def test_jump_figure_plots_the_trajectory_data(leg, tmp_path):
    robot, _ = leg
    traj = with_forces(*leg)
    fig = jump_figure(traj)
    lines = lines_by_gid(fig)
    # Body height: the body frame's height from Pinocchio forward kinematics of q.
    data = robot.model.createData()
    fid = robot.frame_id("body")
    z = []
    for q in traj.q:
        pin.framesForwardKinematics(robot.model, data, q)
        z.append(data.oMf[fid].translation[2])
    body = lines["body_height_m:body"]
    np.testing.assert_array_equal(body.get_xdata(), traj.t)
    np.testing.assert_allclose(body.get_ydata(), z, atol=1e-12)
    # Paw: the lowest point of the sphere touches the ground in stance.
    paw = lines["paw_height_m:leg paw"].get_ydata()
    stance = traj.t < traj.events["liftoff"]
    assert np.max(np.abs(paw[stance])) < 1e-6
    for a in robot.actuators:
        np.testing.assert_array_equal(
            lines[f"tau:{a.joint}"].get_ydata(), traj.series["tau"][:, a.idx_v]
        )
        np.testing.assert_allclose(
            lines[f"motor_angle_deg:{a.joint}"].get_ydata(), np.degrees(traj.q[:, a.idx_q])
        )
        np.testing.assert_array_equal(
            lines[f"motor_speed_rad_s:{a.joint}"].get_ydata(), traj.v[:, a.idx_v]
        )
    np.testing.assert_array_equal(
        lines["contact_force_z:leg paw"].get_ydata(), traj.series["contact_force"][:, 0, 2]
    )
    # The envelope: 24.8 Nm up to 225 rpm, zero at 382 rpm (the AK70-10 taper).
    env = lines["envelope"]
    w, tau = env.get_xdata(), env.get_ydata()
    assert np.interp(0.0, w, tau) == pytest.approx(24.8)
    assert np.interp(225 * np.pi / 30, w, tau) == pytest.approx(24.8, rel=1e-3)
    assert np.interp(382 * np.pi / 30, w, tau) == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_array_equal(
        lines["energy_total_j"].get_ydata(), traj.series["energy_total_j"]
    )
    np.testing.assert_array_equal(
        lines["energy_kinetic_j"].get_ydata(), traj.series["energy_kinetic_j"]
    )
    assert fig.trajopt_notes == []
    out = save_png(fig, tmp_path / "jump.png")
    assert_png_has_content(out)


def test_missing_series_leave_a_note_not_a_crash(leg, tmp_path):
    robot, traj = leg  # kinematic preview: no tau, no contact forces
    fig = jump_figure(traj)
    notes = " ".join(fig.trajopt_notes)
    assert "'tau'" in notes and "'contact_force'" in notes and "'energy_*'" in notes
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert any("no 'tau'" in t for t in texts) and any("no 'contact_force'" in t for t in texts)
    # Spring tension from q: k * (knee distance - natural length), the knee distance from FK.
    spring = robot.springs[0]
    line = lines_by_gid(fig)[f"spring_force_n:{spring.name}"]
    d = robot.model.createData()
    f1, f2 = robot.frame_id(spring.frame1), robot.frame_id(spring.frame2)
    expected = []
    for q in traj.q:
        pin.framesForwardKinematics(robot.model, d, q)
        stretch = (
            np.linalg.norm(d.oMf[f1].translation - d.oMf[f2].translation) - spring.natural_length_m
        )
        expected.append(spring.stiffness_n_per_m * max(stretch, 0.0))
    np.testing.assert_allclose(line.get_ydata(), expected, atol=1e-9)
    assert_png_has_content(save_png(fig, tmp_path / "bare.png"))


def test_comparison_overlays_earth_and_mars(leg, tmp_path):
    robot, _ = leg
    earth = kinematic_jump(robot, KinematicJump(landing_s=0.1))
    mars = kinematic_jump(robot, KinematicJump(landing_s=0.1, gravity_m_s2=3.71))
    fig = comparison_figure([earth, mars], ["earth", "mars"], align="liftoff")
    lines = lines_by_gid(fig)
    for name, traj in (("earth", earth), ("mars", mars)):
        body = lines[f"{name}:body_height_m"]
        np.testing.assert_allclose(body.get_xdata(), traj.t - traj.events["liftoff"])
        # Same lift-off speed: the apex rises v^2 / 2g above lift-off, 2.6x higher on Mars.
        assert np.max(body.get_ydata()) == pytest.approx(
            traj.metrics["apex_body_height_m"], abs=1e-12
        )
    rise = {
        name: lines[f"{name}:body_height_m"].get_ydata().max()
        - lines[f"{name}:body_height_m"].get_ydata()[0]
        for name in ("earth", "mars")
    }
    v = earth.metrics["liftoff_velocity_m_s"]
    assert rise["mars"] - rise["earth"] == pytest.approx(v**2 / 2 * (1 / 3.71 - 1 / 9.81), rel=1e-9)
    assert any("no 'tau'" in n for n in fig.trajopt_notes)
    assert_png_has_content(save_png(fig, tmp_path / "earth_mars.png"))
    with pytest.raises(ValueError, match="align"):
        comparison_figure([earth], align="apex")


def test_plot_cli(leg, tmp_path, capsys):
    robot, _ = leg
    traj = with_forces(*leg)
    traj.save(tmp_path / "a")
    kinematic_jump(robot, KinematicJump(landing_s=0.1, gravity_m_s2=3.71)).save(tmp_path / "b")
    out = tmp_path / "one.png"
    assert main(["plot", str(tmp_path / "a.npz"), "--out", str(out)]) == 0
    assert_png_has_content(out)
    two = tmp_path / "two.png"
    args = ["plot", str(tmp_path / "a.npz"), str(tmp_path / "b.npz"), "--out", str(two)]
    assert main([*args, "--labels", "earth,mars", "--align", "liftoff", "--json"]) == 0
    assert '"left_out"' in capsys.readouterr().out
    assert_png_has_content(two)
    assert main(["plot", str(tmp_path / "a.npz"), "--out", str(tmp_path / "x.jpg")]) == 2
    assert "--out must name a .png" in capsys.readouterr().err
    assert main([*args, "--labels", "only-one"]) == 2
    assert main(["plot", str(tmp_path / "missing.npz"), "--out", str(out)]) == 2
    assert "no such trajectory file" in capsys.readouterr().err


def test_time_window_keeps_only_the_jump(leg, tmp_path, capsys):
    robot, traj = leg
    fig = jump_figure(traj, window="jump")
    body = lines_by_gid(fig)["body_height_m:body"]
    t = body.get_xdata()
    assert t[0] >= traj.events["liftoff"] - 0.3 - 1e-12
    assert t[-1] <= traj.events["touchdown"] + 0.3 + 1e-12
    keep = (traj.t >= t[0]) & (traj.t <= t[-1])
    np.testing.assert_array_equal(t, traj.t[keep])
    fig = jump_figure(traj, window=(0.2, 0.4))
    assert lines_by_gid(fig)["body_height_m:body"].get_xdata().min() >= 0.2
    with pytest.raises(ValueError, match="fewer than 2 samples"):
        jump_figure(traj, window=(50.0, 60.0))
    traj.save(tmp_path / "a")
    out = tmp_path / "w.png"
    assert main(["plot", str(tmp_path / "a.npz"), "--out", str(out), "--window", "jump"]) == 0
    assert main(["plot", str(tmp_path / "a.npz"), "--out", str(out), "--window", "1,0"]) == 2
    assert "T1 > T0" in capsys.readouterr().err


def test_gallery_writes_a_figure_per_saved_result(leg, tmp_path):
    from trajopt.viz.gallery import main as gallery_main
    from trajopt.viz.gallery import result_files

    robot, traj = leg
    src = tmp_path / "results"
    traj.save(src / "jump")
    np.savez(src / "jump.warm.npz", x=np.zeros(3))  # a warm start: not a trajectory
    (src / "summary.json").write_text("{}")
    assert [p.name for p in result_files(src)] == ["jump.npz"]
    assert gallery_main([str(src), "--out", str(tmp_path / "fig")]) == 0
    assert_png_has_content(tmp_path / "fig" / "jump.png")
    index = (tmp_path / "fig" / "index.md").read_text()
    assert f"| jump | {traj.metrics['apex_body_height_m']:.3f} |" in index
    assert gallery_main([str(tmp_path / "fig"), "--out", str(tmp_path / "x")]) == 2
