"""A solved sequence as a `Trajectory`, and its torques replayed in the forward simulator.

The replay is the validation: the OCP's torques (feedforward + PD on the actuated joints,
or open loop) drive the simulator's robot from the OCP's initial state, with the simulator's
own contact law and closures, and its body apex, travel and touchdown attitude are compared
with the OCP's.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from trajopt.trajectory import Trajectory, provenance

IMPACT_S = 1e-6  # the pre-impact knot's lead on a touchdown


def to_trajectory(result) -> Trajectory:
    """Knots of every phase on one time line (a knot shared by two phases once, with the
    later phase's velocity: after an impact), each interval's torque held from its knot. A
    touchdown's impact is a velocity jump: its knot is preceded, `IMPACT_S` earlier, by the
    same configuration with the velocity before the impact, so that a reference interpolated
    through the fall meets the ground with the fall's own velocity, not the stance's."""
    t, q, v, tau, force, phases = [], [], [], [], [], []
    last = len(result.phases) - 1
    for i, ph in enumerate(result.phases):
        n = len(ph.tau) + (1 if i == last else 0)  # knots 0..N-1 (the last phase: ..N)
        t.extend(ph.t[:n])
        q.extend(ph.q[:n])
        v.extend(ph.v[:n])
        tau.extend(ph.tau[np.minimum(np.arange(n), len(ph.tau) - 1)])
        force.extend(ph.force[np.minimum(np.arange(n), len(ph.tau) - 1)])
        after = result.phases[i + 1] if i < last else None
        if after is not None and after.v_minus is not None:
            t.append(ph.t[-1] - IMPACT_S)
            q.append(ph.q[-1])
            v.append(after.v_minus)
            tau.append(ph.tau[-1])
            force.append(ph.force[-1])
        phases.append((ph.name, float(ph.t[0]), float(ph.t[-1])))
    p = result.problem
    robot = p.robot
    return Trajectory(
        t=np.array(t),
        q=np.array(q),
        v=np.array(v),
        series={"tau": np.array(tau), "contact_force": np.array(force)},
        phases=phases,
        metrics={f"term_{k}": float(val) for k, val in result.terms.items()},
        metadata=provenance(
            robot.urdf_text,
            source="ocp.sequence",
            problem=p.name,
            robot=robot.name,
            robot_file=str(robot.description_file) if robot.description_file else None,
            description_file=str(robot.description_file) if robot.description_file else None,
            **({"robot_params": robot.parameters} if robot.parameters else {}),
            gravity_m_s2=p.gravity_m_s2,
            status=result.status,
            success=result.success,
        ),
    )


def body_metrics(robot, traj: Trajectory, heading_deg: float = 0.0) -> dict[str, float]:
    """Apex height, travel along the heading and roll/pitch/yaw (deg) of the body frame at the
    end of `traj` (the touchdown, for a trajectory that ends there)."""
    model, data = robot.model, robot.model.createData()
    fid = robot.base_frame_id
    pos, rot = [], None
    for qk in traj.q:
        pin.framesForwardKinematics(model, data, qk)
        pos.append(data.oMf[fid].translation.copy())
        rot = data.oMf[fid].rotation.copy()
    pos = np.array(pos)
    psi = np.radians(heading_deg)
    d = np.array([np.cos(psi), np.sin(psi), 0.0])
    roll, pitch, yaw = np.degrees(pin.rpy.matrixToRpy(rot))
    return {
        "apex_body_height_m": float(pos[:, 2].max()),
        "distance_m": float((pos[-1] - pos[0]) @ d),
        "roll_end_deg": float(roll),
        "pitch_end_deg": float(pitch),
        "yaw_end_deg": float(yaw),
    }


PAWS = ("compliant", "rigid")
RIGID_PAW_SUBSTEPS = 8


def body_heights(robot, q) -> np.ndarray:
    """The body frame's height at each configuration of `q`."""
    model, data = robot.model, robot.model.createData()
    heights = []
    for qk in q:
        pin.framesForwardKinematics(model, data, qk)
        heights.append(data.oMf[robot.base_frame_id].translation[2])
    return np.array(heights)


def window_apex(robot, traj: Trajectory, t0: float, t1: float) -> float:
    """Highest body-frame height of `traj` between t0 and t1 (a hop's flight)."""
    inside = (traj.t >= t0) & (traj.t <= t1)
    return float(body_heights(robot, traj.q[inside]).max()) if inside.any() else float("nan")


def contact_schedule_match(problem, plan: Trajectory, run) -> float:
    """The share of the simulated run's control steps, up to the plan's end, whose set of
    touching contacts (normal force > 0) is the plan's phase's: 1 for a replay that makes
    and breaks every contact when the plan does."""
    names = [c.name for c in problem.robot.contacts]
    active = {ph.name: set(ph.contacts) for ph in problem.phases}
    touching = np.asarray(run.series["contact_force"])[..., 2] > 0.0
    same, steps = 0, 0
    for k, t in enumerate(run.t):
        phase = next((name for name, a, b in plan.phases if a <= t < b), None)
        if phase is None:
            continue
        steps += 1
        same += {n for n, on in zip(names, touching[k], strict=False) if on} == active[phase]
    return same / steps if steps else float("nan")


MODES = ("ffpd", "open-loop", "tvlqr")


def replay(result, mode: str = "ffpd", gains=None, paw: str = "compliant", settle_s: float = 0.0,
           lqr_weights=None, controller=None):
    """Simulate the OCP's torques from its initial state (`replay_plan` on its trajectory)."""
    return replay_plan(result.problem, to_trajectory(result), mode, gains, paw, settle_s, lqr_weights,
                       controller=controller)


def replay_plan(problem, plan: Trajectory, mode: str = "ffpd", gains=None, paw: str = "compliant",
                settle_s: float = 0.0, lqr_weights=None, reference: dict | None = None, controller=None):
    """Simulate the plan's torques (a solved `problem`'s `to_trajectory`, or its saved .npz)
    from its initial state: `mode` "ffpd" (feedforward + PD on the actuated joints),
    "open-loop", or "tvlqr" (feedforward + TVLQR on the full state through the stance, pinned
    paws switching as the OCP loads them, :mod:`trajopt.ocp.sequence.stabilise`; then
    feedforward + PD from the take-off), on the simulator's default compliant paw or its
    near-rigid one (`paw="rigid"`: the rigid-contact OCP's own contact model); returns
    (simulated Trajectory, body metrics), the run ending at the plan's final time (plus
    `settle_s`). `lqr_weights`, `reference`: the TVLQR's `LqrWeights` and the options of its
    reference (`stabilise.contact_reference`). `controller`: one of your own in place of
    `mode`'s (e.g. the hops' touchdown-synchronised FF+PD, :mod:`trajopt.ocp.sequence.hop_replay`),
    or a function of the simulator that returns one (a TVLQR linearised on it)."""
    from trajopt.sim.controllers import FeedforwardPD, Gains, TorqueReplay
    from trajopt.sim.losses import LossModel, near_rigid_paw
    from trajopt.sim.simulator import SimOptions, Simulator

    if paw not in PAWS:
        raise ValueError(f"paw must be one of {PAWS}, got {paw!r}")
    if mode not in MODES:
        raise ValueError(f"replay mode must be one of {MODES}, got {mode!r}")
    loss = near_rigid_paw(LossModel()) if paw == "rigid" else None
    # the near-rigid paw is stiff: more integration steps per control period near the ground
    options = SimOptions(contact_substeps=RIGID_PAW_SUBSTEPS) if paw == "rigid" else None
    sim = Simulator(problem.robot, loss=loss, gravity=problem.gravity_m_s2, options=options)
    if controller is not None:
        mode = "own"
        if not hasattr(controller, "reset"):
            controller = controller(sim)
    elif mode == "open-loop":
        controller = TorqueReplay(plan)
    else:  # saturated at each actuator's peak
        controller = FeedforwardPD(plan, gains or Gains())
    if mode == "tvlqr":
        from trajopt.ocp.sequence.stabilise import tvlqr_replay_controller

        controller = tvlqr_replay_controller(problem, plan, sim, controller, lqr_weights, **(reference or {}))
    run = sim.run(controller, plan.q[0], plan.v[0], duration_s=plan.t[-1] + settle_s)
    return run, body_metrics(problem.robot, run, problem.heading_deg)
