"""Why a sequence OCP's replay falls: the body's attitude, the paws' normal forces and heights
of a replay on the near-rigid paw against the OCP's, along the stance (a table on stdout).

Reads a saved plan (`trajopt solve ... --robot ROBOT --out PLAN.npz`), rebuilds its problem
(vertical-jump or forward-jump, the study's terms) and replays it with `--mode` ffpd or tvlqr
(`--feedforward mean|smooth` for tvlqr). Also prints the OCP's own stance: the sum of the
normal forces per interval in robot weights (the midpoint rule's odd-even mode shows as an
alternation) and the interval torques' largest magnitude (a saturated push leaves feedback no
authority).

    python problems/sequence_replay_diagnosis.py results/ocp/forward_jump_olympus_quadruped_mars.npz \\
        --problem forward-jump --mode tvlqr
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import pinocchio as pin

from trajopt.model.load import load_robot
from trajopt.ocp.sequence.problems import forward_jump, vertical_jump
from trajopt.ocp.sequence.replay import body_metrics, replay_plan
from trajopt.ocp.sequence.stabilise import takeoff_time
from trajopt.robots.olympus import posture_term
from trajopt.trajectory import Trajectory


def attitude(robot, data, q) -> np.ndarray:
    pin.framesForwardKinematics(robot.model, data, q)
    return np.degrees(pin.rpy.matrixToRpy(data.oMf[robot.base_frame_id].rotation))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plan")
    parser.add_argument("--robot", default="urdf/olympus_quadruped.urdf")
    parser.add_argument("--problem", choices=("vertical-jump", "forward-jump"), default="vertical-jump")
    parser.add_argument("--mode", choices=("ffpd", "tvlqr"), default="ffpd")
    parser.add_argument("--feedforward", choices=("mean", "smooth"), default="mean")
    parser.add_argument("--every", type=float, default=0.05, help="table step, s")
    args = parser.parse_args(argv)
    plan = Trajectory.load(args.plan)
    robot = load_robot(args.robot)
    terms = [posture_term(robot)] if robot.legs else []
    problem = (
        forward_jump(robot, plan.metadata["gravity_m_s2"], takeoff_angle_deg=30.0, terms=terms)
        if args.problem == "forward-jump"
        else vertical_jump(robot, plan.metadata["gravity_m_s2"], terms=terms)
    )
    weight = pin.computeTotalMass(robot.model) * problem.gravity_m_s2
    t_off = takeoff_time(problem, plan)
    print("OCP stance: t, sum fz / weight, max |tau| Nm (per interval)")
    for k in np.flatnonzero(plan.t < t_off):
        fz = plan.series["contact_force"][k][:, 2]
        print(f"  {plan.t[k]:.3f} {fz.sum() / weight:5.2f} {np.abs(plan.series['tau'][k]).max():5.1f}")
    reference = {"feedforward": args.feedforward} if args.mode == "tvlqr" else None
    run, sim = replay_plan(problem, plan, args.mode, paw="rigid", reference=reference)
    data = robot.model.createData()
    print(f"replay {args.mode}: t, roll/pitch/yaw sim | OCP (deg), paw fz sim | OCP (N), paw height sim (mm)")
    for t in np.arange(0.0, t_off + 1e-9, args.every):
        k, j = int(np.argmin(abs(run.t - t))), int(np.searchsorted(plan.t, t, side="right") - 1)
        print(
            f"  {t:.3f} {attitude(robot, data, run.q[k]).round(1)} | {attitude(robot, data, plan.q[j]).round(1)}"
            f"  {run.series['contact_force'][k][:, 2].round(0)} | {plan.series['contact_force'][j][:, 2].round(0)}"
            f"  {(1e3 * run.series['paw_height_m'][k]).round(1)}"
        )
    ocp = body_metrics(robot, plan, problem.heading_deg)
    for key in ("apex_body_height_m", "distance_m", "roll_end_deg", "pitch_end_deg", "yaw_end_deg"):
        print(f"{key:22s} sim {sim[key]:9.3f}   OCP {ocp[key]:9.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
