"""Why the grid's optimum is not the paper's ~0.63: each candidate effect switched on alone.

On a coarse subset of the paper's grid (every 4th l1 and l3: 11 x 16 thigh/calf lengths, all
five k, plus the paper's design l1 = 0.18, l3 = 0.30 at every k, which the subset misses) the
PID protocol is jumped under the baseline (the grid before issue 20: spring natural length at
each design's nominal knee distance, no housing contact, 21.6 Nm, the protocol's PID) and under
variants that each change one thing (the baseline copies the committed pre-issue-20 full
grid's rows where they still hold, `copy_committed_rows`; the Earth baseline was simulated in
full and reproduces them exactly):

* ``natural_length_0.2``: the spring's natural length 0.2 m for every design (the paper's text);
* ``housing_contact``: the motor housings and the body meet the ground (a deep squat sits on
  them; `trajopt.model.olympus.housing_contact_spheres`); the baseline rows they cannot
  change are copied, the others simulated (`copy_clear_rows`; ``default`` likewise from
  ``natural_length_0.2``);
* ``torque_22.5``: the paper's text's torque limit (the authors' data say 21.6 Nm);
* ``pd_no_integral``: the PD part of the protocol's PID (kp 85, kd 2; the squat then goes
  deeper than commanded under the spring's load);
* ``soft_pd``: the softer gains of another of the authors' simulators (kp 17, kd 1, no ki);
* ``slow_squat``: the squat over 2.6 s instead of 1.3 s (the hold 0.5 s), the timing candidate;

and the combination that the grid's default became (``default``: natural length 0.2 m with
housing contact; its rows are read from the full grid results/grid_<gravity>.csv when that
holds the same protocol, complete, since it contains every design of the subset). For each:
the optimum's l1/l3, the paper design's rank and fraction of the best apex, the ratios of the best l1 per calf length, the statuses, and the Spearman rank
correlation of the apexes between every pair of variants (designs ranked in both). The knee's
mechanical stop is not a variant (its angle is not published); the 5-bar's closeness to its
singularity is reported instead: the angle between the calves at the paw at theta = 90 deg,
where the knees are widest apart (0 deg: calves collinear).

Rows stream to resumable CSVs in results/grid_sensitivity/ (a killed run resumes); the summary
goes to results/grid_sensitivity.json and .md.

    python problems/grid_sensitivity.py [--gravity earth mars] [--variants ...] [--workers 2]
    python problems/grid_sensitivity.py --summarize-only   # the summary of what is complete
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from trajopt.design.evaluate import JumpProtocol
from trajopt.design.pool import run_tasks
from trajopt.design.space import GridSpec, Sweep, make_design
from trajopt.design.store import COLUMNS, GridStore, read_grid_csv, read_wall_times
from trajopt.design.summary import PAPER_BEST_RATIO, PAPER_DESIGN, best_ratio, compare_maps
from trajopt.sim.controllers import PAPER_GAINS, Gains
from trajopt.sim.paper_controllers import JumpTiming

COARSE = GridSpec(l1=Sweep(0.10, 0.30, 0.02), l3=Sweep(0.15, 0.45, 0.02))
BASELINE = {"spring_natural_length": "nominal", "housing_contact": False}
SOFT_GAINS = Gains(kp_nm_per_rad=17.0, kd_nms_per_rad=1.0, ki_nm_per_rad_s=0.0)
PD_GAINS = replace(PAPER_GAINS, ki_nm_per_rad_s=0.0)
SLOW_TIMING = JumpTiming(squat_s=2.6)
# name: (what changes, protocol fields over the baseline, controller: gains/timing or None)
VARIANTS = {
    "baseline": ("the grid before issue 20", {}, None),
    "natural_length_0.2": ("spring natural length 0.2 m", {"spring_natural_length": 0.2}, None),
    "housing_contact": ("housings and body meet the ground", {"housing_contact": True}, None),
    "torque_22.5": ("torque limit 22.5 Nm (paper text)", {"torque_limit_nm": 22.5}, None),
    "pd_no_integral": ("PD kp 85 kd 2, no integral", {}, "pd"),
    "soft_pd": ("PD kp 17 kd 1 (another authors' simulator)", {}, "soft"),
    "slow_squat": ("squat over 2.6 s instead of 1.3 s", {}, "slow"),
    "default": (
        "natural length 0.2 m + housing contact (the new grid default)",
        {"spring_natural_length": 0.2, "housing_contact": True},
        None,
    ),
}
OUT = Path("results")
HOUSING_FLOOR_M = 0.040  # AK70-10 housing radius: the axes' lowest height with housings clear


def pd_jump(design, protocol):
    from trajopt.design.sim_jump import simulated_jump

    return simulated_jump(design, protocol, gains=PD_GAINS)


def soft_jump(design, protocol):
    from trajopt.design.sim_jump import simulated_jump

    return simulated_jump(design, protocol, gains=SOFT_GAINS)


def slow_jump(design, protocol):
    from trajopt.design.sim_jump import simulated_jump

    return simulated_jump(design, protocol, timing=SLOW_TIMING)


EVALUATORS = {None: "sim", "pd": pd_jump, "soft": soft_jump, "slow": slow_jump}


def study_designs() -> list:
    """The coarse subset, then the paper's design at every k (not on the subset)."""
    designs = COARSE.designs()
    keys = {d.key for d in designs}
    for k in COARSE.k.values("k"):
        d = make_design(PAPER_DESIGN["l1_m"], PAPER_DESIGN["l3_m"], k)
        if d.key not in keys:
            designs.append(d)
    return designs


