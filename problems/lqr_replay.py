"""TVLQR replay ("feedforward-lqr") against feedforward + PD on OCP jumps (Mars).

Rows: the rigid-paw forward jump free in pitch (30 deg, 60 knots) replayed on the near-rigid
paw (its own contact model) and on the default compliant simulator paw; the gantry forward
jump (compliant OCP, 60 knots); the vertical main job (rail, compliant); the free-pitch jump
at 120 knots. Each replay reports the simulated distance and body apex against the OCP's, and
the seconds the linearisation along the stance takes. A second table starts the simulator on
the OCP's own state just before the push and replays the rest open loop: the take-off COM
velocity and ballistic COM apex against the OCP's: the OCP's own accuracy over its push,
where the torques are saturated and feedback can only take torque away.

    python problems/lqr_replay.py     # -> results/ocp/lqr_replay.json, .md, _push.md
The problems are the uniform-grid ones this study was made with (`lean_knots=0`, the start
free to tilt: `level_start=False`); `problems/forward_jump.py` tracks the forward jumps with a
lean.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from trajopt.ocp.library import forward_jump, vertical_jump
from trajopt.ocp.solve import solve
from trajopt.ocp.validate import loss_model_for, near_rigid_paw, replay
from trajopt.report import write_markdown_table

ROOT = Path(__file__).resolve().parents[1]
MODES = ("feedforward-pd", "feedforward-lqr")


def free_pitch_rigid(knots: int):
    """The Mars forward jump free in pitch at 30 deg on the rigid paw, one uniform grid."""
    return forward_jump(
        gravity="mars",
        takeoff_angle_deg=30.0,
        gantry=False,
        losses="calibrated",
        knots=knots,
        lean_knots=0,
        flight_knots=0,  # the closed-form flight (this study's results)
    ).with_(paw_contact="rigid", level_start=False)


def cases():
    """(name, problem, paw) of every row; paw "near-rigid" or "compliant"."""
    free, fine = free_pitch_rigid(60), free_pitch_rigid(120)
    gantry = forward_jump(
        gravity="mars", takeoff_angle_deg=30.0, gantry=True, knots=60, lean_knots=0
    )
    return [
        ("forward free pitch, rigid OCP", free, "near-rigid"),
        ("forward free pitch, rigid OCP", free, "compliant"),
        ("forward gantry", gantry, "compliant"),
        ("vertical main job", vertical_jump(gravity="mars"), "compliant"),
        ("forward free pitch, rigid OCP, 120 knots", fine, "near-rigid"),
        ("forward free pitch, rigid OCP, 120 knots", fine, "compliant"),
    ]


def push_from_reference(result, loss, lead_s: float = 0.1) -> dict:
    """Open loop from the OCP's state `lead_s` before lift-off (the TVLQR reference on the
    500 Hz grid): the take-off COM velocity and ballistic COM apex against the OCP's."""
    import pinocchio as pin

    from trajopt.ocp.transcription import problem_robot
    from trajopt.ocp.validate import OcpReplay, lqr_reference
    from trajopt.sim.simulator import SimOptions, Simulator

    p = result.problem
    robot = problem_robot(p)
    sim = Simulator(robot, loss, p.gravity_m_s2, SimOptions(contact_substeps=4))
    ctrl = OcpReplay(result, "open-loop")
    ref = lqr_reference(result, sim)
    period = ref.period_s
    k0 = round((ctrl.liftoff_s - lead_s) / period)
    t0 = k0 * period

    class Shifted:
        """The replay's clock started at t0."""

        def reset(self, sim_, q, v):
            ctrl.reset(sim_, q, v)

        def __call__(self, t, q, v, contact):
            return ctrl(t + t0, q, v, contact)

    k_liftoff = round((ctrl.liftoff_s - t0) / period)
    traj = sim.run(Shifted(), ref.q[k0], ref.v[k0], duration_s=(k_liftoff + 1) * period)
    data = robot.model.createData()
    pin.centerOfMass(robot.model, data, traj.q[k_liftoff], traj.v[k_liftoff])
    vx, vz = float(data.vcom[0][0]), float(data.vcom[0][2])
    ocp_v = result.metrics["takeoff_com_velocity_m_s"]
    return {
        "start s": t0,
        "sim com vx m/s": vx,
        "ocp com vx m/s": ocp_v[0],
        "sim com vz m/s": vz,
        "ocp com vz m/s": ocp_v[1],
        "sim com apex m": float(data.com[0][2]) + vz * vz / (2 * p.gravity_m_s2),
        "ocp com apex m": result.metrics["com_apex_m"],
    }


def rel(sim, ocp):
    return None if sim is None or ocp is None else (sim - ocp) / ocp


def main() -> int:
    rows, solved = [], {}
    for name, problem, paw in cases():
        if name not in solved:
            solved[name] = solve(problem)
        result = solved[name]
        if not result.success:
            raise RuntimeError(f"{name}: the OCP did not converge ({result.status})")
        loss = near_rigid_paw(loss_model_for(problem)) if paw == "near-rigid" else None
        row = {
            "case": name,
            "sim paw": paw,
            "ocp distance m": result.metrics.get("distance_m"),
            "ocp apex m": result.metrics["apex_body_height_m"],
        }
        for mode in MODES:
            wall = time.perf_counter()
            out = replay(result, mode, loss=loss)
            ctrl = out["trajectory"].metadata["controller"]
            tag = "pd" if mode == "feedforward-pd" else "lqr"
            dist = out.get("sim_distance_m")
            row[f"{tag} distance m"] = dist
            row[f"{tag} distance err"] = rel(dist, row["ocp distance m"])
            row[f"{tag} apex m"] = out["sim_apex_body_height_m"]
            row[f"{tag} apex err"] = out["apex_relative_error"]
            row[f"{tag} replay s"] = time.perf_counter() - wall
            if tag == "lqr":
                row["lqr linearisation s"] = ctrl["lqr"]["linearisation_s"]
        rows.append(row)
        print(json.dumps(row), flush=True)
    pushes = []
    for name, problem, paw in cases():
        if paw != "near-rigid":
            continue
        row = {
            "case": name,
            **push_from_reference(solved[name], near_rigid_paw(loss_model_for(problem))),
        }
        pushes.append(row)
        print(json.dumps(row), flush=True)
    out_dir = ROOT / "results" / "ocp"
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "lqr_replay.json").write_text(
        json.dumps({"replays": rows, "push_from_reference": pushes}, indent=1) + "\n"
    )
    write_markdown_table(
        out_dir / "lqr_replay.md",
        "TVLQR replay against feedforward + PD (Mars)",
        "problems/lqr_replay.py",
        list(rows[0]),
        rows,
        "Errors relative to the OCP's distance and body apex.",
    )
    write_markdown_table(
        out_dir / "lqr_replay_push.md",
        "The OCP's push replayed open loop from its own state 0.1 s before lift-off (near-rigid)",
        "problems/lqr_replay.py",
        list(pushes[0]),
        pushes,
        "The OCP's own accuracy over its (saturated) push.",
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
