"""One jump NLP, four solver backends: IPOPT (MUMPS), FATROP, and both on CasADi-generated C.

FATROP exploits the stage structure of an optimal control problem (a Riccati recursion instead
of a sparse LDL^T of the whole KKT system), but it needs the variables in stage order
x0, u0, x1, u1, ..., xN(, uN) and every stage coupled to the next only by gap-closing
constraints x_{k+1} - F(x_k, u_k) = 0. `trajopt.ocp.transcription` declares whole-phase
matrices (all q, then all chords, ...) and one duration for the whole stance, so this module
writes the *same* vertical-jump NLP stage by stage: the duration T and the paw anchor become
states copied from stage to stage, and the values a stage needs from the one before (the
previous chord for RATTLE's mid-knot velocity and acceleration, the previous torque for the
smoothing term) are states too. The limits (posture, torque, torque-speed), friction cone, paw
anchor, initial statics and closed-form flight are written by the transcription's own builders
(public functions of an `NlpContext`) into this module's Opti; the dynamics balances and closures by this module on the same
`RobotFunctions`. The closures and paw anchor of knot k+1 are written in stage k, as functions
of (x_k, u_k), so FATROP's Riccati recursion has no state-only equality to push back a stage.
Tests compare the optima with `trajopt.ocp.solve.solve`.

RATTLE stance (the project's default, `scheme="rattle"`), knots k = 0..N:

    x_k = (q_k, u_{k-1}, T, anchor, tau_{k-1}/limit)   (u_{-1}, tau_{-1} absent at k = 0)
    w_k = (u_k, tau_k, lam_k, f_k)   with u_N := v_end, the take-off velocity
          [+ the static holding (tau, lam, f) at k = 0]
    q_{k+1} = q_k + (T / N) u_k; u_{k-1} -> u_k; T, anchor constant; tau_{k-1} -> tau_k

and at knot k the transcription's balance: a RATTLE half step from rest at k = 0, the
Stormer-Verlet balance rnea(q_k, (u_{k-1} + u_k) / 2, (u_k - u_{k-1}) / h) = forces at the
interior knots, and at k = N the half step to v_end with J_c v_end = 0, J_paw v_end = 0.

Implicit Euler (`scheme="implicit-euler"`), intervals k = 0..N-1:

    x_k = (q_k, v_k, T, anchor, tau_{k-1}/limit),  w_k = (v_{k+1}, tau, lam, f)_k [+ statics]
    q_{k+1} = q_k + (T / N) v_{k+1}, v_{k+1} = w_k.v

The NLP is written in whatever order is convenient and then permuted into stage order
(`StageLayout`: each variable block and constraint row is tagged with its stage), expanded to
SX, and FATROP gets the stage dimensions explicitly (`structure_detection="manual"`: N, nx,
nu, ng per stage, the rows of a stage ordered gap-closing then path), which also works for the
compiled NLP (CasADi's "auto" detection fails on a plain nlpsol).

Supported: `library.vertical_jump` problems on the rail (Stance + closed-form Flight, the
nominal or a free apex posture, body-apex or paw-clearance objective).

Compiled backends: the NLP's functions (objective, constraints, their derivatives and the
Lagrangian Hessian) are generated as C by CasADi, compiled once with gcc (COMPILE_FLAGS) into a
cache directory keyed by the hash of the generated source, and loaded back as the solver's
NLP. The expanded NLP is megabytes of C, so a first compilation is slow (benchmarks/bench_backends.py
reports it as `compile_s`); later runs load the cached library.
"""

from __future__ import annotations

import shutil
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from trajopt.codegen import CACHE_DIR, COMPILE_FLAGS, NotCompiled, compile_c  # noqa: F401
from trajopt.codegen import generate as _generate
from trajopt.ocp.problem import JumpProblem
from trajopt.ocp.solve import ipopt_options
from trajopt.ocp.transcription import JumpTranscription
from trajopt.ocp.transcription.contact import (
    contact_cone,
    min_normal_force_n,
    paw_anchor,
    paw_plane_jacobian,
    static_equilibrium,
)
from trajopt.ocp.transcription.flight import closed_form_flight
from trajopt.ocp.transcription.limits import posture_limits, torque_limits

BACKENDS = ("ipopt", "fatrop", "ipopt-codegen", "fatrop-codegen")
OBJECTIVES = ("body-apex", "paw-clearance")