def variant_protocol(name: str, gravity: str) -> JumpProtocol:
    return JumpProtocol(gravity=gravity, **{**BASELINE, **VARIANTS[name][1]})


def full_grid_rows(name: str, gravity: str, designs: list, results: Path) -> list[dict] | None:
    """The variant's rows from the full grid results/grid_<gravity>.csv, if that grid ran the
    same protocol with the default controller and holds every design of the study."""
    path = results / f"grid_{gravity}.csv"
    meta_path = results / f"grid_{gravity}.meta.json"
    if VARIANTS[name][2] is not None or not meta_path.exists():
        return None
    meta = json.loads(meta_path.read_text())
    if (
        meta.get("evaluator") != "sim"
        or meta.get("protocol") != variant_protocol(name, gravity).as_dict()
    ):
        return None
    wanted = {d.key for d in designs}
    rows = [r for r in read_grid_csv(path) if key_of(r) in wanted]
    return rows if len(rows) == len(wanted) else None


def full_grid_summary(gravity: str, results: Path) -> dict | None:
    """The full grid's summary if that grid ran the default protocol and is complete."""
    path = results / f"grid_summary_{gravity}.json"
    if not path.exists():
        return None
    summary = json.loads(path.read_text())
    same = summary.get("protocol") == variant_protocol("default", gravity).as_dict()
    return summary if same and summary.get("designs") == 12505 else None


def against_committed_grid(rows: list[dict], gravity: str, results: Path) -> dict | None:
    """The baseline's simulated rows (not those copied from the grid, NaN wall time) against
    the committed pre-issue-20 full grid (same reading): how many apexes agree exactly and
    which statuses differ (`cannot_squat` is now `partial_squat`)."""
    walls = read_wall_times(results / "grid_sensitivity" / f"{gravity}_baseline.wall_time.csv")
    rows = [r for r in rows if math.isfinite(walls.get(key_of(r), math.nan))]
    meta_path = results / f"grid_{gravity}.meta.json"
    if (
        not meta_path.exists()
        or "spring_natural_length" in json.loads(meta_path.read_text())["protocol"]
    ):
        return None
    old = {key_of(r): r for r in read_grid_csv(results / f"grid_{gravity}.csv")}
    out = {"designs": 0, "same_status": 0, "renamed_cannot_squat": 0, "other_status": 0,
           "apex_compared": 0, "apex_identical": 0, "max_apex_difference_m": 0.0}  # fmt: skip
    for r in rows:
        o = old.get(key_of(r))
        if o is None:
            continue
        out["designs"] += 1
        if o["status"] == r["status"]:
            out["same_status"] += 1
        elif (o["status"], r["status"]) == ("cannot_squat", "partial_squat"):
            out["renamed_cannot_squat"] += 1
        else:
            out["other_status"] += 1
        if math.isfinite(o["body_max_m"]) and math.isfinite(r["body_max_m"]):
            d = abs(o["body_max_m"] - r["body_max_m"])
            out["apex_compared"] += 1
            out["apex_identical"] += d == 0.0
            out["max_apex_difference_m"] = max(out["max_apex_difference_m"], d)
    return out


