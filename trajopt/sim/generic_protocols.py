"""Simulation protocols for any loaded robot: `stand` and `squat-jump`.

Both start from the description's nominal posture (loops closed, see
:mod:`trajopt.model.posture`) with the lowest contact `drop_height_m` above the ground, at
rest, and hold the nominal posture with the joint PID of :mod:`trajopt.sim.controllers`
(`PAPER_GAINS`, each motor saturated at its `peak_torque_nm`), so the robot drops onto its
contacts and settles.

* `stand`: that hold, for `duration_s`. Its metrics say whether the robot stands: the sum of
  the contact normal forces against the weight, the body height's range and the posture
  error, over the last `settle_window_s`.
* `squat-jump`: the OLYMPUS paper's protocol generalised. After the settle, every actuated
  joint ramps from its nominal angle towards the limit of its range that lowers the body, by
  `squat_fraction` of the way (`squat_posture`); hold; then the setpoint steps back to
  nominal and the saturated PID pushes (`push="setpoint"`, the paper's protocol) or every
  motor gives full torque until lift-off (`push="max-effort"`). Which limit lowers the body
  is measured per joint (body height above the lowest contact at +-1 mrad, loops closed),
  never taken from a sign convention; a joint that does not move the body height to first
  order (a hip abduction at zero) keeps its nominal angle.

The loss model defaults to `LossModel()` (the calibrated one was fitted to OLYMPUS).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trajopt.model.closure import ClosureError, project_closure
from trajopt.model.posture import lowest_contact_z, nominal_configuration, vertical_base_index
from trajopt.model.robot import RobotModel
from trajopt.sim.controllers import (
    PAPER_GAINS,
    Gains,
    JointPD,
    SquatJump,
    SquatMaxEffort,
    SquatTiming,
)
from trajopt.sim.losses import LossModel
from trajopt.sim.simulator import SimOptions, Simulator
from trajopt.trajectory import Trajectory
from trajopt.units import gravity_m_s2

PROTOCOLS = ("stand", "squat-jump")
DEFAULT_TIMING = SquatTiming()
PUSHES = ("setpoint", "max-effort")
DROP_HEIGHT_M = 0.05
STAND_DURATION_S = 2.0
SETTLE_WINDOW_S = 0.5
SQUAT_FRACTION = 0.5
LANDING_TIME_S = 0.3
FORCE_TOLERANCE = 0.01  # `stands`: contact forces within 1 % of the weight
HEIGHT_TOLERANCE_M = 1e-3  # `stands`: the body moves less than this over the window
STEP_RAD = 1e-3  # joint step of the squat-direction measurement
FIRST_ORDER = 1e-3  # |dh/dq| below this fraction of the largest: the joint keeps nominal


def body_height_above_contacts(robot: RobotModel, q: np.ndarray) -> float:
    """Height of the base frame above the lowest contact point at q (m)."""
    data = robot.model.createData()
    z = lowest_contact_z(robot, q, data)  # also places the frames
    return float(data.oMf[robot.base_frame_id].translation[2] - z)


def _check(robot: RobotModel) -> None:
    if not robot.contacts:
        raise ValueError(f"robot {robot.name!r} declares no contacts: it cannot stand or jump")
    if not robot.actuators:
        raise ValueError(f"robot {robot.name!r} declares no actuators")
    if vertical_base_index(robot) is None:
        raise ValueError(
            f"robot {robot.name!r} has base {robot.base_type!r} without a vertical "
            "translation: it cannot drop onto its contacts (use rail, planar or free_flyer)"
        )


@dataclass(frozen=True)
class SquatPosture:
    """Nominal and squat angles of every actuator (order of `robot.actuators`), the measured
    body-height slope dh/dq at nominal and the direction each joint squats (+1, -1, 0)."""

    q_nominal: np.ndarray  # full configuration, loops closed
    q_squat: np.ndarray
    nominal_rad: list[float]
    squat_rad: list[float]
    slope_m_per_rad: list[float]
    direction: list[int]
    fraction: float
    idx_q: list[int]


def squat_posture(robot: RobotModel, fraction: float = SQUAT_FRACTION) -> SquatPosture:
    """The squat: each actuated joint `fraction` of its range from nominal towards the limit
    that lowers the body (module docstring). Raises ValueError when the loops cannot close
    there or the squat does not lower the body."""
    if not (0.0 < fraction < 1.0):
        raise ValueError(f"squat fraction must be in (0, 1), got {fraction}")
    _check(robot)
    q_nom = nominal_configuration(robot, clearance_m=None)
    h_nom = body_height_above_contacts(robot, q_nom)
    slopes = []
    for a in robot.actuators:
        h = []
        for step in (STEP_RAD, -STEP_RAD):
            q = q_nom.copy()
            q[a.idx_q] += step
            h.append(
                body_height_above_contacts(robot, project_closure(robot, q, closed_form=False))
            )
        slopes.append((h[0] - h[1]) / (2.0 * STEP_RAD))
    big = max(abs(s) for s in slopes)
    if big == 0.0:
        raise ValueError(f"robot {robot.name!r}: no actuated joint moves the body height")
    direction = [0 if abs(s) < FIRST_ORDER * big else (-1 if s > 0.0 else 1) for s in slopes]
    q_sq = q_nom.copy()
    squat = []
    for a, d in zip(robot.actuators, direction, strict=True):
        lim = robot.joint_limits[a.joint]
        start = float(q_nom[a.idx_q])
        if d == 0:
            squat.append(start)
            continue
        end = lim.upper if d > 0 else lim.lower
        if not math.isfinite(end) or abs(end) > 1e6:
            raise ValueError(
                f"joint {a.joint!r} has no position limit on the side that lowers the body: "
                "its range sets the squat depth (declare <limit lower upper>)"
            )
        squat.append(start + fraction * (end - start))
        q_sq[a.idx_q] = squat[-1]
    try:
        q_sq = project_closure(robot, q_sq, closed_form=False)
    except ClosureError as exc:
        raise ValueError(f"squat fraction {fraction:g}: the loops cannot close: {exc}") from None
    if not body_height_above_contacts(robot, q_sq) < h_nom:
        raise ValueError(f"squat fraction {fraction:g} does not lower the body of {robot.name!r}")
    nominal = [float(q_nom[a.idx_q]) for a in robot.actuators]
    iq = [a.idx_q for a in robot.actuators]
    return SquatPosture(q_nom, q_sq, nominal, squat, slopes, direction, float(fraction), iq)


def _simulator(robot, gravity, loss, options) -> Simulator:
    loss = LossModel() if loss is None else loss
    return Simulator(robot, loss, gravity_m_s2(gravity), options or SimOptions())


def _start(robot: RobotModel, drop_height_m: float) -> np.ndarray:
    if not (math.isfinite(drop_height_m) and 0.0 <= drop_height_m <= 10.0):
        raise ValueError(f"drop height must be in [0, 10] m, got {drop_height_m}")
    return nominal_configuration(robot, clearance_m=drop_height_m)


def stand_metrics(traj: Trajectory, sim: Simulator, window_s: float = SETTLE_WINDOW_S) -> dict:
    """Whether the robot stands over the last `window_s`: contact forces against the weight,
    body height range, posture error (rad, actuated joints to their nominal angles)."""
    t = traj.t
    k = int(np.searchsorted(t, t[-1] - window_s))
    normal = traj.series["contact_force"][k:, :, 2].sum(axis=1)
    weight = sim.robot.total_mass_kg * sim.gravity_m_s2
    z = traj.series["body_height_m"][k:]
    q_nom = nominal_configuration(sim.robot, clearance_m=None)
    iq = [a.idx_q for a in sim.robot.actuators]
    ratio = float(np.mean(normal) / weight)
    out = {
        "weight_n": float(weight),
        "contact_force_sum_n": float(np.mean(normal)),
        "contact_force_weight_ratio": ratio,
        "contact_force_spread_n": float(np.max(normal) - np.min(normal)),
        "body_height_m": float(np.mean(z)),
        "body_height_range_m": float(np.max(z) - np.min(z)),
        "posture_error_rad": float(np.max(np.abs(traj.q[-1, iq] - q_nom[iq]))),
        "settle_window_s": float(window_s),
    }
    out["stands"] = bool(
        abs(ratio - 1.0) < FORCE_TOLERANCE and out["body_height_range_m"] < HEIGHT_TOLERANCE_M
    )
    return out


def stand(
    robot: RobotModel,
    gravity: str | float = "earth",
    drop_height_m: float = DROP_HEIGHT_M,
    duration_s: float = STAND_DURATION_S,
    loss: LossModel | None = None,
    gains: Gains = PAPER_GAINS,
    options: SimOptions | None = None,
    full_series: bool = True,
    progress=None,
) -> Trajectory:
    """Drop the robot from `drop_height_m` and hold its nominal posture for `duration_s`."""
    _check(robot)
    sim = _simulator(robot, gravity, loss, options)
    q0 = _start(robot, drop_height_m)
    controller = JointPD(nominal_configuration(robot, clearance_m=None), gains=gains)
    traj = sim.run(
        controller, q0, duration_s=duration_s, full_series=full_series, progress=progress
    )
    traj.phases = [("stand", 0.0, float(traj.t[-1]))]
    traj.metrics.update(
        {"protocol": "stand", "gravity_m_s2": sim.gravity_m_s2, "drop_height_m": drop_height_m}
    )
    traj.metrics.update(stand_metrics(traj, sim))
    traj.metadata["protocol"] = dict(traj.metrics)
    return traj


def squat_jump(
    robot: RobotModel,
    gravity: str | float = "earth",
    squat_fraction: float = SQUAT_FRACTION,
    drop_height_m: float = DROP_HEIGHT_M,
    push: str = "setpoint",
    loss: LossModel | None = None,
    gains: Gains = PAPER_GAINS,
    timing: SquatTiming = DEFAULT_TIMING,
    options: SimOptions | None = None,
    landing_time_s: float = LANDING_TIME_S,
    full_series: bool = True,
    progress=None,
    q0: np.ndarray | None = None,
) -> Trajectory:
    """Squat on all contacts, hold, then a saturated push (module docstring). `q0`: another
    start configuration (default: nominal, `drop_height_m` above the ground)."""
    if push not in PUSHES:
        raise ValueError(f"push must be one of {PUSHES}, got {push!r}")
    posture = squat_posture(robot, squat_fraction)
    sim = _simulator(robot, gravity, loss, options)
    q0 = _start(robot, drop_height_m) if q0 is None else np.array(q0, dtype=float)
    cls = SquatJump if push == "setpoint" else SquatMaxEffort
    controller = cls(posture.nominal_rad, posture.squat_rad, gains=gains, timing=timing)
    g = sim.gravity_m_s2
    traj = run_jump(sim, controller, q0, timing, landing_time_s, full_series, progress, True)
    traj.metrics.update(
        {
            "protocol": "squat-jump",
            "push": push,
            "gravity_m_s2": g,
            "drop_height_m": drop_height_m,
            "squat_fraction": float(squat_fraction),
            "torque_limits_nm": [a.peak_torque_nm for a in robot.actuators],
        }
    )
    traj.metrics.update(squat_metrics(traj, posture, timing))
    traj.metadata["protocol"] = dict(traj.metrics)
    return traj


def run_jump(
    sim: Simulator,
    controller,
    q0: np.ndarray,
    timing: SquatTiming,
    landing_time_s: float = LANDING_TIME_S,
    full_series: bool = True,
    progress=None,
    ballistic_flight: bool = False,
) -> Trajectory:
    """Run a squat-jump controller from q0 until `landing_time_s` after touchdown (or 1 s
    after the jump command without lift-off); the flight time bound is a ballistic rise of
    8 m (far above any design) and back."""
    g = sim.gravity_m_s2
    duration = timing.jump_time_s + 2.0 * math.sqrt(2.0 * 8.0 / g) + 1.0
    return sim.run(
        controller,
        q0,
        duration_s=duration,
        stop_after_touchdown_s=landing_time_s,
        liftoff_deadline_s=timing.jump_time_s + 1.0,
        full_series=full_series,
        progress=progress,
        ballistic_flight=ballistic_flight,
    )


def squat_metrics(traj: Trajectory, posture: SquatPosture, timing: SquatTiming) -> dict:
    """Body heights at nominal and in the squat, and how far the squat got (a fraction of
    the commanded one, the smallest over the squatting joints)."""
    t = traj.t
    z = traj.series["body_height_m"]
    paw = np.min(traj.series["paw_height_m"], axis=1)
    k_nom = max(int(np.searchsorted(t, timing.settle_s)) - 1, 0)
    k_jump = min(int(np.searchsorted(t, timing.jump_time_s)), len(t) - 1)
    reached = [
        (traj.q[k_jump, i] - a) / (b - a)
        for i, a, b, d in zip(
            posture.idx_q, posture.nominal_rad, posture.squat_rad, posture.direction, strict=True
        )
        if d != 0
    ]
    out = {
        "body_nominal_height_m": float(z[k_nom]),
        "body_min_height_m": float(np.min(z[: k_jump + 1])),
        "body_max_height_m": float(np.max(z)),
        "paw_max_height_m": float(np.max(paw)),
        "paw_min_height_m": float(np.min(paw)),
        "squat_reached_fraction": float(min(reached)) * posture.fraction,
        "jump_time_s": timing.jump_time_s,
    }
    if "liftoff" in traj.events:
        out["push_duration_s"] = float(traj.events["liftoff"] - timing.jump_time_s)
    return out