class StageLayout:
    """Which stage each block of Opti variables and each constraint row belongs to.

    Variables are tagged "x" (state) or "u" (control), rows "gap" (x_{k+1} - F(x_k, u_k),
    written in the order of x_{k+1}) or "path"; `permutation()` gives the stage order.
    """

    def __init__(self, opti: ca.Opti) -> None:
        self.opti = opti
        self.variables: list[tuple[int, str, int, int]] = []
        self.rows: list[tuple[int, str, int, int]] = []

    def declared(self) -> int:
        """Scalar variables declared so far (Opti's x is in declaration order; `opti.nx`
        only counts variables already used in a constraint)."""
        adv = self.opti.advanced
        return sum(s.numel() for s in adv.symvar() if adv.get_meta(s).type == ca.OPTI_VAR)

    @contextmanager
    def declaring(self, stage: int, part: str):
        start = self.declared()
        yield
        self.variables.append((stage, part, start, self.declared()))

    @contextmanager
    def writing(self, stage: int, kind: str):
        start = self.opti.ng
        yield
        self.rows.append((stage, kind, start, self.opti.ng))

    def permutation(self) -> tuple[np.ndarray, np.ndarray, dict]:
        """(x order, g order, FATROP's N/nx/nu/ng): stage order of the variables and rows."""
        stages = 1 + max(s for s, *_ in self.variables)

        def gather(blocks, keys):
            idx, sizes = [], {}
            for key in keys:
                for s, part, a, b in blocks:
                    if (s, part) == key:
                        idx.extend(range(a, b))
                        sizes[key] = sizes.get(key, 0) + b - a
            return idx, sizes

        order = [(k, p) for k in range(stages) for p in ("x", "u")]
        x_idx, x_sizes = gather(self.variables, order)
        g_idx, g_sizes = gather(self.rows, [(k, p) for k in range(stages) for p in ("gap", "path")])
        if sorted(x_idx) != list(range(self.opti.nx)) or sorted(g_idx) != list(range(self.opti.ng)):
            raise RuntimeError("a variable or constraint row of the stage-wise NLP has no stage")
        nx = [x_sizes.get((k, "x"), 0) for k in range(stages)]
        for k in range(stages - 1):
            if g_sizes.get((k, "gap"), 0) != nx[k + 1]:
                raise RuntimeError(f"stage {k}: the gap-closing rows do not match x_{k + 1}")
        structure = {
            "N": stages - 1,
            "nx": nx,
            "nu": [x_sizes.get((k, "u"), 0) for k in range(stages)],
            "ng": [g_sizes.get((k, "path"), 0) for k in range(stages)],
        }
        return np.array(x_idx), np.array(g_idx), structure


@dataclass
class JumpNlp:
    """A jump NLP for the backends: an Opti stack and the order in which the solver sees its
    variables and rows (stage order, with FATROP's `structure`, for `build_stagewise`; Opti's
    own order and no structure for `transcription_nlp`)."""

    problem: JumpProblem
    opti: ca.Opti
    body_apex: ca.MX
    stance_duration: ca.MX
    objective: ca.MX
    x_order: np.ndarray
    g_order: np.ndarray
    structure: dict = field(default_factory=dict)  # FATROP's N, nx, nu, ng
    _expanded: dict | None = field(default=None, repr=False)

    def expanded(self) -> dict:
        """The NLP as SX expressions in stage order, with its bounds and initial guess
        (built once: the Opti stack is not changed after `build_stagewise`)."""
        if self._expanded is None:
            self._expanded = self._expand()
        return self._expanded

    def _expand(self) -> dict:
        opti = self.opti
        fun = ca.Function("nlp", [opti.x], [opti.f, opti.g]).expand()
        x = ca.SX.sym("x", opti.nx)
        x_opti = x[np.argsort(self.x_order).tolist()]  # x[j] is opti.x[x_order[j]]
        f, g = fun(x_opti)
        metrics = ca.Function("metrics", [opti.x], [self.body_apex, self.stance_duration])
        g_rows = self.g_order
        return {
            "nlp": {"x": x, "f": f, "g": g[g_rows]},
            "lbg": np.asarray(opti.value(opti.lbg)).ravel()[g_rows],
            "ubg": np.asarray(opti.value(opti.ubg)).ravel()[g_rows],
            "x0": np.asarray(opti.value(opti.x, opti.initial())).ravel()[self.x_order],
            "metrics": ca.Function("metrics_staged", [x], metrics(x_opti)).expand(),
        }


