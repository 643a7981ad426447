"""Our simulator and MuJoCo on the same open-loop torques from the same state: do they agree?

A reference trajectory (a simulated paper-protocol or max-effort jump, or an OCP optimum) gives
the start state (its sample at `start_time_s`, e.g. the jump command) and the torques from there
on. Both engines replay those torques open loop (zero-order hold, the same motor torque-speed
envelope, applied at each engine's own joint speeds) and we compare what a jump is judged by:
the body's vertical velocity at lift-off and its apex height, and report the closure drift of
each. Our engine: Pinocchio constrained dynamics + RK4 + Hunt-Crossley paws. MuJoCo: its own
integrator, soft equality constraints for the closures and soft contacts (see
:func:`trajopt.crosscheck.mujoco_replay.contact_like_ours` for how the softness is matched).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from trajopt.crosscheck.mujoco_replay import (
    ReplayOptions,
    contact_like_ours,
    load_replay,
    replay,
)
from trajopt.model.mjcf import MjcfOptions
from trajopt.model.robot import RobotModel
from trajopt.trajectory import Trajectory


@dataclass
class EngineComparison:
    """One jump replayed in both engines (SI units; relative differences are MuJoCo vs ours)."""

    name: str
    simulated_s: float
    ours: dict = field(default_factory=dict)
    mujoco: dict = field(default_factory=dict)

    def relative(self, key: str) -> float:
        a, b = self.ours.get(key), self.mujoco.get(key)
        if a is None or b is None:
            return float("nan")
        return abs(b - a) / abs(a)

    @property
    def liftoff_velocity_relative_difference(self) -> float:
        return self.relative("liftoff_vertical_velocity_m_s")

    @property
    def apex_relative_difference(self) -> float:
        return self.relative("apex_body_height_m")

    @property
    def com_apex_relative_difference(self) -> float:
        return self.relative("ballistic_com_apex_m")

    @property
    def com_liftoff_velocity_relative_difference(self) -> float:
        return self.relative("liftoff_com_vertical_velocity_m_s")

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "simulated_s": self.simulated_s,
            "ours": self.ours,
            "mujoco": self.mujoco,
            "liftoff_velocity_relative_difference": self.liftoff_velocity_relative_difference,
            "apex_relative_difference": self.apex_relative_difference,
            "com_apex_relative_difference": self.com_apex_relative_difference,
            "com_liftoff_velocity_relative_difference": (
                self.com_liftoff_velocity_relative_difference
            ),
        }


KEYS = (
    "liftoff_time_s",
    "liftoff_vertical_velocity_m_s",
    "apex_body_height_m",
    "paw_clearance_m",
    "ballistic_com_apex_m",
    "liftoff_com_vertical_velocity_m_s",
    "max_closure_residual_m",
    "wall_time_s",
    "simulated_time_s",
)


def torques_from(reference: Trajectory, start_time_s: float) -> tuple[Trajectory, int]:
    """The reference's torque samples from `start_time_s` on, re-timed to start at 0."""
    k = int(np.searchsorted(reference.t, start_time_s - 1e-12))
    if k >= len(reference.t) - 1:
        raise ValueError(
            f"start_time_s = {start_time_s} is at or after the reference's end "
            f"({reference.t[-1]:.4f} s)"
        )
    t = reference.t[k:] - reference.t[k]
    tau = np.asarray(reference.series["tau"])[k:]
    return Trajectory(t=t, q=reference.q[k:], v=reference.v[k:], series={"tau": tau}), k


