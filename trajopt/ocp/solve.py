"""Solve a `JumpProblem` with IPOPT and return the result as a shared `Trajectory`.

Before solving, :func:`check_statics` asks whether the motors can hold the robot at all under
the torque limit (an infeasible request gets an explanation, not an IPOPT failure). After
solving, the reported metrics are recomputed with Pinocchio from the solution (independent of
the CasADi twin that built the NLP). A solve that did not converge is returned with its status
and `success = False`; :meth:`OcpResult.save` refuses to save it as a result.

A closed-form flight (`Flight(knots=0)`) is appended to the trajectory as samples from lift-off
to touchdown (:func:`trajopt.ocp.objectives.ballistic_flight`: COM exactly ballistic, the legs'
path an interpolation), marked by the phase `flight`, the series `flight_interpolated` and the
metadata `flight_interpolated` / `flight_interpolation` (the rule); the metrics are those of
the closed form, except that a body free in pitch has its apex, paw clearance and distance
from the sampled, pitching flight (the level closed form's kept as `unpitched_*`); the flight
samples carry no torques (NaN: not planned).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
from scipy.optimize import linprog

from trajopt.dynamics.forces import spring_generalized_force_numeric
from trajopt.model.convention import NOMINAL_THETA
from trajopt.model.olympus import params_dict
from trajopt.ocp.problem import JumpProblem
from trajopt.ocp.transcription import JumpTranscription, standing_q
from trajopt.paths import trajectory_base
from trajopt.trajectory import Trajectory, provenance

SCHEMES = {
    "implicit-euler": (
        "implicit-euler: q piecewise linear between knots, v and tau piecewise constant, "
        "the value at knot k acting on (t[k-1], t[k]]; tau[0] is the static holding torque"
    ),
    "rattle": (
        "rattle (stance): q piecewise linear between knots (chord velocities), v at knots the "
        "mean of the adjacent chords (weighted by the opposite steps where the step changes), "
        "tau[k] acting on [t[k] - h/2, t[k] + h/2] within the stance; the static holding "
        "torque is metrics initial_holding_torque_nm; later phases implicit-euler"
    ),
}


class InfeasibleRequest(ValueError):
    """The request cannot be met whatever the trajectory (e.g. motors too weak to stand)."""


@dataclass
class StaticsReport:
    """Smallest max motor torque that holds the robot still at each squat angle (Nm)."""

    theta_deg: np.ndarray
    holding_torque_nm: np.ndarray
    torque_limit_nm: float

    @property
    def holdable(self) -> np.ndarray:
        return self.holding_torque_nm <= self.torque_limit_nm + 1e-9

    def deepest_holdable_deg(self) -> float | None:
        ok = self.theta_deg[self.holdable]
        return float(ok.max()) if ok.size else None


def holding_torque(fns, q: np.ndarray, friction_coefficient: float) -> float:
    """Least max |motor torque| holding `q` at rest with the paws on the ground (LP, Pinocchio).

    Uses the base_z and leg rows of the statics (the planar base_x/pitch rows only ask for the
    paw under the COM, which the OCP arranges by itself).
    """
    model, data = fns.model, fns.data
    robot = fns.robot
    nv = model.nv
    gravity = pin.computeGeneralizedGravity(model, data, q)
    spring = sum(
        (spring_generalized_force_numeric(model, data, q, None, s) for s in robot.springs),
        np.zeros(nv),
    )
    b = gravity - spring
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    jc = np.asarray(fns.closure_jacobian(q))
    cols = [fns.selection.T, jc.T]
    for frame in fns.paw_frames:
        jp = pin.getFrameJacobian(model, data, model.getFrameId(frame), lwa)[:3]
        cols.append(jp[[0, 2]].T)
    a = np.hstack(cols)
    rows = [
        i
        for i in range(nv)
        if i not in (fns.base_idx.get("base_x"), fns.base_idx.get("base_pitch"))
    ]
    a, b = a[rows], b[rows]
    na, nc, nf = fns.na, fns.nc, 2 * fns.n_paws
    n = na + nc + nf + 1  # last: the max torque t
    cost = np.zeros(n)
    cost[-1] = 1.0
    a_eq = np.hstack([a, np.zeros((a.shape[0], 1))])
    a_ub, b_ub = [], []
    for i in range(na):
        for s in (1.0, -1.0):
            row = np.zeros(n)
            row[i], row[-1] = s, -1.0
            a_ub.append(row)
            b_ub.append(0.0)
    mu = friction_coefficient
    for p in range(fns.n_paws):
        ix, iz = na + nc + 2 * p, na + nc + 2 * p + 1
        for s in (1.0, -1.0):
            row = np.zeros(n)
            row[ix], row[iz] = s, -mu
            a_ub.append(row)
            b_ub.append(0.0)
        row = np.zeros(n)
        row[iz] = -1.0
        a_ub.append(row)
        b_ub.append(0.0)
    res = linprog(
        cost, A_ub=np.array(a_ub), b_ub=b_ub, A_eq=a_eq, b_eq=b, bounds=[(None, None)] * n
    )
    return float(res.x[-1]) if res.status == 0 else math.inf


def check_statics(transcription: JumpTranscription, n_angles: int = 12) -> StaticsReport:
    """Holding torque from the nominal posture to the squat limit; raise if nothing is holdable."""
    p, fns = transcription.problem, transcription.numeric_fns
    lim = p.limits
    thetas = np.linspace(NOMINAL_THETA, lim.squat_rad, n_angles)
    need = np.array(
        [
            holding_torque(fns, standing_q(transcription.robot, fns, th), lim.friction_coefficient)
            for th in thetas
        ]
    )
    report = StaticsReport(np.degrees(thetas), need, lim.torque_limit_nm)
    if not report.holdable.any():
        raise InfeasibleRequest(
            f"the motors cannot lift the robot: holding it still needs at least "
            f"{need.min():.2f} Nm per motor (at theta = {np.degrees(thetas[need.argmin()]):.1f} "
            f"deg, {fns.total_mass_kg:.2f} kg in {p.gravity_m_s2:.2f} m/s^2) but "
            f"torque_limit_nm = {lim.torque_limit_nm:g}; raise --torque-limit above "
            f"{need.min():.2f} Nm or lower the gravity"
        )
    return report


@dataclass
class OcpResult:
    """The solved (or failed) problem: status, statistics, metrics and the trajectory."""

    problem: JumpProblem
    status: str
    success: bool
    iterations: int
    solve_time_s: float
    build_time_s: float
    stats: dict
    metrics: dict
    trajectory: Trajectory
    raw: dict = field(default_factory=dict)  # x, lam_g: for warm starts
    statics: StaticsReport | None = None

    def save(self, path: str | Path) -> Path:
        """Save the trajectory (npz + json) and the raw solution (for warm starts)."""
        if not self.success:
            raise RuntimeError(
                f"refusing to save a failed solve as a result (status {self.status!r})"
            )
        npz = self.trajectory.save(path)
        np.savez_compressed(npz.with_name(npz.stem + ".warm.npz"), **self.raw)
        return npz

    def summary(self) -> dict:
        out = {
            "status": self.status,
            "success": self.success,
            "iterations": self.iterations,
            "solve_time_s": self.solve_time_s,
        }
        out.update(self.metrics)
        return out


def load_warm_start(path: str | Path) -> dict[str, np.ndarray]:
    """Raw NLP values saved next to a result (`NAME.warm.npz`), finite (a NaN or inf start
    is refused here, naming the file, before CasADi sees it)."""
    base = trajectory_base(path)
    if base.name.endswith(".warm"):
        base = base.with_name(base.name[: -len(".warm")])
    warm = base.with_name(base.name + ".warm.npz")
    if not warm.is_file():
        raise FileNotFoundError(f"{warm}: no warm-start file next to {path}")
    try:
        with np.load(warm, allow_pickle=False) as data:
            raw = {k: data[k] for k in data.files}
    except Exception as exc:  # a truncated zip, a text file, pickled objects
        raise ValueError(f"{warm}: not a readable warm-start .npz ({type(exc).__name__})") from None
    for k, arr in raw.items():
        if not np.issubdtype(arr.dtype, np.number) or not np.all(np.isfinite(arr)):
            raise ValueError(f"{warm}: warm-start array {k!r} is not finite numbers")
    return raw


def fixed_design_warm_start(raw: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A co-design solution's primal values as the warm start of the fixed-design problem at
    its optimal design (the co-design NLP is that problem plus the design variables and the
    design-dependent nominal posture)."""
    if "design_only_x" not in raw:
        raise ValueError("not a co-design solution (no design_only_x entry)")
    return {"x": np.delete(raw["x"], raw["design_only_x"])}