def key_of(row: dict) -> tuple[str, ...]:
    return make_design(row["l1_m"], row["l3_m"], row["k_n_per_m"], row["l0_m"]).key


HOUSING_REFERENCE = {"housing_contact": "baseline", "default": "natural_length_0.2"}
CLEAR_OF_HOUSINGS_M = HOUSING_FLOOR_M + 0.02 + 0.005  # + SimOptions.contact_margin_m + 5 mm


def copy_clear_rows(store: GridStore, designs: list, baseline: Path) -> int:
    """Copy into the housing variant the baseline rows its housings cannot change.

    A design whose 5-bar cannot close is not simulated; one whose baseline squat kept the
    motor axes `CLEAR_OF_HOUSINGS_M` above the ground (and then jumped and landed in the
    nominal posture) never brings a housing or the body within the simulator's contact
    margin: no contact force, the same integration steps, the same run (a test checks it
    on the paper's design). The others are simulated. Copied rows get a NaN wall time.
    """
    if not baseline.exists():
        return 0
    by_key = {key_of(r): r for r in read_grid_csv(baseline)}
    copied = 0
    for d in designs:
        r = by_key.get(d.key)
        if r is None or d.key in store.done:
            continue
        geometry = r["status"].startswith("cannot_close")
        clear = r["status"] in ("ok", "partial_squat", "apex_below_nominal") and (
            r["body_min_m"] >= CLEAR_OF_HOUSINGS_M
        )
        if geometry or clear:
            store.append(d, r, math.nan)
            copied += 1
    return copied


def copy_committed_rows(store: GridStore, designs: list, gravity: str, results: Path) -> int:
    """Copy into the baseline the rows of the committed pre-issue-20 full grid, which ran the
    baseline's protocol (checked on Earth, simulated in full: identical apexes, see the
    summary's check), except its `cannot_squat` rows: those are now `partial_squat` with the
    jump from the squat reached, and are simulated. Copied rows get a NaN wall time."""
    meta_path = results / f"grid_{gravity}.meta.json"
    if not meta_path.exists():
        return 0
    meta = json.loads(meta_path.read_text())
    if "spring_natural_length" in meta["protocol"] or meta["evaluator"] != "sim":
        return 0
    by_key = {key_of(r): r for r in read_grid_csv(results / f"grid_{gravity}.csv")}
    copied = 0
    for d in designs:
        r = by_key.get(d.key)
        if r is not None and d.key not in store.done and r["status"] != "cannot_squat":
            store.append(d, r, math.nan)
            copied += 1
    return copied


def run_variant(name: str, gravity: str, designs: list, workers: int, directory: Path) -> Path:
    """Evaluate the designs of one variant not yet in its CSV (resumable)."""
    protocol = variant_protocol(name, gravity)
    controller = VARIANTS[name][2]
    evaluator = EVALUATORS[controller]
    out = directory / f"{gravity}_{name}.csv"
    meta = {
        "study": "problems/grid_sensitivity.py",
        "variant": name,
        "grid": {"coarse": COARSE.as_dict(), "plus": "the paper design l1 0.18, l3 0.30, every k"},
        "protocol": protocol.as_dict(),
        "controller": {
            "gains": asdict({"pd": PD_GAINS, "soft": SOFT_GAINS}.get(controller, PAPER_GAINS)),
            "timing": asdict(SLOW_TIMING if controller == "slow" else JumpTiming()),
        },
        "columns": list(COLUMNS),
    }
    store = GridStore(out, meta)
    if name == "baseline":
        copy_committed_rows(store, designs, gravity, directory.parent)
    if name in HOUSING_REFERENCE:  # the same protocol without housings
        copy_clear_rows(store, designs, directory / f"{gravity}_{HOUSING_REFERENCE[name]}.csv")
    done = store.done
    tasks = [(i, d, protocol, evaluator) for i, d in enumerate(designs) if d.key not in done]
    bar = tqdm(total=len(designs), initial=len(designs) - len(tasks), unit="design",
               desc=f"{gravity} {name}", file=sys.stderr, smoothing=0.05)  # fmt: skip
    try:
        for outcome in run_tasks(tasks, workers):
            store.append(designs[outcome.index], outcome.record, outcome.wall_time_s)
            if outcome.error:
                bar.write(f"{designs[outcome.index]}: {outcome.error}", sys.stderr)
            bar.update(1)
    finally:
        bar.close()
        store.close()
    if len(store.done) == len(designs):
        store.finalize(designs)
    return out


