"""Check an OCP solution against physics it was not built from.

* `energy_audit`: along the stance, motor work minus joint losses plus the work of the paw's
  contact forces (the simulator's own contact laws on Pinocchio kinematics: the compliant paw
  returns its preload and dissipates in its Hunt-Crossley and tangential damping) against the
  mechanical energy gained (kinetic + gravity + spring), all recomputed with Pinocchio. Backward
  Euler is dissipative, so `work - losses + contact work - gained` is the scheme's numerical
  dissipation: >= 0 up to round-off, and small (a fake energy source would make it negative).
* `residuals`: closure and contact residuals at the knots (Pinocchio kinematics).
* `replay`: the optimal torques in the forward simulator (`trajopt.sim`, RK4 at 500 Hz
  control, compliant paw contact, starting compressed by the OCP's initial normal force),
  open loop or feedforward + PD; in flight the legs are held
  at the OCP's apex posture by PD, as the paper's controller holds nominal (a transcribed
  flight: they track it, its torques plus PD). The simulated apex is compared with the OCP's.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicHermiteSpline

from trajopt.dynamics.forces import spring_energy_numeric
from trajopt.ocp.solve import OcpResult
from trajopt.ocp.transcription import JumpTranscription
from trajopt.sim.losses import near_rigid_paw

REPLAY_MODES = ("open-loop", "feedforward-pd", "feedforward-lqr")


LQR_TORQUE_FRACTION = 1e-3  # a swing at the normal-force margin: a minimum-effort regulator
LQR_TORQUE_FRACTION_LEAN = 3e-2  # a stance with a lean (its load band keeps the paw loaded)


def replay_lqr_weights(problem=None):
    """The TVLQR weights of the "feedforward-lqr" replay of `problem`: Bryson weights on the
    state, the torque weight 1 / (fraction x limit)^2. The fraction is the paw's load margin:
    - 1e-3 (a minimum-effort regulator) for one uniform stance grid: the free-pitch forward
      jump then swings at the OCP's normal-force margin, and a stiffer feedback unloads the
      paw early in the push and the replay hops (problems/lqr_replay.py ->
      results/ocp/lqr_replay.md measures the fractions on the Mars rigid-paw jumps);
    - 3e-2 for a stance with a lean (`Stance.lean_knots`), whose load band holds the paw
      near the weight: the firmer hold of the unstable lean keeps the forward jumps' replays
      closer to the OCP than 1e-3, under which the lean drifts in pitch
      (problems/forward_jump.py -> results/ocp/forward_jump.md has the TVLQR replays)."""
    from trajopt.sim.lqr import LqrWeights

    lean = problem is not None and bool(problem.stance.lean_knots)
    return LqrWeights(torque_fraction=LQR_TORQUE_FRACTION_LEAN if lean else LQR_TORQUE_FRACTION)


def _energy(fns, q, v, smoothing_m):
    model, data = fns.model, fns.data
    m = pin.crba(model, data, q)
    m = np.triu(m) + np.triu(m, 1).T
    kinetic = 0.5 * float(v @ m @ v)
    potential = float(pin.computePotentialEnergy(model, data, q))
    elastic = sum(spring_energy_numeric(model, data, q, s, smoothing_m) for s in fns.robot.springs)
    return kinetic, potential, float(elastic)


def energy_audit(result: OcpResult, fns, phase: str = "stance") -> dict:
    """Energy balance of the stance phase (J): motor work, losses, gained, numerical residue.

    `phase` "flight": of a transcribed flight that ends the jump (RATTLE, no contact), from the
    take-off knot to touchdown; `absolute_motor_work_j` (the integral of |tau w|) is the scale
    of its residue, since the legs' braking and swinging work cancel in the motor work."""
    traj = result.trajectory
    p = result.problem
    if phase == "stance":
        rows = slice(0, p.stance.knots + 1)
    elif phase == "flight":
        rows = result.problem.flight_rows
        if rows is None:
            raise ValueError("phase='flight' needs a transcribed flight to touchdown")
    else:
        raise ValueError(f"phase must be 'stance' or 'flight', got {phase!r}")
    t, q, v, tau = traj.t[rows], traj.q[rows], traj.v[rows], traj.series["tau"][rows]
    h = np.diff(t)
    eps = fns.losses.coulomb_velocity_rad_s or p.friction_smoothing_rad_s
    b, c = fns.losses.viscous, fns.losses.coulomb
    loss_power = np.sum(b * v**2 + c * v * np.tanh(v / eps), axis=1)
    motor_power = np.sum(tau * v, axis=1)
    if _scheme(result) == "rattle":  # knot values, trapezoidal weights
        w = np.zeros(len(t))
        w[:-1] += 0.5 * h
        w[1:] += 0.5 * h
    else:  # implicit Euler: the knot k+1 value holds over (t_k, t_k+1]
        w = np.concatenate([[0.0], h])
    work = float(np.sum(w * motor_power))
    absolute_work = float(np.sum(w * np.sum(np.abs(tau * v), axis=1)))
    losses = float(np.sum(w * loss_power))
    contact_work = float(np.sum(w * _paw_power(fns, p.loss_model().contact, q, v)))
    e0 = _energy(fns, q[0], v[0], p.spring_smoothing_m)
    e1 = _energy(fns, q[-1], v[-1], p.spring_smoothing_m)
    gained = sum(e1) - sum(e0)
    return {
        "motor_work_j": work,
        "absolute_motor_work_j": absolute_work,
        "joint_losses_j": losses,
        "contact_work_j": contact_work,
        "energy_gained_j": gained,
        "kinetic_gained_j": e1[0] - e0[0],
        "gravity_gained_j": e1[1] - e0[1],
        "spring_gained_j": e1[2] - e0[2],
        "numerical_dissipation_j": work - losses + contact_work - gained,
    }


