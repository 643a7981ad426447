"""Time the compiled twin functions (M, RNEA) against pin.crba / pin.rnea.

Usage: PYTHONPATH=. python benchmarks/bench_twin.py [--base free_flyer] [--jit]
Prints microseconds per evaluation on the OLYMPUS model (16 dof with a free-flyer base) and on
Pinocchio's random humanoid (32 dof): a Python call of the ca.Function ("casadi", includes the
Python/numpy call overhead) and the per-state cost of a mapped call over 500 states ("mapped",
what a solver sees). `--jit` compiles the CasADi functions to C first.
"""

from __future__ import annotations

import argparse
import timeit

import casadi as ca
import numpy as np
import pinocchio as pin

from trajopt.dynamics.twin import CasadiTwin


def per_call_us(fun, number: int) -> float:
    return min(timeit.repeat(fun, number=number, repeat=5)) / number * 1e6


def bench(name: str, model: pin.Model, jit: bool) -> None:
    twin = CasadiTwin(model)
    opts = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O2"]}} if jit else {}
    f_m = twin.function("M")
    f_rnea = twin.function("rnea")
    if jit:
        q_s = ca.SX.sym("q", model.nq)
        v_s, a_s = ca.SX.sym("v", model.nv), ca.SX.sym("a", model.nv)
        f_m = ca.Function("M", [q_s], [twin.function("M")(q_s)], opts)
        f_rnea = ca.Function("rnea", [q_s, v_s, a_s], [twin.function("rnea")(q_s, v_s, a_s)], opts)
    data = model.createData()
    rng = np.random.default_rng(0)
    q = pin.integrate(model, pin.neutral(model), rng.uniform(-1, 1, model.nv))
    v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
    n = 2000
    rows = [
        ("M    casadi", per_call_us(lambda: f_m(q), n), f_m.n_instructions()),
        ("M    pin.crba", per_call_us(lambda: pin.crba(model, data, q), n), None),
        ("rnea casadi", per_call_us(lambda: f_rnea(q, v, a), n), f_rnea.n_instructions()),
        ("rnea pin.rnea", per_call_us(lambda: pin.rnea(model, data, q, v, a), n), None),
    ]
    # inside a solver the call overhead of Python is absent: time a map over many states
    batch = 500
    qb, vb, ab = np.tile(q, (batch, 1)).T, np.tile(v, (batch, 1)).T, np.tile(a, (batch, 1)).T
    m_map, rnea_map = f_m.map(batch), f_rnea.map(batch)
    rows.insert(1, ("M    mapped", per_call_us(lambda: m_map(qb), 20) / batch, None))
    rows.insert(4, ("rnea mapped", per_call_us(lambda: rnea_map(qb, vb, ab), 20) / batch, None))
    print(f"{name}: nq={model.nq} nv={model.nv}{' (jit)' if jit else ''}")
    for label, us, instr in rows:
        extra = f"  ({instr} SX instructions)" if instr else ""
        print(f"  {label:<15} {us:8.2f} us/call{extra}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="free_flyer")
    parser.add_argument("--jit", action="store_true")
    args = parser.parse_args()
    from trajopt.model.olympus import OlympusParams, build_robot

    bench(f"OLYMPUS ({args.base})", build_robot(OlympusParams(base=args.base)).model, args.jit)
    bench("humanoid", pin.buildSampleModelHumanoidRandom(), args.jit)


if __name__ == "__main__":
    main()