def calf_angle_at_90_deg(l0: float, l1: float, l3: float) -> float:
    """Angle (deg) between the two calves at the paw with the thighs at 90 deg (widest knees):
    0 is the 5-bar's singularity (calves collinear); NaN where the leg cannot close there."""
    half = (l0 + 2.0 * l1) / 2.0
    return math.degrees(math.pi - 2.0 * math.asin(half / l3)) if half < l3 else math.nan


def _is_paper(r: dict, k: float | None = None) -> bool:
    return (
        abs(r["l1_m"] - PAPER_DESIGN["l1_m"]) < 1e-6
        and abs(r["l3_m"] - PAPER_DESIGN["l3_m"]) < 1e-6
        and (k is None or abs(r["k_n_per_m"] - k) < 1e-6)
    )


def variant_summary(rows: list[dict]) -> dict:
    """Optimum, paper design's rank and share, ratios and statuses of one variant's rows."""
    ok = [r for r in rows if r["status"] == "ok" and math.isfinite(r["body_max_m"])]
    statuses: dict[str, int] = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    out: dict = {
        "designs": len(rows),
        "ranked": len(ok),
        "statuses": dict(sorted(statuses.items())),
    }
    if not ok:
        return out
    ranked = sorted(ok, key=lambda r: -r["body_max_m"])
    best = ranked[0]
    out["best"] = {
        "l1_m": best["l1_m"], "l3_m": best["l3_m"], "k_n_per_m": best["k_n_per_m"],
        "ratio_l1_l3": round(best["l1_m"] / best["l3_m"], 4),
        "apex_body_height_m": round(best["body_max_m"], 4),
        "calf_angle_at_90_deg": round(calf_angle_at_90_deg(best["l0_m"], best["l1_m"], best["l3_m"]), 2),
        "squat_body_height_m": round(best["body_min_m"], 4),
    }  # fmt: skip
    paper = {}
    for r in rows:
        if _is_paper(r):
            entry = {"status": r["status"], "apex_body_height_m": round(r["body_max_m"], 4)}
            if r in ok:
                entry["rank"] = ranked.index(r) + 1
                entry["fraction_of_best"] = round(r["body_max_m"] / best["body_max_m"], 4)
            paper[f"{r['k_n_per_m']:.0f}"] = entry
    out["paper_design"] = paper
    out["paper_calf_angle_at_90_deg"] = round(calf_angle_at_90_deg(0.09, 0.18, 0.30), 2)
    out["best_ratio"] = best_ratio(ok)
    top = ranked[: max(1, len(ranked) // 20)]
    out["top_5pct_ratio_median"] = round(float(np.median([r["l1_m"] / r["l3_m"] for r in top])), 4)
    # How flat the optimum is: the l1/l3 of every design within 1 % / 2 % of the best apex.
    for pct in (1, 2):
        near = [
            r["l1_m"] / r["l3_m"]
            for r in ok
            if r["body_max_m"] >= (1 - pct / 100) * best["body_max_m"]
        ]
        out[f"within_{pct}pct"] = {
            "designs": len(near),
            "ratio_range": [round(min(near), 4), round(max(near), 4)],
        }
    # Squats that bring the motor axes below the housings' 40 mm (they would sit on them).
    out["ranked_below_housing_floor"] = sum(r["body_min_m"] < HOUSING_FLOOR_M for r in ok)
    out["ranked_body_below_ground"] = sum(r["body_min_m"] < 0.0 for r in ok)
    low = [i + 1 for i, r in enumerate(ranked) if r["body_min_m"] < HOUSING_FLOOR_M]
    out["best_rank_below_housing_floor"] = low[0] if low else None
    # The apex over the calf lengths at the best thigh and spring: how flat the optimum is.
    profile = [
        r["body_max_m"]
        for r in ok
        if r["l1_m"] == best["l1_m"] and r["k_n_per_m"] == best["k_n_per_m"]
    ]
    out["calf_profile_at_best"] = {
        "calves": len(profile),
        "apex_range_m": [round(min(profile), 4), round(max(profile), 4)],
    }
    out["best_per_k"] = [
        {"k_n_per_m": k, "l1_m": b["l1_m"], "l3_m": b["l3_m"],
         "ratio_l1_l3": round(b["l1_m"] / b["l3_m"], 4), "apex_body_height_m": round(b["body_max_m"], 4)}
        for k in sorted({r["k_n_per_m"] for r in ok})
        for b in [max((r for r in ok if r["k_n_per_m"] == k), key=lambda r: r["body_max_m"])]
    ]  # fmt: skip
    return out


def correlations(maps: dict[str, list[dict]]) -> dict:
    """Spearman rank correlation of the apexes of every pair of variants (designs both rank)."""
    names = list(maps)
    out = {}
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            try:
                c = compare_maps(maps[a], maps[b])
                out[f"{a}|{b}"] = {
                    "rho": c["spearman_rank_correlation"],
                    "designs": c["designs_in_both"],
                }
            except ValueError:
                out[f"{a}|{b}"] = None
    return out


def _share(v: dict, k: str = "800") -> str:
    p = v.get("paper_design", {}).get(k, {})
    if "rank" not in p:
        return f"paper design {p.get('status', 'absent')}"
    return f"paper design rank {p['rank']} of {v['ranked']}, {100 * p['fraction_of_best']:.1f} % of the best"


def reasoning(gravity_summaries: dict, full: dict) -> list[str]:
    """What each effect does to the optimum, in measured numbers, and the default's grounds."""
    lines = []
    for g, s in gravity_summaries.items():
        v = s["variants"]
        if "best" not in v.get("baseline", {}):
            continue
        b0 = v["baseline"]
        lines.append(
            f"**{g}, baseline**: optimum {b0['best']['l1_m']:.2f}/{b0['best']['l3_m']:.2f} m,"
            f" k {b0['best']['k_n_per_m']:.0f}, l1/l3 {b0['best']['ratio_l1_l3']:.3f}; the"
            f" {b0['within_1pct']['designs']} designs within 1 % of its apex span l1/l3"
            f" {b0['within_1pct']['ratio_range'][0]:.3f}-{b0['within_1pct']['ratio_range'][1]:.3f}"
            f" (within 2 %: {b0['within_2pct']['designs']} designs,"
            f" {b0['within_2pct']['ratio_range'][0]:.3f}-{b0['within_2pct']['ratio_range'][1]:.3f}):"
            + (
                " the apex is flat across these ratios, so the optimum's ratio is weakly determined;"
                if b0["within_2pct"]["ratio_range"][1] - b0["within_2pct"]["ratio_range"][0] > 0.1
                else ""
            )
            + f" {_share(b0)}. {b0['ranked_below_housing_floor']} ranked squats bring the motor axes"
            f" below the housings' 40 mm ({b0['ranked_body_below_ground']} below the ground)."
        )
        for name in [n for n in VARIANTS if n in v and n != "baseline"]:
            x = v[name]
            if "best" not in x:
                lines.append(f"- {name}: no design ranked")
                continue
            rho = s["rank_correlation"].get(f"baseline|{name}")
            lines.append(
                f"- {name} ({VARIANTS[name][0]}): optimum {x['best']['l1_m']:.2f}/{x['best']['l3_m']:.2f},"
                f" k {x['best']['k_n_per_m']:.0f}, l1/l3 {x['best']['ratio_l1_l3']:.3f}"
                f" ({x['best']['apex_body_height_m']:.3f} m); within 1 %: l1/l3"
                f" {x['within_1pct']['ratio_range'][0]:.3f}-{x['within_1pct']['ratio_range'][1]:.3f};"
                f" {_share(x)}; {x['ranked']} ranked (baseline {b0['ranked']}),"
                f" {x['statuses'].get('partial_squat', 0)} partial squats (baseline"
                f" {b0['statuses'].get('partial_squat', 0)})"
                + (f"; Spearman rho vs baseline {rho['rho']:.3f} over {rho['designs']} designs" if rho else "")
                + "."
            )  # fmt: skip
    for g, s in gravity_summaries.items():
        d, b0 = s["variants"].get("default", {}), s["variants"].get("baseline", {})
        if "best" not in d or "best" not in b0:
            continue
        br, dp, cp = d["best_ratio"], d["paper_design"], d["calf_profile_at_best"]
        share = {k: v.get("fraction_of_best") for k, v in dp.items()}
        lines += [
            "",
            f"**{g}, the default against the paper** (0.18/0.30 m, k ~800, l1/l3 ~{PAPER_BEST_RATIO}):"
            f" the best design is {d['best']['l1_m']:.2f}/{d['best']['l3_m']:.2f} m at the softest"
            f" k {d['best']['k_n_per_m']:.0f} (every variant's best is at k"
            f" {sorted({s['variants'][n]['best']['k_n_per_m'] for n in s['variants'] if 'best' in s['variants'][n]})});"
            f" its l1/l3 {d['best']['ratio_l1_l3']:.3f}, the top 5 % median {d['top_5pct_ratio_median']:.3f},"
            f" the median of the best l1 per calf length {br['per_l3_median']:.3f} (quartiles"
            f" {br['per_l3_quartiles'][0]:.3f}-{br['per_l3_quartiles'][1]:.3f}); at the best thigh"
            f" and k the apex spans {cp['apex_range_m'][0]:.3f}-{cp['apex_range_m'][1]:.3f} m"
            f" ({100 * (1 - cp['apex_range_m'][0] / cp['apex_range_m'][1]):.1f} %) over its"
            f" {cp['calves']} calf lengths"
            f" (within 1 % of the best: {d['within_1pct']['designs']} designs, l1/l3"
            f" {d['within_1pct']['ratio_range'][0]:.3f}-{d['within_1pct']['ratio_range'][1]:.3f})."
            f" The paper's design reaches {', '.join(f'{100 * v:.1f} % at k {k}' for k, v in share.items() if v)}"
            f" of the best (baseline: {100 * b0['paper_design']['800']['fraction_of_best']:.1f} % at k 800)."
            f" Of the candidates, the natural length moves the optimum (thigh"
            f" {b0['best']['l1_m']:.2f} -> {s['variants'].get('natural_length_0.2', {}).get('best', {}).get('l1_m', float('nan')):.2f} m:"
            f" the 0.2 m spring is already stretched at nominal on a long thigh, which then cannot"
            f" squat fully: partial squats {b0['statuses'].get('partial_squat', 0)} ->"
            f" {s['variants'].get('natural_length_0.2', {}).get('statuses', {}).get('partial_squat', 0)});"
            f" the housings change the ranking little (rho"
            f" {(s['rank_correlation'].get('baseline|housing_contact') or {}).get('rho', float('nan')):.4f}):"
            f" of the baseline's {b0['ranked']} ranked squats {b0['ranked_below_housing_floor']} reach"
            f" them, the best of these ranked {b0['best_rank_below_housing_floor']}."
            f" What remains between the paper's choice and this optimum is the softest spring and"
            f" a longer thigh, which the paper's caption declines for robustness across k and for"
            f" squatting without torque close to the limit (not modelled here: no margin criterion).",
        ]  # fmt: skip
    lines += [
        "",
        "**The default** (what `trajopt grid` runs): spring natural length 0.2 m for every design"
        " and housing contact on, the 21.6 Nm of the authors' data and the protocol's PID."
        " Both changes are taken for what they are, not for where they move the optimum: 0.2 m is"
        " the paper's text read literally (a 200 mm cord whose length the paper justifies by leg"
        " size and parts, not per design), and the housings are on the real robot, which sits on"
        " them rather than passing its body through the floor. The torque limit stays at the"
        " authors' data (the paper's text's 22.5 Nm is a variant above), the PID and timing at"
        " the protocol's (the paper gives no gains).",
    ]
    for g, f in full.items():
        if f is None:
            lines.append(
                f"- full {g} grid: not yet regenerated with the default (results/grid_{g}.csv is the"
                f" pre-issue-20 one); `trajopt grid --gravity {g} --restart` does it."
            )
            continue
        br = f["best_ratio"]
        dp = f.get("design_point") or {}
        lines.append(
            f"- full {g} grid (results/grid_summary_{g}.md): optimum"
            f" {f['best']['l1_m']:.3f}/{f['best']['l3_m']:.3f} m, k {f['best']['k_n_per_m']:.0f},"
            f" l1/l3 {br['best_design']:.3f} beside the paper's ~{PAPER_BEST_RATIO}; best l1 per"
            f" calf length: median {br['per_l3_median']:.3f}; top 1 % median {br['top_1pct_median']:.3f};"
            f" the paper's design "
            + (f"ranks {dp['rank']}, {100 * dp['fraction_of_best_apex']:.1f} % of the best apex."
               if "rank" in dp else f"is {dp.get('status', 'absent')}.")
        )  # fmt: skip
    return lines


def markdown(summary: dict) -> str:
    lines = ["# Grid sensitivity: each candidate effect switched on alone", "",
             "Produced by `python problems/grid_sensitivity.py`. Coarse subset of the paper's grid"
             " (every 4th l1 and l3, all k: 880 designs, plus the paper's design 0.18/0.30 at every k)."
             " Baseline: the grid before issue 20 (spring natural length at each design's nominal"
             " knee distance, no housing contact, 21.6 Nm, the protocol's PID kp 85 kd 2 ki 400,"
             " squat 1.3 s). Only full squats (status ok) rank.", ""]  # fmt: skip
    for g, s in summary["gravities"].items():
        lines += [f"## {g}", "",
                  "| variant | change | ranked | best l1/l3 | best l1 / l3 / k | best apex (m) |"
                  " paper design (k 800) rank | its share of best | per-l3 median l1/l3 | top 5 % median l1/l3 |"
                  " rho vs baseline |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for name, (what, _, _) in VARIANTS.items():
            if name not in s["variants"]:
                continue
            v = s["variants"][name]
            if "best" not in v:
                lines.append(f"| {name} | {what} | 0 | | | | | | | | |")
                continue
            b, p = v["best"], v["paper_design"].get("800", {})
            rho = s["rank_correlation"].get(f"baseline|{name}")
            lines.append(
                f"| {name} | {what} | {v['ranked']} | {b['ratio_l1_l3']:.3f} |"
                f" {b['l1_m']:.2f} / {b['l3_m']:.2f} / {b['k_n_per_m']:.0f} | {b['apex_body_height_m']:.3f} |"
                f" {p.get('rank', p.get('status', ''))} | {100 * p.get('fraction_of_best', float('nan')):.1f} % |"
                f" {v['best_ratio']['per_l3_median']:.3f} | {v['top_5pct_ratio_median']:.3f} |"
                f" {'' if rho is None else format(rho['rho'], '.3f')} |"
            )  # fmt: skip
        lines += ["", "Statuses per variant:", ""]
        for name in [n for n in VARIANTS if n in s["variants"]]:
            st = s["variants"][name]["statuses"]
            lines.append(f"- {name}: " + ", ".join(f"{k} {n}" for k, n in st.items()))
        lines.append("")
    for g, s in summary["gravities"].items():
        c = s.get("baseline_vs_committed_grid")
        if c:
            lines.append(
                f"Check ({g}): the baseline's {c['designs']} simulated rows against the committed pre-issue-20"
                f" results/grid_{g}.csv: {c['apex_identical']} of {c['apex_compared']} apexes identical"
                f" (largest difference {c['max_apex_difference_m']:.3g} m), {c['same_status']} statuses"
                f" the same, {c['renamed_cannot_squat']} cannot_squat now partial_squat,"
                f" {c['other_status']} other changes."
            )  # fmt: skip
    lines += ["", "## Reading", "", *summary["reasoning"], ""]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gravity", nargs="+", default=["earth", "mars"])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument(
        "--summarize-only", action="store_true",
        help="summarise the variants already complete (run none); the others are left out",
    )  # fmt: skip
    args = ap.parse_args(argv)
    designs = study_designs()
    directory = args.out / "grid_sensitivity"
    t0 = time.perf_counter()
    summary: dict = {"designs": len(designs), "gravities": {}}
    for g in args.gravity:
        maps = {}
        for name in args.variants:
            rows = full_grid_rows(name, g, designs, args.out)
            if rows is None:
                path = directory / f"{g}_{name}.csv"
                if args.summarize_only:
                    done = read_grid_csv(path) if path.exists() else []
                    if len(done) == len(designs):
                        maps[name] = done
                    continue
                rows = read_grid_csv(run_variant(name, g, designs, args.workers, directory))
            maps[name] = rows
        summary["gravities"][g] = {
            "variants": {n: variant_summary(rows) for n, rows in maps.items()},
            "rank_correlation": correlations(maps),
            "baseline_vs_committed_grid": (
                against_committed_grid(maps["baseline"], g, args.out)
                if "baseline" in maps
                else None
            ),
        }
    summary["wall_time_s"] = round(time.perf_counter() - t0, 1)
    summary["full_grids"] = {g: full_grid_summary(g, args.out) for g in args.gravity}
    summary["reasoning"] = reasoning(summary["gravities"], summary["full_grids"])
    (args.out / "grid_sensitivity.json").write_text(json.dumps(summary, indent=2) + "\n")
    (args.out / "grid_sensitivity.md").write_text(markdown(summary))
    print(markdown(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
