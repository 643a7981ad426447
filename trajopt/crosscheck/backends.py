"""One jump NLP, four solver backends: IPOPT (MUMPS), FATROP, and both on CasADi-generated C.

FATROP exploits the stage structure of an optimal control problem (a Riccati recursion instead
of a sparse LDL^T of the whole KKT system), but it needs the variables in stage order
x0, u0, x1, u1, ..., xN and every stage coupled to the next only by gap-closing constraints
x_{k+1} = F(x_k, u_k). `trajopt.ocp.transcription` declares whole-phase matrices (all q, then
all v, ...) through Opti and has no stage-ordering hook, so this module writes the *same*
vertical-jump NLP in stage order, on the same `RobotFunctions` (constrained inverse-dynamics
residual, closures, paw and COM kinematics) with the same scaling, bounds, initial guess and
objective:

    x_k = (q_k, v_k, T, paw anchor, tau_{k-1})   (tau_{k-1} carries the smoothing term)
    u_k = (v_{k+1}, tau_{k+1}, lam_{k+1}, f_{k+1}) [+ the initial static (tau, lam, f) at k=0]
    q_{k+1} = q_k + (T / N) v_{k+1}, v_{k+1} = u_k.v, T and the anchor constant

so the optimum must equal :func:`trajopt.ocp.solve.solve`'s (a test checks it). Supported:
`library.vertical_jump` problems on the rail (Stance + closed-form Flight, nominal apex posture,
body-apex objective). The variables are declared with Opti in stage order and the NLP is
expanded to SX; FATROP gets the stage dimensions explicitly (`structure_detection="manual"`,
N, nx, nu, ng per stage, constraints ordered gap-closing then path per stage), which also
works for the compiled NLP (CasADi's "auto" detection fails on a plain nlpsol).

Compiled backends: the NLP's functions (objective, constraints, their derivatives and the
Lagrangian Hessian) are generated as C by CasADi, compiled once with gcc (COMPILE_FLAGS) into a
cache directory keyed by the hash of the generated source, and loaded back as the solver's
NLP. The expanded NLP is 4-8 MB of C: a first compilation takes about a minute.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from trajopt.model.convention import NOMINAL_THETA
from trajopt.ocp.problem import JumpProblem
from trajopt.ocp.solve import ipopt_options
from trajopt.ocp.transcription import JumpTranscription, standing_q

CACHE_DIR = Path(os.environ.get("TRAJOPT_CACHE", Path.home() / ".cache" / "trajopt")) / "casadi"
BACKENDS = ("ipopt", "fatrop", "ipopt-codegen", "fatrop-codegen")


@dataclass
class StagewiseNlp:
    """The NLP in stage order (an Opti stack, variables declared x0, u0, x1, ...)."""

    problem: JumpProblem
    opti: ca.Opti
    body_apex: ca.MX
    objective: ca.MX
    structure: dict = field(default_factory=dict)  # FATROP's N, nx, nu, ng

    def expanded(self) -> dict:
        """The NLP as SX expressions with its bounds and initial guess (for nlpsol)."""
        opti = self.opti
        fun = ca.Function("nlp", [opti.x], [opti.f, opti.g]).expand()
        x = ca.SX.sym("x", opti.x.numel())
        f, g = fun(x)
        apex = ca.Function("apex", [opti.x], [self.body_apex]).expand()
        return {
            "nlp": {"x": x, "f": f, "g": g},
            "lbg": np.asarray(opti.value(opti.lbg)).ravel(),
            "ubg": np.asarray(opti.value(opti.ubg)).ravel(),
            "x0": np.asarray(opti.value(opti.x, opti.initial())).ravel(),
            "apex": apex,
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
    x: np.ndarray
    compile_time_s: float = 0.0


def implicit_euler(problem: JumpProblem) -> JumpProblem:
    """`problem` with the implicit-Euler stance scheme and the rigid paw (what this module
    writes)."""
    if hasattr(problem, "paw_contact"):
        return problem.with_(paw_contact="rigid", scheme="implicit-euler")
    if hasattr(problem, "scheme"):
        return problem.with_(scheme="implicit-euler")
    return problem


def _check_supported(problem: JumpProblem) -> None:
    scheme = getattr(problem, "scheme", "implicit-euler")
    if scheme != "implicit-euler":
        raise ValueError(
            f"the stage-wise NLP writes the implicit-Euler stance, not {scheme!r}: "
            "pass implicit_euler(problem)"
        )
    if getattr(problem, "paw_contact", "rigid") != "rigid":
        raise ValueError("the stage-wise NLP writes the rigid paw: pass implicit_euler(problem)")
    if problem.robot.base != "rail" or len(problem.phases) != 2:
        raise ValueError("the stage-wise NLP covers rail vertical jumps (Stance + Flight)")
    if not problem.flight.closed_form or problem.flight_posture != "nominal":
        raise ValueError("the stage-wise NLP needs a closed-form flight to the nominal posture")
    if problem.objective != "body-apex":
        raise ValueError(f"the stage-wise NLP maximises the body apex, not {problem.objective!r}")


def build_stagewise(problem: JumpProblem) -> StagewiseNlp:
    """The vertical-jump NLP of `problem` in stage order (see the module docstring).

    Every constraint is written as the transcription writes it (`opti.bounded` rows for the
    bounds, in the same scaling), so IPOPT follows the same iterates up to the ordering.
    """
    _check_supported(problem)
    tr = JumpTranscription(problem)  # for its robot, functions and nominal apex posture
    f, robot, lim = tr.fns, tr.robot, problem.limits
    n = problem.stance.knots
    nq, nv, na, nc, npaw = f.nq, f.nv, f.na, f.nc, f.n_paws
    weight, limit, g_acc = f.weight_n, lim.torque_limit_nm, problem.gravity_m_s2
    t_lo, t_hi = problem.stance.duration_s
    opti = ca.Opti()
    bounded = lambda lo, x, hi: opti.subject_to(opti.bounded(lo, x, hi))  # noqa: E731

    def posture(q) -> None:
        for jl in robot.joint_limits.values():
            if not jl.name.startswith("base_"):
                bounded(jl.lower, q[jl.idx_q], jl.upper)
        m = lim.knee_margin_rad
        for (i_front, i_rear), (k_front, k_rear) in zip(f.motor_idx, f.knee_idx, strict=True):
            bounded(lim.min_opening_rad, -q[i_front], lim.squat_rad)
            bounded(lim.min_opening_rad, q[i_rear], lim.squat_rad)
            bounded(m, q[k_front], math.pi - m)
            bounded(-(math.pi - m), q[k_rear], -m)

    # The transcription's stance margins (absent in older versions: then no margin).
    mu = lim.friction_coefficient * getattr(lim, "friction_use", 1.0)
    f_min = getattr(lim, "min_normal_force_fraction", 0.0) * weight / npaw

    def cone(force) -> None:
        fx, fz = force[0::2], force[1::2]
        opti.subject_to(fz >= 0)
        opti.subject_to(fx <= mu * fz)
        opti.subject_to(-fx <= mu * fz)

    # Initial guess: the transcription's kinematic guess (squat to nominal, quadratic in time).
    t_guess = float(np.clip(0.2, t_lo, t_hi))
    theta0 = min(lim.squat_rad, math.radians(110.0))
    thetas = theta0 + (NOMINAL_THETA - theta0) * (np.linspace(0, 1, n + 1) ** 2)
    q_guess = np.column_stack([standing_q(robot, f, th) for th in thetas])
    v_guess = np.zeros_like(q_guess)
    v_guess[:, 1:] = np.diff(q_guess, axis=1) / (t_guess / n)

    # Variables in stage order: x_k then u_k.
    X, U = [], []
    for k in range(n + 1):
        x = {
            "q": opti.variable(nq),
            "v": opti.variable(nv),
            "T": opti.variable(),
            "anchor": opti.variable(npaw),
        }
        if k >= 1:
            x["tau_prev"] = opti.variable(na)
        X.append(x)
        if k < n:
            u = {
                "w": opti.variable(nv),
                "tau": limit * opti.variable(na),
                "lam": weight * opti.variable(nc),
                "f": weight * opti.variable(2 * npaw),
            }
            if k == 0:
                u["tau0"] = limit * opti.variable(na)
                u["lam0"] = weight * opti.variable(nc)
                u["f0"] = weight * opti.variable(2 * npaw)
            U.append(u)
        opti.set_initial(x["q"], q_guess[:, k])
        opti.set_initial(x["v"], v_guess[:, k])
        opti.set_initial(x["T"], t_guess)
        if k < n:
            opti.set_initial(u["w"], v_guess[:, k + 1])
            opti.set_initial(u["f"][1::2], weight / npaw)
            if k == 0:
                opti.set_initial(u["f0"][1::2], weight / npaw)

    reg = 0
    rows = []  # (gap-closing rows, path rows) per stage, for FATROP's manual structure
    for k in range(n + 1):
        x = X[k]
        q, v, dur = x["q"], x["v"], x["T"]
        r0 = opti.ng
        if k < n:  # gap closing to stage k + 1 first, then the path constraints of stage k
            u, nxt = U[k], X[k + 1]
            h = dur / n
            opti.subject_to(nxt["q"] == q + h * u["w"])
            opti.subject_to(nxt["v"] == u["w"])
            opti.subject_to(nxt["T"] == dur)
            opti.subject_to(nxt["anchor"] == x["anchor"])
            opti.subject_to(nxt["tau_prev"] == u["tau"])
        r1 = opti.ng
        if k == 0:
            bounded(t_lo, dur, t_hi)
            opti.subject_to(v == 0)
            zero = ca.DM.zeros(nv)
            res0 = f.dynamics_residual(q, zero, zero, U[0]["tau0"], U[0]["lam0"], U[0]["f0"])
            opti.subject_to(res0 / weight == 0)
            bounded(-limit, U[0]["tau0"], limit)
            cone(U[0]["f0"])
        if nc:
            opti.subject_to(f.closure(q) == 0)
        posture(q)
        paws = f.paw_position(q)
        for i in range(npaw):
            opti.subject_to(paws[3 * i + 2] == f.paw_radius_m)
            opti.subject_to(paws[3 * i] == x["anchor"][i])
        if k < n:
            u = U[k]
            w = u["w"]
            h = dur / n
            res = f.dynamics_residual(q + h * w, w, (w - v) / h, u["tau"], u["lam"], u["f"])
            opti.subject_to(res / weight == 0)
            bounded(-limit, u["tau"], limit)
            if lim.torque_speed:
                for i, act in enumerate(f.actuators):
                    w0, w1 = act.no_load_speed_rad_s, act.full_torque_speed_rad_s
                    slope = act.peak_torque_nm / (w0 - w1)
                    opti.subject_to(u["tau"][i] <= slope * (w0 - w[act.idx_v]))
                    opti.subject_to(-u["tau"][i] <= slope * (w0 + w[act.idx_v]))
            cone(u["f"])
            if k < n - 1 and f_min > 0.0:  # contact kept with a margin until lift-off
                opti.subject_to(u["f"][1::2] >= f_min)
            if k == n - 1:
                opti.subject_to(u["f"][1::2] == 0)  # lift-off: no normal force at the end
            if k >= 1:
                reg = reg + ca.sumsqr(u["tau"] - x["tau_prev"]) / limit**2
        rows.append([r1 - r0, opti.ng - r1])
    # Terminal stage: the closed-form flight of the transcription.
    q, v = X[n]["q"], X[n]["v"]
    c, vc = f.com(q), f.com_velocity(q, v)
    opti.subject_to(vc[2] >= 0.05)
    q_a = ca.DM(tr.q_nominal_rel)
    com_above_body = f.com(q_a)[2] - f.body_position(q_a)[2]
    paw_below_body = f.body_position(q_a)[2] - f.paw_position(q_a)[2]
    body_apex = c[2] + vc[2] ** 2 / (2 * g_acc) - com_above_body
    opti.subject_to(body_apex - paw_below_body - f.paw_radius_m >= 0.0)
    rows[-1][1] += 2
    sizes = lambda d: sum(int(e.numel()) for e in d.values())  # noqa: E731
    structure = {
        "N": n,
        "nx": [sizes(x) for x in X],
        "nu": [sizes(u) for u in U] + [0],
        "ng": [r[1] for r in rows],
    }
    objective = -body_apex + problem.regularisation * reg / n
    opti.minimize(objective)
    return StagewiseNlp(
        problem=problem, opti=opti, body_apex=body_apex, objective=objective, structure=structure
    )


class NotCompiled(RuntimeError):
    """The compiled code is not in the cache and compiling was not allowed."""


COMPILE_FLAGS = ("-O1",)  # -O2 takes ~4x longer on the expanded NLP for ~10 % faster code


def compile_c(source: Path, name: str, allow_compile: bool = True) -> tuple[Path, float]:
    """Shared library of a generated C file, cached by the hash of the source and the flags.

    Returns (library path, compile seconds: 0 on a cache hit). Raises NotCompiled on a miss
    when `allow_compile` is False.
    """
    if shutil.which("gcc") is None:
        raise RuntimeError("the compiled backend needs gcc on the PATH")
    digest = hashlib.sha256(source.read_bytes() + " ".join(COMPILE_FLAGS).encode()).hexdigest()
    lib = CACHE_DIR / f"{name}_{digest[:16]}.so"
    if lib.exists():
        return lib, 0.0
    if not allow_compile:
        raise NotCompiled(f"{lib.name} is not compiled yet (cache {CACHE_DIR})")
    t0 = time.perf_counter()
    partial = CACHE_DIR / f"{lib.name}.{os.getpid()}.tmp"
    cmd = ["gcc", *COMPILE_FLAGS, "-fPIC", "-shared", str(source), "-o", str(partial), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True)
    os.replace(partial, lib)
    return lib, time.perf_counter() - t0


def _generate(writer, name: str) -> Path:
    """Run `writer(filename)` in a private directory of the cache (CasADi writes into the
    working directory and names the file inside the code: the name must not vary)."""
    work = CACHE_DIR / f"gen-{os.getpid()}"
    work.mkdir(parents=True, exist_ok=True)
    cwd = os.getcwd()
    try:
        os.chdir(work)
        writer(f"{name}.c")
    finally:
        os.chdir(cwd)
    return work / f"{name}.c"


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


def fatrop_options(max_iter: int = 2000) -> dict:
    return {"print_level": 0, "max_iter": int(max_iter), "tol": 1e-8}


def _result(backend, stats, objective, apex, x, wall, build) -> BackendResult:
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
        apex_body_height_m=float(apex),
        x=np.asarray(x, dtype=float).ravel(),
    )


def solve_backend(
    nlp: StagewiseNlp, backend: str, max_iter: int = 2000, allow_compile: bool = True
) -> BackendResult:
    """Solve the stage-wise NLP with one backend (see BACKENDS); raises on unknown names.

    `solve_time_s` is the solver's own wall time (CasADi's t_wall_total: iterations, function
    evaluations and linear algebra); building the solver (and for the compiled backends,
    generating and, on a cache miss, compiling the C code) is `build_time_s`.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    t0 = time.perf_counter()
    e = nlp.expanded()
    if backend.startswith("ipopt"):
        solver_name = "ipopt"
        opts = {"print_time": False, "record_time": True, "ipopt": ipopt_options(max_iter)}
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
        backend, stats, sol["f"], e["apex"](x), x, float(stats.get("t_wall_total", wall)), build
    )
    result.compile_time_s = compile_s
    return result
