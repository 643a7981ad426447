"""Replaying consecutive hops: feedforward + PD re-timed at each touchdown, and per-hop apexes.

A time-indexed replay of a multi-hop plan drifts: a hop that flies a few per cent higher in
the simulator lands tens of ms after the plan's touchdown, so the plan's landing torques act
in the air and its next push ends before the simulator's stance does (measured: apex errors
of -11 % and +30 % on hops 2 and 3 of the rail rig). `TouchdownSynchronised` keeps the plan's
clock in step with the simulator's contacts: at each detected touchdown the plan's time jumps
to the plan's own touchdown, and while the simulator is still in the air past it the plan's
time waits there. The contacts are the simulator's contact sensor (normal force > 0).
"""

from __future__ import annotations

import numpy as np

MIN_FLIGHT_S = 0.1  # an airborne stretch shorter than this is a bounce, not a flight
LIFTOFF_S = 0.02  # every contact open this long: airborne


class TouchdownSynchronised:
    """Wraps a controller of the plan's time (FeedforwardPD): calls it at t + offset, the offset
    reset at every touchdown to the plan's next one. `flights_s`: the plan's (lift-off,
    touchdown) times; a touchdown counts only once the plan's clock is past that flight's
    lift-off (a paw that slips off the ground in a squat is no flight)."""

    def __init__(self, inner, flights_s) -> None:
        self.inner = inner
        flights = sorted((float(a), float(b)) for a, b in flights_s)
        self.liftoffs_s = [a for a, _ in flights]
        self.touchdowns_s = [b for _, b in flights]
        self.jump_time_s = getattr(inner, "jump_time_s", None)

    def reset(self, sim, q0, v0) -> None:
        self.inner.reset(sim, q0, v0)
        self.offset_s = 0.0
        self.next = 0  # index of the next plan touchdown
        self.air_since = None
        self.open_since = None
        self.events = []  # (simulator time, plan time) of each synchronised touchdown

    def __call__(self, t, q, v, contact) -> np.ndarray:
        touching = bool(np.any(contact))
        if touching:
            self.open_since = None
            airborne_long = self.air_since is not None and t - self.air_since >= MIN_FLIGHT_S
            flying = self.next < len(self.touchdowns_s) and t + self.offset_s >= self.liftoffs_s[self.next]
            if airborne_long and flying:
                self.offset_s = self.touchdowns_s[self.next] - t
                self.events.append((t, self.touchdowns_s[self.next]))
                self.next += 1
            self.air_since = None
        else:
            self.open_since = t if self.open_since is None else self.open_since
            if self.air_since is None and t - self.open_since >= LIFTOFF_S:
                self.air_since = self.open_since
        t_plan = t + self.offset_s
        if self.air_since is not None and self.next < len(self.touchdowns_s) and t_plan >= self.liftoffs_s[self.next]:
            t_plan = min(t_plan, self.touchdowns_s[self.next] - 1e-6)  # wait for the ground
            self.offset_s = t_plan - t
        return self.inner(t_plan, q, v, contact)


def flight_windows(run, min_flight_s: float = MIN_FLIGHT_S, min_rise_m: float = 0.1) -> list[tuple[float, float]]:
    """(start, end) times of the simulator's flights: every contact's normal force zero for
    at least `min_flight_s` and the body rising `min_rise_m` above its height at the start of
    the run (not a paw slipping off the ground)."""
    fz = np.asarray(run.series["contact_force"])[..., 2]
    air = ~np.any(fz > 0.0, axis=1)
    height = np.asarray(run.series["body_height_m"])
    windows, start = [], None
    for k, a in enumerate(air):
        if a and start is None:
            start = k
        elif not a and start is not None:
            windows.append((start, k))
            start = None
    if start is not None:
        windows.append((start, len(air) - 1))
    return [
        (float(run.t[a]), float(run.t[b]))
        for a, b in windows
        if run.t[b] - run.t[a] >= min_flight_s and height[a : b + 1].max() >= height[0] + min_rise_m
    ]


def hop_apexes(robot, run, takeoffs_s=None) -> list[float]:
    """The body frame's highest point in each of the simulator's flights; with `takeoffs_s`
    (the plan's), in the flight that starts nearest each (a bounce the simulator adds at a
    landing is then no hop), NaN where the simulator has no flight."""
    from trajopt.ocp.sequence.replay import window_apex

    windows = flight_windows(run)
    if takeoffs_s is not None:
        windows = [min(windows, key=lambda w, t=t: abs(w[0] - t)) if windows else None for t in takeoffs_s]
    return [float("nan") if w is None else window_apex(robot, run, *w) for w in windows]


def replay_hops(result, paw: str = "rigid", gains=None, settle_s: float = 0.5):
    """FF+PD replay of a multi-hop result, re-timed at each touchdown; returns (simulated
    Trajectory, body metrics, the apex of the simulator's flight nearest each of the plan's
    take-offs, and the number of the simulator's flights)."""
    from trajopt.ocp.sequence.replay import replay, to_trajectory
    from trajopt.sim.controllers import FeedforwardPD, Gains

    flights, liftoff = [], None
    for before, ph in zip(result.phases, result.phases[1:], strict=False):
        if before.contacts and not ph.contacts:
            liftoff = ph.t[0]
        if ph.v_minus is not None and liftoff is not None:
            flights.append((liftoff, ph.t[0]))
            liftoff = None
    controller = TouchdownSynchronised(FeedforwardPD(to_trajectory(result), gains or Gains()), flights)
    run, metrics = replay(result, "ffpd", gains, paw=paw, settle_s=settle_s, controller=controller)
    takeoffs = [a for a, _ in flights]
    return run, metrics, hop_apexes(result.problem.robot, run, takeoffs), len(flight_windows(run))
