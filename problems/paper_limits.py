"""The OCP under each of the paper's limits, next to the paper's PID protocol and its numbers.

Methods: for every (torque limit, squat angle, spring) the paper reports, on the biped on the
rail (symmetric one-leg rig, hips locked):
1. the optimal jump (OCP, rail, nominal flight posture) and its replay in our simulator, open
   loop and feedforward + PD;
2. the paper's protocol (PID to 17.5 deg, 1.3 s squat, 0.5 s hold, saturated jump) and the
   max-effort heuristic (full torque until lift-off), both in our simulator on the same robot;
3. the paper's measured or simulated height.
The loss model is the simulator's calibrated fit (trajopt/sim/loss_fit.json) when it exists,
otherwise the simulator's default LossModel (knee damping 0.1 Nms/rad, no motor friction):
the table says which. A PD squat can overshoot the commanded angle under the
spring and the weight, so the OCP is also solved with the squat limit the protocol actually
reached (like for like). The OCP's stance paw is the simulator's compliant paw (the default);
80 stance knots, so that the step resolving its contact mode (<= 2.2 ms) leaves the slowest push
(14.4 Nm) its length. Writes results/ocp_vs_paper.md and results/ocp/paper_limits.json.

    python problems/paper_limits.py
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from trajopt.ocp import library
from trajopt.ocp.library import vertical_jump

ROOT = Path(__file__).resolve().parents[1]
KNOTS = 80  # stance knots (see the module docstring)
CONVERGENCE_KNOTS = (60, 120)
# (torque Nm, squat deg, spring N/m, gravity, paper body apex m, source)
CASES = [
    (14.4, 90.0, 435.0, "earth", 0.92, "experiment"),
    (18.0, 90.0, 435.0, "earth", 1.01, "experiment"),
    (21.6, 90.0, 435.0, "earth", 1.07, "experiment"),
    (18.0, 115.0, 435.0, "earth", 1.141, "experiment"),
    (24.8, 120.0, 435.0, "earth", 1.41, "Simscape"),
    (24.8, 120.0, 870.0, "earth", 1.52, "Simscape"),
    (24.8, 120.0, 435.0, "mars", 3.31, "Simscape"),
    (24.8, 120.0, 870.0, "mars", 3.63, "Simscape"),
]


def build_problem(**options):
    """`trajopt solve problems/paper_limits.py --torque-limit 18 --squat-deg 115`."""
    return library.build_problem("vertical-jump", **options)


def loss_model():
    from trajopt.sim.losses import LOSS_FIT_FILE, LossModel

    if LOSS_FIT_FILE.is_file():
        import hashlib

        loss = LossModel.calibrated()
        digest = hashlib.sha256(LOSS_FIT_FILE.read_bytes()).hexdigest()[:12]
        return loss, (
            f"calibrated (trajopt/sim/loss_fit.json, sha256 {digest}...: motor damping "
            f"{loss.motor_damping_nms_per_rad:.4g} Nms/rad, motor friction "
            f"{loss.motor_friction_nm:.3g} Nm, knee damping {loss.knee_damping_nms_per_rad:.3g} "
            f"Nms/rad)"
        )
    return LossModel(), "simulator default LossModel() (no calibration file yet)"


def run_case(torque, squat, spring, gravity, loss):
    from trajopt.ocp.solve import solve
    from trajopt.ocp.validate import near_rigid_paw, replay
    from trajopt.sim.protocol import paper_params, simulate_jump

    row = {
        "torque_limit_nm": torque,
        "squat_deg": squat,
        "spring_n_per_m": spring,
        "gravity": gravity,
    }
    for proto in ("paper", "max-effort"):
        sim = simulate_jump(
            paper_params(spring),
            torque,
            squat,
            gravity,
            loss,
            proto,
            use_symmetry=True,
            full_series=False,
        )
        key = "pid" if proto == "paper" else "max_effort"
        row[f"{key}_apex_m"] = sim.metrics["apex_body_height_m"]
        row[f"{key}_paw_m"] = sim.metrics["paw_clearance_m"]
        row[f"{key}_squat_reached_deg"] = sim.metrics["squat_reached_deg"]
    reached = max(squat, row["pid_squat_reached_deg"], row["max_effort_squat_reached_deg"])
    for tag, sq in (("ocp", squat), ("ocp_reached", min(reached, 150.0))):
        problem = vertical_jump(
            gravity=gravity,
            torque_limit_nm=torque,
            squat_deg=sq,
            spring_n_per_m=spring,
            losses=loss,
            knots=KNOTS,
        )
        result = solve(problem)
        row[f"{tag}_status"] = result.status
        row[f"{tag}_squat_limit_deg"] = sq
        if not result.success:
            row[f"{tag}_apex_m"] = None
            continue
        row[f"{tag}_apex_m"] = result.metrics["apex_body_height_m"]
        row[f"{tag}_paw_m"] = result.metrics["paw_clearance_m"]
        row[f"{tag}_solve_time_s"] = result.solve_time_s
        if tag == "ocp":
            for mode in ("open-loop", "feedforward-pd"):
                rep = replay(result, mode, loss=loss)
                row[f"ocp_sim_{mode}_apex_m"] = rep["sim_apex_body_height_m"]
            rigid = replay(result, "open-loop", loss=near_rigid_paw(loss))
            row["ocp_sim_rigid_paw_apex_m"] = rigid["sim_apex_body_height_m"]
            name = f"paper_{gravity}_{torque:g}Nm_{squat:g}deg_k{spring:g}".replace(".", "p")
            result.save(ROOT / "results" / "ocp" / name)
    return row


def fmt(x, digits=3):
    return "-" if x is None else f"{x:.{digits}f}"


def convergence(row, loss, knots=CONVERGENCE_KNOTS):
    """OCP@reached for one case at refined stance grids, with a Richardson extrapolation.

    RATTLE is second order: apex(N) ~ apex* - C / N^2, so apex* ~ (4 apex(2N) - apex(N)) / 3.
    """
    from trajopt.ocp.solve import solve

    apex, stance, bound = [], [], []
    for n in knots:
        problem = vertical_jump(
            gravity=row["gravity"],
            torque_limit_nm=row["torque_limit_nm"],
            squat_deg=row["ocp_reached_squat_limit_deg"],
            spring_n_per_m=row["spring_n_per_m"],
            losses=loss,
            knots=n,
        )
        result = solve(problem)
        apex.append(result.metrics["apex_body_height_m"] if result.success else None)
        stance.append(result.metrics["stance_duration_s"])
        bound.append(n * result.metrics["stance_max_step_s"])
    extrapolated = (4 * apex[-1] - apex[-2]) / 3 if None not in apex[-2:] else None
    return {
        "knots": list(knots),
        "apex_m": apex,
        "stance_duration_s": stance,
        "stance_bound_s": bound,
        "richardson_apex_m": extrapolated,
    }


def write_markdown(rows, loss_name, path, conv=None):
    lines = [
        "# Optimal jumps (OCP) under the paper's limits, against the paper's protocol",
        "",
        "Produced by `python problems/paper_limits.py` (do not edit by hand). Biped on the",
        "vertical rail, hips locked (symmetric one-leg rig), body apex above the ground at the",
        "5-bar motor axes, in metres. Loss model: " + loss_name + ".",
        "",
        "Columns: **paper** = the paper's number (experiment or Simscape); **PID** = the paper's",
        "protocol in our simulator; **max-effort** = full torque until lift-off in our",
        "simulator; **OCP** = the optimal jump under the stated squat limit, with its replay in the",
        "simulator open loop (**sim OL**) and with feedforward + PD (**sim FF+PD**) on the",
        "simulator's compliant TPU paw, which the OCP's stance models (so these columns check",
        "the transcription), and open loop on a near-rigid paw (**sim OL rigid paw**, 1e6 N/m,",
        "for comparison: a stiffer paw returns the compression the OCP planned with);",
        "**squat PID** = the squat the protocol's PD actually reached (a PD can overshoot the",
        "command under the spring and the weight); **OCP@reached** = the OCP allowed that squat,",
        "the like-for-like bound for PID and max-effort. Gains are OCP@reached over PID and over",
        "max-effort.",
        "",
        "| g | torque Nm | squat deg | k N/m | paper | PID | max-effort | squat PID | OCP | sim OL |"
        " sim FF+PD | sim OL rigid paw | OCP@reached | gain vs PID | gain vs max-effort |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        best = r.get("ocp_reached_apex_m")
        gain_pid = None if best is None else best - r["pid_apex_m"]
        gain_max = None if best is None else best - r["max_effort_apex_m"]
        lines.append(
            f"| {r['gravity']} | {r['torque_limit_nm']:g} | {r['squat_deg']:g} | "
            f"{r['spring_n_per_m']:g} | {r['paper_apex_m']:.3g} ({r['paper_source']}) | "
            f"{fmt(r['pid_apex_m'])} | {fmt(r['max_effort_apex_m'])} | "
            f"{fmt(r['pid_squat_reached_deg'], 1)} | {fmt(r.get('ocp_apex_m'))} | "
            f"{fmt(r.get('ocp_sim_open-loop_apex_m'))} | "
            f"{fmt(r.get('ocp_sim_feedforward-pd_apex_m'))} | "
            f"{fmt(r.get('ocp_sim_rigid_paw_apex_m'))} | {fmt(best)} | "
            f"{fmt(gain_pid)} | {fmt(gain_max)} |"
        )
    if conv:
        knots = conv[0]["knots"]
        lines += [
            "",
            "## Grid convergence of the OCP",
            "",
            "The OCP's stance scheme (RATTLE) is second order: OCP@reached on refined stance",
            "grids (stance duration in brackets), with the Richardson extrapolation",
            "(4 apex(2N) - apex(N)) / 3. With the compliant paw, N also bounds the stance",
            "(T <= N h_max, the step that resolves the paw's contact mode): where the stance sits",
            "at that bound the optimum is limited by it (a longer push or a countermovement from",
            "a shallower squat would do better) and the extrapolation mixes both effects.",
            "",
            "| case | " + " | ".join(f"N = {n}" for n in knots) + " | Richardson | max-effort |",
            "|---|" + "---|" * (len(knots) + 2),
        ]
        for c in conv:
            r = c["row"]
            lines.append(
                f"| {r['torque_limit_nm']:g} Nm, {r['spring_n_per_m']:g} N/m, {r['gravity']} | "
                + " | ".join(
                    f"{fmt(a)} ({t * 1e3:.0f} ms{' = bound' if t >= 0.999 * b else ''})"
                    for a, t, b in zip(
                        c["apex_m"], c["stance_duration_s"], c["stance_bound_s"], strict=True
                    )
                )
                + f" | {fmt(c['richardson_apex_m'])} | {fmt(r['max_effort_apex_m'])} |"
            )
        lines += [
            "",
            f"The table's rows use N = {KNOTS}. The OCP, max-effort and the replays all run on",
            "the calibrated compliant paw.",
        ]
    path.write_text("\n".join(lines) + "\n")


def main() -> int:
    loss, loss_name = loss_model()
    rows = []
    t0 = time.perf_counter()
    for i, (torque, squat, spring, gravity, paper, source) in enumerate(CASES):
        row = run_case(torque, squat, spring, gravity, loss)
        row.update(paper_apex_m=paper, paper_source=source)
        rows.append(row)
        print(
            f"[{i + 1}/{len(CASES)} {time.perf_counter() - t0:.0f} s] {json.dumps(row)}", flush=True
        )
    out = ROOT / "results" / "ocp" / "paper_limits.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    conv = []
    for i in (5, 7):  # 24.8 Nm, 120 deg, k = 870, on Earth and on Mars
        c = convergence(rows[i], loss)
        print(f"convergence: {json.dumps(c)}", flush=True)
        conv.append({**c, "row": rows[i]})
    write_markdown(rows, loss_name, ROOT / "results" / "ocp_vs_paper.md", conv)
    out.write_text(
        json.dumps(
            {
                "loss_model": loss_name,
                "rows": rows,
                "convergence": [{k: v for k, v in c.items() if k != "row"} for c in conv],
            },
            indent=1,
        )
        + "\n"
    )
    print(f"wrote {out} and results/ocp_vs_paper.md")
    ok = all(r.get("ocp_apex_m") is not None for r in rows)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