@dataclass
class BackendResult:
    """One solve: status, iterations, wall time of the solve (not the build), optimum."""

    backend: str
    status: str
    success: bool
    iterations: int
    solve_time_s: float
    build_time_s: float
    objective: float
    apex_body_height_m: float
    stance_duration_s: float
    x: np.ndarray
    compile_time_s: float = 0.0


def rigid_paw(problem: JumpProblem) -> JumpProblem:
    """`problem` with the rigid stance paw (the contact this module writes stage-wise;
    `trajopt solve` defaults to the simulator's compliant paw)."""
    return problem.with_(paw_contact="rigid")


def implicit_euler(problem: JumpProblem) -> JumpProblem:
    """`problem` with the implicit-Euler stance scheme (and the rigid paw it is written with)."""
    return problem.with_(scheme="implicit-euler", paw_contact="rigid")


def _check_supported(problem: JumpProblem) -> None:
    if problem.paw_contact != "rigid":
        raise ValueError(
            "the stage-wise NLP writes the rigid stance paw, not the compliant one: pass "
            "rigid_paw(problem)"
        )
    if problem.robot.base != "rail" or len(problem.phases) != 2:
        raise ValueError("the stage-wise NLP covers rail vertical jumps (Stance + Flight)")
    if not problem.flight.closed_form:
        raise ValueError("the stage-wise NLP needs a closed-form flight (Flight(knots=0))")
    if problem.objective not in OBJECTIVES:
        raise ValueError(
            f"the stage-wise NLP maximises one of {OBJECTIVES}, not {problem.objective!r}"
        )


