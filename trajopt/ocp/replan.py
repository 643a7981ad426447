"""Re-planning a forward jump's flight from the take-off state the robot actually reached.

The OCP plans its flight from its own take-off. A robot, or the simulator replaying the OCP's
push, leaves the ground in another state, and over a long flight a small error in the angular
momentum becomes a large one in the landing pitch: tracking the OCP's flight, the simulator
can land a Mars jump free in pitch well past the landing-pitch bound the OCP lands on. At
lift-off the robot knows its state; `replan_flight` solves the same transcribed flight from it
(the transcription's flight builders, `trajopt.ocp.transcription`: RATTLE for the legs, the
momentum conserved exactly, the legs under their torque limits), at least effort with the OCP's
touchdown pitch as a target, PITCH_BOUND_MARGIN_DEG inside the landing-pitch bound (a target,
not a bound: where the legs cannot steer all of a take-off's extra spin away they come
closest), starting from the OCP's own flight. The legs hold the nominal posture over the last
fifth of the knots after the release instead of half, so that they steer for longer. The
replay re-plans once more half-way to the planned touchdown, from the state reached: the first
plan's own discretisation error (of the order of a degree of pitch over a Mars flight) is
then mostly corrected (problems/forward_jump.py -> results/ocp/forward_jump.md lists the
replays' touchdown pitch with and without the re-plan).
The COM's parabola is the take-off's, so the distance is what the push made it; what the legs
can still choose is the landing pitch.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from trajopt.ocp.solve import OcpResult, ipopt_options, plugin_options, run_ipopt
from trajopt.ocp.transcription.context import new_context
from trajopt.ocp.transcription.flight import flight_ground, flight_touchdown
from trajopt.ocp.transcription.guess import set_flight_knots
from trajopt.ocp.transcription.schemes import rattle_dynamics
from trajopt.ocp.transcription.variables import rattle_flight_variables

PITCH_TARGET_TOL_RAD = 0.005  # the touchdown pitch's weight: 1 / tol^2 against the effort
# The re-planned legs hold the nominal posture over the last fifth of the knots after the
# release (the OCP: the last half), so they can steer a take-off's extra spin for longer: at
# half the free-angle jumps of problems/forward_jump.py, tracked with TVLQR and open loop from
# the push, landed past the pitch bound, at a fifth within it
REPLAN_HOLD_SHARE = 0.2
# The flight is re-planned again half-way to the planned touchdown, from the state reached
# (`validate.OcpReplay`): the simulator tracking one plan from the lift-off lands past the
# plan's pitch by about the transcribed flight's own error (as it does tracking the OCP's
# flight from the OCP's take-off); a second plan removes most of it
MID_FLIGHT_REPLAN_SHARE = 0.5
# The re-plan aims this far inside the landing-pitch bound (the OCP's pitch sits on it): the
# simulator tracking the two plans lands a little past their pitch (well within this margin
# on problems/forward_jump.py's jumps), so aimed at the bound it would land past it
PITCH_BOUND_MARGIN_DEG = 0.5


@dataclass
class ReplannedFlight:
    """A re-planned flight: knots from the take-off (`t` on the simulation's clock), torques at
    the knots (RATTLE cells), and IPOPT's verdict."""

    status: str
    success: bool
    iterations: int
    solve_time_s: float
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray  # (knots + 1, nv), zero on the unactuated rows
    pitch_touchdown_deg: float


class FlightTranscription:
    """The transcribed flight of `problem` alone, from the take-off state (q0, v0): the
    transcription's flight builders on a fresh NLP, at least effort with the touchdown pitch
    as a target."""

    def __init__(self, problem, q0: np.ndarray, v0: np.ndarray, pitch_target_rad: float):
        if problem.flight.closed_form or problem.landing is not None:
            raise ValueError(
                "flight re-planning needs a transcribed flight that ends the jump "
                "(Flight(knots > 0), no Landing)"
            )
        self.q0, self.v0 = np.asarray(q0, dtype=float), np.asarray(v0, dtype=float)
        self.pitch_target_rad = float(pitch_target_rad)
        ctx = self.ctx = new_context(problem)
        self.problem, self.opti, self.fns = problem, ctx.opti, ctx.fns
        flight = rattle_flight_variables(ctx, problem.flight, ca.DM(self.q0), ca.DM(self.v0))
        self.phases = [flight]
        rattle_dynamics(ctx, flight)
        flight_ground(ctx, flight)
        # the pitch a target, not a bound: the legs may not steer a take-off's extra spin all
        # the way back; they come closest
        self.expr = flight_touchdown(
            ctx, flight, flight.q[:, 0], hold_share=REPLAN_HOLD_SHARE, pitch_bound=False
        )
        limit = ctx.torque_limit
        effort = ca.sum2(flight.knot_weights * ca.sum1(flight.tau**2)) / limit**2
        smooth = ca.sumsqr(flight.tau[:, 1:] - flight.tau[:, :-1]) / limit**2 / flight.knots
        pitch = self.fns.body_pitch(flight.q[:, -1])
        miss = ((pitch - self.pitch_target_rad) / PITCH_TARGET_TOL_RAD) ** 2
        self.expr.update(goal=effort + smooth + miss, pitch_touchdown=pitch)
        self.opti.minimize(self.expr["goal"])

    def set_guess(self, t: np.ndarray, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> None:
        """The OCP's flight knots as the start, moved to this take-off: the base coordinates
        shifted by the take-off's offset, the legs as planned."""
        flight = self.phases[0]
        offset = np.zeros(self.fns.nq)
        for i in self.fns.base_idx.values():
            offset[i] = self.q0[i] - q[0, i]
        set_flight_knots(self.ctx, flight, t, (q + offset).T)
        self.opti.set_initial(flight.tau, (tau @ self.fns.selection.T).T)


def replan_flight(
    result: OcpResult, q0: np.ndarray, v0: np.ndarray, t0: float, max_iter: int = 500
) -> ReplannedFlight:
    """Re-plan `result`'s transcribed flight from the take-off state (q0, v0) at time t0."""
    rows = result.problem.flight_rows
    if rows is None:
        raise ValueError("replan_flight needs a result with a transcribed flight to touchdown")
    traj, p = result.trajectory, result.problem
    aim = p.limits.max_landing_pitch_deg - PITCH_BOUND_MARGIN_DEG
    target = np.radians(np.clip(result.metrics["pitch_touchdown_deg"], -aim, aim))
    wall = time.perf_counter()
    tr = FlightTranscription(p, q0, v0, target)
    tr.set_guess(traj.t[rows], traj.q[rows], traj.v[rows], traj.series["tau"][rows])
    tr.opti.solver("ipopt", plugin_options(), ipopt_options(max_iter))
    sol, stats, status, success = run_ipopt(tr.opti)
    flight, f = tr.phases[0], tr.fns
    n = flight.knots
    q = np.asarray(sol.value(flight.q)).reshape(f.nq, n + 1).T
    v = np.asarray(sol.value(flight.v)).reshape(f.nv, n + 1).T
    tau = (f.selection.T @ np.asarray(sol.value(flight.tau)).reshape(f.na, n + 1)).T
    steps = np.asarray(sol.value(flight.steps), dtype=float).ravel()  # the release's, the rest's
    return ReplannedFlight(
        status=status,
        success=success,
        iterations=int(stats.get("iter_count", -1)),
        solve_time_s=time.perf_counter() - wall,
        t=t0 + np.r_[0.0, np.cumsum(steps)],
        q=q,
        v=v,
        tau=tau,
        pitch_touchdown_deg=float(np.degrees(sol.value(tr.expr["pitch_touchdown"]))),
    )


__all__ = ["FlightTranscription", "ReplannedFlight", "replan_flight"]
