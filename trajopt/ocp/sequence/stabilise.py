"""The sequence OCP's stance as a TVLQR reference, for the stabilised replay (mode "tvlqr").

The OCP's knots are put on the simulator's control grid with the implicit midpoint rule's
odd-even mode removed: on the squat's long steps the scheme's knot velocities and interval
forces alternate (the quadruped's total normal force swings between 0.1 and 2 weights from
one 75 ms interval to the next) while its positions stay smooth, and no simulated robot
follows that. The reference is the cubic Hermite through the knots' configurations, each
knot's velocity the mean of its two intervals' (`knot_velocities`; the first knot and the
take-off keep theirs), projected onto the closures. The feedforward is the OCP's interval
torque averaged over each control period (its exact zero-order hold, "mean") or interpolated
through the intervals' centres ("smooth"); the affine TVLQR's offsets make either consistent
with the simulator. Every contact of a stance phase is pinned (`pin_load_fraction`: only those
the OCP loads above that share of the robot's weight). The reference ends at the first flight
phase (the take-off); the OCP's flight is then replayed with feedforward + PD.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from trajopt.model.closure import project_state
from trajopt.sim.lqr_contact import ContactReference, ContactWeights, SwitchingTvlqr
from trajopt.trajectory import Trajectory

PIN_LOAD_FRACTION = None  # pin every contact of the phase
FEEDFORWARDS = ("mean", "smooth")


def takeoff_time(problem, plan: Trajectory) -> float:
    """Start of the first phase without contacts (the lift-off), from the plan's phases."""
    return stance_windows(problem, plan)[0][1]


def stance_windows(problem, plan: Trajectory) -> list[tuple[float, float]]:
    """(start, lift-off) times of each run of contact phases that ends in a flight: the
    push from rest, then each stance between a touchdown and the next lift-off (a hop's);
    a final stance to rest is no window (nothing takes off)."""
    flights = {ph.name for ph in problem.phases if ph.flight}
    windows, start = [], None
    for name, t0, _ in plan.phases:
        if name in flights:
            if start is not None:
                windows.append((start, float(t0)))
            start = None
        elif start is None:
            start = float(t0)
    if not windows:
        raise ValueError(f"problem {problem.name!r} has no flight phase: nothing takes off")
    return windows


def knot_velocities(robot, plan: Trajectory, t_end: float, t_start: float = 0.0) -> np.ndarray:
    """The knots' velocities with the midpoint scheme's odd-even mode removed: inside
    (t_start, t_end) each knot gets the mean of its two intervals' velocities
    (q_k+1 (-) q_k) / h, which the scheme's positions follow; the knots at t_start (rest, or
    the state after a touchdown's impact) and at t_end (the take-off state the flight starts
    from) keep the plan's."""
    v = plan.v.copy()
    mean = [
        pin.difference(robot.model, plan.q[j], plan.q[j + 1]) / (plan.t[j + 1] - plan.t[j])
        for j in range(len(plan.t) - 1)
    ]
    for k in range(1, len(plan.t) - 1):
        if t_start + 1e-9 < plan.t[k] < t_end - 1e-9:
            v[k] = 0.5 * (mean[k - 1] + mean[k])
    return v


def interpolate(robot, plan: Trajectory, v_knots: np.ndarray, t: float):
    """The stance at t: the cubic Hermite through the knots' configurations and
    `v_knots` in the chart of the interval's first knot, on the closures."""
    j = int(np.clip(np.searchsorted(plan.t, t, side="right") - 1, 0, len(plan.t) - 2))
    h, s = plan.t[j + 1] - plan.t[j], (t - plan.t[j]) / (plan.t[j + 1] - plan.t[j])
    delta = pin.difference(robot.model, plan.q[j], plan.q[j + 1])
    v0, v1 = v_knots[j] * h, v_knots[j + 1] * h
    p = (s**3 - 2 * s**2 + s) * v0 + (-2 * s**3 + 3 * s**2) * delta + (s**3 - s**2) * v1
    dp = (3 * s**2 - 4 * s + 1) * v0 + (-6 * s**2 + 6 * s) * delta + (3 * s**2 - 2 * s) * v1
    return project_state(robot, pin.integrate(robot.model, plan.q[j], p), dp / h)