class _StageWriter:
    """Declares the stage variables and writes each stage's rows (see the module docstring)."""

    def __init__(self, problem: JumpProblem) -> None:
        self.problem = problem
        tr = self.tr = JumpTranscription(problem)  # robot, functions, guess
        tr.set_initial_guess()
        stance, init = tr.phases[0], tr.opti.initial()
        value = lambda e: np.asarray(tr.opti.value(e, init), dtype=float)  # noqa: E731
        self.guess = {
            "q": value(stance.q),
            "T": float(value(stance.duration)),
            "tau": value(stance.tau),
            "lam": value(stance.lam),
            "f": value(stance.force),
            "statics": [value(tr.expr[f"initial_{s}"]) for s in ("tau", "lam", "force")],
        }
        if problem.scheme == "rattle":
            chords, v_end = value(stance.extras["chords"]), value(stance.extras["v_end"])
            self.guess["vel"] = np.column_stack([chords, v_end])  # u_0..u_{N-1}, v_end
        else:
            self.guess["v"] = value(stance.v)
        self.opti = ca.Opti()
        self.ctx = tr.ctx.with_opti(self.opti)  # the transcription's builders, into this NLP
        self.expr = {}  # named expressions (the closed-form flight's)
        self.layout = StageLayout(self.opti)
        self.n = problem.stance.knots
        self.smoothing = 0  # sum of squared torque changes (in torque-limit units)

    def state(self, k: int, rattle: bool) -> dict:
        """Declare x_k, components in the order of their gap-closing rows."""
        f, g, opti = self.tr.fns, self.guess, self.opti
        with self.layout.declaring(k, "x"):
            x = {"q": opti.variable(f.nq)}
            if not rattle:
                x["v"] = opti.variable(f.nv)
            elif k:
                x["chord_prev"] = opti.variable(f.nv)
            x["T"] = opti.variable()
            x["anchor"] = opti.variable(f.n_paws)
            if k:
                x["tau_prev"] = opti.variable(f.na)
        opti.set_initial(x["q"], g["q"][:, k])
        opti.set_initial(x["T"], g["T"])
        if "v" in x:
            opti.set_initial(x["v"], g["v"][:, k])
        if "chord_prev" in x:
            opti.set_initial(x["chord_prev"], g["vel"][:, k - 1])
        return x

    def control(self, k: int, vel_guess: np.ndarray) -> dict:
        """Declare w_k: the velocity (chord, take-off or next-knot velocity), tau, lam, f."""
        f, opti, g = self.tr.fns, self.opti, self.guess
        with self.layout.declaring(k, "u"):
            u = {"vel": opti.variable(f.nv), "tau_raw": opti.variable(f.na)}
            u["tau"] = self.problem.limits.torque_limit_nm * u["tau_raw"]
            u["lam"] = f.weight_n * opti.variable(f.nc)
            u["f"] = f.weight_n * opti.variable(2 * f.n_paws)
        opti.set_initial(u["vel"], vel_guess)
        for name in ("tau", "lam", "f"):
            opti.set_initial(u[name], g[name][:, k])
        return u

    def statics(self, q0) -> None:
        """The transcription's initial static equilibrium; its variables belong to w_0."""
        with self.layout.declaring(0, "u"), self.layout.writing(0, "path"):
            statics = static_equilibrium(self.ctx, q0)
        for var, guess in zip(
            (statics.tau, statics.lam, statics.force), self.guess["statics"], strict=True
        ):
            self.opti.set_initial(var, guess)

    def gap(self, k: int, x: dict, u: dict, nxt: dict, q_next) -> None:
        """x_{k+1} - F(x_k, u_k) = 0, row blocks in the order of x_{k+1}'s components."""
        update = {
            "q": q_next,
            "v": u["vel"],
            "chord_prev": u["vel"],
            "T": x["T"],
            "anchor": x["anchor"],
            "tau_prev": u["tau_raw"],
        }
        with self.layout.writing(k, "gap"):
            for name, var in nxt.items():
                self.opti.subject_to(var - update[name] == 0)

    def knot(self, k: int, x: dict, on_manifold, u: dict | None, res, v_knot, lift_off) -> None:
        """Stage k's path rows: duration bounds at k = 0; closures, posture and paw anchor at
        the stage's knot q; with a force `u`: the dynamics residual `res`, torque limits at
        `v_knot`, the friction cone, the normal-force margin (or zero force at lift-off)."""
        ctx, f, p, opti = self.ctx, self.tr.fns, self.problem, self.opti
        with self.layout.writing(k, "path"):
            if k == 0:
                ctx.bounds(p.stance.duration_s[0], x["T"], p.stance.duration_s[1])
            for q in on_manifold:
                if f.nc:
                    opti.subject_to(f.closure(q) == 0)
                paw_anchor(ctx, q, x["anchor"])
            posture_limits(ctx, x["q"])
            if u is None:
                return
            opti.subject_to(res / f.weight_n == 0)
            torque_limits(ctx, u["tau"], v_knot)
            contact_cone(ctx, u["f"])
            if lift_off:
                opti.subject_to(u["f"][1::2] == 0)
            else:  # contact kept with a margin until lift-off
                opti.subject_to(u["f"][1::2] >= min_normal_force_n(ctx))
        if "tau_prev" in x:
            self.smoothing = self.smoothing + ca.sumsqr(u["tau_raw"] - x["tau_prev"])

    def take_off(self, k: int, q_to, v_to, last_u: dict | None) -> None:
        """RATTLE's take-off projection (J_c v = 0, J_paw v = 0) and the closed-form flight."""
        f, opti = self.tr.fns, self.opti
        with self.layout.writing(k, "path"):
            if last_u is not None:
                opti.subject_to(ca.mtimes(paw_plane_jacobian(f, q_to), v_to) == 0)
                if f.nc:
                    opti.subject_to(ca.mtimes(f.closure_jacobian(q_to), v_to) == 0)
            with self.layout.declaring(k, "u"):  # a free apex posture's variables
                q_start = self.first_state["q"]
                self.expr.update(closed_form_flight(self.ctx, q_to, v_to, q_start))
        if "q_apex_free" in self.expr:  # the transcription's guess: the nominal posture
            opti.set_initial(self.expr["q_apex_free"], self.tr.q_nominal_rel)

    def manifold(self, k: int, x: dict, u: dict | None) -> list:
        """Knots whose closures and paw anchor stage k imposes: q_0 at stage 0, and every stage
        the next knot's, q_{k+1} = q_k + h u_k, as a function of (x_k, u_k). The same rows as
        phi(q_{k+1}) = 0 at stage k+1 (the gap row makes them equal), but FATROP's Riccati
        recursion then has no state-only equality to push back a stage (with them at their own
        stage it could pick another, slightly lower local optimum)."""
        out = [x["q"]] if k == 0 else []
        if u is not None and k < self.n:
            out.append(x["q"] + x["T"] / self.n * u["vel"])
        return out

    # -------------------------------------------------------------- schemes
    def rattle(self) -> None:
        f, n = self.tr.fns, self.n
        zero = ca.DM.zeros(f.nv)
        x = self.first_state = self.state(0, rattle=True)
        for k in range(n + 1):
            u = self.control(k, self.guess["vel"][:, k])
            h = x["T"] / n
            if k == 0:
                self.statics(x["q"])
            if k < n:
                nxt = self.state(k + 1, rattle=True)
                self.gap(k, x, u, nxt, x["q"] + h * u["vel"])
            if k == 0:  # half step from rest
                v_knot, acc = zero, u["vel"] / (0.5 * h)
            elif k < n:  # Stormer-Verlet at the interior knots
                v_knot = 0.5 * (x["chord_prev"] + u["vel"])
                acc = (u["vel"] - x["chord_prev"]) / h
            else:  # half step to the take-off velocity
                v_knot, acc = u["vel"], (u["vel"] - x["chord_prev"]) / (0.5 * h)
            res = f.dynamics_residual(x["q"], v_knot, acc, u["tau"], u["lam"], u["f"])
            self.knot(k, x, self.manifold(k, x, u), u, res, v_knot, lift_off=k == n)
            if k == n:
                self.take_off(k, x["q"], u["vel"], u)
            else:
                x = nxt

    def implicit_euler(self) -> None:
        f, n = self.tr.fns, self.n
        x = self.first_state = self.state(0, rattle=False)
        for k in range(n + 1):
            if k == n:
                self.knot(k, x, self.manifold(k, x, None), None, None, None, lift_off=False)
                self.take_off(k, x["q"], x["v"], None)
                break
            u = self.control(k, self.guess["v"][:, k + 1])
            h = x["T"] / n
            if k == 0:
                self.statics(x["q"])
            nxt = self.state(k + 1, rattle=False)
            q_next = x["q"] + h * u["vel"]
            self.gap(k, x, u, nxt, q_next)
            w = u["vel"]
            res = f.dynamics_residual(q_next, w, (w - x["v"]) / h, u["tau"], u["lam"], u["f"])
            with self.layout.writing(k, "path"):
                if k == 0:
                    self.opti.subject_to(x["v"] == 0)
            self.knot(k, x, self.manifold(k, x, u), u, res, w, lift_off=k == n - 1)
            x = nxt


