"""The CasADi twin against Pinocchio's C++: RNEA, CRBA, a frame Jacobian, RNEA derivatives.

Robot: the OLYMPUS biped on the planar base (13 dof, nq = nv, so the twin's d tau / d q is
Pinocchio's `computeRNEADerivatives` dtau_dq without a tangent-space map). Each twin function
is first checked against Pinocchio at the benchmark state (1e-9); a mismatch raises.

Per call: one Python call of the `ca.Function` (CasADi's virtual machine) against one Python
call of the Pinocchio binding. Batched: `Function.map(B)` over B states, per state, in the
virtual machine and as CasADi-generated C compiled once (cached), against the per-call
Pinocchio time (a Python call, so the baseline includes the binding's call overhead and the
ratio is a lower bound on twin / bare C++). Two more rows try the derivatives without
compilation: the Jacobian built in reverse mode (one adjoint sweep per output row, fewer SX
instructions than `ca.jacobian`'s choice) and the map evaluated by 2 threads (both cores,
against single-threaded Pinocchio).
Usage: python benchmarks/bench_twin_pinocchio.py [--quick] [--json]
"""

from __future__ import annotations

import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _rows import calls_for, median_time, row  # noqa: E402

BATCH = 1000
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _state(model: pin.Model, seed: int = 0):
    rng = np.random.default_rng(seed)
    q = pin.neutral(model) + rng.uniform(-0.5, 0.5, model.nq)
    return q, rng.normal(size=model.nv), rng.normal(size=model.nv)


def _functions(twin, frame: str):
    q = ca.SX.sym("q", twin.nq)
    v, a = ca.SX.sym("v", twin.nv), ca.SX.sym("a", twin.nv)
    tau = twin.rnea(q, v, a)
    opts = {"cse": True}
    return {
        "rnea": ca.Function("twin_rnea", [q, v, a], [tau], opts),
        "crba": ca.Function("twin_crba", [q], [twin.mass_matrix(q)], opts),
        "frame_jacobian": ca.Function("twin_jac", [q], [twin.frame_jacobian(q, frame)], opts),
        "rnea_derivatives": ca.Function(
            "twin_drnea", [q, v, a], [ca.jacobian(tau, q), ca.jacobian(tau, v)], opts
        ),
    }


def _reverse_derivatives(twin) -> ca.Function:
    """d tau / d q and d tau / d v by reverse mode: adjoint seeds on the nv outputs."""
    q = ca.SX.sym("q", twin.nq)
    v, a = ca.SX.sym("v", twin.nv), ca.SX.sym("a", twin.nv)
    tau, seeds = twin.rnea(q, v, a), ca.DM.eye(twin.nv)
    d_q = ca.jtimes(tau, q, seeds, True).T
    d_v = ca.jtimes(tau, v, seeds, True).T
    return ca.Function("twin_drnea_rev", [q, v, a], [d_q, d_v], {"cse": True})


def _check(name, fun, model, data, q, v, a, frame_id) -> None:
    if name == "rnea":
        ours, ref = [np.asarray(fun(q, v, a)).ravel()], [pin.rnea(model, data, q, v, a)]
    elif name == "crba":
        m = pin.crba(model, data, q)
        ours, ref = [np.asarray(fun(q))], [np.triu(m) + np.triu(m, 1).T]
    elif name == "frame_jacobian":
        ours = [np.asarray(fun(q))]
        ref = [pin.computeFrameJacobian(model, data, q, frame_id, LWA)]
    else:
        dq, dv = fun(q, v, a)
        pin.computeRNEADerivatives(model, data, q, v, a)
        ours, ref = [np.asarray(dq), np.asarray(dv)], [data.dtau_dq, data.dtau_dv]
    for o, r in zip(ours, ref, strict=True):
        err = float(np.max(np.abs(o - r)))
        if err > 1e-9:
            raise AssertionError(f"twin {name} differs from Pinocchio by {err:.3g}")


