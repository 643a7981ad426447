"""Consecutive hops, a hop over a wall and a quadruped bound on Mars (issue 19's numbers).

Rows (each solved with IPOPT, audited, replayed in the simulator with feedforward + PD on the
near-rigid paw, the OCP's own contact model, and on the default compliant paw):
- hops3_rig: three consecutive hops of the OLYMPUS rail rig (one 5-bar leg on the vertical
  rail, urdf/olympus_leg.urdf: the paper's experiments run the biped on this rail), each to at
  least 1 m of body apex, least electrical energy; per hop: motor work, electrical energy, the
  springs' energy, the replay's apex.
- single_1..3: one jump from rest of the same rig to each hop's apex (hops 1 at that apex,
  least electrical energy), the baseline the consecutive hops save energy against.
- hops3_biped_rail: the two-leg biped on the same rail (both legs alike: twice the rig).
- biped_single_1..3: the biped on the rail's jumps from rest to its hops' apexes.
- hops3_biped_planar: the biped free to pitch (planar base x, z, pitch): its COM is 13.8 mm
  behind its paws, so it pitches in a vertical jump; reported as IPOPT ends.
- obstacle_biped_planar: the planar biped over a 1 m wall 1.5 m ahead, least electrical
  energy, from its balanced stance (problems.balanced_stance), started from the 30 deg
  forward jump on the same phases; the replays' clearance over the wall (FF+PD on both paws
  and feedforward + TVLQR on the near-rigid one).
- bound_quadruped: the quadruped (urdf/olympus_quadruped.urdf) bounding 1 m in 2 strides for
  the least electrical energy (`problems.bound`'s default); the replay's distance, whether it
  stays up and how much of it makes and breaks contacts when the plan does.

Writes results/ocp/hops_study.md and .json after each row (an interrupted run keeps the
finished rows; `--only ROW` re-runs one and keeps the others). A row that did not converge
says so and carries no values.

    python problems/hop_study.py [--only hops3_rig] [--only single_1 ...]
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path

import numpy as np

from trajopt.model.olympus import OlympusParams, build_robot
from trajopt.ocp.sequence.audit import (
    energy_audit,
    hop_report,
    landing_report,
    total_electrical_energy_j,
    wall_clearance_m,
)
from trajopt.ocp.sequence.hop_replay import flight_windows, hop_apexes, replay_hops
from trajopt.ocp.sequence.problems import PushGrid, bound, forward_jump, hops, obstacle_hop
from trajopt.ocp.sequence.replay import (
    body_heights,
    body_metrics,
    contact_schedule_match,
    replay,
    to_trajectory,
)
from trajopt.ocp.sequence.solve import solve
from trajopt.report import cell
from trajopt.robots.olympus import posture_term
from trajopt.sim.simulator import SimulationError

OUT = Path("results") / "ocp"
GRAVITY = "mars"
MIN_APEX_M = 1.0
WALL = {"wall_distance_m": 1.5, "wall_height_m": 1.0, "wall_width_m": 0.1}
PAWS = {"rigid": "sim_pd", "compliant": "sim_pd_compliant_paw"}
LQR_PAWS = {"rigid": "sim_lqr", "compliant": "sim_lqr_compliant_paw"}
# The hop over the wall leans over its paws for ~1.3 s (unstable, time constant ~0.34 s on
# Mars): its squat on 60 knots, not 20 (59 ms steps: every replay diverged in the lean and
# hit the wall or fell short of it); 10 cm over the wall for the replays' tracking error
# (with 5 cm: 103.7 J, its TVLQR replay diverged and FF+PD on the compliant paw clipped the
# wall by 3 cm).
OBSTACLE_GRID = PushGrid(squat_knots=60, flight_knots=40)
OBSTACLE_MARGIN_M = 0.1


def rig():
    return build_robot(OlympusParams(legs=1, base="rail", lock_hips=True, name="olympus_leg"))


def biped(base: str):
    return build_robot(OlympusParams(legs=2, base=base, lock_hips=True, name=f"olympus_biped_{base}"))


def quadruped():
    return build_robot(OlympusParams(legs=4, base="free_flyer", lock_hips=False, name="olympus_quadruped"))


class Heartbeat:
    """Prints '[row] still solving, N s' every `period_s` while a solve runs."""

    def __init__(self, name: str, period_s: float = 60.0) -> None:
        self.name, self.period_s = name, period_s
        self.stop = threading.Event()

    def __enter__(self):
        t0 = time.perf_counter()

        def beat():
            while not self.stop.wait(self.period_s):
                print(f"[{self.name}] still solving, {time.perf_counter() - t0:.0f} s", flush=True)

        threading.Thread(target=beat, daemon=True).start()
        return self

    def __exit__(self, *exc):
        self.stop.set()


def solve_from(problem, start, max_iter: int):
    """Solve `start` (a problem of the same variables), then `problem` warm-started from its
    optimum (through `problem`'s seed costs first, if any); every stage in `stages`, their
    iterations and times summed. A start that did not converge is returned as the result."""
    first = solve(start, max_iter=max_iter)
    if not first.success:
        return first
    runs = [first]
    if problem.seed_costs:
        runs.append(solve(problem.seed_problem(), max_iter=max_iter, warm_start=runs[-1]))
    runs.append(solve(problem, max_iter=max_iter, warm_start=runs[-1]))
    result = runs[-1]
    result.stages = [s for r in runs for s in r.stages]
    result.iterations = sum(r.iterations for r in runs)
    result.solve_time_s = sum(r.solve_time_s for r in runs)
    result.wall_time_s = sum(r.wall_time_s for r in runs)
    return result


def solved(name: str, robot, problem, max_iter: int = 1500, start=None):
    """Solve (from `start`'s optimum if given: `solve_from`) and start the row: status,
    iterations, IPOPT's time (every stage)."""
    with Heartbeat(name):
        result = solve(problem, max_iter=max_iter) if start is None else solve_from(problem, start, max_iter)
    row = {
        "row": name,
        "robot": robot.name,
        "problem": problem.name,
        "status": result.status,
        "success": result.success,
        "iterations": result.iterations,
        "solve_time_s": result.solve_time_s,
        "stages": result.stages,
    }
    if result.success:
        audit = energy_audit(result)
        row.update({k: v for k, v in audit.as_dict().items() if k != "phase_energy_residues_j"})
        row.update({f"term_{k}": v for k, v in result.terms.items()})
        row.update({f"ocp_{k}": v for k, v in body_metrics(robot, to_trajectory(result), problem.heading_deg).items()})
    return result, row


def replays(result, row: dict, each=None, synchronised: bool = False, tvlqr: bool = False) -> None:
    """FF+PD replays on both paws (`synchronised`: re-timed at each touchdown, the hops', and
    TVLQR through each push on both paws too; `tvlqr`: time-indexed TVLQR through the first
    push on both paws too); `each(run, prefix)` adds the row's own measures."""
    robot = result.problem.robot
    runs = [("ffpd", paw, prefix) for paw, prefix in PAWS.items()]
    if synchronised or tvlqr:
        runs += [("tvlqr", paw, prefix) for paw, prefix in LQR_PAWS.items()]
    for mode, paw, prefix in runs:
        try:
            if synchronised:
                run, sim, _, _ = replay_hops(result, paw=paw, mode=mode)
            else:
                run, sim = replay(result, mode, paw=paw)
        except SimulationError as exc:  # a diverged replay is reported, never measured
            row[f"{prefix}_error"] = str(exc)
            continue
        row.update({f"{prefix}_{k}": v for k, v in sim.items()})
        row[f"{prefix}_lowest_body_height_m"] = lowest_body_height(robot, run.q)
        if each is not None:
            each(run, prefix)


def lowest_body_height(robot, q: np.ndarray) -> float:
    return float(body_heights(robot, q).min())


def run_hops(name: str, robot, n: int = 3, seed_releases_liftoff: bool = True) -> dict:
    problem = hops(robot, n, GRAVITY, MIN_APEX_M, terms=[posture_term(robot)], seed_releases_liftoff=seed_releases_liftoff)
    result, row = solved(name, robot, problem)
    row["seed_releases_liftoff"] = seed_releases_liftoff
    if not result.success:
        return row
    per_hop = hop_report(result)
    row.update(landing_report(result))
    row["electrical_energy_j"] = total_electrical_energy_j(result)

    def each(run, prefix):
        apexes = hop_apexes(robot, run, [h["takeoff_time_s"] for h in per_hop])
        row[f"{prefix}_flights"] = len(flight_windows(run))
        for h, apex in zip(per_hop, apexes, strict=True):
            h[f"{prefix}_apex_body_height_m"] = apex
            h[f"{prefix}_apex_relative_error"] = apex / h["apex_body_height_m"] - 1

    replays(result, row, each, synchronised=True)
    row["hops"] = per_hop
    return row


SINGLES = {"hops3_rig": "single", "hops3_biped_rail": "biped_single"}  # hop row -> its singles' prefix


def run_single(name: str, hop: int, rows: dict, ref_name: str = "hops3_rig") -> dict:
    """One jump from rest of `ref_name`'s robot to that row's hop `hop` apex."""
    ref, prefix = rows.get(ref_name, {}), SINGLES[ref_name]
    if not ref.get("success"):
        raise SystemExit(f"{name}: needs a converged {ref_name} row first (python problems/hop_study.py --only {ref_name})")
    apex = ref["hops"][hop - 1]["apex_body_height_m"]
    for other in (f"{prefix}_{i}" for i in range(1, hop)):  # the same problem solves the same
        if rows.get(other, {}).get("success") and abs(rows[other]["min_apex_m"] - apex) < 1e-6:
            return {**rows[other], "row": name, "same_as": other}
    robot = rig() if ref_name == "hops3_rig" else biped("rail")
    problem = hops(robot, 1, GRAVITY, apex, terms=[posture_term(robot)], seed_releases_liftoff=ref["seed_releases_liftoff"])
    result, row = solved(name, robot, problem)
    row["min_apex_m"] = apex
    if result.success:
        row["hops"] = hop_report(result)
        row.update(landing_report(result))
        row["electrical_energy_j"] = total_electrical_energy_j(result)
    return row


def run_obstacle(name: str) -> dict:
    """Started from the longest 30 deg forward jump on the same phases: from the ballistic
    guess (which moves a planar base only vertically) the copper-loss seed ended
    Infeasible_Problem_Detected after 1093 iterations, even from the balanced stance."""
    robot = biped("planar")
    posture = [posture_term(robot)]
    problem = obstacle_hop(robot, GRAVITY, **WALL, grid=OBSTACLE_GRID, terms=posture,
                           clearance_margin_m=OBSTACLE_MARGIN_M)
    start = forward_jump(robot, GRAVITY, 30.0, grid=OBSTACLE_GRID, terms=posture)
    result, row = solved(name, robot, problem, start=start)
    row.update(WALL)
    row["clearance_margin_m"] = OBSTACLE_MARGIN_M
    if not result.success:
        return row
    wall = (WALL["wall_distance_m"], WALL["wall_height_m"], WALL["wall_width_m"])
    row["ocp_clearance_m"] = wall_clearance_m(robot, to_trajectory(result).q, *wall)
    row["electrical_energy_j"] = total_electrical_energy_j(result)

    def each(run, prefix):
        row[f"{prefix}_clearance_m"] = wall_clearance_m(robot, run.q, *wall)

    replays(result, row, each)
    try:  # the stabilising replay: feedforward + TVLQR through the stance, near-rigid paw
        run, sim = replay(result, "tvlqr", paw="rigid")
    except SimulationError as exc:
        row["sim_lqr_rigid_error"] = str(exc)
    else:
        row.update({f"sim_lqr_rigid_{k}": v for k, v in sim.items()})
        each(run, "sim_lqr_rigid")
    for prefix in ("sim_pd", "sim_pd_compliant_paw", "sim_lqr_rigid"):
        if f"{prefix}_distance_m" in row:
            row[f"{prefix}_distance_relative_error"] = row[f"{prefix}_distance_m"] / row["ocp_distance_m"] - 1
    return row


def run_bound(name: str, strides: int = 2) -> dict:
    """`problems.bound`'s default: the least electrical energy for 1 m (its docstring)."""
    robot = quadruped()
    problem = bound(robot, GRAVITY, strides=strides, terms=[posture_term(robot)])
    result, row = solved(name, robot, problem, 2000)
    row["strides"] = strides
    row.update({t.key: t.lower for t in problem.terms if t.name in ("distance", "body_height")})
    if not result.success:
        return row
    row["electrical_energy_j"] = total_electrical_energy_j(result)
    plan = to_trajectory(result)
    row["ocp_flight_durations_s"] = [round(float(ph.t[-1] - ph.t[0]), 4) for ph in result.phases if not ph.contacts]

    def each(run, prefix):
        start = row["ocp_distance_m"]
        row[f"{prefix}_distance_relative_error"] = row[f"{prefix}_distance_m"] / start - 1
        up = row[f"{prefix}_lowest_body_height_m"] > 0.5 * float(body_heights(robot, plan.q[:1])[0])
        upright = all(abs(row[f"{prefix}_{a}_end_deg"]) < 45.0 for a in ("roll", "pitch"))
        row[f"{prefix}_stays_up"] = bool(up and upright)
        row[f"{prefix}_contact_schedule_match"] = contact_schedule_match(result.problem, plan, run)

    replays(result, row, each, tvlqr=True)  # TVLQR through the first push, then FF+PD
    return row


ROWS = {
    "hops3_rig": lambda rows: run_hops("hops3_rig", rig()),
    "single_1": lambda rows: run_single("single_1", 1, rows),
    "single_2": lambda rows: run_single("single_2", 2, rows),
    "single_3": lambda rows: run_single("single_3", 3, rows),
    "biped_single_1": lambda rows: run_single("biped_single_1", 1, rows, "hops3_biped_rail"),
    "biped_single_2": lambda rows: run_single("biped_single_2", 2, rows, "hops3_biped_rail"),
    "biped_single_3": lambda rows: run_single("biped_single_3", 3, rows, "hops3_biped_rail"),
    # the bipeds' seeds keep the zero-force lift-offs: from the released seed both ran to the
    # iteration limit (1639 and 1666 iterations), from the copper-loss seed of the same
    # problem they converge
    "hops3_biped_rail": lambda rows: run_hops("hops3_biped_rail", biped("rail"), seed_releases_liftoff=False),
    "hops3_biped_planar": lambda rows: run_hops("hops3_biped_planar", biped("planar"), seed_releases_liftoff=False),
    "obstacle_biped_planar": lambda rows: run_obstacle("obstacle_biped_planar"),
    "bound_quadruped": lambda rows: run_bound("bound_quadruped"),
}


# ----------------------------------------------------------------------------- report
def table(columns: list[str], rows: list[dict]) -> list[str]:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    return lines + ["| " + " | ".join(cell(r.get(c)) for c in columns) + " |" for r in rows]


SUMMARY = ["row", "robot", "status", "iterations", "solve_time_s", "result", "electrical_energy_j",
           "motor_work_j", "energy_residue_relative", "ocp_apex_body_height_m", "ocp_distance_m"]  # fmt: skip


def verdict(r: dict) -> str:
    """'yes' for a converged row whose energy audit closes within 1 % of the motor work; else
    why it is not a result."""
    if not r.get("success"):
        return "no: not converged"
    if r.get("energy_residue_relative", 1.0) >= 0.01:
        return "no: energy audit open"
    return "yes"
HOP = ["hop", "apex_body_height_m", "sim_lqr_apex_relative_error", "sim_lqr_compliant_paw_apex_relative_error",
       "sim_pd_apex_body_height_m", "sim_pd_apex_relative_error",
       "sim_pd_compliant_paw_apex_relative_error", "motor_work_j", "electrical_energy_j",
       "single_motor_work_j", "single_electrical_energy_j", "electrical_saving", "impact_j",
       "spring_energy_stored_j", "spring_energy_returned_j", "spring_returned_fraction",
       "spring_share_of_push", "energy_residue_relative"]  # fmt: skip


def hop_rows(rows: dict, name: str) -> list[dict]:
    """The row's hops, each beside its single jump from rest to the same apex (`SINGLES`)."""
    out = []
    for h in rows[name].get("hops", []):
        h = dict(h)
        single = rows.get(f"{SINGLES.get(name)}_{h['hop']}", {})
        if single.get("success"):
            s = single["hops"][0]
            h["single_motor_work_j"] = s["motor_work_j"]
            h["single_electrical_energy_j"] = s["electrical_energy_j"]
            h["electrical_saving"] = 1 - h["electrical_energy_j"] / s["electrical_energy_j"]
        out.append(h)
    return out


NOTES = {
    "bound_quadruped": [
        "The bound travels at least `distance` (m) in `strides` strides (rear pair, flight, front "
        "pair, flight) for the least electrical energy, the body frame at least `body_height` (m) up "
        "(`distance`, `body_height`; `ocp_flight_durations_s` in the JSON: the "
        "durations of its flights), the swinging pair at least 3 cm up through the other pair's "
        "stance (`swing_clearance`) and a `joint_acceleration` regulariser in the cost. Its "
        "replays are time-indexed: FF+PD (sim_pd*), and TVLQR through the first push then FF+PD "
        "(sim_lqr*); `contact_schedule_match` is the share of the replay's steps whose touching "
        "paws are the plan's phase's; stays up: the body above half its start height and roll, "
        "pitch within 45 deg at the end.",
        "",
    ],
    "obstacle_biped_planar": [
        "Clearance: the paws' least height over the wall's top while a paw's centre is over it "
        "(inf: no paw over the wall, the replay landed short of it); the OCP keeps "
        "`clearance_margin_m` over it. sim_lqr_rigid: feedforward + TVLQR through the stance "
        "(trajopt.ocp.sequence.stabilise), then FF+PD, on the near-rigid paw. Distance errors: "
        "simulator / OCP - 1 of the body's travel; pitch at the end of the replay (the OCP's "
        "touchdown).",
        "",
    ],
}


BOUND_REPLAY = ["replay", "distance_m", "distance_relative_error", "stays_up", "contact_schedule_match",
                "roll_end_deg", "pitch_end_deg", "yaw_end_deg", "lowest_body_height_m", "error"]
REPLAY_NAMES = {"sim_pd": "FF+PD, near-rigid paw", "sim_pd_compliant_paw": "FF+PD, compliant paw",
                "sim_lqr": "TVLQR, near-rigid paw", "sim_lqr_compliant_paw": "TVLQR, compliant paw"}


def bound_replays(row: dict) -> list[dict]:
    """One row per replay of the bound (its `prefix_*` keys)."""
    out = []
    for prefix, name in REPLAY_NAMES.items():
        keys = {c: row.get(f"{prefix}_{c}") for c in BOUND_REPLAY[1:]}
        if any(v is not None for v in keys.values()):
            out.append({"replay": name, **keys})
    return out


def write(rows: dict) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "hops_study.json").write_text(json.dumps(rows, indent=1, default=float) + "\n")
    ordered = [{**rows[n], "result": verdict(rows[n])} for n in ROWS if n in rows]
    lines = [
        "# Consecutive hops, a hop over a wall and a quadruped bound on Mars",
        "",
        "Produced by `python problems/hop_study.py` (rows one at a time: `--only ROW`). IPOPT "
        "(MUMPS); `iterations` and `solve_time_s` (IPOPT's own wall time) add both stages of a "
        "seeded solve (copper losses first, then the electrical energy; `stages` in the JSON). "
        "A row whose status is not Solve_Succeeded carries no values and is not a result; nor is "
        "a converged one whose energy audit leaves more than 1 % of the motor work unexplained "
        "(`result`: the transcription was exploited there). "
        "Replays: feedforward + PD in the simulator, `sim_pd` on its near-rigid paw (the OCP's "
        "own rigid contact), `sim_pd_compliant_paw` on its default TPU paw, which the OCP does "
        "not model; the hops' replays re-time the plan at each touchdown the simulator detects "
        "and follow the body's height in the air (trajopt.ocp.sequence.hop_replay), and "
        "`sim_lqr` (near-rigid paw) and `sim_lqr_compliant_paw` add TVLQR through each push "
        "(the stabilised replay: its terminal cost on the take-off momentum corrects what a "
        "hop gained or lost in the air); each hop's apex is the body's highest point in the "
        "simulator's flight nearest the plan's take-off. Electrical energy: per motor max(0, tau w + 1.5 R (tau / k_t)^2), no "
        "regeneration, exact on the solution (the OCP minimises it smoothed over 0.1 W).",
        "",
        "The hops are the rail rig's (one leg of the biped on the paper's vertical rail, "
        "urdf/olympus_leg.urdf, the default of `trajopt solve hops`): the free biped's COM is "
        "13.8 mm behind its paws, so it pitches in a vertical jump (results/ocp/sequence_study.md) "
        "and would land three hops pitched; hops3_biped_rail is the two-leg biped on the same "
        "rail, hops3_biped_planar the biped free to pitch. single_k is one jump from rest to hop "
        "k's apex with the same accounting (squat, push, rise and fall; its landing to rest "
        "apart); a single_k whose apex equals an earlier one's within 1e-6 m is that row "
        "(`same_as`).",
        "",
        *table(SUMMARY, ordered),
        "",
    ]
    for name in ("hops3_rig", "hops3_biped_rail", "hops3_biped_planar"):
        if rows.get(name, {}).get("hops"):
            lines += [f"## {name}: per hop", "", *table(HOP, hop_rows(rows, name)), ""]
    for name, prefix in SINGLES.items():
        hop_row, singles = rows.get(name, {}), [rows.get(f"{prefix}_{i}", {}) for i in (1, 2, 3)]
        if hop_row.get("success") and all(r.get("success") for r in singles):
            seq = hop_row["electrical_energy_j"]
            sep = sum(r["hops"][0]["electrical_energy_j"] + r["landing_electrical_energy_j"] for r in singles)
            lines += [
                f"{name}: three consecutive hops, the final landing to rest included: {seq:.2f} J of "
                f"electrical energy; three separate jumps from rest to the same apexes ({prefix}_1..3), "
                f"each landing to rest: {sep:.2f} J ({100 * (1 - seq / sep):.1f} % saved by hopping on).",
                "",
            ]
    rig_row = rows.get("hops3_rig", {})
    biped_row = rows.get("hops3_biped_rail", {})
    if rig_row.get("success") and biped_row.get("success"):
        ratio = biped_row["electrical_energy_j"] / rig_row["electrical_energy_j"]
        lines += [
            f"The two-leg biped on the rail needs {ratio:.3f} x the rig's electrical energy for "
            "the same three hops (both legs do what the rig's one leg does: 2 expected).",
            "",
        ]
    for name, cols in (
        ("obstacle_biped_planar", ["row", "status", "electrical_energy_j", "clearance_margin_m", "ocp_distance_m",
                                   "ocp_clearance_m", "ocp_pitch_end_deg", "sim_lqr_rigid_clearance_m",
                                   "sim_lqr_rigid_distance_relative_error", "sim_lqr_rigid_pitch_end_deg",
                                   "sim_pd_clearance_m", "sim_pd_distance_relative_error", "sim_pd_pitch_end_deg",
                                   "sim_pd_compliant_paw_clearance_m", "sim_pd_compliant_paw_distance_relative_error",
                                   "sim_pd_compliant_paw_pitch_end_deg", "sim_lqr_rigid_error", "sim_pd_error",
                                   "sim_pd_compliant_paw_error"]),
        ("bound_quadruped", ["row", "status", "strides", "distance", "body_height", "electrical_energy_j",
                             "ocp_distance_m", "ocp_pitch_end_deg", "ocp_flight_durations_s",
                             "energy_residue_relative"]),
    ):  # fmt: skip
        if name in rows:
            lines += [f"## {name}", "", *table(cols, [rows[name]]), ""]
            if name == "bound_quadruped" and rows[name].get("success"):
                lines += [*table(BOUND_REPLAY, bound_replays(rows[name])), ""]
            lines += NOTES.get(name, [])
    (OUT / "hops_study.md").write_text("\n".join(lines))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=sorted(ROWS), action="append", help="a row to (re)run; repeatable")
    args = parser.parse_args(argv)
    path = OUT / "hops_study.json"
    rows = json.loads(path.read_text()) if path.exists() else {}
    for name in args.only or list(ROWS):
        print(f"[{name}] solving ...", flush=True)
        t0 = time.perf_counter()
        r = ROWS[name](rows)
        if path.exists():  # another run of this script may have written rows meanwhile
            rows = json.loads(path.read_text())
        rows[name] = r
        print(f"[{name}] {r['status']}, {r['iterations']} iterations, {r['solve_time_s']:.1f} s IPOPT, "
              f"{time.perf_counter() - t0:.0f} s in all", flush=True)  # fmt: skip
        write(rows)
    failed = [n for n, r in rows.items() if verdict(r) != "yes"]
    if failed:
        print(f"not results (see `result`): {failed}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