def build_stagewise(problem: JumpProblem) -> JumpNlp:
    """The vertical-jump NLP of `problem` in stage order (see the module docstring)."""
    _check_supported(problem)
    w = _StageWriter(problem)
    if problem.scheme == "rattle":
        w.rattle()
    else:
        w.implicit_euler()
    e = w.expr
    goal = -e["apex_body_height"] if problem.objective == "body-apex" else -e["paw_clearance"]
    objective = goal + problem.regularisation * w.smoothing / w.n
    w.opti.minimize(objective)
    x_order, g_order, structure = w.layout.permutation()
    return JumpNlp(
        problem=problem,
        opti=w.opti,
        body_apex=e["apex_body_height"],
        stance_duration=w.first_state["T"],
        objective=objective,
        x_order=x_order,
        g_order=g_order,
        structure=structure,
    )


def transcription_nlp(problem: JumpProblem) -> JumpNlp:
    """The NLP that `trajopt.ocp.solve.solve` hands to IPOPT (the transcription's Opti stack
    and initial guess, in Opti's order), for the IPOPT backends: its compiled form is the same
    solve on generated C. FATROP needs `build_stagewise`."""
    tr = JumpTranscription(problem)
    tr.set_initial_guess()
    return JumpNlp(
        problem=problem,
        opti=tr.opti,
        body_apex=tr.expr["apex_body_height"],
        stance_duration=tr.phases[0].duration,
        objective=tr.opti.f,
        x_order=np.arange(tr.opti.nx),
        g_order=np.arange(tr.opti.ng),
    )


def compiled_function(fun: ca.Function, allow_compile: bool = True) -> tuple[ca.Function, float]:
    """`fun` as compiled C (CasADi codegen + gcc, cached): (external function, compile s)."""
    source = _generate(lambda fname: fun.generate(fname), f"fn_{fun.name()}")
    try:
        lib, seconds = compile_c(source, f"fn_{fun.name()}", allow_compile)
    finally:
        shutil.rmtree(source.parent, ignore_errors=True)
    return ca.external(fun.name(), str(lib)), seconds


