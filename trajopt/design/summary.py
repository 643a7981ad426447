"""What a grid says: the optimum overall and per stiffness, the paper's design point, the best
thigh/calf ratio, and how that compares with the paper (l1 = 0.18, l3 = 0.30, k ~ 800, ~0.63).

The apex is the body reference's (5-bar motor axes) maximum height above the ground,
`body_max_m`, the quantity of the paper's 4D figure; only designs with status ``ok`` (full
squats) rank, unless `include_partial` also ranks ``partial_squat`` rows (the jump from the
squat they reached).
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

PAPER_DESIGN = {"l1_m": 0.18, "l3_m": 0.30, "k_n_per_m": 800.0}
PAPER_BEST_RATIO = 0.63


def _point(row: dict) -> dict:
    return {
        "l1_m": row["l1_m"],
        "l2_m": row["l2_m"],
        "l3_m": row["l3_m"],
        "l4_m": row["l4_m"],
        "k_n_per_m": row["k_n_per_m"],
        "ratio_l1_l3": round(row["l1_m"] / row["l3_m"], 4),
        "apex_body_height_m": row["body_max_m"],
        "jump_height_m": row["jump_height_m"],
        "paw_max_m": row["paw_max_m"],
        "status": row["status"],
    }


def _close(a: float, b: float) -> bool:
    return abs(a - b) < 1e-6


def best_ratio(ok: list[dict]) -> dict:
    """The ratio l1/l3 of the best design, and of the best l1 for each calf length l3."""
    per_l3: dict[float, dict] = {}
    for r in ok:
        cur = per_l3.get(r["l3_m"])
        if cur is None or r["body_max_m"] > cur["body_max_m"]:
            per_l3[r["l3_m"]] = r
    ratios = np.array([r["l1_m"] / r["l3_m"] for r in per_l3.values()])
    top = sorted(ok, key=lambda r: -r["body_max_m"])[: max(1, len(ok) // 100)]
    top_ratios = np.array([r["l1_m"] / r["l3_m"] for r in top])
    best = max(ok, key=lambda r: r["body_max_m"])
    return {
        "best_design": round(best["l1_m"] / best["l3_m"], 4),
        "per_l3_median": round(float(np.median(ratios)), 4),
        "per_l3_quartiles": [round(float(x), 4) for x in np.percentile(ratios, [25, 75])],
        "top_1pct_median": round(float(np.median(top_ratios)), 4),
        "top_1pct_range": [round(float(top_ratios.min()), 4), round(float(top_ratios.max()), 4)],
    }


RANKED = ("ok",)
RANKED_WITH_PARTIAL = ("ok", "partial_squat")


def summarize(
    rows: list[dict], wall_time_s: float | None = None, include_partial: bool = False
) -> dict:
    """Summary of result rows (as from `store.read_grid_csv`); `include_partial` ranks the
    ``partial_squat`` rows too."""
    if not rows:
        raise ValueError("no rows to summarise")
    ranked_statuses = RANKED_WITH_PARTIAL if include_partial else RANKED
    ok = [r for r in rows if r["status"] in ranked_statuses and math.isfinite(r["body_max_m"])]
    failures = Counter(r["status"] for r in rows if r["status"] not in ranked_statuses)
    out: dict = {
        "designs": len(rows),
        "ranked_statuses": list(ranked_statuses),
        "failed": len(rows) - len(ok),
        "failures_by_reason": dict(sorted(failures.items())),
        "best": None,
        "best_per_k": [],
        "design_point": None,
        "best_ratio": None,
        "wall_time_s": wall_time_s,
    }
    dp = [
        r
        for r in rows
        if _close(r["l1_m"], PAPER_DESIGN["l1_m"])
        and _close(r["l3_m"], PAPER_DESIGN["l3_m"])
        and _close(r["k_n_per_m"], PAPER_DESIGN["k_n_per_m"])
    ]
    if not ok:
        out["design_point"] = _point(dp[0]) if dp else None
        return out
    ranked = sorted(ok, key=lambda r: -r["body_max_m"])
    best = ranked[0]
    out["best"] = _point(best)
    for k in sorted({r["k_n_per_m"] for r in rows}):
        at_k = [r for r in ok if _close(r["k_n_per_m"], k)]
        if at_k:
            out["best_per_k"].append(_point(max(at_k, key=lambda r: r["body_max_m"])))
    if dp:
        point = _point(dp[0])
        if dp[0] in ok:
            point["rank"] = ranked.index(dp[0]) + 1
            point["fraction_of_best_apex"] = round(dp[0]["body_max_m"] / best["body_max_m"], 4)
        out["design_point"] = point
    out["best_ratio"] = best_ratio(ok)
    return out


def markdown(summary: dict, title: str) -> str:
    """A short report of `summary`, with the comparison to the paper."""
    lines = [f"# {title}", ""]
    ranked = summary.get("ranked_statuses", list(RANKED))
    lines.append(
        f"{summary['designs']} designs, {summary['failed']} not ranked"
        + (
            " (" + ", ".join(f"{k}: {v}" for k, v in summary["failures_by_reason"].items()) + ")"
            if summary["failures_by_reason"]
            else ""
        )
        + "."
    )
    lines.append(
        "Ranked: " + " and ".join(f"status {r}" for r in ranked)
        + (" (full squats; partial squats keep their jump in the CSV)"
           if "partial_squat" not in ranked else " (partial squats ranked too)") + "."
    )  # fmt: skip
    if summary.get("wall_time_s") is not None:
        lines.append(f"Wall time of the producing run: {summary['wall_time_s']:.1f} s.")
    if summary.get("design_wall_time_s") is not None:
        lines.append(
            f"Sum of the per-design evaluation times: {summary['design_wall_time_s']:.0f} s"
            " (resumed or reused rows keep the times of the run that computed them)."
        )
    lines += [
        "",
        "| | l1 (m) | l3 (m) | k (N/m) | l1/l3 | apex body (m) | jump (m) | paw apex (m) |",
    ]
    lines.append("|---|---|---|---|---|---|---|---|")

    def row(label: str, p: dict | None) -> None:
        if p is None:
            lines.append(f"| {label} | not in grid | | | | | | |")
            return
        lines.append(
            f"| {label} | {p['l1_m']:.3f} | {p['l3_m']:.3f} | {p['k_n_per_m']:.0f} |"
            f" {p['ratio_l1_l3']:.3f} | {p['apex_body_height_m']:.3f} | {p['jump_height_m']:.3f} |"
            f" {p['paw_max_m']:.3f} |"
        )

    row("best overall", summary["best"])
    for p in summary["best_per_k"]:
        row(f"best at k = {p['k_n_per_m']:.0f}", p)
    row("paper design 0.18 / 0.30 / 800", summary["design_point"])
    dp, br = summary["design_point"], summary["best_ratio"]
    lines.append("")
    if dp and "rank" in dp:
        lines.append(
            f"The paper's design ranks {dp['rank']} of {summary['designs'] - summary['failed']}"
            f" ranked designs and reaches {100 * dp['fraction_of_best_apex']:.1f} % of the best apex."
        )
    elif dp:
        lines.append(f"The paper's design is not ranked here: {dp['status']}.")
    if br:
        lines.append(
            f"Best ratio l1/l3: {br['best_design']:.3f} for the best design; the best l1 per calf"
            f" length gives a median of {br['per_l3_median']:.3f} (quartiles"
            f" {br['per_l3_quartiles'][0]:.3f}-{br['per_l3_quartiles'][1]:.3f}); the top 1 % of"
            f" designs have a median {br['top_1pct_median']:.3f}"
            f" (range {br['top_1pct_range'][0]:.3f}-{br['top_1pct_range'][1]:.3f})."
            f" The paper reports ~{PAPER_BEST_RATIO}."
        )
    return "\n".join(lines) + "\n"


def _rank(values: np.ndarray) -> np.ndarray:
    order = np.argsort(-values, kind="stable")
    ranks = np.empty(len(values))
    ranks[order] = np.arange(1, len(values) + 1)
    return ranks


def compare_maps(a: list[dict], b: list[dict], top: int = 5) -> dict:
    """How two maps of the same designs (e.g. PID protocol vs OCP-optimal) rank them.

    Returns the designs both solved, the Spearman rank correlation of their apexes, each
    map's top designs with their rank in the other map, and the apex gain b - a at each.
    """
    key = lambda r: (round(r["l1_m"], 4), round(r["l3_m"], 4), round(r["k_n_per_m"], 1))  # noqa: E731
    ok_a = {key(r): r for r in a if r["status"] == "ok" and math.isfinite(r["body_max_m"])}
    ok_b = {key(r): r for r in b if r["status"] == "ok" and math.isfinite(r["body_max_m"])}
    both = sorted(set(ok_a) & set(ok_b))
    if len(both) < 2:
        raise ValueError("the maps share fewer than two solved designs")
    ha = np.array([ok_a[k]["body_max_m"] for k in both])
    hb = np.array([ok_b[k]["body_max_m"] for k in both])
    ra, rb = _rank(ha), _rank(hb)
    rho = float(np.corrcoef(ra, rb)[0, 1])

    def tops(rank_own, rank_other, h_own, h_other):
        idx = np.argsort(rank_own)[:top]
        return [
            {"l1_m": both[i][0], "l3_m": both[i][1], "k_n_per_m": both[i][2],
             "apex_body_height_m": float(h_own[i]), "rank_here": int(rank_own[i]),
             "rank_in_other": int(rank_other[i]), "other_apex_body_height_m": float(h_other[i])}
            for i in idx
        ]  # fmt: skip

    all_a = {key(r): r for r in a}

    def tops_any(ok_own: dict) -> list[dict]:
        """The best of one map whatever the other made of them (its status there)."""
        best = sorted(ok_own.values(), key=lambda r: -r["body_max_m"])[:top]
        return [
            {"l1_m": r["l1_m"], "l3_m": r["l3_m"], "k_n_per_m": r["k_n_per_m"],
             "apex_body_height_m": r["body_max_m"],
             "status_in_other": all_a.get(key(r), {}).get("status", "not in grid")}
            for r in best
        ]  # fmt: skip

    return {
        "top_b_any": tops_any(ok_b),
        "designs_in_both": len(both),
        "only_a_solved": len(set(ok_a) - set(ok_b)),
        "only_b_solved": len(set(ok_b) - set(ok_a)),
        "spearman_rank_correlation": round(rho, 4),
        "top_a": tops(ra, rb, ha, hb),
        "top_b": tops(rb, ra, hb, ha),
        "mean_gain_b_minus_a_m": round(float(np.mean(hb - ha)), 4),
    }
