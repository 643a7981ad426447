"""Replay results in meshcat: a live viewer on 127.0.0.1, or a static page that needs no server.

`write_html(traj, path, compare=...)` is what the `replay`, `simulate` and `solve` commands call
for `--html`; `LiveReplay` serves the same scene through meshcat's own server. A page opened
with `#t=SECONDS` (the first result's time since its first sample) starts paused there.
"""

from __future__ import annotations

import base64
import contextlib
import html
import json
import re
import sys
import time
from pathlib import Path

import meshcat
import umsgpack

from trajopt.model.robot import RobotModel
from trajopt.trajectory import Trajectory
from trajopt.viz.recorder import page_html, recording_visualizer
from trajopt.viz.scene import JumpScene, ReplayOptions, ShownResult
from trajopt.viz.source import robot_for

TrajectoryLike = Trajectory | str | Path


def _load(item: TrajectoryLike) -> tuple[Trajectory, str]:
    if isinstance(item, Trajectory):
        return item, str(item.metadata.get("label", "result"))
    traj = Trajectory.load(item)
    return traj, str(traj.metadata.get("label", Path(item).with_suffix("").name))


def shown_results(
    traj: TrajectoryLike,
    compare: TrajectoryLike | None = None,
    labels: tuple[str, ...] | None = None,
    robots: tuple[RobotModel | None, ...] | None = None,
) -> list[ShownResult]:
    """The results of a replay with their robots (rebuilt from metadata unless given)."""
    items = [traj] if compare is None else [traj, compare]
    out = []
    for i, item in enumerate(items):
        t, label = _load(item)
        robot = robot_for(t, robots[i] if robots else None)
        out.append(ShownResult(t, robot, labels[i] if labels else label))
    if len(out) == 2 and out[0].label == out[1].label:
        out[0].label, out[1].label = f"{out[0].label} (A)", f"{out[1].label} (B)"
    return out


def build_scene(
    vis: meshcat.Visualizer,
    traj: TrajectoryLike,
    compare: TrajectoryLike | None = None,
    options: ReplayOptions | None = None,
    labels: tuple[str, ...] | None = None,
    robots: tuple[RobotModel | None, ...] | None = None,
) -> JumpScene:
    """Draw the scene of `traj` (and `compare`) in `vis` and send its animation."""
    scene = JumpScene(vis, shown_results(traj, compare, labels, robots), options)
    scene.build()
    scene.play()
    return scene


_OVERLAY_JS = """
(function () {
  var info = __INFO__;
  var overlay = document.getElementById("trajopt-overlay");
  function animTime() {
    var a = viewer.animator.actions;
    return a.length ? a[0].time : 0.0;
  }
  function phaseAt(r, t) {
    var found = "-", n = r.phases.length;
    for (var i = 0; i < n; i++)
      if (t >= r.phases[i][1] && t <= r.phases[i][2]) found = r.phases[i][0];
    if (n && t > r.phases[n - 1][2]) found = r.phases[n - 1][0];
    if (n && t < r.phases[0][1]) found = r.phases[0][0];
    return found;
  }
  function draw() {
    var t = animTime(), rows = [];
    var clock = t * info.speed - info.clock_offset_s;
    rows.push("t = " + clock.toFixed(3) + " s   (speed x" + info.speed + ")");
    for (var i = 0; i < info.results.length; i++) {
      var r = info.results[i];
      rows.push('<span style="color:' + r.colour + '">&#9632;</span> ' + r.label +
                "   apex " + r.apex_m.toFixed(3) + " m" +
                (r.apex_sampled ? "" : " (stated; flight not sampled)") + "   " + phaseAt(r, t));
    }
    overlay.innerHTML = rows.join("\\n");
    requestAnimationFrame(draw);
  }
  var m = /[#&]t=([0-9.eE+-]+)/.exec(window.location.hash);
  if (m) {
    viewer.animator.pause();
    viewer.animator.seek((parseFloat(m[1]) + info.clock_offset_s) / info.speed);
  }
  draw();
})();
"""


