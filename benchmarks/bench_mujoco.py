"""Our simulator against MuJoCo: the same jumps replayed open loop, and speed at equal accuracy.

Cross-check rows: a paper-protocol jump (21.6 Nm, 90 deg squat) and a max-effort jump
(24.8 Nm, 120 deg) of the biped on the rail (hips locked, the paper's rig), and the OCP optimum
of `trajopt.ocp.library.vertical_jump` (one-leg rail rig, N = 40), each replayed open loop from
the same state in both engines (see trajopt.crosscheck.compare): lift-off velocity, apex height,
their relative differences and both engines' closure drift. `ours_s`/`baseline_s` there are the
wall times of the two replays (with recording).

Speed rows: wall time per simulated second of the paper jump from the jump command to the apex,
each engine at the cheapest setting whose apex is within a tolerance of its own converged value
(ours: the fastest of a ladder of schemes, substeps and the Pinocchio or compiled dynamics,
`SimOptions.scheme` / `dynamics`; MuJoCo: the time step, implicitfast). MuJoCo is timed as a
user would run it (mj_step with nstep per 2 ms control period, no recording). Our setup (for
the compiled dynamics: code generation and loading the cached library, or compiling it once)
is `ours_setup_s`, not in the per-run time, as MuJoCo's model compilation is not.
Usage: python benchmarks/bench_mujoco.py [--quick] [--json]
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _rows import median_time, row, unavailable  # noqa: E402

LADDER_S = (2e-3, 1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5)
MUJOCO_REFERENCE_S = 2.5e-5
TOLERANCES = (1e-2, 1e-3)
CROSSCHECK_TIMESTEP_S = 2.5e-4


def _ours_ladder():
    """Our settings, from the default down (2 ms zero-order-hold control in all of them)."""
    from trajopt.sim.simulator import SimOptions

    return (
        ("RK4, 2 substeps near the ground (default)", SimOptions()),
        ("RK4, 1 substep", SimOptions(contact_substeps=1)),
        ("RK4 near the ground (2 substeps), midpoint in flight",
         SimOptions(flight_scheme="midpoint")),
        ("RK4 near the ground (1 substep), midpoint in flight",
         SimOptions(flight_scheme="midpoint", contact_substeps=1)),
        ("midpoint, 2 substeps near the ground", SimOptions(scheme="midpoint")),
        ("RK4 near the ground (1 substep), midpoint in flight, closures projected beyond 10 um",
         SimOptions(flight_scheme="midpoint", contact_substeps=1, closure_projection_m=1e-5)),
        ("RK4 near the ground (2 substeps), midpoint in flight, closures projected beyond 10 um",
         SimOptions(flight_scheme="midpoint", closure_projection_m=1e-5)),
        # the same physics compiled to C (SimOptions.dynamics): a projection is now the
        # expensive part, so the 10 um threshold pays more than fewer substeps
        ("compiled, RK4, 2 substeps near the ground (default settings)",
         SimOptions(dynamics="compiled")),
        ("compiled, RK4 near the ground (2 substeps), midpoint in flight, closures projected "
         "beyond 10 um",
         SimOptions(dynamics="compiled", flight_scheme="midpoint", closure_projection_m=1e-5)),
        ("compiled, RK4 near the ground (1 substep), midpoint in flight, closures projected "
         "beyond 10 um",
         SimOptions(dynamics="compiled", flight_scheme="midpoint", contact_substeps=1,
                    closure_projection_m=1e-5)),
        ("compiled, midpoint, 2 substeps near the ground, closures projected beyond 10 um",
         SimOptions(dynamics="compiled", scheme="midpoint", closure_projection_m=1e-5)),
    )  # fmt: skip


def _comparison_row(name: str, c, mujoco_version: str) -> dict:
    return row(
        f"cross-check: {name}",
        "trajopt.sim (Pinocchio, RK4)",
        c.ours["wall_time_s"],
        f"MuJoCo {mujoco_version} (dt {CROSSCHECK_TIMESTEP_S:g} s)",
        c.mujoco["wall_time_s"],
        "s per replay",
        apex_relative_difference=c.apex_relative_difference,
        com_apex_relative_difference=c.com_apex_relative_difference,
        liftoff_velocity_relative_difference=c.liftoff_velocity_relative_difference,
        com_liftoff_velocity_relative_difference=c.com_liftoff_velocity_relative_difference,
        ours_apex_m=c.ours["apex_body_height_m"],
        mujoco_apex_m=c.mujoco["apex_body_height_m"],
        ours_liftoff_velocity_m_s=c.ours["liftoff_vertical_velocity_m_s"],
        mujoco_liftoff_velocity_m_s=c.mujoco["liftoff_vertical_velocity_m_s"],
        ours_closure_drift_m=c.ours["max_closure_residual_m"],
        mujoco_closure_drift_m=c.mujoco["max_closure_residual_m"],
        within_3_percent=bool(
            c.apex_relative_difference < 0.03 and c.liftoff_velocity_relative_difference < 0.03
        ),
        note=(
            f"apex {c.ours['apex_body_height_m']:.3f} vs {c.mujoco['apex_body_height_m']:.3f} m, "
            f"lift-off {c.ours['liftoff_vertical_velocity_m_s']:.3f} vs "
            f"{c.mujoco['liftoff_vertical_velocity_m_s']:.3f} m/s (COM "
            f"{c.com_liftoff_velocity_relative_difference:.2%}), COM apex diff "
            f"{c.com_apex_relative_difference:.2%}, closure drift "
            f"{c.ours['max_closure_residual_m']:.1e} vs {c.mujoco['max_closure_residual_m']:.1e} m"
        ),
    )


def _ocp_reference(result):
    """The OCP optimum as a torque trajectory: the scheme's piecewise-constant stance torque
    (ZOH samples at its breaks), zero after lift-off (the legs are unpowered in flight)."""
    from trajopt.ocp.validate import torque_schedule
    from trajopt.trajectory import Trajectory

    traj = result.trajectory
    scheme = str(traj.metadata.get("scheme_name", "implicit-euler"))
    n = result.problem.stance.knots + 1  # the planned stance; sampled flights carry no torque
    tau = np.asarray(traj.series["tau"])[:n]
    breaks, values = torque_schedule(traj.t[:n], tau, scheme)
    t = np.asarray(breaks, dtype=float)
    samples = np.vstack([values, np.zeros((1, tau.shape[1]))])
    nq = traj.q.shape[1]
    return Trajectory(t=t, q=np.zeros((t.size, nq)), v=np.zeros((t.size, traj.v.shape[1])),
                      series={"tau": samples})  # fmt: skip


def rows(quick: bool = False) -> list[dict]:
    try:
        import mujoco
    except ImportError:
        return [unavailable("simulator vs MuJoCo", "the mujoco package is not installed")]
    from trajopt.crosscheck.compare import compare_jump, mujoco_options_like, torques_from
    from trajopt.crosscheck.mujoco_replay import grounded_posture, load_replay, replay, run_lean
    from trajopt.model.olympus import OlympusParams, build_robot
    from trajopt.sim.controllers import TorqueReplay
    from trajopt.sim.paper_controllers import MaxEffort, PaperProtocol
    from trajopt.sim.simulator import SimOptions, SimulationError, Simulator

    version = mujoco.__version__
    ladder = _ours_ladder()
    repeats = 3 if quick else 7
    out = []
    robot = build_robot(OlympusParams(base="rail", lock_hips=True))
    sim = Simulator(robot)
    q0 = grounded_posture(robot, math.radians(17.5))
    references = {}
    for label, ctrl in (
        ("paper protocol 21.6 Nm / 90 deg (biped, rail)", PaperProtocol(21.6, 90.0)),
        ("max effort 24.8 Nm / 120 deg (biped, rail)", MaxEffort(24.8, 120.0)),
    ):
        ref = sim.run(ctrl, q0, duration_s=ctrl.jump_time_s + 0.7, full_series=False)
        duration = ref.events["apex"] - ctrl.jump_time_s + 0.05
        references[label] = (ref, ctrl.jump_time_s, duration)
        options = mujoco_options_like(sim, CROSSCHECK_TIMESTEP_S)
        c = compare_jump(robot, sim, ref, ctrl.jump_time_s, duration, label, options)
        out.append(_comparison_row(label, c, version))

    # The paper's best experiment with the losses calibrated to the four experiments.
    try:
        from trajopt.sim.losses import LossModel

        calibrated = LossModel.calibrated()
    except (FileNotFoundError, ValueError, OSError) as exc:
        out.append(unavailable("cross-check: calibrated losses", str(exc)))
    else:
        csim = Simulator(robot, loss=calibrated)
        ctrl = PaperProtocol(18.0, 115.0)
        ref = csim.run(ctrl, q0, duration_s=ctrl.jump_time_s + 0.7, full_series=False)
        duration = ref.events["apex"] - ctrl.jump_time_s + 0.05
        label = "paper protocol 18 Nm / 115 deg, calibrated losses (biped, rail)"
        options = mujoco_options_like(csim, CROSSCHECK_TIMESTEP_S)
        c = compare_jump(robot, csim, ref, ctrl.jump_time_s, duration, label, options)
        out.append(_comparison_row(label, c, version))

    # The OCP optimum replayed in both engines.
    try:
        from trajopt.ocp.library import vertical_jump
        from trajopt.ocp.solve import solve
    except ImportError as exc:
        out.append(unavailable("cross-check: OCP optimum", f"trajopt.ocp: {exc}"))
    else:
        problem = vertical_jump(knots=40)
        result = solve(problem)
        if not result.success:
            out.append(unavailable("cross-check: OCP optimum", f"OCP status {result.status}"))
        else:
            leg = build_robot(problem.robot)
            leg_sim = Simulator(leg)
            ref = _ocp_reference(result)
            ref.q[0], ref.v[0] = result.trajectory.q[0], result.trajectory.v[0]
            duration = result.trajectory.events["apex"] + 0.05
            options = mujoco_options_like(leg_sim, CROSSCHECK_TIMESTEP_S)
            scheme = result.trajectory.metadata.get("scheme_name", "implicit-euler")
            label = f"OCP optimum, vertical jump N=40, {scheme} (one-leg rail rig)"
            c = compare_jump(leg, leg_sim, ref, 0.0, duration, label, options)
            r = _comparison_row(label, c, version)
            r["ocp_apex_m"] = float(result.metrics["apex_body_height_m"])
            r["note"] += f"; OCP predicted {r['ocp_apex_m']:.3f} m"
            out.append(r)
            # The same torques on a stiff paw in both engines: what is left is the engines.
            from trajopt.sim.contact import ContactModel
            from trajopt.sim.losses import LossModel

            stiff = LossModel(
                contact=ContactModel(stiffness_n_per_m=1e6, hunt_crossley_s_per_m=0.1)
            )
            stiff_sim = Simulator(leg, loss=stiff)
            options = mujoco_options_like(stiff_sim, CROSSCHECK_TIMESTEP_S)
            label += ", stiff paw 1e6 N/m in both"
            c = compare_jump(leg, stiff_sim, ref, 0.0, duration, label, options)
            out.append(_comparison_row(label, c, version))

    # Speed at equal accuracy, on the paper jump from the jump command.
    label = "paper protocol 21.6 Nm / 90 deg (biped, rail)"
    ref, t_jump, duration = references[label]
    torques, k = torques_from(ref, t_jump)
    qs, vs = ref.q[k], ref.v[k]
    fine = Simulator(robot, options=SimOptions(contact_substeps=8, flight_substeps=4))
    ours_fine = fine.run(TorqueReplay(torques), qs, vs, duration_s=duration, full_series=False)
    apex_ours_ref = ours_fine.metrics["apex_body_height_m"]
    ours = []  # (label, apex error vs our converged apex, wall s per run, apex, setup s)
    for setting, options in ladder:
        setup0 = time.perf_counter()
        s_opt = Simulator(robot, options=options)  # compiled: code generation, cache or gcc
        setup_s = time.perf_counter() - setup0
        try:
            tr = s_opt.run(TorqueReplay(torques), qs, vs, duration_s=duration, full_series=False)
        except SimulationError as exc:  # this setting cannot run the jump: not a candidate
            print(f"bench_mujoco: ours, {setting}: {exc}", file=sys.stderr)
            continue
        apex_o = tr.metrics["apex_body_height_m"]
        wall = median_time(
            lambda s_opt=s_opt: s_opt.run(
                TorqueReplay(torques), qs, vs, duration_s=duration, full_series=False
            ),
            repeats,
        )
        ours.append((setting, abs(apex_o - apex_ours_ref) / apex_ours_ref, wall, apex_o, setup_s))
    apex = {}
    for dt in (*LADDER_S, MUJOCO_REFERENCE_S):
        opt = replace(mujoco_options_like(sim, dt), duration_s=duration)
        tr = replay(robot, torques, qs, vs, opt, load_replay(robot, opt), sim.motor_torque)
        apex[dt] = tr.metrics["apex_body_height_m"]
    apex_mj_ref = apex[MUJOCO_REFERENCE_S]
    for tol in TOLERANCES:
        name = f"simulator vs MuJoCo: paper jump, apex within {tol:.1%} of converged"
        within = [o for o in ours if o[1] <= tol]
        if not within:
            out.append(unavailable(name, f"no setting of ours reaches {tol:g}"))
            continue
        ours_label, ours_err, ours_s, ours_apex, ours_setup_s = min(within, key=lambda o: o[2])
        ok = [dt for dt in LADDER_S if abs(apex[dt] - apex_mj_ref) / apex_mj_ref <= tol]
        if not ok:
            out.append(unavailable(name, f"no MuJoCo step in {LADDER_S} reaches {tol:g}"))
            continue
        dt = max(ok)
        opt = replace(mujoco_options_like(sim, dt), duration_s=duration)
        session = load_replay(robot, opt)
        mj_s = median_time(
            lambda s=session: run_lean(s, torques, qs, vs, duration, envelope=sim.motor_torque),
            repeats,
        )
        mj_err = abs(apex[dt] - apex_mj_ref) / apex_mj_ref
        out.append(
            row(
                name,
                f"trajopt.sim {ours_label}",
                ours_s / duration,
                f"MuJoCo {version} implicitfast dt {dt:g} s",
                mj_s / duration,
                "s per simulated s",
                apex_relative_difference=abs(apex[dt] - ours_apex) / ours_apex,
                ours_apex_error=ours_err,
                mujoco_apex_error=mj_err,
                mujoco_timestep_s=dt,
                simulated_s=duration,
                ours_setup_s=ours_setup_s,
                note=(
                    f"apex error vs own converged: ours {ours_err:.1e}, MuJoCo {mj_err:.1e}; "
                    f"{duration:.2f} s simulated"
                ),
            )
        )
    return out


if __name__ == "__main__":
    import json

    result = rows("--quick" in sys.argv)
    print(json.dumps(result, indent=1, default=float))
