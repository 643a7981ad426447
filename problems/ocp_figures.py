"""Figures for the OCP tables (results/ocp/*.md, results/ocp_vs_paper.md) from the saved results.

Methods: every figure is drawn from committed result files (results/ocp/*.npz + .json, written
by problems/vertical_jump.py, forward_jump.py, jump_and_land.py, paper_limits.py and
`trajopt solve vertical-jump --gravity mars`), whose closed-form flights carry their sampled
flight (`flight_interpolated`). The OCP-vs-simulator figure needs the simulator's replay, which
the results do not store: the paper-limit problem is rebuilt as paper_limits.py builds it,
re-solved from its saved warm start (the apex must agree with the saved one within 1e-6 m,
else this script stops) and its torques replayed open loop in the simulator (calibrated
compliant paw). Writes results/ocp/figures/*.png and results/ocp/figures/index.md.

    python problems/ocp_figures.py
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "ocp"
OUT = RESULTS / "figures"
DPI = 80
PAPER_CASE = dict(gravity="earth", torque_limit_nm=24.8, squat_deg=120.0, spring_n_per_m=870.0)
PAPER_FILE = "paper_earth_24p8Nm_120deg_k870"


def _load(name: str):
    from trajopt.trajectory import Trajectory

    return Trajectory.load(RESULTS / name)


def paper_case_replay():
    """(OCP trajectory, simulator replay) of the paper's best simulated limits on Earth."""
    sys.path.insert(0, str(ROOT / "problems"))
    from paper_limits import KNOTS, loss_model

    from trajopt.ocp.library import vertical_jump
    from trajopt.ocp.solve import load_warm_start, solve
    from trajopt.ocp.validate import replay

    loss, _ = loss_model()
    problem = vertical_jump(**PAPER_CASE, losses=loss, knots=KNOTS)
    result = solve(problem, warm_start=load_warm_start(RESULTS / PAPER_FILE))
    saved = _load(PAPER_FILE).metrics["apex_body_height_m"]
    apex = result.metrics["apex_body_height_m"]
    if not result.success or abs(apex - saved) > 1e-6:
        raise RuntimeError(
            f"{PAPER_FILE}: the re-solve gives {result.status}, apex {apex:.6f} m, the saved "
            f"result {saved:.6f} m: regenerate it with python problems/paper_limits.py"
        )
    rep = replay(result, "open-loop", loss=loss)
    sim = rep["trajectory"]
    return result.trajectory, sim, rep["sim_apex_body_height_m"]


def main() -> int:
    from trajopt.viz.plots import comparison_figure, jump_figure, save_png

    OUT.mkdir(parents=True, exist_ok=True)
    rows = []

    def single(name: str, png: str, caption: str) -> None:
        traj = _load(name)
        save_png(jump_figure(traj, title=name, window="jump"), OUT / png, dpi=DPI)
        rows.append((png, caption, f"`{name}`"))

    def overlay(names: list[str], labels: list[str], png: str, caption: str) -> None:
        trajs = [_load(n) for n in names]
        fig = comparison_figure(trajs, labels, align="liftoff", title=caption)
        save_png(fig, OUT / png, dpi=DPI)
        rows.append((png, caption, ", ".join(f"`{n}`" for n in names)))

    single(
        "vertical_jump_rail_mars",
        "main_job_vertical_mars.png",
        "Main job: the optimal vertical jump on Mars (rail, 24.8 Nm, k = 435 N/m)",
    )
    overlay(
        ["vertical_rail_earth_k435", "vertical_rail_mars_k435"],
        ["Earth", "Mars"],
        "vertical_earth_vs_mars_k435.png",
        "Vertical jump on the rail, Earth vs Mars (k = 435 N/m, nominal flight posture)",
    )
    overlay(
        [
            "vertical_rail_mars_k435",
            "vertical_rail_mars_k435_free_body-apex",
            "vertical_rail_mars_k435_free_paw-clearance",
        ],
        ["nominal posture", "free: body apex", "free: paw clearance"],
        "vertical_mars_flight_postures.png",
        "Vertical jump on Mars: nominal vs free flight posture (body apex, paw clearance)",
    )
    single(
        "forward_pitch_earth_30deg",
        "forward_pitch_earth_30deg.png",
        "Forward jump on Earth, 30 deg from vertical, body pitch free",
    )
    overlay(
        ["forward_pitch_mars_30deg", "forward_pitch_flight_mars_30deg"],
        ["closed-form flight", "transcribed flight"],
        "forward_pitch_mars_closed_vs_transcribed_flight.png",
        "Forward jump on Mars free in pitch, 30 deg: the closed-form flight vs the transcribed "
        "one (the legs steer the pitch, then hold the nominal posture)",
    )
    single(
        "jump_and_land_earth",
        "jump_and_land_earth.png",
        "Jump and land on Earth (transcribed flight and landing)",
    )
    ocp, sim, sim_apex = paper_case_replay()
    ocp.metadata["label"], sim.metadata["label"] = "OCP", "simulator (open loop)"
    png = "paper_24p8Nm_120deg_k870_ocp_vs_sim.png"
    caption = (
        "Paper limits 24.8 Nm, 120 deg, k = 870 N/m (Earth): OCP "
        f"{ocp.metrics['apex_body_height_m']:.3f} m vs its torques in the simulator "
        f"{sim_apex:.3f} m"
    )
    save_png(comparison_figure([ocp, sim], ["OCP", "simulator"], title=caption), OUT / png, dpi=DPI)
    rows.append((png, caption, f"`{PAPER_FILE}` + its open-loop replay"))

    lines = [
        "# Figures of the OCP tables",
        "",
        "Produced by `python problems/ocp_figures.py` from the saved results in results/ocp/ "
        "(closed-form flights are sampled: phase `flight`, series `flight_interpolated`).",
        "",
        "| figure | what | results |",
        "|---|---|---|",
    ]
    lines += [f"| [{png}]({png}) | {caption} | {src} |" for png, caption, src in rows]
    (OUT / "index.md").write_text("\n".join(lines) + "\n")
    total = sum((OUT / png).stat().st_size for png, _, _ in rows)
    print(f"wrote {len(rows)} figures ({total / 1e6:.2f} MB) and {OUT / 'index.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