def _compiled_nlp(nlp: dict, solver: str, options: dict, allow_compile: bool) -> tuple[str, float]:
    """Compiled shared library of the NLP's functions (objective, constraints, derivatives)."""
    probe = ca.nlpsol("nlp_probe", solver, nlp, options)
    source = _generate(probe.generate_dependencies, "trajopt_nlp")
    try:
        lib, seconds = compile_c(source, "trajopt_nlp", allow_compile)
    finally:
        shutil.rmtree(source.parent, ignore_errors=True)
    return str(lib), seconds


# Both backends decrease the barrier parameter one step at a time. With the fast monotone
# decrease (IPOPT's and FATROP's default) mu falls from 0.1 to 2e-6 in one iteration once the
# first barrier problem is solved, and the long step that follows decides between local optima
# of this nonconvex NLP that lie close together in apex: the two solvers, whose iterates agree
# closely up to that point, can then part (at its iterate FATROP finds a slight negative
# curvature and regularises the Hessian, IPOPT at its own does not). One step at a time, both
# reach `trajopt solve`'s optimum on the benchmarked grids (benchmarks/bench_backends.py
# compares the optima; not a guarantee).


def ipopt_stage_options(max_iter: int = 2000) -> dict:
    """The project's IPOPT options (`trajopt.ocp.solve.ipopt_options`), one barrier step at
    a time."""
    return {**ipopt_options(max_iter), "mu_allow_fast_monotone_decrease": "no"}


def fatrop_options(max_iter: int = 2000) -> dict:
    """FATROP with IPOPT's tolerance, one barrier step at a time."""
    return {
        "print_level": 0,
        "max_iter": int(max_iter),
        "tol": 1e-8,
        "mu_allow_fast_monotone_decrease": False,
    }


def _result(backend, stats, objective, metrics, x, wall, build) -> BackendResult:
    status = str(stats.get("return_status", "unknown"))
    success = bool(stats.get("success", False))
    return BackendResult(
        backend=backend,
        status=status,
        success=success,
        iterations=int(stats.get("iter_count", -1)),
        solve_time_s=wall,
        build_time_s=build,
        objective=float(objective),
        apex_body_height_m=float(metrics[0]),
        stance_duration_s=float(metrics[1]),
        x=np.asarray(x, dtype=float).ravel(),
    )


def solve_backend(
    nlp: JumpNlp, backend: str, max_iter: int = 2000, allow_compile: bool = True
) -> BackendResult:
    """Solve a jump NLP with one backend (see BACKENDS); raises on unknown names. IPOPT runs
    with `trajopt solve`'s options on the transcription's NLP, one barrier step at a time on the
    stage-wise one (see `ipopt_stage_options`).

    `solve_time_s` is the solver's own wall time (CasADi's t_wall_total: iterations, function
    evaluations and linear algebra); building the solver (and for the compiled backends,
    generating and, on a cache miss, compiling the C code) is `build_time_s`.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend.startswith("fatrop") and not nlp.structure:
        raise ValueError("FATROP needs the stage-wise NLP (build_stagewise), not this one")
    t0 = time.perf_counter()
    e = nlp.expanded()
    if backend.startswith("ipopt"):
        solver_name = "ipopt"
        ipopt = ipopt_stage_options(max_iter) if nlp.structure else ipopt_options(max_iter)
        opts = {"print_time": False, "record_time": True, "ipopt": ipopt}
    else:
        solver_name = "fatrop"
        opts = {
            "structure_detection": "manual",
            **nlp.structure,
            "equality": [bool(lo == hi) for lo, hi in zip(e["lbg"], e["ubg"], strict=True)],
            "print_time": False,
            "record_time": True,
            "fatrop": fatrop_options(max_iter),
        }
    compile_s = 0.0
    if backend.endswith("codegen"):
        lib, compile_s = _compiled_nlp(e["nlp"], solver_name, opts, allow_compile)
        solver = ca.nlpsol(backend.replace("-", "_"), solver_name, lib, opts)
    else:
        solver = ca.nlpsol(backend.replace("-", "_"), solver_name, e["nlp"], opts)
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    sol = solver(x0=e["x0"], lbg=e["lbg"], ubg=e["ubg"])
    wall = time.perf_counter() - t1
    stats = solver.stats()
    x = np.asarray(sol["x"]).ravel()
    result = _result(
        backend, stats, sol["f"], e["metrics"](x), x, float(stats.get("t_wall_total", wall)), build
    )
    result.compile_time_s = compile_s
    return result
