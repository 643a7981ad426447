"""Simulator speed: one paper-protocol jump, next to Pinocchio's bare constraintDynamics call.

    python benchmarks/bench_sim.py [--repeat N]

Prints a table: wall and CPU time per jump, simulated time, real-time factor (simulated / CPU),
control periods, integration steps and right-hand sides (4 per RK4 step, 2 per midpoint step),
CPU time per step, and the bare ``pin.constraintDynamics`` call (two closures for the biped, one
for the rig) measured in the same process. Best of N repeats (the machine is shared). The
"compiled" rows run `SimOptions(dynamics="compiled")`; its setup (code generation, loading or
compiling the C) is done once before the timing.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from trajopt.model.convention import NOMINAL_THETA  # noqa: E402
from trajopt.sim.losses import LossModel  # noqa: E402
from trajopt.sim.protocol import (  # noqa: E402
    build_sim_robot,
    leg_rig_params,
    paper_params,
    simulate_jump,
    simulate_paper_jump,
    standing_q,
)
from trajopt.sim.simulator import SimOptions, Simulator  # noqa: E402


def best(fn, repeat):
    """(best wall time, best CPU time of this process, last result): the CPU time is what
    the run costs when the machine is shared (wall time then includes waiting)."""
    walls, cpus, out = [], [], None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus), out


def bare_calls(params, n=20000):
    robot = build_sim_robot(params)
    sim = Simulator(robot, LossModel())
    q = standing_q(robot, np.radians(60.0), 0.0)
    v = np.zeros(robot.nv)
    tau = np.zeros(robot.nv)
    m, d = sim.model, sim.data
    t0 = time.perf_counter()
    for _ in range(n):
        pin.constraintDynamics(m, d, q, v, tau, sim._cmodels, sim._cdatas, sim._prox)
    cd = (time.perf_counter() - t0) / n
    tau_cmd = np.zeros(len(robot.actuators))
    q = standing_q(robot, NOMINAL_THETA, robot.legs[0]["paw_radius_m"] - 0.002)  # in contact
    t0 = time.perf_counter()
    for _ in range(n // 4):
        sim._rhs(q, v, tau_cmd)
    rhs = (time.perf_counter() - t0) / (n // 4)
    return cd, rhs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    loss = LossModel.calibrated()
    biped = paper_params(435.0)
    rig = leg_rig_params(biped)
    print(f"{'robot':<28s} {'constraintDynamics':>18s} {'one RHS':>10s}")
    for name, p in (("biped (rail, 2 closures)", biped), ("one-leg rig (1 closure)", rig)):
        cd, rhs = bare_calls(p)
        print(f"{name:<28s} {1e6 * cd:15.2f} us {1e6 * rhs:7.2f} us")
    print()
    head = (
        f"{'case':<40s} {'wall s':>7s} {'CPU s':>6s} {'sim s':>6s} {'RTF':>6s} {'periods':>8s} "
        f"{'steps':>6s} {'RHS':>6s} {'us/step':>8s} {'apex m':>7s}"
    )
    print(head)
    print("-" * len(head))
    cases = [
        ("biped, paper 18 Nm 115 deg, Earth", biped, "earth", False, True),
        ("biped, paper 24.8 Nm 120 deg, Mars", biped, "mars", False, True),
        ("biped, same, no series (metrics only)", biped, "mars", False, False),
        ("rig, paper 18 Nm 115 deg, Earth", biped, "earth", True, False),
        ("rig, paper 24.8 Nm 120 deg, Mars", biped, "mars", True, False),
        ("rig, Mars, ballistic flight (grid path)", biped, "mars", True, None),
        ("rig, Mars, midpoint in flight (option)", biped, "mars", True, "midpoint"),
        ("biped, Mars, no series, compiled (option)", biped, "mars", False, "compiled"),
        ("rig, Mars, compiled (option)", biped, "mars", True, "compiled"),
    ]
    special = {
        "midpoint": SimOptions(flight_scheme="midpoint"),
        "compiled": SimOptions(dynamics="compiled"),
    }
    for label, p, g, sym, full in cases:
        fast = full is None
        options = special.get(full)
        if options is not None:
            full = False
            # the compiled code is generated (and on a cache miss compiled) once, untimed
            Simulator(build_sim_robot(leg_rig_params(p) if sym else p), loss, g, options)
        squat, torque = (115.0, 18.0) if g == "earth" else (120.0, 24.8)
        wall, cpu, traj = best(
            lambda p=p, g=g, sym=sym, full=full, squat=squat, torque=torque, fast=fast,
            options=options: (
                simulate_jump(
                    p, torque, squat, g, loss, use_symmetry=sym, full_series=bool(full),
                    ballistic_flight=fast, options=options,
                )
            ),
            args.repeat,
        )  # fmt: skip
        m = traj.metrics
        sim_t = m["simulated_time_s"]
        print(
            f"{label:<40s} {wall:7.3f} {cpu:6.3f} {sim_t:6.2f} {sim_t / cpu:6.1f} "
            f"{m['control_periods']:8d} {m['integration_steps']:6d} {m['rhs_evaluations']:6d} "
            f"{1e6 * cpu / m['integration_steps']:8.1f} "
            f"{m['apex_body_height_m']:7.3f}"
        )
    print()
    for g in ("earth", "mars"):
        wall, cpu, m = best(
            lambda g=g: simulate_paper_jump(biped, 22.5, 120.0, g, loss), args.repeat
        )
        print(
            f"simulate_paper_jump (grid entry), 22.5 Nm 120 deg, {g:<5s}: {wall:.3f} s wall, "
            f"{cpu:.3f} s CPU per design"
        )
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    print(f"\nRTF and us/step use CPU time; load average during the run: {' '.join(load)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