def mujoco_options_like(sim, timestep_s: float = 2.5e-4) -> ReplayOptions:
    """MuJoCo replay options matching a `trajopt.sim.simulator.Simulator`: gravity, contact
    time scale and friction, joint damping; Coulomb joint friction maps to MuJoCo's
    `frictionloss` (a hard Coulomb law; ours is tanh-regularised)."""
    robot, loss = sim.robot, sim.loss
    c = loss.contact
    contact = contact_like_ours(
        c.stiffness_n_per_m,
        c.hunt_crossley_s_per_m,
        c.friction_coefficient,
        robot.total_mass_kg / max(1, len(robot.legs)),
        sim.gravity_m_s2,
    )
    damping, friction = {}, {}
    for a in robot.actuators:
        damping[a.joint] = loss.motor_damping_nms_per_rad
        friction[a.joint] = loss.motor_friction_nm
    for leg in robot.legs:
        for key in ("knee_front", "knee_rear"):
            damping[leg[key]] = loss.knee_damping_nms_per_rad
            friction[leg[key]] = loss.knee_friction_nm
    return ReplayOptions(
        mjcf=MjcfOptions(timestep_s=timestep_s, contact=contact),
        gravity_m_s2=sim.gravity_m_s2,
        joint_damping_nms_per_rad=damping,
        joint_friction_nm=friction,
    )


def compare_jump(
    robot: RobotModel,
    sim,
    reference: Trajectory,
    start_time_s: float,
    duration_s: float,
    name: str = "jump",
    mujoco_options: ReplayOptions | None = None,
) -> EngineComparison:
    """Replay `reference`'s torques from `start_time_s` for `duration_s` in both engines.

    `sim` is a `trajopt.sim.simulator.Simulator` on `robot` (its losses, gravity and contact
    model define the physics; MuJoCo gets the same through :func:`mujoco_options_like`).
    """
    from trajopt.sim.controllers import TorqueReplay

    torques, k = torques_from(reference, start_time_s)
    q0, v0 = reference.q[k], reference.v[k]
    ours = sim.run(TorqueReplay(torques), q0, v0, duration_s=duration_s, full_series=False)
    opt = mujoco_options or mujoco_options_like(sim)
    opt = replace(opt, duration_s=duration_s)
    session = load_replay(robot, opt)
    theirs = replay(robot, torques, q0, v0, opt, session=session, envelope=sim.motor_torque)
    mj = dict(theirs.metrics)
    if "liftoff_velocity_m_s" in mj:
        mj["liftoff_vertical_velocity_m_s"] = mj.pop("liftoff_velocity_m_s")
    ours_metrics = dict(ours.metrics)
    for metrics, traj in ((ours_metrics, ours), (mj, theirs)):
        metrics["ballistic_com_apex_m"] = ballistic_com_apex(robot, traj, sim.gravity_m_s2)
        com = liftoff_com(robot, traj)
        metrics["liftoff_com_vertical_velocity_m_s"] = None if com is None else com[1]
    return EngineComparison(
        name=name,
        simulated_s=duration_s,
        ours={key: _plain(ours_metrics.get(key)) for key in KEYS},
        mujoco={key: _plain(mj.get(key)) for key in KEYS},
    )


def liftoff_com(robot: RobotModel, traj: Trajectory) -> tuple[float, float] | None:
    """(z, vz) of the COM at the lift-off sample (Pinocchio on the engine's state): the take-off
    state of the whole robot, which the body's velocity at that instant is not (the legs are
    still moving relative to the body when each engine lets go of the paw)."""
    import pinocchio as pin

    if "liftoff" not in traj.events:
        return None
    k = int(np.searchsorted(traj.t, traj.events["liftoff"]))
    model, data = robot.model, robot.model.createData()
    pin.centerOfMass(model, data, traj.q[k], traj.v[k])
    return float(data.com[0][2]), float(data.vcom[0][2])


def ballistic_com_apex(robot: RobotModel, traj: Trajectory, gravity_m_s2: float) -> float | None:
    """z_com + vz_com^2 / (2 g) at the lift-off sample (Pinocchio on the engine's state).

    The same formula on both engines' states: unlike the body apex, it does not depend on how
    the legs swing in flight (unpowered legs swing chaotically: tiny differences at lift-off
    grow into different apex postures).
    """
    com = liftoff_com(robot, traj)
    if com is None:
        return None
    z, vz = com
    return z + max(vz, 0.0) ** 2 / (2.0 * gravity_m_s2)


def _plain(x):
    return None if x is None else float(x)
