"""Workspace of one OLYMPUS leg (the paper's Sec. IV-A and its workspace figure).

1. Load the leg from its URDF: 5-bar lengths and joint limits (the paper's motor ranges
   through the convention's mapping).
2. Sweep the two 5-bar motors over their ranges; keep the poses that close in the working
   mode with the knees in range and the two chains not crossing (trajopt.model.workspace.RULE).
3. Rasterise the reached paw region exactly by inverse kinematics: area and extents.
4. Check sampled poses against Pinocchio: closure residual and paw position.
5. Sweep the hip over its range in 2.5 deg steps: the 3-D workspace outline and volume.
6. Mark the paw at max squat (120 deg) and end of jump (17.5 deg); write PNGs and JSON.

    python problems/workspace.py [--urdf urdf/olympus_leg.urdf] [--out results]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

from trajopt.model import convention as cv
from trajopt.model import workspace as ws
from trajopt.model.closure import closure_residual, project_closure
from trajopt.model.fivebar import FiveBar
from trajopt.model.load import load_robot

ROOT = Path(__file__).resolve().parents[1]
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--urdf", default=str(ROOT / "urdf/olympus_leg.urdf"))
parser.add_argument("--out", default=str(ROOT / "results"))
parser.add_argument("--cell-mm", type=float, default=1.0, help="raster cell of the 2-D region")
parser.add_argument("--step-deg", type=float, default=0.5, help="motor grid of the forward sweep")
args = parser.parse_args()
t0 = time.time()

# 1. the leg, as every layer sees it
robot = load_robot(args.urdf)
leg = robot.legs[0]
g = FiveBar.from_leg(leg)
limits = ws.LegLimits.from_robot(robot, leg)
paper = ws.LegLimits.paper()
assert np.allclose(
    [limits.motor_front, limits.motor_rear, limits.hip],
    [paper.motor_front, paper.motor_rear, paper.hip],
    atol=1e-8,
), "URDF joint limits differ from the paper's motor ranges mapped by trajopt.model.convention"

# 2. forward sweep over the motor grid
sweep = ws.fk_sweep(g, limits, math.radians(args.step_deg))

# 3. the reached region, exact membership on a raster (and its discretisation error)
cell = args.cell_mm * 1e-3
region = ws.leg_plane_slice(g, limits, cell)
coarse = ws.leg_plane_slice(g, limits, 2 * cell)
crossing = ws.leg_plane_slice(g, limits, cell, allow_crossing=True)
fk_inside = float(ws.reachable(g, limits, sweep.paw_x[sweep.ok], sweep.paw_z[sweep.ok]).mean())

# 4. Pinocchio agrees with the closed form on sampled admissible poses
rng = np.random.default_rng(0)
worst_residual = worst_paw = 0.0
plane = next(c.plane_frame for c in robot.closures if leg["paw_frame"] in (c.frame1, c.frame2))
for i in rng.choice(np.flatnonzero(sweep.ok), 200, replace=False):
    q = pin.neutral(robot.model)
    q[robot.idx_q(leg["motor_front"])], q[robot.idx_q(leg["motor_rear"])] = (
        sweep.q_front[i],
        sweep.q_rear[i],
    )
    q = project_closure(robot, q)
    worst_residual = max(worst_residual, float(np.max(np.abs(closure_residual(robot, q)))))
    paw = robot.data.oMf[robot.frame_id(plane)].actInv(
        robot.data.oMf[robot.frame_id(leg["paw_frame"])].translation
    )
    worst_paw = max(worst_paw, float(np.max(np.abs(paw - [sweep.paw_x[i], 0.0, sweep.paw_z[i]]))))

# 5. the hip sweep: outlines in the body frame at each hip angle
marks = {"end of jump": cv.NOMINAL_THETA, "max squat": cv.MAX_SQUAT}
marks_xz = {k: np.array([g.paw(-th, th)]) for k, th in marks.items()}
hips = np.radians(np.arange(cv.MOTOR3_RANGE_DEG[0], cv.MOTOR3_RANGE_DEG[1] + 1e-9, cv.HIP_STEP_DEG))
frames = [ws.leg_plane_to_frame(robot, leg, h) for h in hips]
outline = region.boundary()
outlines_3d = [[ws.plane_points_3d(M, line) for line in outline] for M in frames]
arcs = {k: np.vstack([ws.plane_points_3d(M, p) for M in frames]) for k, p in marks_xz.items()}
cloud = np.vstack([pts for lines in outlines_3d for pts in lines])

# 6. figures and numbers
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)
fig, ax = plt.subplots(figsize=(6.5, 6.5))
ws.plot_slice(ax, g, region, marks, crossing)
ax.set_title(
    f"{robot.name}: paw workspace in the leg plane (hip = 0), area {region.area:.4f} m$^2$"
)
fig.savefig(out / "workspace.png", dpi=150, bbox_inches="tight")
fig = plt.figure(figsize=(7, 7))
ax = fig.add_subplot(projection="3d")
ws.plot_3d(ax, outlines_3d, arcs)
ax.set_title(
    f"3-D workspace: hip {cv.MOTOR3_RANGE_DEG[0]:g}..{cv.MOTOR3_RANGE_DEG[1]:g} deg "
    f"in {cv.HIP_STEP_DEG} deg steps (body frame)"
)
fig.savefig(out / "workspace_3d.png", dpi=150, bbox_inches="tight")


def r6(x):
    return [round(float(v), 6) for v in np.atleast_1d(x)]


report = {
    "robot": robot.name,
    "urdf": Path(args.urdf).name,
    "geometry_m": dict(zip(("l0", "l1", "l2", "l3", "l4"), r6(g.lengths), strict=True)),
    "ranges_deg": {
        "motor_front (= paper Motor 1)": r6(np.degrees(limits.motor_front)),
        "motor_rear (= paper Motor 2 - 180)": r6(np.degrees(limits.motor_rear)),
        "knees": r6(np.degrees(limits.knee_front)),
        "hip (= paper Motor 3)": r6(np.degrees(limits.hip)),
    },
    "rule": ws.RULE,
    "forward_sweep": {
        "step_deg": args.step_deg,
        "poses": int(sweep.q_front.size),
        "closing_working_mode": int(sweep.closes.sum()),
        "admissible_if_chains_may_cross": int(sweep.ok_crossing.sum()),
        "admissible": int(sweep.ok.sum()),
        "fraction_inside_ik_region": fk_inside,
    },
    "slice_2d_hip_0": {
        "frame": "hip_link x (forward) - z (up), origin midway between the 5-bar motors",
        "cell_m": cell,
        "x_range_m": r6(region.extent()["x"]),
        "z_range_m": r6(region.extent()["z"]),
        "area_m2": round(region.area, 6),
        "area_m2_at_double_cell": round(coarse.area, 6),
        "cells": int(region.mask.sum()),
        "if_chains_may_cross": {
            "area_m2": round(crossing.area, 6),
            **{f"{k}_range_m": r6(v) for k, v in crossing.extent().items()},
        },
    },
    "marked_paw_xz_m": {
        f"{k} (theta {math.degrees(marks[k]):g} deg)": {
            "xz": r6(p[0]),
            "inside": bool(region.contains(p[:, 0], p[:, 1], 1)[0]),
        }
        for k, p in marks_xz.items()
    },
    "workspace_3d": {
        "frame": "body (x forward, y left, z up)",
        "hip_slices": int(hips.size),
        "extent_m": {a: r6([cloud[:, i].min(), cloud[:, i].max()]) for i, a in enumerate("xyz")},
        "volume_m3_continuous_hip": round(ws.swept_volume(region, limits.hip), 6),
    },
    "pinocchio_check": {
        "poses": 200,
        "max_closure_residual_m": worst_residual,
        "max_paw_difference_m": worst_paw,
    },
    "runtime_s": round(time.time() - t0, 2),
}
(out / "workspace.json").write_text(json.dumps(report, indent=2) + "\n")
print(json.dumps(report, indent=2))
