"""What the viewer and the plots read from a trajectory: saved series first, else from q and v.

Saved series (the simulator's and the OCP's `tau`, `contact_force`, `body_height_m`,
`paw_height_m`, `spring_force_n`) are used as they are; quantities a result does not carry but
that follow from its configurations (heights, knee positions, spring tension, motor angles and
speeds) are computed with Pinocchio forward kinematics. Every :class:`Curve` says which it is.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from trajopt.dynamics.forces import spring_law
from trajopt.model.robot import RobotModel
from trajopt.trajectory import Trajectory


@dataclass(frozen=True)
class Curve:
    """One plotted quantity: values (N,) or (N, k), the column labels, and where it came from."""

    values: np.ndarray
    labels: tuple[str, ...]
    source: str  # "saved <series name>" or "from q" / "from v"


@dataclass
class JumpKinematics:
    """World positions of the frames the viewer draws, sampled at the trajectory's times."""

    t: np.ndarray
    body: np.ndarray  # (N, 3) origin of the robot's base frame (OLYMPUS: the motor axes)
    paws: dict[str, np.ndarray] = field(default_factory=dict)  # contact -> (N, 3) centre
    knees: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)  # spring -> ends
    spring_length_m: dict[str, np.ndarray] = field(default_factory=dict)
    spring_tension_n: dict[str, np.ndarray] = field(default_factory=dict)


APEX_TOLERANCE_M = 0.01


@dataclass(frozen=True)
class Apex:
    """Where the jump's apex is marked.

    `sampled` is False when the result states (metrics `apex_body_height_m`) an apex higher
    than any of its samples (a result saved before OCPs sampled their closed-form flight ends
    at lift-off). The marker then stands above the last sample at the stated height, and says
    so.
    """

    height_m: float
    time_s: float | None
    position: np.ndarray
    sampled: bool


def apex_of(traj: Trajectory, kin: JumpKinematics) -> Apex:
    """The highest body sample, or the result's stated apex when its flight is not sampled."""
    k = int(np.argmax(kin.body[:, 2]))
    best = Apex(float(kin.body[k, 2]), float(traj.t[k]), kin.body[k].copy(), True)
    claim = traj.metrics.get("apex_body_height_m")
    if not isinstance(claim, (int, float)) or not np.isfinite(claim):
        return best
    if claim <= best.height_m + APEX_TOLERANCE_M:
        return best
    position = kin.body[-1].copy()
    position[2] = float(claim)
    return Apex(float(claim), traj.events.get("apex"), position, False)


def frame_positions(robot: RobotModel, q: np.ndarray, frames: list[str]) -> dict[str, np.ndarray]:
    """World positions (N, 3) of the named frames along the configurations q (N, nq)."""
    model, data = robot.model, robot.model.createData()
    ids = {name: robot.frame_id(name) for name in frames}
    out = {name: np.empty((q.shape[0], 3)) for name in frames}
    for k, qk in enumerate(q):
        pin.framesForwardKinematics(model, data, qk)
        for name, fid in ids.items():
            out[name][k] = data.oMf[fid].translation
    return out


def jump_kinematics(robot: RobotModel, traj: Trajectory) -> JumpKinematics:
    """Base frame, contact and spring-end positions and the springs' length and tension
    along `traj`."""
    names = [robot.base_frame] + [c.frame for c in robot.contacts]
    for s in robot.springs:
        names += [s.frame1, s.frame2]
    pos = frame_positions(robot, traj.q, list(dict.fromkeys(names)))
    kin = JumpKinematics(t=traj.t, body=pos[robot.base_frame])
    for c in robot.contacts:
        kin.paws[c.name] = pos[c.frame]
    for s in robot.springs:
        a, b = pos[s.frame1], pos[s.frame2]
        length = np.linalg.norm(a - b, axis=1)
        rate = _rate(length, traj.t) if s.damping_ns_per_m > 0.0 else np.zeros_like(length)
        kin.knees[s.name] = (a, b)
        kin.spring_length_m[s.name] = length
        kin.spring_tension_n[s.name] = np.asarray(spring_law(length, rate, s, None, np)[1])
    return kin