def rows(quick: bool = False) -> list[dict]:
    from trajopt.crosscheck.backends import NotCompiled, compiled_function
    from trajopt.dynamics.twin import CasadiTwin
    from trajopt.model.olympus import OlympusParams, build_robot

    robot = build_robot(OlympusParams(base="planar"))
    model, data = robot.model, robot.model.createData()
    frame = robot.legs[0]["paw_frame"]
    frame_id = robot.frame_id(frame)
    q, v, a = _state(model)
    twin = CasadiTwin(model)
    funs = _functions(twin, frame)
    repeats = 3 if quick else 7
    budget = 0.02 if quick else 0.1
    pin_calls = {
        "rnea": lambda: pin.rnea(model, data, q, v, a),
        "crba": lambda: pin.crba(model, data, q),
        "frame_jacobian": lambda: pin.computeFrameJacobian(model, data, q, frame_id, LWA),
        "rnea_derivatives": lambda: pin.computeRNEADerivatives(model, data, q, v, a),
    }
    pin_names = {
        "rnea": "pin.rnea",
        "crba": "pin.crba",
        "frame_jacobian": "pin.computeFrameJacobian",
        "rnea_derivatives": "pin.computeRNEADerivatives",
    }
    batch = BATCH // 4 if quick else BATCH
    qb, vb, ab = (np.tile(x[:, None], (1, batch)) for x in (q, v, a))
    out, base_times = [], {}
    for name, fun in funs.items():
        _check(name, fun, model, data, q, v, a, frame_id)
        args = (q, v, a) if name in ("rnea", "rnea_derivatives") else (q,)
        bargs = (qb, vb, ab) if len(args) == 3 else (qb,)
        base = pin_calls[name]
        n = calls_for(base, budget)
        base_s = base_times[name] = median_time(base, repeats, n)
        call = lambda f=fun, x=args: f(*x)  # noqa: E731
        ours_s = median_time(call, repeats, calls_for(call, budget))
        label = f"twin {name} ({model.nv} dof)"
        out.append(
            row(
                f"{label}, per call",
                "ca.Function (VM)",
                ours_s,
                pin_names[name],
                base_s,
                "s/call",
                instructions=fun.n_instructions(),
            )  # fmt: skip
        )
        mapped = fun.map(batch)
        call = lambda f=mapped, x=bargs: f(*x)  # noqa: E731
        ours_b = median_time(call, repeats, calls_for(call, budget)) / batch
        out.append(
            row(
                f"{label}, batched map({batch})",
                "map, VM",
                ours_b,
                pin_names[name],
                base_s,
                "s/state",
            )  # fmt: skip
        )
        try:
            compiled, compile_s = compiled_function(mapped, allow_compile=True)
            call = lambda f=compiled, x=bargs: f(*x)  # noqa: E731
            got = compiled(*bargs)
            got = got[0] if isinstance(got, (list, tuple)) else got
            ref = mapped(*bargs)
            ref = ref[0] if isinstance(ref, (list, tuple)) else ref
            if float(np.max(np.abs(np.asarray(got) - np.asarray(ref)))) > 1e-9:
                raise AssertionError(f"compiled twin {name} differs from the VM")
            ours_c = median_time(call, repeats, calls_for(call, budget)) / batch
            out.append(
                row(
                    f"{label}, batched map({batch}), compiled C",
                    "map, gcc -O1",
                    ours_c,
                    pin_names[name],
                    base_s,
                    "s/state",
                    compile_s=compile_s,
                )  # fmt: skip
            )
        except (NotCompiled, RuntimeError) as exc:
            from _rows import unavailable

            out.append(unavailable(f"{label}, batched, compiled C", str(exc)))
    timing = (batch, repeats, budget, base_times["rnea_derivatives"])
    out += _derivative_variants(
        twin, funs["rnea_derivatives"], model, data, (q, v, a), (qb, vb, ab), timing
    )
    return out


def _derivative_variants(twin, default, model, data, args, bargs, timing) -> list[dict]:
    """RNEA derivatives without compilation: reverse mode, and the map on 2 threads."""
    q, v, a = args
    batch, repeats, budget, base_s = timing  # base_s: the rnea_derivatives rows' baseline
    pin.computeRNEADerivatives(model, data, q, v, a)
    reverse = _reverse_derivatives(twin)
    d_q, d_v = reverse(q, v, a)
    err = max(float(np.max(np.abs(np.asarray(d_q) - data.dtau_dq))),
              float(np.max(np.abs(np.asarray(d_v) - data.dtau_dv))))  # fmt: skip
    if err > 1e-9:
        raise AssertionError(f"reverse-mode twin derivatives differ from Pinocchio by {err:.3g}")
    label = f"twin rnea_derivatives ({model.nv} dof), batched map({batch})"
    variants = (
        ("reverse mode", "map, VM, reverse-mode Jacobian", reverse.map(batch), reverse),
        ("2 threads", "map(thread, 2), VM", default.map(batch, "thread", 2), default),
    )
    out = []
    for what, ours, mapped, fun in variants:
        call = lambda f=mapped: f(*bargs)  # noqa: E731
        ours_s = median_time(call, repeats, calls_for(call, budget)) / batch
        out.append(
            row(
                f"{label}, {what}",
                ours,
                ours_s,
                "pin.computeRNEADerivatives",
                base_s,
                "s/state",
                instructions=fun.n_instructions(),
            )  # fmt: skip
        )
    return out


if __name__ == "__main__":
    import json

    quick = "--quick" in sys.argv
    result = rows(quick)
    if "--json" in sys.argv:
        print(json.dumps(result, indent=1))
    else:
        from _rows import fmt_seconds

        for r in result:
            print(f"{r['name']:<60} {fmt_seconds(r['ours_s']):>10} {fmt_seconds(r['baseline_s']):>10}"
                  f" {r['ratio'] if r['ratio'] is None else round(r['ratio'], 2)}")  # fmt: skip