LANDING_MUMPS_PIVTOL = 1e-4  # see solve()
LANDING_ACCEPTABLE_ITER = 5  # (IPOPT's default: 15)
LEAN_MUMPS_PIVOT_ORDER = 2  # AMF, for stances with a lean (see solve())
LEAN_BARRIER_TOL_FACTOR = 0.3  # the closed-form flight free in pitch (see solve())


def ipopt_options(max_iter: int = 2000, verbose: bool = False) -> dict:
    return {
        "print_level": 5 if verbose else 0,
        "max_iter": int(max_iter),
        "tol": 1e-8,
        "acceptable_tol": 1e-6,
        "linear_solver": "mumps",
        "mu_strategy": "monotone",
        "sb": "yes",
    }


def plugin_options(verbose: bool = False) -> dict:
    """CasADi's options for its IPOPT plugin: the NLP expanded to SX, its timings recorded."""
    return {"expand": True, "print_time": verbose, "record_time": True}


def run_ipopt(opti: ca.Opti):
    """Solve `opti` (its solver set): (solution, or the last iterate if IPOPT failed; stats;
    IPOPT's return status; success, which only a converged status is)."""
    try:
        sol = opti.solve()
    except RuntimeError as exc:
        sol, failure = opti.debug, exc
    else:
        failure = None
    try:
        stats = opti.stats()
    except RuntimeError:  # IPOPT never ran: the reason is the solve's own error
        why = str(failure).strip().splitlines()[-1] if failure else "no statistics"
        raise RuntimeError(f"IPOPT did not start: {why}") from None
    status = str(stats.get("return_status", "unknown"))
    success = bool(stats.get("success", False)) and status in (
        "Solve_Succeeded",
        "Solved_To_Acceptable_Level",
    )
    return sol, stats, status, success