def replay_page(
    traj: TrajectoryLike,
    compare: TrajectoryLike | None = None,
    options: ReplayOptions | None = None,
    labels: tuple[str, ...] | None = None,
    title: str | None = None,
    robots: tuple[RobotModel | None, ...] | None = None,
) -> str:
    """The self-contained HTML page of a replay (meshcat viewer, scene, animation, overlay)."""
    scene = build_scene(recording_visualizer(), traj, compare, options, labels, robots)
    return scene_page(scene, title)


def scene_page(scene: JumpScene, title: str | None = None) -> str:
    """The static page of a scene built in a :func:`recording_visualizer` (with the overlay)."""
    table = scene.phase_table()
    for row in table:
        row["label"] = html.escape(row["label"])
    info = {
        "speed": scene.options.speed,
        "duration_s": scene.duration_s,
        "clock_offset_s": table[0]["t0"] - table[0]["start"],  # result 0's clock at t_anim 0
        "results": table,
    }
    js = _OVERLAY_JS.replace("__INFO__", json.dumps(info).replace("</", "<\\/"))
    title = title or " vs ".join(r.label for r in scene.results)
    return page_html(scene.vis.window, title=f"trajopt replay: {title}", extra_js=js)


def write_html(
    traj: TrajectoryLike,
    path: str | Path,
    compare: TrajectoryLike | None = None,
    options: ReplayOptions | None = None,
    labels: tuple[str, ...] | None = None,
    title: str | None = None,
    robots: tuple[RobotModel | None, ...] | None = None,
) -> Path:
    """Write the static replay page of `traj` (optionally against `compare`) to `path`.

    `traj` and `compare` are Trajectory objects or saved result paths; the robots are rebuilt
    from the results' metadata unless given.
    """
    path = Path(path)
    if path.suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"--html output must end in .html, got {str(path)!r}")
    text = replay_page(traj, compare, options, labels, title, robots)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


class LiveReplay:
    """A meshcat server on 127.0.0.1 (a subprocess, as meshcat starts it) showing a replay.

    Use as a context manager; `close()` stops the server process it started.
    """

    def __init__(
        self,
        traj: TrajectoryLike,
        compare: TrajectoryLike | None = None,
        options: ReplayOptions | None = None,
        labels: tuple[str, ...] | None = None,
        robots: tuple[RobotModel | None, ...] | None = None,
    ):
        results = shown_results(traj, compare, labels, robots)  # bad input fails before serving
        with contextlib.redirect_stdout(sys.stderr):  # meshcat prints its URL on stdout
            self.vis = meshcat.Visualizer()
        try:
            self.scene = JumpScene(self.vis, results, options)
            self.scene.build()
            self.scene.play()
        except BaseException:
            self.close()
            raise

    @property
    def url(self) -> str:
        return self.vis.url()

    def scene_paths(self) -> list[str]:
        return server_scene_paths(self.vis)

    def serve(self, seconds: float | None = None) -> None:
        """Keep the server up for `seconds` (None: until interrupted)."""
        end = None if seconds is None else time.monotonic() + seconds
        while end is None or time.monotonic() < end:
            time.sleep(0.2 if end is None else max(0.0, min(0.2, end - time.monotonic())))

    def close(self) -> None:
        proc = getattr(self.vis.window, "server_proc", None)
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except Exception:
                proc.kill()
                proc.wait()

    def __enter__(self) -> LiveReplay:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def server_scene_paths(vis: meshcat.Visualizer) -> list[str]:
    """Paths of the objects a meshcat server holds, read back from the server's scene dump."""
    page = vis.window.get_scene()
    paths = []
    for blob in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", page):
        command = umsgpack.unpackb(base64.b64decode(blob))
        if command.get("type") == "set_object":
            paths.append(command["path"])
    return paths
