"""Replaying consecutive hops: feedforward + PD re-timed at each touchdown, and per-hop apexes.

A time-indexed replay of a multi-hop plan drifts: a hop that flies a few per cent higher in
the simulator lands tens of ms after the plan's touchdown, so the plan's landing torques act
in the air and its next push ends before the simulator's stance does (measured: apex errors
of -11 % and +30 % on hops 2 and 3 of the rail rig). `TouchdownSynchronised` keeps the plan's
clock in step with the simulator's contacts: at each detected touchdown the plan's time jumps
to the plan's own touchdown, and while the simulator is still in the air past it the plan's
time waits there. The contacts are the simulator's contact sensor (normal force > 0).

Within a flight the plan's clock follows the body's height, not the time: an energy-optimal
plan retracts its legs just before touchdown (the paws meet the ground slowly, which spares
the impact's loss), so a simulated hop a few per cent higher that kept the plan's time would
retract too early and touch down crouched (measured on the rail rig: 4.5 cm lower, its next
push short of stroke). While the simulator's body rises the plan's time stops at the plan's
apex; once it falls, the plan's time is the one of the plan's fall at the body's height.

The stabilised replay (`mode="tvlqr"`) runs, in the same re-timed clock, one TVLQR through
each stance that ends in a lift-off (`StanceTvlqr`: the push from rest and the push after each
touchdown, :mod:`trajopt.ocp.sequence.stabilise`), its terminal cost on the take-off's
centroidal momentum correcting the energy a hop gained or lost in the air; FF+PD in the
flights and the final landing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MIN_FLIGHT_S = 0.1  # an airborne stretch shorter than this is a bounce, not a flight
LIFTOFF_S = 0.02  # every contact open this long: airborne


@dataclass(frozen=True)
class Fall:
    """A plan's flight from its apex: knot times (ascending) and body heights (descending)."""

    times_s: np.ndarray
    heights_m: np.ndarray

    def time_at(self, height_m: float) -> float:
        """The fall's time at the body height (its apex's above, its touchdown's below)."""
        return float(np.interp(height_m, self.heights_m[::-1], self.times_s[::-1]))


def plan_falls(robot, plan, flights_s) -> list[Fall]:
    """Each flight's `Fall`: the plan's knots from the body's highest one to the touchdown."""
    from trajopt.ocp.sequence.replay import body_heights

    heights = body_heights(robot, plan.q)
    falls = []
    for a, b in flights_s:
        k = np.flatnonzero((plan.t >= a - 1e-9) & (plan.t <= b + 1e-9))
        k = k[int(np.argmax(heights[k])) :]
        falls.append(Fall(plan.t[k], np.minimum.accumulate(heights[k])))
    return falls


class TouchdownSynchronised:
    """Wraps a controller of the plan's time (FeedforwardPD): calls it at t + offset, the offset
    reset at every touchdown to the plan's next one. `flights_s`: the plan's (lift-off,
    touchdown) times; a touchdown counts only once the plan's clock is past that flight's
    lift-off (a paw that slips off the ground in a squat is no flight). With `falls` (one
    `Fall` per flight) and `body_height` (q -> the body frame's height), the plan's clock in
    the air follows the body's height (module docstring)."""

    def __init__(self, inner, flights_s, falls=None, body_height=None) -> None:
        self.inner = inner
        order = np.argsort([float(a) for a, _ in flights_s])
        self.liftoffs_s = [float(flights_s[i][0]) for i in order]
        self.touchdowns_s = [float(flights_s[i][1]) for i in order]
        self.falls = None if falls is None else [falls[i] for i in order]
        if (falls is None) != (body_height is None):
            raise ValueError("TouchdownSynchronised: give both `falls` and `body_height`, or neither")
        self.body_height = body_height
        self.jump_time_s = getattr(inner, "jump_time_s", None)

    def reset(self, sim, q0, v0) -> None:
        self.inner.reset(sim, q0, v0)
        self.offset_s = 0.0
        self.next = 0  # index of the next plan touchdown
        self.air_since = None
        self.open_since = None
        self.peak_m = -np.inf  # the body's highest point in the current flight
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
            if self.falls is not None:
                t_plan = self.in_flight(t_plan, self.body_height(q), self.falls[self.next])
            t_plan = min(t_plan, self.touchdowns_s[self.next] - 1e-6)  # wait for the ground
            self.offset_s = t_plan - t
        else:
            self.peak_m = -np.inf
        return self.inner(t_plan, q, v, contact)

    def in_flight(self, t_plan: float, height_m: float, fall: Fall) -> float:
        """Rising: the plan's time, stopped at its apex; falling (1 mm below the flight's
        peak): the fall's time at the body's height, never earlier than the clock's."""
        self.peak_m = max(self.peak_m, height_m)
        if height_m > self.peak_m - 1e-3:
            return min(t_plan, float(fall.times_s[0]))
        return max(t_plan, fall.time_at(height_m))  # time_at is never before the apex


