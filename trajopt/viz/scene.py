"""The replay scene in meshcat: robots from their URDF visuals, springs, trails, apex and phase.

Each shown result lives under its own node (`result0`, `result1`, ...) so that a comparison is
two robots side by side (or overlaid, the second one tinted). Per result the scene holds

* the robot, through :class:`pinocchio.visualize.MeshcatVisualizer` on the URDF's visual model,
  so both 5-bar branches are drawn closed at the paw wherever the trajectory closes them;
* the knee spring as a cylinder between the knees whose width and colour (grey slack, then
  yellow, orange, red as the tension rises) show its tension;
* the paw and body paths (trails), the apex as a line with its height, and a label above the
  body naming the phase (stance, flight, landing), visible only during that phase.

Everything that moves is a keyframe track of one meshcat animation; nothing depends on a
browser being open while it is built.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from PIL import Image, ImageDraw, ImageFont
from pinocchio.visualize import MeshcatVisualizer

from trajopt.model.robot import RobotModel
from trajopt.trajectory import Trajectory
from trajopt.viz.series import (
    Apex,
    JumpKinematics,
    apex_of,
    contact_phases,
    jump_kinematics,
    phase_at,
)

PHASE_RGB = {
    "stance": (0.15, 0.40, 0.85),
    "flight": (0.15, 0.65, 0.30),
    "landing": (0.90, 0.50, 0.10),
}
OTHER_PHASE_RGB = (0.45, 0.45, 0.45)
# First result: the URDF's own colours; later results tinted so they stand apart.
ROBOT_TINT_RGBA = [None, (0.20, 0.55, 1.00, 0.55), (0.85, 0.20, 0.60, 0.55)]
TRAIL_RGB = [0xFF7F0E, 0x1F77B4, 0xD62728]
SPRING_BINS = ((0.6, 0.6, 0.6), (0.95, 0.85, 0.15), (0.95, 0.55, 0.10), (0.85, 0.10, 0.10))
SPRING_RADIUS_M = (0.004, 0.012)  # slack, at the largest tension shown
LAYOUTS = ("side", "overlay")
ALIGNMENTS = ("start", "liftoff")
PHASE_LABEL_OFFSET_M = np.array([-0.20, 0.0, 0.10])  # the phase label rides beside the body


@dataclass(frozen=True)
class ReplayOptions:
    """How a replay is played: `speed` 1 = real time, 0.25 = four times slower."""

    speed: float = 1.0
    fps: float = 30.0
    layout: str = "side"  # side by side along x, or overlaid
    side_offset_m: float = 0.8
    repetitions: int = 1
    align: str = "start"  # compared results start together, or lift off together

    def __post_init__(self) -> None:
        if not 0.01 <= self.speed <= 100.0:
            raise ValueError(f"speed must be in [0.01, 100] (1 = real time), got {self.speed}")
        if not 1.0 <= self.fps <= 240.0:
            raise ValueError(f"fps must be in [1, 240] frames per second, got {self.fps}")
        if self.layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {LAYOUTS}, got {self.layout!r}")
        if self.align not in ALIGNMENTS:
            raise ValueError(f"align must be one of {ALIGNMENTS}, got {self.align!r}")
        if self.repetitions < 1:
            raise ValueError(f"repetitions must be >= 1, got {self.repetitions}")


@dataclass
class ShownResult:
    """One trajectory in the scene with its robot, label and derived kinematics."""

    traj: Trajectory
    robot: RobotModel
    label: str
    kin: JumpKinematics | None = None
    visualizer: MeshcatVisualizer | None = None
    phases: list[tuple[str, float, float]] | None = None  # stance / flight / landing

    @property
    def apex(self) -> Apex:
        return apex_of(self.traj, self.kin)


def _rgb_int(rgb) -> int:
    r, g, b = (int(round(255 * c)) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


def text_png(text: str, rgb=(0.1, 0.1, 0.1), height_px: int = 96) -> bytes:
    """A label as PNG bytes: white text on a coloured card sized to the text."""
    font = ImageFont.load_default(size=int(height_px * 0.6))
    box = ImageDraw.Draw(Image.new("RGB", (1, 1))).textbbox((0, 0), text, font=font)
    width_px = (box[2] - box[0]) + height_px // 2
    image = Image.new("RGB", (width_px, height_px), tuple(int(255 * c) for c in rgb))
    draw = ImageDraw.Draw(image)
    x = (width_px - (box[2] - box[0])) / 2 - box[0]
    y = (height_px - (box[3] - box[1])) / 2 - box[1]
    draw.text((x, y), text, fill=(255, 255, 255), font=font)
    out = io.BytesIO()
    image.save(out, format="PNG")
    return out.getvalue()


def _label_object(text: str, rgb, height_m: float = 0.04) -> mg.Mesh:
    """A card facing -y (the camera) with `text`, `height_m` tall."""
    png = text_png(text, rgb)
    width_px, height_px = Image.open(io.BytesIO(png)).size
    texture = mg.ImageTexture(image=mg.PngImage(png))
    box = mg.Box([height_m * width_px / height_px, 0.002, height_m])
    return mg.Mesh(box, mg.MeshBasicMaterial(map=texture))


def _translation(p) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = p
    return m


def _segment_transform(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """Transform placing a unit cylinder (axis y) from a to b, and the length |b - a|."""
    d = b - a
    length = float(np.linalg.norm(d))
    m = np.eye(4)
    m[:3, 3] = 0.5 * (a + b)
    if length > 1e-12:
        m[:3, :3] = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), d / length).matrix()
    return m, length


def sample_q(robot: RobotModel, traj: Trajectory, t: float) -> np.ndarray:
    """Configuration at time t (clamped to the trajectory), interpolated on the manifold."""
    if t <= traj.t[0] or len(traj) == 1:
        return traj.q[0]
    if t >= traj.t[-1]:
        return traj.q[-1]
    k = int(np.searchsorted(traj.t, t, side="right")) - 1
    span = traj.t[k + 1] - traj.t[k]
    alpha = 0.0 if span <= 0.0 else (t - traj.t[k]) / span
    return pin.interpolate(robot.model, traj.q[k], traj.q[k + 1], float(alpha))


def _interp_rows(t: np.ndarray, values: np.ndarray, at: float) -> np.ndarray:
    return np.array([np.interp(at, t, values[:, i]) for i in range(values.shape[1])])


class JumpScene:
    """Builds the static scene and the animation of one or more results in a meshcat visualizer."""

    def __init__(
        self,
        vis: meshcat.Visualizer,
        results: list[ShownResult],
        options: ReplayOptions | None = None,
    ):
        if not results:
            raise ValueError("a replay needs at least one trajectory")
        if len(results) > len(ROBOT_TINT_RGBA):
            raise ValueError(f"at most {len(ROBOT_TINT_RGBA)} results can be shown together")
        self.vis, self.results, self.options = vis, results, options or ReplayOptions()
        for r in results:
            if len(r.traj) == 0:
                raise ValueError(f"trajectory {r.label!r} has no samples")
            r.kin = r.kin or jump_kinematics(r.robot, r.traj)
            r.phases = r.phases if r.phases is not None else contact_phases(r.traj)
        if self.options.align == "liftoff":
            lacking = [r.label for r in results if "liftoff" not in r.traj.events]
            if lacking:
                raise ValueError(f"align='liftoff': no 'liftoff' event in {', '.join(lacking)}")
        self.max_tension_n = max(
            [float(np.max(x)) for r in results for x in r.kin.spring_tension_n.values()] + [1e-9]
        )

    # ---- layout -------------------------------------------------------------------------
    def root(self, i: int) -> str:
        return f"result{i}"

    def offset(self, i: int) -> np.ndarray:
        if self.options.layout == "overlay":
            return np.zeros(3)
        return np.array([self.options.side_offset_m * (i - 0.5 * (len(self.results) - 1)), 0, 0])

    def start_time(self, i: int) -> float:
        """Trajectory time of result `i` shown at animation time 0 (see `ReplayOptions.align`)."""
        r = self.results[i]
        if self.options.align == "start":
            return float(r.traj.t[0])
        lead = max(x.traj.events["liftoff"] - x.traj.t[0] for x in self.results)
        return float(r.traj.events["liftoff"] - lead)

    def traj_time(self, i: int, t_anim: float) -> float:
        """Trajectory time of result `i` at animation time `t_anim` (clamped to its span)."""
        t = self.start_time(i) + t_anim * self.options.speed
        tr = self.results[i].traj
        return float(min(max(t, tr.t[0]), tr.t[-1]))

    @property
    def duration_s(self) -> float:
        """Length of the animation (wall-clock seconds at the chosen speed)."""
        ends = [r.traj.t[-1] - self.start_time(i) for i, r in enumerate(self.results)]
        return float(max(ends)) / self.options.speed

    # ---- static scene -------------------------------------------------------------------
    def build(self) -> None:
        vis = self.vis
        top = max(r.apex.height_m for r in self.results)
        xs = [r.kin.body[:, 0] + self.offset(i)[0] for i, r in enumerate(self.results)]
        x_min, x_max = min(float(x.min()) for x in xs), max(float(x.max()) for x in xs)
        x_mid, width = 0.5 * (x_min + x_max), x_max - x_min
        vis["ground"].set_object(
            mg.Box([max(6.0, width + 4.0), 3.0, 0.01]),
            mg.MeshLambertMaterial(color=0x8C8C80, opacity=1.0),
        )
        vis["ground"].set_transform(_translation([x_mid, 0.0, -0.005]))
        # Meshcat's camera has a 75 deg vertical field of view (about 90 deg across at 4:3):
        # frame the jump from the ground to above the apex label, and the whole x travel
        # (forward jumps, the robots of a side-by-side comparison).
        target = np.array([x_mid, 0.0, 0.5 * (top + 0.35)])
        distance = max(1.0, 0.75 * (top + 0.6), 0.6 * (width + 0.8))
        # This meshcat's orbit controls always look at the world origin: shift the drawn world
        # so that the target lies there, and hide the origin's grid and axes (the ground box is
        # the reference). Camera position in the camera node's y-up frame: looking along +y.
        vis.set_transform(_translation(-target))
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        vis["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 0.0, distance])
        for i, r in enumerate(self.results):
            self._build_result(i, r)

    def _build_result(self, i: int, r: ShownResult) -> None:
        root, vis = self.root(i), self.vis
        vis[root].set_transform(_translation(self.offset(i)))
        if r.robot.visual_model is None:
            raise ValueError(f"robot {r.robot.name!r} has no visual model to draw")
        viz = MeshcatVisualizer(r.robot.model, None, r.robot.visual_model)
        viz.initViewer(viewer=vis)
        tint = ROBOT_TINT_RGBA[i]
        viz.loadViewerModel(rootNodeName=f"{root}/robot", visual_color=tint)
        viz.display(r.traj.q[0])
        r.visualizer = viz
        trail = TRAIL_RGB[i]
        for leg, path in r.kin.paws.items():
            vis[f"{root}/trails/paw_{leg}"].set_object(
                mg.Line(mg.PointsGeometry(path.T), mg.LineBasicMaterial(color=trail))
            )
        vis[f"{root}/trails/body"].set_object(
            mg.Line(mg.PointsGeometry(r.kin.body.T), mg.LineBasicMaterial(color=trail, opacity=0.5))
        )
        mark = r.apex
        apex = mark.position
        ends = np.array([apex - [0.25, 0, 0], apex + [0.25, 0, 0]]).T
        vis[f"{root}/apex/line"].set_object(
            mg.Line(mg.PointsGeometry(ends), mg.LineBasicMaterial(color=trail))
        )
        prefix = f"{r.label}: " if len(self.results) > 1 else ""
        vis[f"{root}/apex/label"].set_object(
            _label_object(
                f"{prefix}apex {apex[2]:.2f} m"
                + ("" if mark.sampled else " (flight not in result)"),
                (0.2, 0.2, 0.2),
                height_m=0.05,
            )
        )
        vis[f"{root}/apex/label"].set_transform(_translation(apex + [0.0, 0.0, 0.09]))
        for name in self.phase_names(r):
            node = vis[f"{root}/phase/{name}"]
            node.set_object(_label_object(name, PHASE_RGB.get(name, OTHER_PHASE_RGB)))
            node.set_property("visible", name == phase_at(r.phases, float(r.traj.t[0])))
        for spring in r.robot.springs:
            for b, rgb in enumerate(SPRING_BINS):
                vis[f"{root}/springs/{spring.name}/{b}"].set_object(
                    mg.Cylinder(1.0, 1.0), mg.MeshLambertMaterial(color=_rgb_int(rgb))
                )

    @staticmethod
    def phase_names(r: ShownResult) -> list[str]:
        return list(dict.fromkeys(name for name, _, _ in r.phases))

    # ---- animation ----------------------------------------------------------------------
    def frame_times(self) -> np.ndarray:
        """Animation times (s) of the keyframes."""
        n = int(np.ceil(self.duration_s * self.options.fps)) + 1
        return np.arange(n) / self.options.fps

    def animation(self) -> Animation:
        """One keyframe per 1/fps wall-clock second, at `speed` times trajectory time."""
        anim = Animation(default_framerate=self.options.fps)
        for frame, tau in enumerate(self.frame_times()):
            for i, r in enumerate(self.results):
                self._frame(anim, frame, i, r, self.traj_time(i, tau))
        return anim

    def _frame(self, anim: Animation, frame: int, i: int, r: ShownResult, t: float) -> None:
        root, viz = self.root(i), r.visualizer
        at = anim.at_frame(self.vis, frame)
        saved = viz.viewer
        try:
            viz.viewer = at  # MeshcatVisualizer.display writes its transforms into the frame
            viz.display(sample_q(r.robot, r.traj, t))
        finally:
            viz.viewer = saved
        body = _interp_rows(r.traj.t, r.kin.body, t)
        current = phase_at(r.phases, t)
        for name in self.phase_names(r):
            node = at[f"{root}/phase/{name}"]
            node.set_property("visible", "boolean", name == current)
            node.set_transform(_translation(body + PHASE_LABEL_OFFSET_M))
        for spring in r.robot.springs:
            a = _interp_rows(r.traj.t, r.kin.knees[spring.name][0], t)
            b = _interp_rows(r.traj.t, r.kin.knees[spring.name][1], t)
            tension = float(np.interp(t, r.traj.t, r.kin.spring_tension_n[spring.name]))
            frac = min(max(tension / self.max_tension_n, 0.0), 1.0)
            level = 0 if tension <= 1e-6 else 1 + min(int(3 * frac), 2)
            radius = SPRING_RADIUS_M[0] + frac * (SPRING_RADIUS_M[1] - SPRING_RADIUS_M[0])
            m, length = _segment_transform(a, b)
            for k in range(len(SPRING_BINS)):
                node = at[f"{root}/springs/{spring.name}/{k}"]
                node.set_transform(m)
                node.set_property("scale", "vector3", [radius, length, radius])
                node.set_property("visible", "boolean", k == level)

    def play(self) -> None:
        """Send the animation; the browser plays it (controls under 'Animations')."""
        self.vis.set_animation(self.animation(), play=True, repetitions=self.options.repetitions)

    def phase_table(self) -> list[dict]:
        """Phases of every result in animation time (for the page's overlay)."""
        s = self.options.speed
        return [
            {
                "label": r.label,
                "phases": [
                    [n, (a - self.start_time(i)) / s, (b - self.start_time(i)) / s]
                    for n, a, b in r.phases
                ],
                "t0": float(r.traj.t[0]),
                "start": self.start_time(i),
                "apex_m": r.apex.height_m,
                "apex_sampled": r.apex.sampled,
                "colour": f"#{TRAIL_RGB[i]:06x}",
            }
            for i, r in enumerate(self.results)
        ]