def solve(
    problem: JumpProblem,
    warm_start: dict[str, np.ndarray] | None = None,
    max_iter: int = 2000,
    verbose: bool = False,
    check: bool = True,
    flight_seed: OcpResult | None = None,
    lean_seed: OcpResult | None = None,
) -> OcpResult:
    """Transcribe, check statics, solve with IPOPT (MUMPS) and extract the result.

    `warm_start`: raw values of a solution of the same NLP; `flight_seed`: a solution of the
    same problem with the closed-form flight (`library.closed_form_twin`), the start of its
    transcribed flight and landing (`JumpTranscription.set_flight_seed`); `lean_seed`: a
    solution of the same problem at another lean resolution, warm-starting this one
    (`JumpTranscription.lean_refined_x`)."""
    t0 = time.perf_counter()
    tr = JumpTranscription(problem)
    statics = check_statics(tr) if check else None
    if sum(x is not None for x in (warm_start, flight_seed, lean_seed)) > 1:
        raise ValueError("pass one of warm_start, flight_seed and lean_seed")
    if lean_seed is not None:
        warm_start = {"x": tr.lean_refined_x(lean_seed)}
    if flight_seed is not None:
        tr.set_initial_guess()
        tr.set_flight_seed(flight_seed)
    elif warm_start is not None:
        try:
            tr.set_warm_start(warm_start)
        except RuntimeError as exc:
            raise ValueError(f"warm start does not fit this problem: {exc}") from None
    else:
        tr.set_initial_guess()
    options = ipopt_options(max_iter, verbose)
    if problem.landing is not None:
        # Set when the rest knot still carried dependent rows (see transcription: the landing),
        # which made the KKT matrices singular: with MUMPS's default pivot tolerance (1e-6) it
        # kept reallocating its memory, and IPOPT crawled through the flat valley of the flight
        # and landing motions long after the apex had converged (hence the shorter
        # acceptable_iter). Without those rows IPOPT's defaults solve too, a little slower; the
        # jump-and-land study (problems/jump_and_land.py -> results/ocp/jump_and_land.md)
        # records the iterations and solve time with these settings.
        options["mumps_pivtol"] = LANDING_MUMPS_PIVTOL
        options["acceptable_iter"] = LANDING_ACCEPTABLE_ITER
    plugin = plugin_options(verbose)
    if problem.stance.lean_knots:
        # A lean's KKT matrices (thousands of variables, equalities and inequalities free in
        # pitch) dominate its solves. Against IPOPT's monotone barrier solved to 0.3 x mu and
        # MUMPS's defaults, each of these made the transcribed forward jumps faster, at the
        # same optima:
        # - the variables' bounds handed to IPOPT as bounds (`detect_simple_bounds`: fewer
        #   general inequalities, so a smaller KKT system, and fewer iterations);
        # - MUMPS's AMF ordering (it factorises these matrices faster than METIS or SCOTCH)
        #   without its permuting scaling;
        # - the adaptive barrier, never monotone (fewer iterations).
        # The closed-form flight free in pitch keeps MUMPS's AMF ordering alone and IPOPT's
        # monotone barrier, each barrier problem of a cold solve solved to 0.3 x mu (from the
        # closed-form guess IPOPT otherwise settles on a small hop at mu ~ 0.1-0.02 and grows
        # the jump in many short steps near the bounds). With the simple bounds and without the
        # permuting scaling it was no faster, and the adaptive barrier stepped into NaNs of
        # its touchdown formula. The forward study (problems/forward_jump.py ->
        # results/ocp/forward_jump.md) and benchmarks/bench_ocp.py (-> results/benchmarks.md)
        # record the iterations and solve times with these settings.
        options["mumps_pivot_order"] = LEAN_MUMPS_PIVOT_ORDER
        if problem.flight.closed_form and not problem.lock_pitch:
            if warm_start is None:
                options["barrier_tol_factor"] = LEAN_BARRIER_TOL_FACTOR
        else:
            plugin["detect_simple_bounds"] = True
            options.update(
                mumps_permuting_scaling=0,
                mu_strategy="adaptive",
                adaptive_mu_globalization="never-monotone-mode",
            )
    if warm_start is not None:  # start close to the solution: small barrier, no bound push
        options.update(
            warm_start_init_point="yes",
            mu_init=1e-6,
            warm_start_bound_push=1e-9,
            warm_start_mult_bound_push=1e-9,
            warm_start_slack_bound_push=1e-9,
        )
    tr.opti.solver("ipopt", plugin, options)
    build_time = time.perf_counter() - t0
    sol, stats, status, success = run_ipopt(tr.opti)
    solve_time = float(stats.get("t_wall_total", math.nan))
    result = extract(tr, sol, status, success, stats, solve_time, build_time)
    result.statics = statics
    return result


