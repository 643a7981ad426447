"""Reproduce the paper's jumps in the simulator: fit the losses, predict, tabulate, plot.

    python problems/paper_reproduction.py          # fit (trajopt/sim/loss_fit.json), then predict
    python problems/paper_reproduction.py --no-fit # predict with the committed calibration

Writes trajopt/sim/loss_fit.json, results/paper_reproduction.md, results/paper_*.png and two small
trajectories in results/paper_jumps/. The biped is on the vertical rail with its hips locked
(the paper's setting); forward jumps use the pitch-locked planar gantry (see
trajopt.sim.protocol). Experiments are fitted; every other case is predicted without refitting.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trajopt.sim import calibration  # noqa: E402
from trajopt.sim.controllers import PAPER_GAINS  # noqa: E402
from trajopt.sim.losses import LOSS_FIT_FILE, LossModel  # noqa: E402
from trajopt.sim.protocol import paper_params, simulate_jump  # noqa: E402
from trajopt.sim.simulator import SimOptions  # noqa: E402
from trajopt.viz.plots import jump_figure, jump_window, save_png  # noqa: E402

RESULTS = ROOT / "results"
EXPERIMENT_TARGET = 0.03
PREDICTION_TARGET = 0.10

# The simulation figure's "six identical scenarios of torque and squat angle" are not listed in
# the paper. ASSUMPTION: the four experimental settings plus full torque at 90 and 120 deg.
SIX_SCENARIOS = (
    (14.4, 90.0),
    (18.0, 90.0),
    (21.6, 90.0),
    (18.0, 115.0),
    (24.8, 90.0),
    (24.8, 120.0),
)


def run(label, k, torque, squat, gravity, loss, forward_deg=0.0, **kw):
    t0 = time.perf_counter()
    base = "planar" if forward_deg > 0.0 else "rail"
    kw.setdefault("ballistic_flight", True)  # same metrics (tested), faster
    traj = simulate_jump(
        paper_params(k, base=base), torque, squat, gravity, loss, forward_deg=forward_deg, **kw
    )
    m = traj.metrics
    print(
        f"  {label:<48s} apex {m['apex_body_height_m']:.3f} m, paw {m['paw_clearance_m']:.3f} m"
        + (f", distance {m['distance_m']:.3f} m" if m.get("distance_m") is not None else "")
        + f"  ({time.perf_counter() - t0:.2f} s)",
        flush=True,
    )
    return traj


def err(ours, paper):
    return 100.0 * (ours / paper - 1.0)


def row(case, quantity, paper, ours, target):
    if paper is None:
        return f"| {case} | {quantity} | - | {ours:.3f} | - | (no paper value) |"
    e = err(ours, paper)
    ok = "yes" if abs(e) <= 100 * target else "**no**"
    return f"| {case} | {quantity} | {paper:.3f} | {ours:.3f} | {e:+.1f} % | {ok} |"


def plot_jump(traj, path, title):
    """The paper-style figure (trajopt.viz.plots.jump_figure) from 2 s before the jump command
    (the end of the squat and the hold, where the PID's tracking shows) to after touchdown."""
    t0 = traj.metrics["jump_time_s"]
    save_png(jump_figure(traj, title=title, window=(t0 - 2.0, jump_window(traj)[1])), path, dpi=80)


def paw_clearance_analysis(best) -> list[str]:
    """Body apex minus paw clearance is the leg's hanging length at the apex: compare ours (legs
    held at nominal) with the one the paper's pair of numbers implies."""
    from scipy.optimize import brentq

    from trajopt.model.fivebar import FiveBar
    from trajopt.sim.protocol import build_sim_robot

    leg = build_sim_robot(paper_params(435.0)).legs[0]
    geometry = FiveBar.from_leg(leg)
    radius = leg["paw_radius_m"]

    def centre_drop(theta_deg: float) -> float:  # paw centre below the body reference
        th = np.radians(theta_deg)
        return -float(geometry.paw(-th, th)[1])

    m = best.metrics
    ours = m["apex_body_height_m"] - m["paw_clearance_m"]
    paper = 1.141 - 0.70
    nominal = centre_drop(17.5)
    theta_lowest = brentq(lambda th: centre_drop(th) + radius - paper, 17.5, 60.0)
    theta_centre = brentq(lambda th: centre_drop(th) - paper, 17.5, 60.0)
    return [
        f"The paw clearance is the body apex minus the leg's hanging length: ours is {ours:.3f} m "
        f"(the legs are back at the nominal 17.5 deg, paw centre {nominal:.3f} m below the body "
        f"reference plus the {radius:g} m paw radius), the paper's pair (1.141 m, 0.70 m) implies "
        f"{paper:.3f} m. Our body apex is {err(m['apex_body_height_m'], 1.141):+.1f} % off; the "
        f"clearance error comes from that {1000 * (ours - paper):.0f} mm difference. It would "
        f"vanish if the paper measured the paw's centre with the leg at {theta_centre:.1f} deg, or "
        f"its lowest point with the leg at {theta_lowest:.1f} deg, at the apex (the paper's leg "
        "still folding, or a different paw point; its simulated pairs for k 870, 1.52/1.06 m and "
        "3.63/3.17 m, imply 0.46 m, between our paw centre and lowest point). We hold the legs at "
        "nominal as the protocol says and did not fit this.",
    ]


def identifiability(fitted: dict) -> str:
    """What the fitted values say about which losses the four heights determine."""
    at_zero = [k for k, v in fitted.items() if v < 1e-6]
    free = [k for k in fitted if k not in at_zero]
    if not at_zero:
        return "All three parameters are away from their bound 0."
    return (
        f"The fit moves {', '.join(f'`{k}`' for k in free) or 'no parameter'} away from 0; "
        f"{', '.join(f'`{k}`' for k in at_zero)} run to the bound 0: a Coulomb torque lowers "
        "all four jumps about equally and worsens the fit of the 115 deg one, so these heights "
        "do not identify it."
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-fit", action="store_true", help="use the committed trajopt/sim/loss_fit.json")
    args = ap.parse_args(argv)
    RESULTS.mkdir(exist_ok=True)
    wall0 = time.perf_counter()
    if not args.no_fit:
        print("fitting the loss model to the four experiments ...", flush=True)
        record = calibration.fit()
        calibration.write_fit(record, LOSS_FIT_FILE)
        print(f"  wrote {LOSS_FIT_FILE}")
    loss = LossModel.calibrated()
    fit_record = json.loads(LOSS_FIT_FILE.read_text())
    if fit_record["gains"] != asdict(PAPER_GAINS):
        raise SystemExit(
            f"{LOSS_FIT_FILE} was fitted with gains {fit_record['gains']}, the protocol now uses "
            f"{asdict(PAPER_GAINS)}: refit (run without --no-fit)"
        )

    lines = []
    print("experiments (fitted), biped on the rail:")
    exp_trajs = []
    for e in calibration.EXPERIMENTS:
        tr = run(f"experiment {e.label}", 435.0, e.torque_limit_nm, e.squat_deg, "earth", loss)
        exp_trajs.append((e, tr))
        lines.append(
            row(
                f"experiment {e.label}, k 435",
                "body apex [m]",
                e.apex_body_height_m,
                tr.metrics["apex_body_height_m"],
                EXPERIMENT_TARGET,
            )
        )
        if e.paw_clearance_m is not None:
            lines.append(
                row(
                    f"experiment {e.label}, k 435 (not fitted)",
                    "paw clearance [m]",
                    e.paw_clearance_m,
                    tr.metrics["paw_clearance_m"],
                    EXPERIMENT_TARGET,
                )
            )

    print("paper simulations (predicted, no refit):")
    pred = []
    cases = [
        ("24.8 Nm, 120 deg, k 435, Earth", 435.0, "earth", 1.41, None),
        ("24.8 Nm, 120 deg, k 435, Mars", 435.0, "mars", 3.31, None),
        ("24.8 Nm, 120 deg, k 870, Earth", 870.0, "earth", 1.52, 1.06),
        ("24.8 Nm, 120 deg, k 870, Mars", 870.0, "mars", 3.63, 3.17),
    ]
    keep = {}
    for label, k, g, apex, paw in cases:
        tr = run(label, k, 24.8, 120.0, g, loss)
        keep[label] = tr
        pred.append(
            row(label, "body apex [m]", apex, tr.metrics["apex_body_height_m"], PREDICTION_TARGET)
        )
        if paw is not None:
            pred.append(
                row(
                    label,
                    "paw clearance [m]",
                    paw,
                    tr.metrics["paw_clearance_m"],
                    PREDICTION_TARGET,
                )
            )
    fwd = run(
        "forward 30 deg, 24.8 Nm, 120 deg, k 435, Mars",
        435.0,
        24.8,
        120.0,
        "mars",
        loss,
        forward_deg=30.0,
    )
    keep["forward"] = fwd
    fm = fwd.metrics
    pred.append(
        row(
            "forward 30 deg, 24.8 Nm, 120 deg, k 435, Mars",
            "distance [m]",
            4.95,
            fm["distance_m"],
            PREDICTION_TARGET,
        )
    )
    pred.append(
        row(
            "forward 30 deg, 24.8 Nm, 120 deg, k 435, Mars",
            "apogee [m]",
            2.65,
            fm["apogee_m"],
            PREDICTION_TARGET,
        )
    )
    # the launch that the paper's (distance, apogee) pair implies for a 30 deg ballistic flight
    g_mars = fm["gravity_m_s2"]
    paper_h0 = 2.65 - 4.95 / (4.0 * np.tan(np.radians(30.0)))
    paper_speed = float(np.sqrt(2.0 * g_mars * (2.65 - paper_h0)) / np.cos(np.radians(30.0)))
    vcom = fm["liftoff_com_velocity_m_s"]
    launch_deg = float(np.degrees(np.arctan2(vcom[0], vcom[1])))
    launch_speed = float(np.hypot(*vcom))

    print("six scenarios of the simulation figure (assumed settings), k 435:")
    six = []
    for torque, squat in SIX_SCENARIOS:
        cells = []
        for g in ("earth", "mars"):
            tr = run(
                f"vertical {torque:g} Nm {squat:g} deg {g}",
                435.0,
                torque,
                squat,
                g,
                loss,
                use_symmetry=True,
                full_series=False,
            )
            cells.append(tr.metrics["apex_body_height_m"])
        for g in ("earth", "mars"):
            tr = run(
                f"forward {torque:g} Nm {squat:g} deg {g}",
                435.0,
                torque,
                squat,
                g,
                loss,
                forward_deg=30.0,
                full_series=False,
            )
            cells += [tr.metrics["distance_m"], tr.metrics["apogee_m"]]
        six.append((torque, squat, cells))

    # why the forward apogee differs: launch decomposition, friction sensitivity
    k_lo = int(np.searchsorted(fwd.t, fwd.events["liftoff"]))
    h0_body = float(fwd.series["body_height_m"][k_lo])
    rise_30 = (launch_speed * np.cos(np.radians(30.0))) ** 2 / (2.0 * g_mars)
    apogee_30 = h0_body + rise_30
    f = fwd.series["contact_force"]
    k_j = int(np.searchsorted(fwd.t, fm["jump_time_s"]))
    mu = loss.contact.friction_coefficient
    push = f[k_j:k_lo]
    slipping = float(np.mean(np.abs(push[:, :, 0]) >= mu * push[:, :, 2] - 1e-9))
    grippy = run(
        "forward, same, paw friction mu 1.2",
        435.0,
        24.8,
        120.0,
        "mars",
        loss.with_(contact_friction_coefficient=1.2),
        forward_deg=30.0,
        full_series=False,
    ).metrics

    print("max-effort heuristic and gain sensitivity:")
    effort = []
    for label, k, g in (
        ("k 435, Earth", 435.0, "earth"),
        ("k 435, Mars", 435.0, "mars"),
        ("k 870, Earth", 870.0, "earth"),
        ("k 870, Mars", 870.0, "mars"),
    ):
        paper_tr = keep.get(f"24.8 Nm, 120 deg, {label}")
        tr = run(
            f"max-effort 24.8 Nm 120 deg {label}",
            k,
            24.8,
            120.0,
            g,
            loss,
            protocol="max-effort",
            use_symmetry=True,
            full_series=False,
        )
        effort.append(
            (
                label,
                paper_tr.metrics["apex_body_height_m"],
                tr.metrics["apex_body_height_m"],
                tr.metrics["paw_clearance_m"],
            )
        )
    pd_squat = run(
        "24.8 Nm 120 deg k 435, PD (ki 0) squat",
        435.0,
        24.8,
        120.0,
        "earth",
        loss,
        gains=replace(PAPER_GAINS, ki_nm_per_rad_s=0.0),
        use_symmetry=True,
        full_series=False,
    ).metrics["squat_reached_deg"]
    gains_rows = []
    for kd in (1.0, 2.0, 3.0):
        tr = run(
            f"18 Nm 115 deg, kd {kd:g}",
            435.0,
            18.0,
            115.0,
            "earth",
            loss,
            gains=replace(PAPER_GAINS, kd_nms_per_rad=kd),
            use_symmetry=True,
            full_series=False,
        )
        gains_rows.append((kd, tr.metrics["apex_body_height_m"]))

    # numerical check: the same case with 4x finer contact steps
    fine = run(
        "check: 18 Nm 115 deg, 8 RK4 steps per period",
        435.0,
        18.0,
        115.0,
        "earth",
        loss,
        options=SimOptions(contact_substeps=8, quiet_speed=0.0),
        use_symmetry=True,
        full_series=False,
    )
    best = exp_trajs[3][1]
    num_err = abs(fine.metrics["apex_body_height_m"] - best.metrics["apex_body_height_m"])

    # ---- plots and trajectories
    plot_jump(
        best,
        RESULTS / "paper_best_experiment.png",
        "18 Nm, 115 deg, k 435 (paper's best experiment: 1.141 m)",
    )
    plot_jump(
        keep["24.8 Nm, 120 deg, k 870, Mars"],
        RESULTS / "paper_k870_mars.png",
        "24.8 Nm, 120 deg, k 870, Mars (paper: 3.63 m)",
    )
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for e, tr in exp_trajs:
        t0 = tr.metrics["jump_time_s"]
        ax[0].plot(
            tr.t - t0,
            tr.series["body_height_m"],
            label=f"{e.label}: paper {e.apex_body_height_m} m",
        )
    ax[0].set_xlim(-2.0, 1.2)
    ax[0].set_xlabel("time from jump command [s]")
    ax[0].set_ylabel("body height [m]")
    ax[0].legend(fontsize=7)
    ax[0].grid(alpha=0.3)
    body = fwd.series["body_position_m"]
    ax[1].plot(body[:, 0], body[:, 2])
    ax[1].set_xlabel("x [m]")
    ax[1].set_ylabel("body height [m]")
    ax[1].set_title("forward jump 30 deg, Mars (paper 4.95 m, apogee 2.65 m)", fontsize=9)
    ax[1].set_aspect("equal")
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(RESULTS / "paper_jumps.png", dpi=80)
    plt.close(fig)
    (RESULTS / "paper_jumps").mkdir(exist_ok=True)
    best.save(RESULTS / "paper_jumps" / "experiment_18nm_115deg")
    keep["24.8 Nm, 120 deg, k 870, Mars"].save(RESULTS / "paper_jumps" / "k870_mars_24p8nm_120deg")

    # ---- report
    fitted = fit_record["fitted_parameters"]
    md = [
        "# The paper's jumps reproduced in trajopt's simulator",
        "",
        "Produced by `python problems/paper_reproduction.py` ("
        + ("predictions with the committed fit" if args.no_fit else "fit + predictions")
        + f", {time.perf_counter() - wall0:.0f} s on this shared machine). Biped on the vertical rail, hips "
        "locked, paper protocol (PID to 17.5 deg, squat over 1.3 s, hold 0.5 s, setpoint back to "
        "17.5 deg at the torque limit), 500 Hz zero-order hold, AK70-10 torque-speed envelope, "
        "knee damping 0.1 Nms/rad. PID gains fixed at "
        f"kp {PAPER_GAINS.kp_nm_per_rad:g} Nm/rad, kd {PAPER_GAINS.kd_nms_per_rad:g} Nms/rad, "
        f"ki {PAPER_GAINS.ki_nm_per_rad_s:g} Nm/(rad s) (integral time "
        f"{PAPER_GAINS.kp_nm_per_rad / PAPER_GAINS.ki_nm_per_rad_s:.2f} s); anti-windup by "
        "conditional integration (no integration while the command saturates) and a clamp "
        "(ki * I within the torque limit); the integral is reset at the jump command (it held the "
        "squat's static load, which the jump leaves behind) and runs only while a paw touches the "
        "ground (in flight nothing loads the joints; the PD part holds nominal). See "
        "trajopt/sim/controllers.py.",
        "",
        "## Loss calibration (trajopt/sim/loss_fit.json)",
        "",
        "Least squares on the relative apex errors of the four experiments over three parameters "
        "(motor viscous damping, motor Coulomb friction, knee Coulomb friction):",
        "",
        *[f"- `{k}` = {v:.4g}" for k, v in fitted.items()],
        "",
        f"Solver: {fit_record['solver']['message']} (status {fit_record['solver']['status']}, "
        f"{fit_record['solver']['nfev']} evaluations), rms relative error "
        f"{100 * fit_record['solver']['rms_relative_error']:.2f} %. " + identifiability(fitted),
        "",
        "## Experiments (fitted, target 3 %) and the paper's simulations (predicted, target 10 %)",
        "",
        "| case | quantity | paper | ours | error | within target |",
        "|---|---|---|---|---|---|",
        *lines,
        *pred,
        "",
        "Squat angle reached at the jump command (the PID under the spring and body load): "
        + ", ".join(f"{e.label} {tr.metrics['squat_reached_deg']:.2f} deg" for e, tr in exp_trajs)
        + "; 24.8 Nm / 120 deg: "
        + ", ".join(
            f"{label.split(', ', 2)[2]} {keep[label].metrics['squat_reached_deg']:.2f} deg"
            for label, *_ in cases
        )
        + f". A PD squat (ki = 0) under the same load goes deeper: {pd_squat:.1f} deg for the "
        "120 deg command at k 435 (past the paper's 120 deg maximum).",
        "",
        "### Why the paw clearance of the 115 deg experiment misses",
        "",
        *paw_clearance_analysis(best),
        "",
        "### Why the forward apogee misses",
        "",
        "How the 30 deg push is produced: the biped is on a pitch-locked planar gantry (x, z "
        "free, body level) and both thighs of each leg are rotated backwards by the same angle "
        "phi(theta) so that the paw stays on the line 30 deg behind the vertical through the body "
        "reference while the leg squats and extends (the paper does not say how its Simscape "
        "forward jump held the attitude or aimed the push).",
        "",
        f"- Launch (COM velocity at lift-off): {launch_speed:.2f} m/s at {launch_deg:.1f} deg "
        "from vertical. The paper's pair (4.95 m, 2.65 m) is ballistic for a launch of "
        f"{paper_speed:.2f} m/s at 30 deg from a body height of {paper_h0:.2f} m (distance / "
        f"(apogee - h0) = 4 tan 30 deg). The launch speeds differ by "
        f"{err(launch_speed, paper_speed):+.1f} %.",
        f"- Our body reference is {h0_body:.3f} m above the ground at lift-off (the tilted, not "
        f"fully extended leg), {paper_h0 - h0_body:.2f} m lower than the paper's implied "
        f"{paper_h0:.2f} m.",
        f"- Our launch is {launch_deg - 30.0:.1f} deg flatter than the push line: the centre of "
        "mass is below the body reference, off the line, and the legs' own momentum is not along "
        f"it. At exactly 30 deg with our speed and lift-off height the apogee would be "
        f"{apogee_30:.2f} m; the rest of the gap is the lower lift-off height.",
        f"- Paw friction: the paws slip in {100 * slipping:.0f} % of the push samples at "
        f"mu = {mu:g}; with mu = 1.2 the apogee is {grippy['apogee_m']:.3f} m and the distance "
        f"{grippy['distance_m']:.3f} m ({err(grippy['apogee_m'], fm['apogee_m']):+.1f} %, "
        f"{err(grippy['distance_m'], fm['distance_m']):+.1f} %), so it is not the cause.",
        "",
        "We did not tune the push angle to match: the distance is "
        f"{err(fm['distance_m'], 4.95):+.1f} % and the apogee {err(fm['apogee_m'], 2.65):+.1f} % "
        "off the paper's values, for the geometric reasons above.",
        "",
        "## The max-effort heuristic (no PD braking during the push), 24.8 Nm, 120 deg",
        "",
        "| case | paper protocol apex [m] | max-effort apex [m] | max-effort paw clearance [m] |",
        "|---|---|---|---|",
        *[f"| {lab} | {a:.3f} | {b:.3f} | {c:.3f} |" for lab, a, b, c in effort],
        "",
        "## Gains and damping trade off (the issue's warning), 18 Nm / 115 deg, losses fixed",
        "",
        "| kd [Nms/rad] | apex [m] |",
        "|---|---|",
        *[f"| {kd:g} | {apex:.3f} |" for kd, apex in gains_rows],
        "",
        "During the saturated push the derivative term brakes the motors like viscous damping: "
        "a different kd would be fitted with a different motor damping; the fit is only "
        "meaningful together with the gains it was made with (kp "
        f"{PAPER_GAINS.kp_nm_per_rad:g}, kd {PAPER_GAINS.kd_nms_per_rad:g}, ki "
        f"{PAPER_GAINS.ki_nm_per_rad_s:g}).",
        "",
        "## Six scenarios of the simulation figure (predictions, k 435)",
        "",
        "The paper's figure lists no settings; ASSUMED: the four experimental settings plus "
        "24.8 Nm at 90 and 120 deg. Paper values exist only for 24.8 Nm / 120 deg (above).",
        "",
        "| torque [Nm] | squat [deg] | Earth apex [m] | Mars apex [m] | Earth fwd distance / apogee [m] | Mars fwd distance / apogee [m] |",
        "|---|---|---|---|---|---|",
        *[
            f"| {tq:g} | {sq:g} | {c[0]:.3f} | {c[1]:.3f} | {c[2]:.3f} / {c[3]:.3f} | {c[4]:.3f} / {c[5]:.3f} |"
            for tq, sq, c in six
        ],
        "",
        "## Numerical check",
        "",
        f"18 Nm / 115 deg with 8 RK4 steps per control period in contact instead of the default: "
        f"apex differs by {1000 * num_err:.3f} mm. Max closure residual in the reproduced runs: "
        f"{max(tr.metrics['max_closure_residual_m'] for _, tr in exp_trajs):.2e} m.",
        "",
        "Plots: `paper_best_experiment.png` (like the paper's figure of its best jump: height, "
        "torques, motor angles and velocities), `paper_k870_mars.png`, `paper_jumps.png` (the four "
        "experiments and the forward jump's path). Trajectories: `paper_jumps/*.npz|json`.",
        "",
    ]
    (RESULTS / "paper_reproduction.md").write_text("\n".join(md))
    print(f"wrote {RESULTS / 'paper_reproduction.md'} ({time.perf_counter() - wall0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
