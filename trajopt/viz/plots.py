"""The figures people read jumps by (matplotlib, Agg, PNG), drawn from a result's own arrays.

`jump_figure` is the paper's figure of a jump: body and paw heights, motor torques against
their peak and speed-dependent limits, motor angles, motor speeds, the torque-speed plane with
the motor's envelope, ground reaction force and knee spring force, each over coloured phase
bands. `comparison_figure` overlays several results (an OCP plan and its simulated replay,
Earth against Mars). A panel whose series the result lacks is left empty with a note saying
so; every line carries a `gid` naming the series it shows, so tests can read it back.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from trajopt.model.robot import RobotModel
from trajopt.trajectory import Trajectory
from trajopt.viz.scene import OTHER_PHASE_RGB, PHASE_RGB
from trajopt.viz.series import (
    Curve,
    apex_of,
    body_height,
    contact_phases,
    jump_kinematics,
    motor_angles,
    motor_speeds,
    motor_torques,
    paw_heights,
    spring_forces,
    vertical_contact_force,
)
from trajopt.viz.source import robot_for

ALIGNMENTS = ("start", "liftoff")
SUMMARY_METRICS = (
    "apex_body_height_m",
    "paw_clearance_m",
    "liftoff_velocity_m_s",
    "flight_time_s",
    "distance_m",
    "peak_motor_torque_nm",
    "peak_torque_nm",
    "peak_motor_speed_rad_s",
    "electrical_energy_j",
    "squat_deg",
    "torque_limit_nm",
    "gravity_m_s2",
)
MAX_SUMMARY_METRICS = 16
RESULT_COLOURS = ("C0", "C3", "C2", "C1", "C4", "C5", "C6", "C7")


def _phase_bands(ax, traj: Trajectory, shift: float = 0.0) -> None:
    for name, a, b in contact_phases(traj):
        ax.axvspan(
            a - shift, b - shift, color=PHASE_RGB.get(name, OTHER_PHASE_RGB), alpha=0.10, lw=0
        )


def _missing(ax, what: str, series: str) -> str:
    ax.text(
        0.5,
        0.5,
        f"no {series!r} in this result",
        ha="center",
        va="center",
        transform=ax.transAxes,
        color="0.4",
    )
    ax.set_title(f"{what} (not available)")
    ax.set_xticks([])
    ax.set_yticks([])
    return f"{what}: the result has no '{series}' series"


def _lines(ax, t: np.ndarray, curve: Curve, gid: str, scale: float = 1.0, **style) -> None:
    values = curve.values.reshape(curve.values.shape[0], -1)
    for j, label in enumerate(curve.labels):
        (line,) = ax.plot(t, scale * values[:, j], label=label, **style)
        line.set_gid(f"{gid}:{label}")


def _gravity(traj: Trajectory) -> float | None:
    g = traj.metadata.get("gravity_m_s2")
    return float(g) if g is not None else None


def jump_window(traj: Trajectory, margin_s: float = 0.3) -> tuple[float, float]:
    """The jump itself: from before the jump command (or lift-off) to after touchdown."""
    start = traj.metrics.get("jump_time_s", traj.events.get("liftoff", traj.t[0]))
    end = traj.events.get("touchdown", traj.t[-1])
    return float(start) - margin_s, float(end) + margin_s


def time_slice(traj: Trajectory, t0: float, t1: float) -> Trajectory:
    """The samples of `traj` with t0 <= t <= t1 (events, phases, metrics kept)."""
    if not t1 > t0:
        raise ValueError(f"time window must have t1 > t0, got ({t0}, {t1})")
    keep = (traj.t >= t0) & (traj.t <= t1)
    if keep.sum() < 2:
        raise ValueError(
            f"time window ({t0:.3f}, {t1:.3f}) s holds fewer than 2 samples of a result spanning "
            f"({traj.t[0]:.3f}, {traj.t[-1]:.3f}) s"
        )
    return Trajectory(
        t=traj.t[keep],
        q=traj.q[keep],
        v=traj.v[keep],
        series={k: np.asarray(a)[keep] for k, a in traj.series.items()},
        phases=list(traj.phases),
        events=dict(traj.events),
        metrics=dict(traj.metrics),
        metadata=traj.metadata,
    )


def jump_figure(
    traj: Trajectory,
    robot: RobotModel | None = None,
    title: str | None = None,
    window: str | tuple[float, float] | None = None,
) -> Figure:
    """The paper-style figure of one jump (see the module docstring).

    `window`: None (the whole result), "jump" (:func:`jump_window`) or (t0, t1) in seconds.
    """
    robot = robot_for(traj, robot)
    if window is not None:
        traj = time_slice(traj, *(jump_window(traj) if window == "jump" else window))
    kin = jump_kinematics(robot, traj)
    t = traj.t
    fig = Figure(figsize=(13, 16), layout="constrained")
    axes = fig.subplots(5, 2, gridspec_kw={"height_ratios": [1, 1, 1, 1, 0.55]})
    notes: list[str] = []
    time_axes = [axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1], axes[2, 1], axes[3, 0], axes[3, 1]]

    ax = axes[0, 0]
    bh, ph = body_height(robot, traj, kin), paw_heights(robot, traj, kin)
    _lines(ax, t, bh, "body_height_m", color="k", lw=2)
    _lines(ax, t, ph, "paw_height_m", ls="--")
    k = int(np.argmax(bh.values[:, 0]))
    mark = apex_of(traj, kin)
    ax.plot([t[k]], [bh.values[k, 0]], "k*", ms=10)
    ax.annotate(
        f"{'apex' if mark.sampled else 'highest sample'} {bh.values[k, 0]:.3f} m",
        (t[k], bh.values[k, 0]),
        textcoords="offset points",
        xytext=(6, -12),
    )
    if not mark.sampled:
        (line,) = ax.plot(
            [t[0], t[-1]],
            [mark.height_m] * 2,
            color="0.3",
            ls="--",
            label=f"stated apex {mark.height_m:.3f} m (flight not sampled)",
        )
        line.set_gid("stated_apex_m")
        notes.append("heights: the flight is not sampled; the apex is the result's metric")
    ax.set_title(f"heights ({bh.source}; paws {ph.source})")
    ax.set_ylabel("height above ground (m)")
    handles = [
        Patch(color=PHASE_RGB.get(n, OTHER_PHASE_RGB), alpha=0.3, label=n)
        for n in dict.fromkeys(p[0] for p in contact_phases(traj))
    ]
    ax.legend(handles=ax.get_legend_handles_labels()[0] + handles, fontsize=8, loc="upper left")

    ax = axes[0, 1]
    tau, speeds = motor_torques(robot, traj), motor_speeds(robot, traj)
    if tau is None:
        notes.append(_missing(ax, "motor torques", "tau"))
    else:
        _lines(ax, t, tau, "tau")
        peak = max(a.peak_torque_nm for a in robot.actuators)
        ax.axhline(peak, color="r", lw=1, label=f"peak +-{peak:g} Nm")
        ax.axhline(-peak, color="r", lw=1)
        bound = np.min(
            [a.torque_bound(speeds.values[:, j]) for j, a in enumerate(robot.actuators)], axis=0
        )
        (line,) = ax.plot(t, bound, "r:", lw=1, label="speed limit (slowest motor)")
        line.set_gid("torque_bound")
        ax.plot(t, -bound, "r:", lw=1)
        ax.set_title(f"motor torques ({tau.source})")
        ax.set_ylabel("torque (Nm)")
        ax.legend(fontsize=7, ncol=2)

    ax = axes[1, 0]
    _lines(ax, t, motor_angles(robot, traj), "motor_angle_deg", scale=180.0 / np.pi)
    ax.set_title("motor angles (joint convention, from q)")
    ax.set_ylabel("angle (deg)")
    ax.legend(fontsize=7, ncol=2)

    ax = axes[1, 1]
    _lines(ax, t, speeds, "motor_speed_rad_s")
    act = robot.actuators[0] if robot.actuators else None
    if act is not None:
        for w, style, label in (
            (act.full_torque_speed_rad_s, "--", "full torque up to"),
            (act.no_load_speed_rad_s, "-", "no-load speed"),
        ):
            ax.axhline(w, color="r", ls=style, lw=1, label=f"{label} {w:.1f} rad/s")
            ax.axhline(-w, color="r", ls=style, lw=1)
    ax.set_title("motor speeds (from v)")
    ax.set_ylabel("speed (rad/s)")
    ax.legend(fontsize=7, ncol=2)

    ax = axes[2, 0]
    if tau is None:
        notes.append(_missing(ax, "torque-speed plane", "tau"))
    else:
        for j, label in enumerate(tau.labels):
            (line,) = ax.plot(speeds.values[:, j], tau.values[:, j], ".", ms=2, label=label)
            line.set_gid(f"torque_speed:{label}")
        for a in {
            (a.peak_torque_nm, a.full_torque_speed_rad_s, a.no_load_speed_rad_s): a
            for a in robot.actuators
        }.values():
            # The envelope is piecewise linear: its corners draw it exactly.
            w0, w1 = a.full_torque_speed_rad_s, a.no_load_speed_rad_s
            w = np.array([-w1, -w0, 0.0, w0, w1])
            (line,) = ax.plot(w, a.torque_bound(w), "r-", lw=1, label="envelope")
            line.set_gid("envelope")
            ax.plot(w, -a.torque_bound(w), "r-", lw=1)
        ax.set_title("torque-speed plane with the motor envelope")
        ax.set_xlabel("speed (rad/s)")
        ax.set_ylabel("torque (Nm)")
        ax.legend(fontsize=7, ncol=2)

    ax = axes[2, 1]
    grf = vertical_contact_force(robot, traj)
    if grf is None:
        notes.append(_missing(ax, "ground reaction force", "contact_force"))
    else:
        _lines(ax, t, grf, "contact_force_z")
        (line,) = ax.plot(t, grf.values.sum(axis=1), "k", lw=2, label="total")
        line.set_gid("contact_force_z:total")
        g = _gravity(traj)
        if g is not None:
            ax.axhline(
                robot.total_mass_kg * g,
                color="0.3",
                ls=":",
                label=f"weight {robot.total_mass_kg * g:.1f} N",
            )
        ax.set_title(f"vertical ground reaction force ({grf.source})")
        ax.set_ylabel("force (N)")
        ax.legend(fontsize=7)

    ax = axes[3, 0]
    sf = spring_forces(robot, traj, kin)
    if not robot.springs:
        ax.text(0.5, 0.5, "the robot has no springs", ha="center", va="center",
                transform=ax.transAxes, color="0.4")  # fmt: skip
        ax.set_title("spring tension")
    elif sf is None:
        notes.append(_missing(ax, "knee spring force", "spring_force_n"))
    else:
        _lines(ax, t, sf, "spring_force_n")
        ax.set_title(f"knee spring tension ({sf.source})")
        ax.set_ylabel("force (N)")
        ax.legend(fontsize=7)

    ax = axes[3, 1]
    energy = {k: v for k, v in traj.series.items() if k.startswith("energy_")}
    if not energy:
        notes.append(_missing(ax, "energies", "energy_*"))
    else:
        for name in sorted(energy, key=lambda k: (k == "energy_total_j", k)):
            total = name == "energy_total_j"
            (line,) = ax.plot(
                t,
                np.asarray(energy[name], dtype=float).reshape(len(t), -1).sum(axis=1),
                lw=2 if total else 1,
                color="k" if total else None,
                label=name.removeprefix("energy_").removesuffix("_j"),
            )
            line.set_gid(name)
        ax.set_title("energies (saved energy_* series)")
        ax.set_ylabel("energy (J)")
        ax.legend(fontsize=7, ncol=2)

    for ax in time_axes:
        if ax.has_data():
            _phase_bands(ax, traj)
            for name in ("liftoff", "touchdown"):
                if name in traj.events:
                    ax.axvline(traj.events[name], color="0.3", lw=0.8, ls=":")
            if "jump_time_s" in traj.metrics:  # the jump command (the paper's dotted line)
                ax.axvline(traj.metrics["jump_time_s"], color="k", lw=1.0, ls="--")
            ax.set_xlabel("time (s)")
    grid = axes[4, 0].get_gridspec()
    for ax in axes[4]:
        ax.remove()
    _summary(fig.add_subplot(grid[4, :]), [(title or _label(traj), traj)], notes, columns=2)
    fig.suptitle(title or _label(traj))
    fig.trajopt_notes = notes  # what was left out, for callers and tests
    return fig


def _label(traj: Trajectory) -> str:
    return str(traj.metadata.get("label") or traj.metadata.get("source") or "trajectory")


def _summary(
    ax, labelled: list[tuple[str, Trajectory]], notes: list[str], columns: int = 1
) -> None:
    ax.axis("off")
    lines = []
    for label, traj in labelled:
        lines.append(label)
        known = [k for k in SUMMARY_METRICS if k in traj.metrics]
        others = sorted(k for k in traj.metrics if k not in SUMMARY_METRICS)
        shown = (known + others)[:MAX_SUMMARY_METRICS]
        for key in shown:
            value = traj.metrics[key]
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            lines.append(f"  {key} = {value:.4g}" if number else f"  {key} = {value}")
        if len(shown) < len(traj.metrics):
            lines.append(f"  ({len(traj.metrics) - len(shown)} more metrics in the result's json)")
        for key, value in sorted(traj.events.items()):
            lines.append(f"  event {key} at {value:.4f} s")
        solver = traj.metadata.get("solver")
        status = solver.get("status") if isinstance(solver, dict) else traj.metadata.get("status")
        if status:
            lines.append(f"  status: {status}")
    if notes:
        lines.append("")
        lines.append("left out:")
        lines.extend(f"  {n}" for n in notes)
    per_column = -(-len(lines) // columns)
    for c in range(columns):
        ax.text(
            c / columns,
            1.0,
            "\n".join(lines[c * per_column : (c + 1) * per_column]),
            va="top",
            ha="left",
            family="monospace",
            fontsize=8,
            transform=ax.transAxes,
        )


def comparison_figure(
    trajs: list[Trajectory],
    labels: list[str] | None = None,
    robots: list[RobotModel | None] | None = None,
    align: str = "start",
    title: str | None = None,
    window: tuple[float, float] | None = None,
) -> Figure:
    """Several results overlaid: heights, a motor's torque and speed, ground and spring force.

    `align="liftoff"` shifts each result's time so that its `liftoff` event is at t = 0;
    `window` = (t0, t1) keeps that span of the (shifted) time axis.
    """
    if align not in ALIGNMENTS:
        raise ValueError(f"align must be one of {ALIGNMENTS}, got {align!r}")
    if not trajs:
        raise ValueError("comparison_figure needs at least one trajectory")
    if len(trajs) > len(RESULT_COLOURS):
        raise ValueError(f"at most {len(RESULT_COLOURS)} results can be overlaid, got {len(trajs)}")
    labels = list(labels) if labels else [_label(t) for t in trajs]
    if len(labels) != len(trajs):
        raise ValueError(f"{len(labels)} labels for {len(trajs)} results")
    robots = [robot_for(t, r) for t, r in zip(trajs, robots or [None] * len(trajs), strict=True)]
    fig = Figure(figsize=(13, 11), layout="constrained")
    axes = fig.subplots(3, 2)
    notes: list[str] = []
    missing: dict[str, list[str]] = {}
    for i, (traj, robot, label) in enumerate(zip(trajs, robots, labels, strict=True)):
        if align == "liftoff":
            if "liftoff" not in traj.events:
                raise ValueError(f"align='liftoff': result {label!r} has no 'liftoff' event")
            shift = traj.events["liftoff"]
        else:
            shift = traj.t[0]
        if window is not None:
            traj = time_slice(traj, window[0] + shift, window[1] + shift)
        t = traj.t - shift
        colour = RESULT_COLOURS[i]
        kin = jump_kinematics(robot, traj)
        style = {"color": colour}
        bh = body_height(robot, traj, kin)
        (line,) = axes[0, 0].plot(t, bh.values[:, 0], lw=2, label=label, **style)
        line.set_gid(f"{label}:body_height_m")
        ph = paw_heights(robot, traj, kin)
        (line,) = axes[0, 1].plot(t, ph.values[:, 0], label=f"{label} ({ph.labels[0]})", **style)
        line.set_gid(f"{label}:paw_height_m")
        tau = motor_torques(robot, traj)
        if tau is None:
            missing.setdefault("tau", []).append(label)
        else:
            (line,) = axes[1, 0].plot(
                t, tau.values[:, 0], label=f"{label} ({tau.labels[0]})", **style
            )
            line.set_gid(f"{label}:tau")
        speeds = motor_speeds(robot, traj)
        (line,) = axes[1, 1].plot(
            t, speeds.values[:, 0], label=f"{label} ({speeds.labels[0]})", **style
        )
        line.set_gid(f"{label}:motor_speed_rad_s")
        grf = vertical_contact_force(robot, traj)
        if grf is None:
            missing.setdefault("contact_force", []).append(label)
        else:
            (line,) = axes[2, 0].plot(t, grf.values.sum(axis=1), label=label, **style)
            line.set_gid(f"{label}:contact_force_z")
        sf = spring_forces(robot, traj, kin)
        if sf is not None:
            (line,) = axes[2, 1].plot(
                t, sf.values[:, 0], label=f"{label} ({sf.labels[0]})", **style
            )
            line.set_gid(f"{label}:spring_force_n")
        else:
            missing.setdefault("spring_force_n", []).append(label)
        if len(trajs) == 1 or i == 0:
            for ax in axes.flat:
                _phase_bands(ax, traj, shift)
    titles = [
        ("body height (m)", None),
        ("paw height (m)", None),
        ("motor torque (Nm)", "tau"),
        ("motor speed (rad/s)", None),
        ("vertical ground reaction force (N)", "contact_force"),
        ("knee spring tension (N)", "spring_force_n"),
    ]
    for ax, (name, series) in zip(axes.flat, titles, strict=True):
        lacking = missing.get(series, []) if series else []
        ax.set_title(
            name + (f"  [no '{series}' in: {', '.join(lacking)}]" if lacking else ""), fontsize=10
        )
        if lacking:
            notes.append(f"{name}: no '{series}' in {', '.join(lacking)}")
        ax.set_xlabel("time since lift-off (s)" if align == "liftoff" else "time (s)")
        if ax.get_lines():
            ax.legend(fontsize=7)
        else:
            ax.text(
                0.5,
                0.5,
                f"no {series!r} in these results",
                ha="center",
                va="center",
                transform=ax.transAxes,
                color="0.4",
            )
    fig.suptitle(
        title or " vs ".join(labels) + ("  (phase bands: first result)" if len(trajs) > 1 else "")
    )
    fig.trajopt_notes = notes
    return fig


def save_png(fig: Figure, path: str | Path, dpi: int = 100) -> Path:
    """Write `fig` as a PNG (the suffix must be .png)."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"plot output must end in .png, got {str(path)!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", dpi=dpi)
    return path


def plot_results(
    paths: list[str | Path],
    out: str | Path,
    labels: list[str] | None = None,
    align: str = "start",
    title: str | None = None,
) -> Path:
    """One result: its jump figure; several: their comparison figure. Returns the PNG path."""
    trajs = [Trajectory.load(p) for p in paths]
    names = labels or [
        str(t.metadata.get("label") or Path(p).with_suffix("").name)
        for t, p in zip(trajs, paths, strict=True)
    ]
    if len(trajs) == 1:
        fig = jump_figure(trajs[0], title=title or names[0])
    else:
        fig = comparison_figure(trajs, names, align=align, title=title)
    return save_png(fig, out)