def solve_continuation(
    stages: tuple[JumpProblem, ...], max_iter: int = 2000, verbose: bool = False
) -> OcpResult:
    """Solve `stages` in turn, each from the previous stage's solution (a failed stage hands
    on nothing: the next starts cold); returns the last stage's result, its `solve_time_s` and
    `iterations` the sums over the stages (the cost of the answer) and metrics `continuation`
    the stages' status, iterations and time."""
    start, record, total, iterations, previous = None, [], 0.0, 0, None
    for stage in stages:
        seeds_flight = (
            previous is not None
            and previous.success
            and previous.problem.flight.closed_form
            and not stage.flight.closed_form
        )
        refines_lean = (
            previous is not None
            and previous.success
            and previous.problem.stance.lean_knots != stage.stance.lean_knots
        )
        if seeds_flight:  # the same problem, its flight transcribed: seeded by the closed form
            result = solve(stage, max_iter=max_iter, verbose=verbose, flight_seed=previous)
        elif refines_lean:  # the same problem, its lean resolved finer
            result = solve(stage, max_iter=max_iter, verbose=verbose, lean_seed=previous)
        else:
            result = solve(stage, warm_start=start, max_iter=max_iter, verbose=verbose)
        previous = result
        total += result.solve_time_s
        iterations += result.iterations
        record.append(
            {
                "status": result.status,
                "iterations": result.iterations,
                "time_s": result.solve_time_s,
            }
        )
        start = result.raw if result.success else None
    result.solve_time_s, result.iterations = total, iterations
    result.metrics["continuation"] = record
    result.trajectory.metrics["continuation"] = record
    return result


