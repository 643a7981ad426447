"""The static replay page in a real browser: headless Chromium renders the robot, and it moves.

Two moments of one page are shot through the page's `#t=SECONDS` hook (pause, seek the meshcat
animation): a deep squat in stance and the apex in flight. The robot's pixels are found by
comparing each shot with the same page whose robot nodes were deleted (ground, labels, trails
and springs stay), so the test checks what the URDF visuals draw, where they are drawn.
"""

from __future__ import annotations

import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from trajopt.model.olympus import LEG_RIG, build_robot
from trajopt.viz.kinematic_jump import KinematicJump, kinematic_jump
from trajopt.viz.recorder import recording_visualizer
from trajopt.viz.replay import build_scene, scene_page
from trajopt.viz.scene import ReplayOptions

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (CI installs it)"),
]
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--window-size=800,600",
    "--virtual-time-budget=4000",
]


def screenshot(page: Path, moment_s: float, out: Path, profile: Path) -> np.ndarray:
    """Render `page` paused at trajectory time `moment_s` and return the RGB pixels."""
    url = f"{page.resolve().as_uri()}#t={moment_s:.4f}"
    cmd = [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", f"--screenshot={out}", url]
    done = subprocess.run(cmd, capture_output=True, timeout=90)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    assert out.is_file(), f"chromium wrote no screenshot: {done.stderr.decode()[-2000:]}"
    return np.asarray(Image.open(out).convert("RGB"), dtype=np.int16)


def robot_and_empty_pages(traj, directory: Path, fps: float) -> tuple[Path, Path]:
    """The replay page of `traj`, and the same scene with the robot deleted (the background a
    screenshot of the robot is compared against)."""
    options = ReplayOptions(fps=fps)
    with_robot = directory / "jump.html"
    with_robot.write_text(scene_page(build_scene(recording_visualizer(), traj, options=options)))
    scene = build_scene(recording_visualizer(), traj, options=options)
    scene.vis["result0/robot"].delete()
    without_robot = directory / "empty.html"
    without_robot.write_text(scene_page(scene))
    return with_robot, without_robot


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("browser")
    robot = build_robot(LEG_RIG)
    traj = kinematic_jump(robot, KinematicJump(squat_deg=110.0, landing_s=0.1))
    with_robot, without_robot = robot_and_empty_pages(traj, tmp, fps=30.0)
    squat_s, apex_s = 0.05, traj.events["apex"]
    jobs = [
        (with_robot, squat_s, "robot_squat"),
        (with_robot, apex_s, "robot_apex"),
        (without_robot, squat_s, "empty_squat"),
        (without_robot, apex_s, "empty_apex"),
    ]
    with ThreadPoolExecutor(max_workers=2) as pool:
        images = pool.map(
            lambda job: screenshot(
                job[0], job[1], tmp / f"{job[2]}.png", tmp / f"profile_{job[2]}"
            ),
            jobs,
        )
        return {name: img for (_, _, name), img in zip(jobs, images, strict=True)}


def robot_mask(with_robot: np.ndarray, without: np.ndarray) -> np.ndarray:
    return np.abs(with_robot - without).sum(axis=2) > 30


def test_scene_renders_with_webgl(shots):
    """The page draws a scene at all: sky gradient and ground, not a blank canvas."""
    img = shots["empty_squat"]
    assert img.shape == (600, 800, 3)
    assert img.reshape(-1, 3).std(axis=0).max() > 20.0
    top, bottom = img[:100].mean(axis=(0, 1)), img[-100:].mean(axis=(0, 1))
    assert np.abs(top - bottom).max() > 20.0, "sky and ground should differ"


def test_robot_is_drawn_at_both_moments(shots):
    for moment in ("squat", "apex"):
        mask = robot_mask(shots[f"robot_{moment}"], shots[f"empty_{moment}"])
        rows, cols = np.nonzero(mask)
        assert mask.sum() > 800, f"{moment}: only {mask.sum()} robot pixels"
        # The jump is vertical and the camera looks at the leg from the side, centred in x.
        assert abs(cols.mean() - 400) < 80, f"{moment}: robot drawn off-centre at x={cols.mean()}"


def test_robot_moves_up_between_squat_and_apex(shots):
    squat = robot_mask(shots["robot_squat"], shots["empty_squat"])
    apex = robot_mask(shots["robot_apex"], shots["empty_apex"])
    overlap = (squat & apex).sum() / max(1, min(squat.sum(), apex.sum()))
    assert overlap < 0.5, f"the two shots draw the robot in the same place ({overlap:.0%} overlap)"
    rise_px = np.nonzero(squat)[0].mean() - np.nonzero(apex)[0].mean()
    assert rise_px > 40, f"the robot's pixels rose by only {rise_px:.0f} px from squat to apex"
    # At the apex the legs are extended: the drawn robot is taller than in the deep squat.
    height = {k: np.ptp(np.nonzero(m)[0]) for k, m in (("squat", squat), ("apex", apex))}
    assert height["apex"] > 1.2 * height["squat"], height


def test_compare_page_draws_two_robots_in_distinguishable_colours(tmp_path):
    """--compare side by side: a robot in each half, the second one tinted blue."""
    robot = build_robot(LEG_RIG)
    a = kinematic_jump(robot, KinematicJump(landing_s=0.1))
    b = kinematic_jump(robot, KinematicJump(landing_s=0.1, liftoff_velocity_m_s=2.0))
    pages = {}
    for name, keep_robots in (("both", True), ("none", False)):
        scene = build_scene(recording_visualizer(), a, compare=b, labels=("a", "b"))
        if not keep_robots:
            scene.vis["result0/robot"].delete()
            scene.vis["result1/robot"].delete()
        pages[name] = tmp_path / f"{name}.html"
        pages[name].write_text(scene_page(scene))
    with ThreadPoolExecutor(max_workers=2) as pool:
        both, none = pool.map(
            lambda n: screenshot(pages[n], 0.05, tmp_path / f"{n}.png", tmp_path / f"p_{n}"),
            ("both", "none"),
        )
    mask = robot_mask(both, none)
    left, right = mask[:, :400], mask[:, 400:]
    assert left.sum() > 300 and right.sum() > 300, (left.sum(), right.sum())
    rgb_left = both[:, :400][left].mean(axis=0)
    rgb_right = both[:, 400:][right].mean(axis=0)
    assert rgb_right[2] > rgb_right[0] + 20, f"second robot not tinted blue: {rgb_right}"
    assert rgb_left[0] > rgb_right[0] + 20, f"robots not distinguishable: {rgb_left} vs {rgb_right}"