def mean_torque(plan: Trajectory, t0: float, t1: float) -> np.ndarray:
    """The plan's piecewise-constant torque (held from each knot) averaged over [t0, t1]."""
    t, tau = plan.t, plan.series["tau"]
    edges = np.concatenate([[t0], t[(t > t0) & (t < t1)], [t1]])
    total = np.zeros(tau.shape[1])
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        j = int(np.clip(np.searchsorted(t, 0.5 * (a + b), side="right") - 1, 0, len(t) - 1))
        total += (b - a) * tau[j]
    return total / (t1 - t0)


def smooth_torque(plan: Trajectory, t: float, t_end: float, t_start: float = 0.0) -> np.ndarray:
    """The interval torques as a piecewise-linear function through the centres of the
    intervals in (t_start, t_end) (their odd-even mode halved; the affine TVLQR's offsets
    make the rest consistent)."""
    t_knots, tau = plan.t, plan.series["tau"]
    first = int(np.searchsorted(t_knots, t_start - 1e-9))
    last = int(np.searchsorted(t_knots, t_end - 1e-9))  # intervals before the take-off
    centres = 0.5 * (t_knots[first:last] + t_knots[first + 1 : last + 1])
    return np.array([np.interp(t, centres, tau[first:last, i]) for i in range(tau.shape[1])])


def contact_reference(
    problem,
    plan: Trajectory,
    sim,
    period_s: float | None = None,
    pin_load_fraction: float | None = PIN_LOAD_FRACTION,
    smooth_velocities: bool = True,
    feedforward: str = "mean",
    window: tuple[float, float] | None = None,
) -> ContactReference:
    """The plan's stance up to its take-off on the control grid (module docstring); with
    `window` (one of `stance_windows`) that stance, its grid starting at the window's start
    (the reference's time 0)."""
    robot = problem.robot
    period = period_s or sim.options.control_period_s
    t_start, t_end = window if window is not None else (0.0, takeoff_time(problem, plan))
    n = int(round((t_end - t_start) / period))
    grid = t_start + np.arange(n + 1) * period
    v_knots = knot_velocities(robot, plan, t_end, t_start) if smooth_velocities else plan.v
    states = [interpolate(robot, plan, v_knots, t) for t in grid]
    active = {ph.name: set(ph.contacts) for ph in problem.phases}
    weight = pin.computeTotalMass(robot.model) * problem.gravity_m_s2
    force = plan.series["contact_force"]
    pinned = []
    for t in grid[:-1]:
        mid = t + 0.5 * period
        phase = next(name for name, a, b in plan.phases if a <= mid <= b)
        j = int(np.clip(np.searchsorted(plan.t, mid, side="right") - 1, 0, len(plan.t) - 1))
        pinned.append(
            tuple(
                paw.frame_id
                for i, paw in enumerate(sim.paws[: len(robot.contacts)])
                if paw.name in active[phase] and (pin_load_fraction is None or force[j, i, 2] > pin_load_fraction * weight)
            )
        )
    iv = [a.idx_v for a in robot.actuators]
    if feedforward == "mean":
        tau = np.array([mean_torque(plan, t, t + period) for t in grid[:-1]])
    elif feedforward == "smooth":
        tau = np.array([smooth_torque(plan, t + 0.5 * period, t_end, t_start) for t in grid[:-1]])
    else:
        raise ValueError(f"feedforward must be one of {FEEDFORWARDS}, got {feedforward!r}")
    if tau.shape[1] != len(iv):
        tau = tau[:, iv]
    return ContactReference(
        period,
        np.array([s[0] for s in states]),
        np.array([s[1] for s in states]),
        tau,
        pinned,
    )


def tvlqr_replay_controller(problem, plan: Trajectory, sim, after, weights=None, contact=None,
                            **reference) -> SwitchingTvlqr:
    """TVLQR along the plan's stance (linearised on `sim`; `reference`: `contact_reference`'s
    options, `window` one stance of several, the controller's time 0 at its start), then
    `after` from the take-off."""
    ref = contact_reference(problem, plan, sim, **reference)
    limits = np.array([a.peak_torque_nm for a in problem.robot.actuators])
    if problem.limits.torque_limit_nm is not None:
        limits = np.minimum(limits, problem.limits.torque_limit_nm)
    return SwitchingTvlqr(ref, limits, after, weights, contact or ContactWeights())
