"""The NLP's derivatives built knot by knot: a transcription's heavy rows are one small function
repeated at every knot, so their Jacobian and Lagrangian Hessian are derived once per function
and evaluated at every knot, instead of symbolically on the whole NLP.

A `KnotBlock` is a set of rows `scale * vec(K.map(N)(Z))` of the constraint vector, with `K` an
SX function of one knot's inputs and `Z = reshape(A x + b)` affine in the decision variables
`x` (slices of them, scaled). Then

    d g / d x = scale * blockdiag_k(dK/dz (z_k)) A,
    d^2 (mu^T g) / d x^2 = scale * A^T blockdiag_k(d^2 (mu_k^T K) / dz^2 (z_k)) A.

CasADi's expanded NLP re-derives `K` at every knot on one graph of every knot inlined (tens
of seconds of set-up on a 12-motor free flyer); here `K`'s derivatives are derived once. The
remaining rows (terms, contacts, limits) are differentiated by CasADi as before.

Rows of `g` that bound one decision variable affinely (`lb <= a x_j + b <= ub`) become
bounds on `x_j` (IPOPT's variable bounds; what nlpsol's `detect_simple_bounds` does, here
before the derivatives are assembled, so that their rows match).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import casadi as ca
import numpy as np

from trajopt.codegen import COMPILE_FLAGS, cached_function, compiled_function


@dataclass(frozen=True)
class KnotBlock:
    """Rows `rows` of the NLP's constraints: `scale * vec(function.map(N)(*inputs))`."""

    function: ca.Function  # SX, one knot: inputs as columns, one column out
    inputs: tuple[ca.MX, ...]  # each (n_i x N), affine in the decision variables
    rows: range
    scale: float


def add_knot_block(
    opti: ca.Opti, blocks: list[KnotBlock], function: ca.Function, inputs, scale: float = 1.0,
    lower: float = 0.0, upper: float = 0.0,
) -> None:
    """Constrain `lower <= scale * function(inputs at knot k) <= upper` at every knot k (the
    inputs' columns; a one-column input is the same at every knot) and record the rows."""
    n = max(int(z.shape[1]) for z in inputs)
    full = tuple(ca.repmat(z, 1, n) if z.shape[1] == 1 else z for z in inputs)
    expr = scale * ca.vec(function.map(n)(*full))
    start = opti.ng
    opti.subject_to(expr == lower if lower == upper else opti.bounded(lower, expr, upper))
    blocks.append(KnotBlock(function, full, range(start, opti.ng), float(scale)))


def _affine(expr: ca.MX, x: ca.MX) -> tuple[ca.DM, np.ndarray]:
    """(A, b) with expr == A x + b, or ValueError when expr is not affine in x."""
    if any(ca.which_depends(expr, x, 2, True)):
        raise ValueError("a knot block's inputs must be affine in the decision variables")
    fn = ca.Function("affine", [x], [ca.jacobian(expr, x), expr])
    a, b = fn(ca.DM.zeros(x.shape))
    return ca.sparsify(a), np.asarray(b).ravel()


@dataclass
class StructuredNLP:
    """An NLP for nlpsol with its own Jacobian and Hessian functions and variable bounds."""

    nlp: dict
    options: dict  # jac_g, hess_lag
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    kept_rows: np.ndarray  # rows of opti.g that stay constraints


def constraint_bounds(opti: ca.Opti) -> tuple[np.ndarray, np.ndarray]:
    """(lbg, ubg) of every row of the Opti's constraints, as numbers."""
    return np.asarray(ca.evalf(opti.lbg)).ravel(), np.asarray(ca.evalf(opti.ubg)).ravel()


