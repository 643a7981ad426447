"""Heatmaps of a grid (the paper's 4D figure): one panel per spring stiffness, apex colour.

x = thigh l1, y = calf l3, colour = body apex above ground; failed designs are grey. The best
design of each panel is starred and the paper's design (0.18, 0.30) circled.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from trajopt.design.summary import PAPER_DESIGN


def apex_grids(rows: list[dict]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(l1 values, l3 values, k values, apex[k, l3, l1]) with NaN for failed or missing designs."""
    l1 = np.array(sorted({r["l1_m"] for r in rows}))
    l3 = np.array(sorted({r["l3_m"] for r in rows}))
    ks = np.array(sorted({r["k_n_per_m"] for r in rows}))
    apex = np.full((len(ks), len(l3), len(l1)), np.nan)
    index = (
        {v: i for i, v in enumerate(ks)},
        {v: i for i, v in enumerate(l3)},
        {v: i for i, v in enumerate(l1)},
    )
    for r in rows:
        if r["status"] == "ok" and math.isfinite(r["body_max_m"]):
            apex[index[0][r["k_n_per_m"]], index[1][r["l3_m"]], index[2][r["l1_m"]]] = r[
                "body_max_m"
            ]
    return l1, l3, ks, apex


def edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around grid values `v` (for pcolormesh)."""
    if len(v) == 1:
        return np.array([v[0] - 0.0025, v[0] + 0.0025])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def plot_heatmaps(rows: list[dict], path: str | Path, title: str, value_label: str = "") -> Path:
    """Write the per-stiffness heatmaps of `rows` to `path` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    l1, l3, ks, apex = apex_grids(rows)
    finite = apex[np.isfinite(apex)]
    if finite.size == 0:
        raise ValueError("no successful design to plot")
    vmin, vmax = float(finite.min()), float(finite.max())
    n = len(ks)
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n + 1.2, 3.8), squeeze=False, sharey=True)
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.8")

    mesh = None
    for ax, k, grid in zip(axes[0], ks, apex, strict=True):
        mesh = ax.pcolormesh(
            edges(l1), edges(l3), np.ma.masked_invalid(grid), cmap=cmap, vmin=vmin, vmax=vmax
        )
        if np.isfinite(grid).any():
            j, i = np.unravel_index(np.nanargmax(grid), grid.shape)
            ax.plot(l1[i], l3[j], marker="*", color="red", ms=11, mec="white", ls="none")
            ax.text(
                0.02, 0.98, f"max {grid[j, i]:.2f} m\n({l1[i]:.3f}, {l3[j]:.3f})",
                transform=ax.transAxes, va="top", fontsize=7, color="white",
            )  # fmt: skip
        ax.plot(
            PAPER_DESIGN["l1_m"], PAPER_DESIGN["l3_m"], marker="o", mfc="none", mec="red",
            ms=9, ls="none",
        )  # fmt: skip
        ax.set_title(f"k = {k:.0f} N/m", fontsize=9)
        ax.set_xlabel(
            "l1 = l2 thigh (m)" if rows[0]["layout"] == "symmetric" else "l1 front thigh (m)"
        )
    axes[0][0].set_ylabel("l3 calf (m)")
    fig.colorbar(mesh, ax=axes[0].tolist(), label=value_label or "body apex above ground (m)")
    fig.suptitle(title + "   (grey: failed; star: best; circle: paper design)", fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_comparison(
    maps: list[tuple[str, list[dict]]], path: str | Path, title: str, ks: list[float] | None = None
) -> Path:
    """Rows of heatmaps, one row per map (e.g. PID protocol, OCP-optimal), the same stiffness
    columns `ks` (default: those common to all maps), one colour scale per row."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if ks is None:
        common = set.intersection(*({r["k_n_per_m"] for r in rows} for _, rows in maps))
        ks = sorted(common)
    if not ks:
        raise ValueError("the maps share no spring stiffness")
    fig, axes = plt.subplots(
        len(maps), len(ks), figsize=(3.2 * len(ks) + 1.4, 3.4 * len(maps)), squeeze=False,
        layout="constrained",
    )  # fmt: skip
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.8")
    for row_axes, (label, rows) in zip(axes, maps, strict=True):
        sel = [r for r in rows if r["k_n_per_m"] in ks]
        l1, l3, kk, apex = apex_grids(sel)
        finite = apex[np.isfinite(apex)]
        vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        mesh = None
        for ax, k in zip(row_axes, ks, strict=True):
            grid = apex[list(kk).index(k)]
            mesh = ax.pcolormesh(
                edges(l1), edges(l3), np.ma.masked_invalid(grid), cmap=cmap, vmin=vmin, vmax=vmax
            )
            if np.isfinite(grid).any():
                j, i = np.unravel_index(np.nanargmax(grid), grid.shape)
                ax.plot(l1[i], l3[j], marker="*", color="red", ms=11, mec="white", ls="none")
                ax.set_title(f"{label}, k = {k:.0f} N/m\nmax {grid[j, i]:.2f} m", fontsize=8)
            ax.plot(PAPER_DESIGN["l1_m"], PAPER_DESIGN["l3_m"], "o", mfc="none", mec="red", ms=9)
            ax.set_xlabel("l1 (m)", fontsize=8)
            ax.set_ylabel("l3 (m)", fontsize=8)
        fig.colorbar(mesh, ax=row_axes.tolist(), label=f"{label}: body apex (m)")
    fig.suptitle(title + "   (grey: failed; star: best; circle: paper design)", fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