def _paw_power(fns, contact, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Power of the paw-ground forces on the robot at each knot (W), from Pinocchio
    kinematics and the simulator's own contact laws (`trajopt.sim.contact`: clipped
    Hunt-Crossley, the stick spring anchored at the paw's first position, bounded by mu f_n).
    A rigid paw (no penetration, at rest) gives zeros."""
    from trajopt.sim.contact import friction_force, normal_force

    model, data = fns.model, fns.data
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    ids = [model.getFrameId(fr) for fr in fns.paw_frames]
    power, anchor = np.zeros(len(q)), None
    for k in range(len(q)):
        pin.computeJointJacobians(model, data, q[k])
        pin.updateFramePlacements(model, data)
        pos = np.array([data.oMf[i].translation for i in ids])
        vel = np.array([pin.getFrameJacobian(model, data, i, lwa)[:3] @ v[k] for i in ids])
        anchor = pos[:, 0] if anchor is None else anchor
        for i in range(len(ids)):
            fn = normal_force(contact, fns.paw_radius_m - pos[i, 2], -vel[i, 2])
            fx = friction_force(contact, fn, pos[i, 0] - anchor[i], vel[i, 0])[0]
            power[k] += fx * vel[i, 0] + fn * vel[i, 2]
    return power


def residuals(result: OcpResult, tr: JumpTranscription) -> dict:
    """Closure residual (m), stance paw drift from its anchor (m) and, per contact model, the
    paw height error (rigid) or the penetration and the knot forces against the simulator's
    contact laws (compliant, N), at the knots, via Pinocchio."""
    from trajopt.model.closure import closure_residual

    traj, fns = result.trajectory, tr.fns
    closure = max(float(np.max(np.abs(closure_residual(tr.robot, q)))) for q in traj.q)
    n = result.problem.stance.knots
    model, data = fns.model, fns.data
    fid = model.getFrameId(fns.paw_frames[0])
    paws = []
    for q in traj.q[: n + 1]:
        pin.framesForwardKinematics(model, data, q)
        paws.append(data.oMf[fid].translation.copy())
    paws = np.array(paws)
    drift = float(np.max(np.abs(paws[:-1, 0] - paws[0, 0])))
    penetration = fns.paw_radius_m - paws[:, 2]
    out = {"max_closure_residual_m": closure, "max_paw_drift_m": drift}
    if result.problem.paw_contact == "rigid":  # the paw sits on the ground at its anchor
        out["max_paw_height_error_m"] = float(np.max(np.abs(penetration)))
        return out
    # compliant: the stance forces against the simulator's contact laws at the knots
    from trajopt.sim.contact import friction_force, normal_force

    contact = result.problem.loss_model().contact
    traj_f = traj.series["contact_force"][: n + 1, 0]
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    law_knots = set(tr.phases[0].extras.get("paw_law_knots", range(n + 1)))
    worst, worst_lean = 0.0, 0.0
    for k, (q, v) in enumerate(zip(traj.q[:n], traj.v[:n], strict=True)):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        vel = pin.getFrameJacobian(model, data, fid, lwa)[:3] @ v
        fn = normal_force(contact, penetration[k], -vel[2])
        fx = friction_force(contact, fn, paws[k, 0] - paws[0, 0], vel[0])[0]
        err = max(abs(fn - traj_f[k, 2]), abs(fx - traj_f[k, 0]))
        if k in law_knots:
            worst = max(worst, err)
        else:  # a lean knot: the paw is held, its force is the stance's, not the law's
            worst_lean = max(worst_lean, err)
    out.update(
        max_paw_penetration_m=float(np.max(penetration)),
        min_paw_penetration_m=float(np.min(penetration[:-1])),
        max_contact_law_residual_n=worst,
    )
    if len(law_knots) < n + 1:
        out["max_lean_contact_law_residual_n"] = worst_lean
    return out


def loss_model_for(problem):
    """The simulator's LossModel describing the same joint losses as the OCP."""
    return problem.loss_model()


def torque_schedule(t: np.ndarray, tau: np.ndarray, scheme: str) -> tuple[np.ndarray, np.ndarray]:
    """(breaks, values): the scheme's piecewise-constant torque, values[j] on [b_j, b_j+1).

    implicit-euler: tau[k] acts on (t[k-1], t[k]]; rattle: tau[k] on [t[k] - h/2, t[k] + h/2].
    """
    if scheme == "rattle":
        mids = 0.5 * (t[:-1] + t[1:])
        return np.concatenate([[t[0]], mids, [t[-1]]]), tau
    return t, tau[1:]


def mean_torque(breaks: np.ndarray, values: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Mean of a piecewise-constant schedule over [t0, t1] (clamped to its span)."""
    a0, a1 = max(t0, breaks[0]), min(t1, breaks[-1])
    if a1 <= a0:
        return values[-1] if t0 >= breaks[-1] else values[0]
    total = np.zeros(values.shape[1])
    for j in range(len(breaks) - 1):
        a, b = max(a0, breaks[j]), min(a1, breaks[j + 1])
        if b > a:
            total += (b - a) * values[j]
    return total / (a1 - a0)


def _scheme(result: OcpResult) -> str:
    return str(result.trajectory.metadata.get("scheme_name", "implicit-euler"))


def feedforward_pd(ff, q_ref, v_ref, q, v, kp: float, kd: float, limit: float):
    """Motor torques: feedforward plus PD toward (q_ref, v_ref), clipped to the limit (all in
    the motors' coordinates)."""
    tau = ff + kp * (q_ref - q) + kd * (v_ref - v)
    return np.clip(tau, -limit, limit)


class OcpReplay:
    """Simulator controller: the OCP's torques during the stance, then PD to the apex posture.

    `mode` "open-loop": the scheme's piecewise-constant torque averaged over each control
    period (the exact zero-order-hold equivalent); "feedforward-pd": the same plus PD tracking
    of the OCP's motor angles and speeds; "feedforward-lqr": the same torques plus TVLQR
    feedback (`trajopt.sim.lqr`) on the full state in the closures' tangent space, linearised
    on the simulator it runs in (`reset`) along `lqr_reference`. After the OCP's lift-off time
    the legs are held at the apex posture (kp, kd as the paper's controller); with a
    transcribed flight (`Flight(knots > 0)`) they follow it instead, its torques plus PD on
    its motor angles and speeds (every mode: the flight's torques are the OCP's too), then
    hold its touchdown posture.
    """

    def __init__(
        self,
        result: OcpResult,
        mode: str = "open-loop",
        kp: float = 85.0,
        kd: float = 2.0,
        period_s: float = 0.002,
        lqr_weights=None,
        lqr_stance: str | None = None,
        start_s: float = 0.0,
        replan_flight: bool = False,
    ):
        if mode not in REPLAY_MODES:
            raise ValueError(f"mode must be one of {REPLAY_MODES}, got {mode!r}")
        self.mode, self.kp, self.kd, self.period_s = mode, kp, kd, period_s
        traj = result.trajectory
        n = result.problem.stance.knots
        self.t = traj.t[: n + 1]
        self.scheme = _scheme(result)
        self.breaks, self.values = torque_schedule(self.t, traj.series["tau"][: n + 1], self.scheme)
        self.q_ref, self.v_ref = traj.q[: n + 1], traj.v[: n + 1]
        self.liftoff_s = float(self.t[-1])
        self.q_apex = np.asarray(traj.metadata["q_apex"], dtype=float)
        self.limit = result.problem.limits.torque_limit_nm
        self.jump_time_s = 0.0
        self.result, self.lqr_weights, self.lqr_stance = result, lqr_weights, lqr_stance
        self.lqr = None
        self.start_s = float(start_s)  # the OCP's time at the simulation's t = 0
        k = result.problem.flight_rows
        self.flight = None
        if k is not None:
            self.flight = _Segment(traj.t[k], traj.q[k], traj.v[k], traj.series["tau"][k], "rattle")
        if replan_flight and self.flight is None:
            raise ValueError("replan_flight needs a result with a transcribed flight to touchdown")
        self.replan_flight, self.replans = replan_flight, []
        self._ocp_flight = self.flight

    def reset(self, sim, q0, v0) -> None:
        self.flight, self.replans = self._ocp_flight, []
        acts = sim.robot.actuators
        self._iq = np.array([a.idx_q for a in acts], dtype=int)
        self._iv = np.array([a.idx_v for a in acts], dtype=int)
        self._robot = sim.robot
        if self.mode == "feedforward-lqr" and self.lqr is None:  # gains once per replay
            from trajopt.sim.lqr import TvlqrController

            ref = lqr_reference(self.result, sim, self.period_s)
            weights = self.lqr_weights or replay_lqr_weights(self.result.problem)
            # the OCP's own stance model: a rigid paw pinned, a compliant one the simulator's law
            stance = self.lqr_stance or (
                "pinned" if self.result.problem.paw_contact == "rigid" else "compliant"
            )
            self.lqr = TvlqrController(ref, self.limit, weights, stance=stance)
            self.lqr.design(sim)

    def _ff(self, t0: float) -> np.ndarray:
        """Mean scheme torque over [t0, t0 + period] (the exact zero-order-hold equivalent)."""
        t1 = min(t0 + self.period_s, self.liftoff_s)
        if t1 <= t0:
            return np.zeros(len(self._iv))
        return mean_torque(self.breaks, self.values, t0, t1)[self._iv]

    def __call__(self, t, q, v, contact) -> np.ndarray:
        t = t + self.start_s
        if self.mode == "feedforward-lqr" and t < self.liftoff_s:
            return self.lqr(t, q, v, contact)
        if t >= self.liftoff_s and self.flight is not None:
            if self.replan_flight and not np.any(contact) and self._replan_due(t):
                self._replan(t, q, v)
            fl = self.flight
            q_ref, v_ref = fl.reference(t + 0.5 * self.period_s)
            ff = fl.torque(t, t + self.period_s)[self._iv] if t < fl.t[-1] else 0.0
            return self._pd(ff, q_ref[self._iq], v_ref[self._iv], q, v)
        if t >= self.liftoff_s:  # the legs held at the apex posture
            return self._pd(0.0, self.q_apex[self._iq], 0.0, q, v)
        tau = self._ff(t)
        if self.mode == "feedforward-pd":
            tm = t + 0.5 * self.period_s
            q_ref = np.array([np.interp(tm, self.t, self.q_ref[:, i]) for i in self._iq])
            if self.scheme == "rattle":  # knot velocities: interpolate
                v_ref = np.array([np.interp(tm, self.t, self.v_ref[:, i]) for i in self._iv])
            else:  # implicit Euler: v[k] holds on (t[k-1], t[k]]
                k = min(int(np.searchsorted(self.t, tm)), len(self.t) - 1)
                v_ref = self.v_ref[k, self._iv]
            return self._pd(tau, q_ref, v_ref, q, v)
        return np.clip(tau, -self.limit, self.limit)

    def _pd(self, ff, q_ref, v_ref, q, v) -> np.ndarray:
        """`feedforward_pd` toward motor references (q_ref, v_ref) from the state (q, v)."""
        return feedforward_pd(
            ff, q_ref, v_ref, q[self._iq], v[self._iv], self.kp, self.kd, self.limit
        )

    @property
    def replanned(self):
        """The last re-planned flight (`replans`: all of them), None before the lift-off."""
        return self.replans[-1] if self.replans else None

    def _replan_due(self, t: float) -> bool:
        """Re-plan at the lift-off, then once more MID_FLIGHT_REPLAN_SHARE of the way to the
        first plan's touchdown (if that plan succeeded)."""
        from trajopt.ocp.replan import MID_FLIGHT_REPLAN_SHARE

        if not self.replans:
            return True
        first = self.replans[0]
        t_mid = first.t[0] + MID_FLIGHT_REPLAN_SHARE * (first.t[-1] - first.t[0])
        return len(self.replans) == 1 and first.success and t >= t_mid

    def _replan(self, t: float, q, v) -> None:
        """The flight re-planned from the simulator's state (`replan_flight`, when
        `_replan_due`). A failed re-plan is reported (`replans`) and the flight tracked so far
        is kept."""
        from trajopt.model.closure import project_state
        from trajopt.ocp.replan import replan_flight

        q_s, v_s = project_state(self._robot, q, v)
        plan = replan_flight(self.result, q_s, v_s, t)
        self.replans.append(plan)
        if plan.success:
            self.flight = _Segment(plan.t, plan.q, plan.v, plan.tau, "rattle")

    def settings(self) -> dict:
        out = {"mode": self.mode, "kp": self.kp, "kd": self.kd, "liftoff_s": self.liftoff_s}
        if self.start_s:
            out["start_s"] = self.start_s
        if self.lqr is not None:
            out["lqr"] = self.lqr.settings()
        return out


def _rattle_interpolant(t, q, v, grid):
    """RATTLE's stance between its knots: the cubic Hermite through the knots' configurations
    and velocities (at rest at the start, the take-off velocity at the end, Verlet's knot
    velocity between; second order like the scheme). It passes through the knots exactly: the
    scheme's other continuous model, accelerations constant on the torque cells
    [t_k - h/2, t_k + h/2] with q their integral from q_0, drifts by h^2 / 8 x the change in
    acceleration, which adds up over a long-step lean (Stance.lean_knots); on the free-pitch
    forward optima a TVLQR that tracked it landed further off than one tracking this."""
    spline = CubicHermiteSpline(t, q, v, axis=0)
    return spline(grid), spline(grid, 1)


def lqr_reference(result: OcpResult, sim, period_s: float = 0.002):
    """The OCP's stance on the control grid, for TVLQR: the scheme's continuous state at
    t_k = k T (RATTLE: `_rattle_interpolant`; implicit Euler: its own interpolant), projected
    onto the closures; the feedforward is the scheme's torque averaged over each period (as
    `OcpReplay`). A rigid-paw OCP's reference is moved by the simulator paw's deformation
    under the OCP's contact force (its knot forces interpolated, normal and tangential), so the
    linearisation sees the paw loaded as the OCP does; a compliant OCP already carries its own
    (the simulator's) deformation. The paw's stick point is the OCP's paw at the start."""
    from trajopt.model.closure import project_state
    from trajopt.sim.lqr import TrackingReference

    p, traj = result.problem, result.trajectory
    n = p.stance.knots
    t, scheme = traj.t[: n + 1], _scheme(result)
    liftoff = float(t[-1])
    grid = np.minimum(np.arange(int(math.ceil(liftoff / period_s - 1e-9)) + 1) * period_s, liftoff)
    q_knots, v_knots = traj.q[: n + 1], traj.v[: n + 1]
    force = traj.series["contact_force"][: n + 1]
    robot, contact = sim.robot, sim.loss.contact
    ix = robot.idx_q("base_x") if robot.model.existJointName("base_x") else None
    iz = robot.idx_q("base_z")
    if scheme == "rattle":
        q_grid, v_grid = _rattle_interpolant(t, q_knots, v_knots, grid)
    else:  # implicit Euler: q linear, v[k] on (t[k-1], t[k]] (its own interpolant)
        q_grid = np.array(
            [[np.interp(tk, t, q_knots[:, i]) for i in range(len(q_knots[0]))] for tk in grid]
        )
        v_grid = v_knots[np.minimum(np.searchsorted(t, grid), n)]
    qs, vs = [], []
    for tk, q, v in zip(grid, q_grid, v_grid, strict=True):
        q, v = q.copy(), v.copy()
        if p.paw_contact == "rigid":  # the one-leg rigs: one paw moves the base with it
            f = np.array([np.interp(tk, t, force[:, 0, i]) for i in range(3)])
            q[iz] -= f[2] / contact.stiffness_n_per_m
            if ix is not None:
                q[ix] -= f[0] / contact.tangential_stiffness_n_per_m
        q, v = project_state(robot, q, v)
        qs.append(q)
        vs.append(v)
    pin.framesForwardKinematics(sim.model, sim.data, q_knots[0])  # the OCP's stick points
    anchors = np.array([sim.data.oMf[paw.frame_id].translation[:2] for paw in sim.paws])
    breaks, values = torque_schedule(t, traj.series["tau"][: n + 1], scheme)
    iv = [a.idx_v for a in robot.actuators]
    tau = np.array(
        [mean_torque(breaks, values, a, min(a + period_s, liftoff))[iv] for a in grid[:-1]]
    )
    return TrackingReference(period_s, np.array(qs), np.array(vs), tau, anchors)


def preloaded_start(result: OcpResult, robot, loss) -> np.ndarray:
    """The OCP's initial configuration with the simulator's paws compressed by the OCP's
    initial normal force (its static penetration under the simulator's contact stiffness):
    a compliant-paw OCP already starts compressed, by its own (the same) law; a rigid-paw OCP
    starts on the surface; a replay on another paw shifts the body by the difference."""
    q0 = result.trajectory.q[0].copy()
    n_paws = max(1, len(robot.legs))
    fz0 = float(result.metrics["initial_normal_force_n"])
    ocp_penetration = float(result.metrics.get("initial_paw_penetration_m", 0.0))
    q0[robot.idx_q("base_z")] -= fz0 / loss.contact.stiffness_n_per_m / n_paws - ocp_penetration
    return q0


def push_start(result: OcpResult, robot) -> tuple[float, np.ndarray, np.ndarray]:
    """(time, q, v) of the OCP at the end of its stance's lean: the knot's state projected
    onto the closures (RATTLE's knot velocity there is Verlet's, the adjacent chords weighted
    by the opposite steps). The lean holds the compliant paw at its start, so the simulator's
    paw sticks where the OCP's does."""
    from trajopt.model.closure import project_state

    p, traj = result.problem, result.trajectory
    if not p.stance.lean_knots:
        raise ValueError("start='push' needs a stance with a lean (Stance.lean_knots > 0)")
    k = p.stance.lean_knots
    q_s, v_s = project_state(robot, traj.q[k], traj.v[k])
    return float(traj.t[k]), q_s, v_s


REPLAY_STARTS = ("rest", "push", "takeoff")
TAKEOFF_CLEARANCE_M = 1e-4  # a replay from the take-off starts with the paws this far up


def takeoff_start(result: OcpResult, robot) -> tuple[float, np.ndarray, np.ndarray]:
    """(time, q, v) of the OCP at lift-off, projected onto the closures and raised by
    TAKEOFF_CLEARANCE_M (the paws just off the ground): the start of a replay of the flight
    alone, for a transcribed flight that ends the jump."""
    from trajopt.model.closure import project_state

    rows = result.problem.flight_rows
    if rows is None:
        raise ValueError(
            "start='takeoff' needs a transcribed flight to touchdown (Flight(knots>0))"
        )
    traj = result.trajectory
    q_s, v_s = project_state(robot, traj.q[rows.start], traj.v[rows.start])
    q_s = q_s.copy()
    q_s[robot.idx_q("base_z")] += TAKEOFF_CLEARANCE_M
    return float(traj.t[rows.start]), q_s, v_s


def replay(
    result: OcpResult,
    mode: str = "open-loop",
    robot=None,
    loss=None,
    landing_time_s: float = 0.05,
    start: str = "rest",
    replan_flight: bool = False,
) -> dict:
    """Simulate the OCP's torques; returns the simulator's jump metrics plus the deviations.

    `start` "rest": from the OCP's initial (preloaded) configuration at rest; "push": from the
    OCP's state at the end of the stance's lean (`push_start`), so that an open-loop replay
    tests the push, where the jump is made, without the drift of the unstable lean before it;
    "takeoff": from the OCP's take-off state (`takeoff_start`), the flight alone (touchdown:
    the first contact). Distances are measured from the OCP's starting body position."""
    from trajopt.ocp.transcription import problem_robot
    from trajopt.sim.simulator import SimOptions, Simulator

    if start not in REPLAY_STARTS:
        raise ValueError(f"start must be one of {REPLAY_STARTS}, got {start!r}")
    p = result.problem
    robot = robot if robot is not None else problem_robot(p)
    loss = loss if loss is not None else loss_model_for(p)
    sim = Simulator(robot, loss, p.gravity_m_s2, SimOptions(contact_substeps=4))
    q0, v0, t0 = preloaded_start(result, robot, loss), None, 0.0
    if start == "push":
        t0, q0, v0 = push_start(result, robot)
    elif start == "takeoff":
        t0, q0, v0 = takeoff_start(result, robot)
    controller = OcpReplay(result, mode, start_s=t0, replan_flight=replan_flight)
    g = p.gravity_m_s2
    vz = result.metrics["takeoff_com_velocity_m_s"][1]
    duration = controller.liftoff_s - t0 + 2.2 * max(vz, 0.5) / g + 0.2
    sim_traj = sim.run(
        controller,
        q0,
        v0,
        duration_s=duration,
        stop_after_touchdown_s=landing_time_s,
        full_series=False,
    )
    m = dict(sim_traj.metrics)
    out = {
        "mode": mode,
        "start": start,
        "sim_apex_body_height_m": m.get("apex_body_height_m"),
        "sim_paw_clearance_m": m.get("paw_clearance_m"),
        # on the OCP's clock (a replay from the push starts at the lean's end)
        "sim_liftoff_time_s": (
            None if m.get("liftoff_time_s") is None else t0 + float(m["liftoff_time_s"])
        ),
        "sim_max_closure_residual_m": m.get("max_closure_residual_m"),
    }
    planar = robot.model.existJointName("base_x")
    if planar:
        out["sim_flight_distance_m"] = m.get("distance_m")  # the simulator's lift-off to touchdown
        out["sim_distance_m"] = None
    # airborne from the take-off, the first contact is the touchdown (no lift-off before it)
    touchdown = sim_traj.events.get("first_contact" if start == "takeoff" else "touchdown")
    if planar and touchdown is not None and "body_position_m" in sim_traj.series:
        # the OCP's distance: body travel from the start of the stance to touchdown
        body_x = sim_traj.series["body_position_m"][:, 0]
        k = min(int(np.searchsorted(sim_traj.t, touchdown)), len(body_x) - 1)
        x_start = body_x[0]
        if start != "rest":  # the OCP's distance counts from its starting body position
            pin.framesForwardKinematics(sim.model, sim.data, result.trajectory.q[0])
            x_start = float(sim.data.oMf[sim.model.getFrameId("body")].translation[0])
        out["sim_distance_m"] = float(body_x[k] - x_start)
        if robot.model.existJointName("base_pitch"):  # against the OCP's pitch_touchdown_deg
            out["sim_pitch_touchdown_deg"] = math.degrees(sim_traj.q[k, robot.idx_q("base_pitch")])
    plans = controller.replans
    if replan_flight:  # the flight re-planned in flight (None: it never left the ground)
        out["sim_flight_replan"] = None if not plans else {
            "status": plans[-1].status,  # the last plan's, the one tracked to touchdown
            "success": all(p.success for p in plans),
            "iterations": sum(p.iterations for p in plans),
            "solve_time_s": sum(p.solve_time_s for p in plans),
            "takeoff_s": float(plans[0].t[0]),
            "replan_times_s": [float(p.t[0]) for p in plans],
            "pitch_touchdown_deg": plans[-1].pitch_touchdown_deg,
        }  # fmt: skip
    apex = result.metrics["apex_body_height_m"]
    if out["sim_apex_body_height_m"] is not None:
        out["apex_relative_error"] = (out["sim_apex_body_height_m"] - apex) / apex
    else:
        out["apex_relative_error"] = math.nan
    out["trajectory"] = sim_traj
    return out


class _Segment:
    """One phase of an OCP trajectory with the scheme's interpolant: implicit Euler, q
    piecewise linear, v and tau piecewise constant, the value at knot k acting on
    (t[k-1], t[k]]; RATTLE, the cubic Hermite through the knots (`_rattle_interpolant`) and
    tau[k] on the knot's cell. At rest (zero velocity) after its end."""

    def __init__(self, t, q, v, tau, scheme: str = "implicit-euler"):
        self.t, self.q, self.v = t, q, v
        self.breaks, self.values = torque_schedule(t, tau, scheme)
        self.spline = CubicHermiteSpline(t, q, v, axis=0) if scheme == "rattle" else None

    def torque(self, t0: float, t1: float) -> np.ndarray:
        """Mean torque over [t0, t1] (clamped to the segment)."""
        return mean_torque(self.breaks, self.values, t0, t1)

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        tc = min(max(t, self.t[0]), self.t[-1])
        if self.spline is not None:
            v = self.spline(tc, 1) if t <= self.t[-1] else np.zeros(self.v.shape[1])
            return self.spline(tc), v
        q = np.array([np.interp(tc, self.t, self.q[:, i]) for i in range(self.q.shape[1])])
        k = min(max(int(np.searchsorted(self.t, tc)), 1), len(self.t) - 1)
        return q, self.v[k] if t <= self.t[-1] else np.zeros(self.v.shape[1])


class OcpLandingReplay:
    """Jump-and-land in the simulator: feedforward + PD along the OCP's stance and flight,
    then, from the touchdown the contact sensor reports, along the OCP's landing (its clock
    restarted at the real touchdown, as an event-triggered controller would), then PD hold
    of the rest posture on the OCP's static holding torque (`rest_holding_torque_nm`)."""

    def __init__(
        self, result: OcpResult, kp: float = 85.0, kd: float = 2.0, period_s: float = 0.002
    ):
        p, traj = result.problem, result.trajectory
        ns, nf = p.stance.knots, p.flight.knots
        tau = traj.series["tau"]
        self.stance = _Segment(
            traj.t[: ns + 1], traj.q[: ns + 1], traj.v[: ns + 1], tau[: ns + 1], _scheme(result)
        )
        self.flight = _Segment(
            traj.t[ns : ns + nf + 1],
            traj.q[ns : ns + nf + 1],
            traj.v[ns : ns + nf + 1],
            tau[ns : ns + nf + 1],
        )
        self.landing = _Segment(
            traj.t[ns + nf + 1 :], traj.q[ns + nf + 1 :], traj.v[ns + nf + 1 :], tau[ns + nf + 1 :]
        )
        self.liftoff_s = float(traj.t[ns])
        self.touchdown_ocp_s = float(traj.t[ns + nf])
        # the static rest's own torque: the landing's last knot's is the last interval's
        # deceleration (the body still moving at the knot before), not the holding torque
        self.rest_tau = np.asarray(result.metrics["rest_holding_torque_nm"], dtype=float)
        self.kp, self.kd, self.period_s = kp, kd, period_s
        self.limit = p.limits.torque_limit_nm
        self.jump_time_s = 0.0
        self.touchdown_sim_s: float | None = None

    def reset(self, sim, q0, v0) -> None:
        acts = sim.robot.actuators
        self._iq = np.array([a.idx_q for a in acts], dtype=int)
        self._iv = np.array([a.idx_v for a in acts], dtype=int)
        self.touchdown_sim_s = None

    def _track(self, seg: _Segment, t: float, q, v) -> np.ndarray:
        q_ref, v_ref = seg.reference(t + 0.5 * self.period_s)
        return self._pd(seg.torque(t, t + self.period_s)[self._iv], q_ref, v_ref, q, v)

    def _pd(self, ff, q_ref, v_ref, q, v) -> np.ndarray:
        """`feedforward_pd` toward full references (q_ref, v_ref) from the state (q, v)."""
        iq, iv = self._iq, self._iv
        return feedforward_pd(ff, q_ref[iq], v_ref[iv], q[iq], v[iv], self.kp, self.kd, self.limit)

    def __call__(self, t, q, v, contact) -> np.ndarray:
        if t < self.liftoff_s:
            return self._track(self.stance, t, q, v)
        if self.touchdown_sim_s is None and np.any(contact) and t > self.liftoff_s + 0.05:
            self.touchdown_sim_s = t
        if self.touchdown_sim_s is None:
            return self._track(self.flight, t, q, v)
        shifted = t - self.touchdown_sim_s + self.touchdown_ocp_s
        if shifted >= self.landing.t[-1]:  # at rest: the rest posture on the static torque
            return self._pd(self.rest_tau, self.landing.q[-1], np.zeros_like(v), q, v)
        return self._track(self.landing, shifted, q, v)

    def settings(self) -> dict:
        return {"kp": self.kp, "kd": self.kd, "touchdown_ocp_s": self.touchdown_ocp_s}


def replay_landing(result: OcpResult, loss=None, settle_s: float = 0.5) -> dict:
    """Simulate a jump-and-land solution (feedforward + PD, event-triggered landing).

    `loss` None: the OCP's own paw, the near-rigid one for a rigid-paw push (the default of
    `jump_and_land`; its landing is rigid either way), the simulator's compliant paw otherwise.
    """
    from trajopt.ocp.transcription import problem_robot
    from trajopt.sim.simulator import SimOptions, Simulator

    p, traj = result.problem, result.trajectory
    if p.landing is None:
        raise ValueError("replay_landing needs a jump-and-land result (a Landing phase)")
    robot = problem_robot(p)
    if loss is None:
        loss = loss_model_for(p)
        loss = near_rigid_paw(loss) if p.paw_contact == "rigid" else loss
    sim = Simulator(robot, loss, p.gravity_m_s2, SimOptions(contact_substeps=4))
    q0 = preloaded_start(result, robot, loss)
    ctrl = OcpLandingReplay(result)
    duration = float(traj.t[-1]) + settle_s
    sim_traj = sim.run(ctrl, q0, duration_s=duration, full_series=False)
    iz = robot.idx_q("base_z")
    return {
        "sim_apex_body_height_m": sim_traj.metrics.get("apex_body_height_m"),
        "ocp_touchdown_s": ctrl.touchdown_ocp_s,
        "sim_touchdown_s": ctrl.touchdown_sim_s,
        "ocp_rest_body_height_m": float(traj.q[-1, iz]),
        "sim_final_body_height_m": float(sim_traj.q[-1, iz]),
        "sim_final_max_speed": float(np.max(np.abs(sim_traj.v[-1]))),
        "sim_final_body_speed_m_s": float(abs(sim_traj.v[-1, robot.idx_v("base_z")])),
        "sim_peak_torque_nm": float(np.max(np.abs(sim_traj.series["tau"]))),
        "sim_max_penetration_m": sim_traj.metrics.get("max_penetration_m"),
        "trajectory": sim_traj,
    }