def simple_bounds(
    opti: ca.Opti, exclude: set[int], lbg: np.ndarray | None = None, ubg: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lbx, ubx, rows): bounds on x implied by rows of g affine in one variable (`lbg`,
    `ubg`: the rows' bounds when the caller has them)."""
    x, g = opti.x, opti.g
    if lbg is None or ubg is None:
        lbg, ubg = constraint_bounds(opti)
    lbx, ubx = np.full(opti.nx, -np.inf), np.full(opti.nx, np.inf)
    sp = ca.jacobian_sparsity(g, x)
    nonlinear = np.asarray(ca.which_depends(g, x, 2, True), bool)
    cols_of_row: dict[int, list[int]] = {}
    for r, j in zip(*sp.get_triplet(), strict=True):
        cols_of_row.setdefault(int(r), []).append(int(j))
    candidates = [r for r, cols in cols_of_row.items() if len(cols) == 1 and not nonlinear[r] and r not in exclude]
    if not candidates:
        return lbx, ubx, np.zeros(0, int)
    cand = np.array(sorted(candidates))
    a_mat, b = _affine(g[cand.tolist()], x)
    coef = dict(zip(zip(*a_mat.sparsity().get_triplet(), strict=True), a_mat.nonzeros(), strict=True))
    for i, r in enumerate(cand):
        j = cols_of_row[int(r)][0]
        a = coef.get((i, j), 0.0)
        if a == 0.0:
            raise ValueError(f"constraint row {r} does not depend on the variable it bounds")
        lo, hi = (lbg[r] - b[i]) / a, (ubg[r] - b[i]) / a
        if a < 0:
            lo, hi = hi, lo
        lbx[j], ubx[j] = max(lbx[j], lo), min(ubx[j], hi)
    return lbx, ubx, cand


def structured_nlp(opti: ca.Opti, blocks: list[KnotBlock], compile_min_nodes: int | None = None) -> StructuredNLP:
    """The NLP of `opti` with the derivatives of `blocks` assembled knot by knot; a knot
    derivative of at least `compile_min_nodes` SX nodes is compiled to C (gcc, cached: see
    trajopt.codegen; None: none is)."""
    if opti.np:
        raise ValueError("structured_nlp does not support Opti parameters")
    x, p, g = opti.x, opti.p, opti.g
    nx = opti.nx
    block_rows = {r for b in blocks for r in b.rows}
    lbg_all, ubg_all = constraint_bounds(opti)
    lbx, ubx, bound_rows = simple_bounds(opti, block_rows, lbg_all, ubg_all)
    kept = np.setdiff1d(np.arange(opti.ng), bound_rows)
    new_index = {int(r): i for i, r in enumerate(kept)}
    rest = [int(r) for r in kept if int(r) not in block_rows]
    g_kept = g[kept.tolist()]

    # the rest: CasADi's own derivatives of the expanded rows
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", len(kept))
    xs, ps = ca.SX.sym("x", nx), ca.SX.sym("p", 0)
    f_s, g_s = ca.Function("rest", [x, p], [opti.f, g[rest]]).expand()(xs, ps)
    lf_s, lr_s = ca.SX.sym("lam_f"), ca.SX.sym("lam_rest", len(rest))
    rest_jac = ca.Function("rest_jac", [xs, ps], [ca.jacobian(g_s, xs)])
    rest_hess = ca.Function(
        "rest_hess", [xs, ps, lf_s, lr_s], [ca.hessian(lf_s * f_s + ca.dot(lr_s, g_s), xs)[0]]
    )
    select_rest = _row_selection([new_index[r] for r in rest], len(kept))
    jac = ca.mtimes(select_rest.T, rest_jac(x, p))
    hess = rest_hess(x, p, lam_f, ca.mtimes(select_rest, lam_g))

    derived: dict[int, tuple[ca.Function, ca.Function]] = {}  # by id of a block's function
    for b in blocks:
        n = int(b.inputs[0].shape[1])
        sizes = [int(z.shape[0]) for z in b.inputs]
        z_all = ca.vertcat(*b.inputs)  # zdim x N
        a_mat, offset = _affine(ca.vec(z_all), x)
        z = ca.reshape(ca.mtimes(a_mat, x) + ca.DM(offset), sum(sizes), n)
        if id(b.function) not in derived:
            derived[id(b.function)] = knot_derivatives(b.function, compile_min_nodes)
        knot_jac, knot_hess = derived[id(b.function)]
        m = int(b.function.size1_out(0))
        rows = [new_index[r] for r in b.rows]
        select = _row_selection(rows, len(kept))
        mus = ca.reshape(ca.mtimes(select, lam_g), m, n)
        jk = knot_jac.map(n)(z)  # m x (zdim N)
        hk = knot_hess.map(n)(z, mus)  # zdim x (zdim N)
        zd = sum(sizes)
        jblocks = ca.diagcat(*[jk[:, k * zd : (k + 1) * zd] for k in range(n)])
        hblocks = ca.diagcat(*[hk[:, k * zd : (k + 1) * zd] for k in range(n)])
        jac = jac + b.scale * ca.mtimes(select.T, ca.mtimes(jblocks, a_mat))
        hess = hess + b.scale * ca.mtimes(a_mat.T, ca.mtimes(hblocks, a_mat))

    jac_g = ca.Function("jac_g", [x, p], [g_kept, jac], ["x", "p"], ["g", "jac_g_x"])
    hess_lag = ca.Function(
        "hess_lag", [x, p, lam_f, lam_g], [ca.triu(hess)], ["x", "p", "lam_f", "lam_g"],
        ["triu_hess_gamma_x_x"],
    )
    return StructuredNLP(
        nlp={"x": x, "p": p, "f": opti.f, "g": g_kept},
        options={"jac_g": jac_g, "hess_lag": hess_lag},
        lbx=lbx, ubx=ubx, lbg=lbg_all[kept], ubg=ubg_all[kept], kept_rows=kept,
    )


def knot_derivatives(function: ca.Function, compile_min_nodes: int | None = None) -> tuple[ca.Function, ca.Function]:
    """(dK/dz (z), d^2 (mu^T K) / dz^2 (z, mu)) of a knot function K of its stacked inputs z.
    A derivative of at least `compile_min_nodes` SX nodes is compiled to C, cached under the
    hash of K itself (so that a cached one is loaded without deriving it again)."""
    key = hashlib.sha256(function.serialize().encode() + ca.__version__.encode() + " ".join(COMPILE_FLAGS).encode())
    out = []
    for kind in ("jac", "hess"):
        name = f"{function.name()}_{kind}"
        digest = hashlib.sha256(key.digest() + kind.encode()).hexdigest()
        cached = cached_function(name, digest) if compile_min_nodes is not None else None
        if cached is not None:
            out.append(cached)
            continue
        derivative = _derivative(function, kind, name)
        if compile_min_nodes is not None and derivative.n_nodes() >= compile_min_nodes:
            derivative = compiled_function(derivative, "compiling the NLP's knot derivatives", digest)
        out.append(derivative)
    return out[0], out[1]


def _derivative(function: ca.Function, kind: str, name: str) -> ca.Function:
    sizes = [function.size1_in(i) for i in range(function.n_in())]
    z = ca.SX.sym("z", sum(sizes))
    out = function(*ca.vertsplit(z, np.cumsum([0, *sizes]).tolist()))
    if kind == "jac":
        return ca.Function(name, [z], [ca.jacobian(out, z)], {"cse": True})
    mu = ca.SX.sym("mu", out.shape[0])
    return ca.Function(name, [z, mu], [ca.hessian(ca.dot(mu, out), z)[0]], {"cse": True})


def _row_selection(rows: list[int], n: int) -> ca.DM:
    """The (len(rows) x n) 0/1 matrix picking `rows` of an n-vector."""
    return ca.DM(ca.Sparsity.triplet(len(rows), n, list(range(len(rows))), list(rows)), 1.0)