def _timing(stats: dict) -> dict:
    keys = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")
    out = {f"t_wall_{k}_s": float(stats.get(f"t_wall_{k}", 0.0)) for k in keys}
    total = float(stats.get("t_wall_total", math.nan))
    evals = sum(out.values())
    out["t_wall_total_s"] = total
    out["t_wall_function_evaluation_s"] = evals
    out["t_wall_solver_s"] = total - evals  # linear algebra (MUMPS) and IPOPT itself
    out["iterations"] = int(stats.get("iter_count", -1))
    return out


def _jsonable_problem(problem: JumpProblem) -> dict:
    out = {}
    for name in problem.__dataclass_fields__:
        value = getattr(problem, name)
        if name == "robot":
            value = params_dict(value)
        elif name == "phases":
            value = [{"type": type(ph).__name__, **asdict(ph)} for ph in value]
        elif is_dataclass(value):
            value = asdict(value)
        out[name] = value
    return out


def extract(tr: JumpTranscription, sol, status, success, stats, solve_time, build_time):
    """Trajectory, metrics (recomputed with Pinocchio) and raw values from an Opti solution."""
    from trajopt.ocp.objectives import (
        ballistic_flight,
        flight_metrics,
        pitched_flight_metrics,
        transcribed_flight_metrics,
    )

    value = sol.value
    p, robot, f = tr.solved_design(value)
    ts, qs, vs, taus, forces, lams, labels = [], [], [], [], [], [], []
    phases, t_start = [], 0.0
    for ph in tr.phases:
        n = ph.knots
        dur = float(value(ph.duration))
        if "steps" in ph.extras:  # a lean, then the push: two steps
            steps = np.atleast_1d(np.asarray(value(ph.steps), dtype=float).ravel())
            tk = t_start + np.concatenate([[0.0], np.cumsum(steps)])
        else:
            tk = t_start + np.linspace(0.0, dur, n + 1)
        q = np.atleast_2d(value(ph.q)).reshape(f.nq, n + 1)
        v = np.atleast_2d(value(ph.v)).reshape(f.nv, n + 1)
        m = n + 1 if ph.extras.get("scheme") == "rattle" else n  # knot vs interval values
        tau = np.atleast_2d(value(ph.tau)).reshape(f.na, m)
        lam = np.atleast_2d(value(ph.lam)).reshape(f.nc, m) if f.nc else np.zeros((0, m))
        force = (
            np.atleast_2d(value(ph.force)).reshape(2 * f.n_paws, m)
            if ph.force is not None
            else np.zeros((2 * f.n_paws, m))
        )
        first = 0 if not ts else 1
        if ph.kind == "landing":
            first = 0  # keep the touchdown knot twice: v- (flight) then v+ (after the impact)
        if ph.kind == "flight" and ph.extras.get("scheme") == "rattle":
            first = 0  # and a RATTLE flight's take-off knot: the flight's own torque acts on
            # its first half cell, the stance's on the stance's last
        tau_full = np.zeros((f.nv, n + 1))
        tau_full[:, n + 1 - m :] = f.selection.T @ tau
        force_full = np.zeros((2 * f.n_paws, n + 1))
        force_full[:, n + 1 - m :] = force
        lam_full = np.zeros((f.nc, n + 1))
        lam_full[:, n + 1 - m :] = lam
        if ph.kind == "stance" and m == n:  # implicit Euler: knot 0 holds the static values
            tau_full[:, 0] = f.selection.T @ np.atleast_1d(value(tr.expr["initial_tau"]))
            force_full[:, 0] = np.atleast_1d(value(tr.expr["initial_force"]))
        ts.append(tk[first:])
        qs.append(q[:, first:])
        vs.append(v[:, first:])
        taus.append(tau_full[:, first:])
        forces.append(force_full[:, first:])
        lams.append(lam_full[:, first:])
        labels += [ph.name] * (n + 1 - first)
        phases.append((ph.name, t_start, t_start + dur))
        t_start += dur
    t = np.concatenate(ts)
    q = np.hstack(qs).T
    v = np.hstack(vs).T
    tau = np.hstack(taus).T
    f2 = np.hstack(forces).T
    contact = np.zeros((t.size, f.n_paws, 3))
    contact[:, :, 0], contact[:, :, 2] = f2[:, 0::2], f2[:, 1::2]
    series = {
        "tau": tau,
        "contact_force": contact,
        "closure_force": np.hstack(lams).T,
        "phase_index": np.array([[ph.name for ph in tr.phases].index(x) for x in labels]),
    }
    stance = tr.phases[0]
    n_s = stance.knots
    q_to, v_to = q[n_s], v[n_s]
    q_apex_key = next((k for k in ("q_apex_free", "q_apex_nominal") if k in tr.expr), None)
    q_apex = np.asarray(value(tr.expr[q_apex_key])).ravel() if q_apex_key else tr.q_nominal_rel
    metrics = flight_metrics(f, p, q[0], q_to, v_to, q_apex)
    metrics.update(
        initial_holding_torque_nm=np.atleast_1d(value(tr.expr["initial_tau"])).tolist(),
        initial_normal_force_n=float(np.sum(np.atleast_1d(value(tr.expr["initial_force"]))[1::2])),
        **(
            {
                "rest_holding_torque_nm": np.atleast_1d(value(tr.expr["rest_tau"])).tolist(),
                "rest_contact_force_n": np.atleast_1d(value(tr.expr["rest_force"])).tolist(),
            }
            if "rest_tau" in tr.expr
            else {}
        ),
        paw_contact=p.paw_contact,
        stance_max_step_s=tr.phases[0].extras.get("max_step_s"),
        # the compliant paw's step bound caps the stance at knots x max step: where the
        # optimum sits on it, the knots (not the robot) limit the push: raise them
        stance_step_bound_active=bool(
            stance.extras.get("max_step_s") is not None
            and float(value(stance.extras.get("push_duration", stance.duration)))
            >= p.stance.push_knots * stance.extras["max_step_s"] * (1.0 - 1e-4)
        ),
        initial_paw_penetration_m=(
            float(np.max(np.atleast_1d(value(tr.expr["initial_penetration"]))))
            if "initial_penetration" in tr.expr
            else 0.0
        ),
        stance_duration_s=phases[0][2] - phases[0][1],
        lean_duration_s=(
            float(value(stance.extras["lean_duration"])) if p.stance.lean_knots else 0.0
        ),
        nlp_apex_body_height_m=float(value(tr.expr["apex_body_height"])),
        objective=float(value(tr.expr["goal"])),
        electrical_energy_j=float(value(tr.expr["electrical_energy"])),
        peak_motor_speed_rad_s=float(np.max(np.abs(v[:, [a.idx_v for a in f.actuators]]))),
        peak_torque_nm=float(np.max(np.abs(tau))),
        initial_squat_deg=float(
            np.degrees(0.5 * (q[0, f.motor_idx[0][1]] - q[0, f.motor_idx[0][0]]))
        ),
        takeoff_squat_deg=float(
            np.degrees(0.5 * (q_to[f.motor_idx[0][1]] - q_to[f.motor_idx[0][0]]))
        ),
    )
    if tr.design is not None:
        dv = tr.problem.design_variables
        metrics["design"] = dv.as_dict(np.asarray(value(tr.design)).ravel())
        metrics["initial_design"] = dv.as_dict(dv.values(tr.problem.robot))
    for name in ("distance", "flight_time", "pitch_touchdown"):
        if name in tr.expr:
            metrics[f"nlp_{name}"] = float(value(tr.expr[name]))
    events = {"liftoff": phases[0][2], "apex": phases[0][2] + metrics["time_to_apex_s"]}
    if tr.problem.landing is not None:
        events["touchdown"] = phases[1][2]
        events["rest"] = phases[2][2]
    interpolated = np.zeros(t.size, dtype=bool)
    flight_info = None
    if p.flight.closed_form:  # metrics above are the closed form's; this samples it
        fl = ballistic_flight(f, q_to, v_to, q_apex)
        if "base_pitch" in f.base_idx:  # a pitching body: its apex and distance as sampled
            for key, pitched in pitched_flight_metrics(f, q[0], fl).items():
                metrics[f"unpitched_{key}"] = metrics[key]
                metrics[key] = pitched
        t_lo = phases[0][2]
        n_fl = fl.t.size
        t, q, v = np.concatenate([t, t_lo + fl.t]), np.vstack([q, fl.q]), np.vstack([v, fl.v])
        unplanned = {"tau": np.nan, "contact_force": 0.0, "closure_force": np.nan}
        for name, fill in unplanned.items():
            arr = series[name]
            series[name] = np.concatenate([arr, np.full((n_fl, *arr.shape[1:]), fill)])
        series["phase_index"] = np.concatenate(
            [series["phase_index"], np.full(n_fl, len(tr.phases))]
        )
        interpolated = np.concatenate([interpolated, np.ones(n_fl, dtype=bool)])
        phases.append((p.flight.name, t_lo, t_lo + fl.touchdown_s))
        events["touchdown"] = t_lo + fl.touchdown_s
        flight_info = {
            "rule": fl.rule,
            "rate_hz": fl.rate_hz,
            "blend_s": fl.blend_s,
            "first_sample": int(t.size - n_fl),
            "samples": int(n_fl),
            "touchdown_s": t_lo + fl.touchdown_s,
            "min_paw_clearance_to_apex_m": fl.min_paw_clearance_m,
            "unplanned_series": "tau and closure_force are NaN, contact_force zero",
        }
    elif p.landing is None:  # a transcribed flight to touchdown: its own apex and distance
        k = p.flight_rows  # the flight's own rows (its take-off knot repeated)
        fl = transcribed_flight_metrics(f, q[0], t[k], q[k], v[k])
        for key, val in fl.items():
            if key in metrics:  # what the closed form would say, for comparison
                metrics[f"closed_form_{key}"] = metrics[key]
            metrics[key] = val
        events["apex"] = float(t[n_s]) + fl["body_apex_time_s"]
        events["touchdown"] = phases[1][2]
    series["flight_interpolated"] = interpolated
    timing = _timing(stats)
    traj = Trajectory(
        t=t,
        q=q,
        v=v,
        series=series,
        phases=phases,
        events=events,
        metrics=dict(metrics),
        metadata=provenance(
            robot.urdf_text,
            source="trajopt.ocp",
            robot=robot.name,
            robot_params=params_dict(p.robot),
            base=robot.base_type,
            gravity_m_s2=p.gravity_m_s2,
            problem=_jsonable_problem(p),
            co_design=None
            if tr.design is None
            else {
                "design_variables": asdict(tr.problem.design_variables),
                "initial_robot_params": params_dict(tr.problem.robot),
                "identification_error": tr.parametric.identification_error,
            },
            scheme=SCHEMES[p.scheme],
            scheme_name=p.scheme,
            losses={
                "source": tr.losses.source,
                "viscous": tr.losses.viscous,
                "coulomb": tr.losses.coulomb,
            },
            solver={
                "name": "ipopt",
                "linear_solver": "mumps",
                "status": status,
                "success": success,
                **timing,
            },
            q_apex=q_apex,
            actuators=[a.name for a in f.actuators],
            flight_interpolated=flight_info is not None,
            flight_interpolation=flight_info,
        ),
    )
    if p.lock_pitch:  # the gantry robot is not the generator's output: keep its URDF
        traj.metadata["urdf_text"] = robot.urdf_text
    raw = {
        "x": np.asarray(value(tr.opti.x)).ravel(),
        "lam_g": np.asarray(value(tr.opti.lam_g)).ravel(),
    }
    if tr.design is not None:
        raw["design_only_x"] = np.asarray(tr.design_only_x, dtype=int)
    return OcpResult(
        problem=p,
        status=status,
        success=success,
        iterations=timing["iterations"],
        solve_time_s=solve_time,
        build_time_s=build_time,
        stats=timing,
        metrics=metrics,
        trajectory=traj,
        raw=raw,
    )


def dense_torque(traj: Trajectory, t: float) -> np.ndarray:
    """The scheme's torque at time t: the value of the knot that ends the interval holding t."""
    k = int(np.searchsorted(traj.t, t, side="left"))
    k = min(max(k, 1), len(traj.t) - 1)
    return traj.series["tau"][k]


__all__ = [
    "InfeasibleRequest",
    "OcpResult",
    "SCHEMES",
    "StaticsReport",
    "check_statics",
    "dense_torque",
    "fixed_design_warm_start",
    "holding_torque",
    "load_warm_start",
    "solve",
]