def _rate(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Time derivative by central differences; zero across repeated times (impact knots)."""
    if x.size < 2:
        return np.zeros_like(x)
    dx, dt = np.diff(x), np.diff(t)
    slope = np.divide(dx, dt, out=np.zeros_like(dx), where=dt > 0.0)
    return np.concatenate([[slope[0]], 0.5 * (slope[1:] + slope[:-1]), [slope[-1]]])


CONTACT_PHASES = ("stance", "flight", "landing")


def contact_phases(traj: Trajectory) -> list[tuple[str, float, float]]:
    """Stance, flight and landing intervals of a result (clamped to its time span).

    A result whose phases already name them (the OCP's) keeps them; otherwise (the
    simulator's controller phases: settle, squat, hold, jump) they follow from the `liftoff`
    and `touchdown` events, with a `drop` before `first_contact` when the run starts in the air.
    """
    t0, t1 = float(traj.t[0]), float(traj.t[-1])

    def clamp(items):
        return [(n, max(a, t0), min(b, t1)) for n, a, b in items if min(b, t1) >= max(a, t0)]

    if any(name in CONTACT_PHASES for name, _, _ in traj.phases) or "liftoff" not in traj.events:
        return clamp(traj.phases)
    ev = traj.events
    start = float(ev.get("first_contact", t0))
    out = [("drop", t0, start)] if start > t0 else []
    out.append(("stance", start, ev["liftoff"]))
    touchdown = ev.get("touchdown")
    out.append(("flight", ev["liftoff"], t1 if touchdown is None else touchdown))
    if touchdown is not None:
        out.append(("landing", touchdown, t1))
    return clamp(out)


def phase_at(phases: list[tuple[str, float, float]], time: float) -> str | None:
    """Name of the last phase containing `time` (phases share their boundary instants)."""
    found = None
    for name, a, b in phases:
        if a <= time <= b:
            found = name
    return found


def _columns(arr: np.ndarray) -> np.ndarray:
    arr = np.asarray(arr, dtype=float)
    return arr[:, None] if arr.ndim == 1 else arr.reshape(arr.shape[0], -1)


def body_height(robot: RobotModel, traj: Trajectory, kin: JumpKinematics) -> Curve:
    if "body_height_m" in traj.series:
        return Curve(_columns(traj.series["body_height_m"]), ("body",), "saved body_height_m")
    return Curve(kin.body[:, 2:3], ("body",), "from q")


def paw_heights(robot: RobotModel, traj: Trajectory, kin: JumpKinematics) -> Curve:
    """Heights of the paws' lowest points (sphere centre - radius, as the simulator records)."""
    legs = tuple(f"{c.name} paw" for c in robot.contacts)
    if "paw_height_m" in traj.series:
        values = _columns(traj.series["paw_height_m"])
        labels = (
            legs
            if values.shape[1] == len(legs)
            else tuple(f"paw {i}" for i in range(values.shape[1]))
        )
        return Curve(values, labels, "saved paw_height_m")
    low = [kin.paws[c.name][:, 2] - c.radius_m for c in robot.contacts]
    return Curve(np.column_stack(low), legs, "from q")


def spring_forces(robot: RobotModel, traj: Trajectory, kin: JumpKinematics) -> Curve | None:
    """Knee spring tension (N), one column per spring; None for a robot without springs."""
    names = tuple(s.name for s in robot.springs)
    if not names:
        return None
    if "spring_force_n" in traj.series:
        values = _columns(traj.series["spring_force_n"])
        labels = (
            names
            if values.shape[1] == len(names)
            else tuple(f"spring {i}" for i in range(values.shape[1]))
        )
        return Curve(values, labels, "saved spring_force_n")
    return Curve(np.column_stack([kin.spring_tension_n[n] for n in names]), names, "from q")


def _motor_columns(robot: RobotModel, width: int, what: str) -> list[int]:
    """Column of each actuator in an array of `width` columns (nv wide, or one per actuator)."""
    if width == robot.nv:
        return [a.idx_v for a in robot.actuators]
    if width == len(robot.actuators):
        return list(range(width))
    raise ValueError(
        f"series {what!r} has {width} columns: expected nv = {robot.nv} or one per actuator "
        f"({len(robot.actuators)})"
    )


def motor_angles(robot: RobotModel, traj: Trajectory) -> Curve:
    cols = [a.idx_q for a in robot.actuators]
    return Curve(traj.q[:, cols], tuple(a.joint for a in robot.actuators), "from q")


def motor_speeds(robot: RobotModel, traj: Trajectory) -> Curve:
    cols = [a.idx_v for a in robot.actuators]
    return Curve(traj.v[:, cols], tuple(a.joint for a in robot.actuators), "from v")


def motor_torques(robot: RobotModel, traj: Trajectory) -> Curve | None:
    """Motor torques from the saved `tau` (N, nv) or (N, n_actuators); None when not saved."""
    if "tau" not in traj.series:
        return None
    tau = _columns(traj.series["tau"])
    cols = _motor_columns(robot, tau.shape[1], "tau")
    return Curve(tau[:, cols], tuple(a.joint for a in robot.actuators), "saved tau")


def vertical_contact_force(robot: RobotModel, traj: Trajectory) -> Curve | None:
    """Vertical ground reaction force per paw from the saved `contact_force` (N, n_paws, 3)."""
    if "contact_force" not in traj.series:
        return None
    f = np.asarray(traj.series["contact_force"], dtype=float)
    if f.ndim == 2 and f.shape[1] == 3:
        f = f[:, None, :]
    if f.ndim != 3 or f.shape[2] != 3:
        raise ValueError(f"series 'contact_force' has shape {f.shape}: expected (N, n_paws, 3)")
    legs = [c.name for c in robot.contacts]
    labels = (
        tuple(f"{n} paw" for n in legs)
        if f.shape[1] == len(legs)
        else tuple(f"contact {i}" for i in range(f.shape[1]))
    )
    return Curve(f[:, :, 2], labels, "saved contact_force")