class StanceTvlqr:
    """`segments`: (start time, SwitchingTvlqr) per stance, each called on its own clock
    (plan time - start) while inside it; `after` (FF+PD on the plan's time) elsewhere."""

    def __init__(self, segments, after) -> None:
        self.segments, self.after = list(segments), after
        self.jump_time_s = getattr(after, "jump_time_s", None)

    def reset(self, sim, q0, v0) -> None:
        for _, segment in self.segments:
            segment.reset(sim, q0, v0)  # designs its gains once; resets `after` too

    def __call__(self, t, q, v, contact) -> np.ndarray:
        for start, segment in self.segments:
            if start - 1e-9 <= t < start + segment.end_s:
                return segment(t - start, q, v, contact)
        return self.after(t, q, v, contact)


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
    (the plan's), in the flight that starts nearest each take-off among those nearer to it
    than to any other take-off (a bounce the simulator adds at a landing is then no hop, and
    a hop the simulator does not fly is NaN, not another hop's flight)."""
    from trajopt.ocp.sequence.replay import window_apex

    windows = flight_windows(run)
    if takeoffs_s is None:
        return [window_apex(robot, run, *w) for w in windows]
    takeoffs = np.asarray(takeoffs_s, dtype=float)
    claimed = [[] for _ in takeoffs]
    for w in windows:
        claimed[int(np.argmin(np.abs(takeoffs - w[0])))].append(w)
    return [
        window_apex(robot, run, *min(ws, key=lambda w, t=t: abs(w[0] - t))) if ws else float("nan")
        for t, ws in zip(takeoffs, claimed, strict=True)
    ]


REPLAY_MODES = ("ffpd", "tvlqr")


def plan_flights(result) -> list[tuple[float, float]]:
    """(lift-off, touchdown) times of the plan's flights that end in an impact."""
    flights, liftoff = [], None
    for before, ph in zip(result.phases, result.phases[1:], strict=False):
        if before.contacts and not ph.contacts:
            liftoff = ph.t[0]
        if ph.v_minus is not None and liftoff is not None:
            flights.append((liftoff, ph.t[0]))
            liftoff = None
    return flights


def replay_hops(result, paw: str = "rigid", gains=None, settle_s: float = 0.5, mode: str = "ffpd",
                lqr_weights=None):
    """Replay of a multi-hop result re-timed at each touchdown, `mode` "ffpd" (feedforward +
    PD) or "tvlqr" (TVLQR through each push, module docstring); returns (simulated
    Trajectory, body metrics, the apex of the simulator's flight nearest each of the plan's
    take-offs, and the number of the simulator's flights)."""
    from trajopt.ocp.sequence.replay import body_heights, replay_plan, to_trajectory
    from trajopt.ocp.sequence.stabilise import stance_windows, tvlqr_replay_controller
    from trajopt.sim.controllers import FeedforwardPD, Gains

    if mode not in REPLAY_MODES:
        raise ValueError(f"hop replay mode must be one of {REPLAY_MODES}, got {mode!r}")
    problem, plan = result.problem, to_trajectory(result)
    flights = plan_flights(result)
    falls = plan_falls(problem.robot, plan, flights)
    inner = FeedforwardPD(plan, gains or Gains())

    def controller(sim):
        stabilised = inner
        if mode == "tvlqr":
            stabilised = StanceTvlqr(
                [(t0, tvlqr_replay_controller(problem, plan, sim, inner, lqr_weights, window=(t0, t1)))
                 for t0, t1 in stance_windows(problem, plan)],
                inner,
            )
        return TouchdownSynchronised(stabilised, flights, falls, lambda q: float(body_heights(problem.robot, [q])[0]))

    run, metrics = replay_plan(problem, plan, "ffpd", gains, paw=paw, settle_s=settle_s, controller=controller)
    takeoffs = [a for a, _ in flights]
    return run, metrics, hop_apexes(problem.robot, run, takeoffs), len(flight_windows(run))
