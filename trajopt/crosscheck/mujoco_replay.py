"""Replay an open-loop torque trajectory in MuJoCo, on the MJCF export of the same robot.

MuJoCo is the independent second engine: its own integrator, soft equality constraints for the
loop closures and soft contacts, sharing with us only the exported model. The replay applies
the torque samples of a `Trajectory` (series ``tau``, zero-order hold between samples, like a
500 Hz controller), passed through the motors' torque-speed envelope at MuJoCo's own joint
speeds (MuJoCo has no such envelope; the caller gives it, see `replay`), and measures the same metrics as our simulator:
lift-off time and vertical body velocity, apex height of the body reference, paw clearance, and
the closure drift |p_paw_front - p_paw_rear|.

`mujoco` is a benchmark/dev dependency, imported only when a replay runs.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from trajopt.model.mjcf import (
    MjcfContact,
    MjcfOptions,
    q_from_qpos,
    qpos_from_q,
    qvel_from_v,
    to_mjcf,
)
from trajopt.model.robot import RobotModel
from trajopt.trajectory import Trajectory

BODY_FRAME = "body"
MIN_FLIGHT_S = 0.01  # a contact-free interval shorter than this is paw chatter, not flight


def _mujoco():
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError(
            "the MuJoCo cross-check needs the `mujoco` package (pip install 'trajopt[bench]')"
        ) from exc
    return mujoco


def contact_like_ours(
    stiffness_n_per_m: float,
    hunt_crossley_s_per_m: float,
    friction_coefficient: float,
    supported_mass_kg: float,
    gravity_m_s2: float,
) -> MjcfContact:
    """MuJoCo contact with the time scale of our Hunt-Crossley paw (see trajopt.sim.contact).

    MuJoCo's contacts are soft constraints, not penalty springs: with impedance d the contact
    acceleration obeys a1 = (1 - d) a0 - d (b r' + k r), so no (k, b) pair reproduces a spring's
    penetration and its dynamics at once (the static penetration scales with 1 - d). We match
    what matters for a push-off, the contact's natural period: our paw spring k on the mass it
    supports m (robot mass / paws) rings at w = sqrt(k / m); MuJoCo gets timeconst = 1 / w. The
    damping ratio is MuJoCo's recommended 1 (ours, k alpha delta / (2 sqrt(k m)) at the static
    penetration delta = m g / k, is lower but grows with penetration). The cross-check reports
    how much the apex moves when this time constant is halved.
    """
    del hunt_crossley_s_per_m, gravity_m_s2  # documented above: not representable in MuJoCo
    omega = (stiffness_n_per_m / supported_mass_kg) ** 0.5
    return MjcfContact(
        friction_coefficient=friction_coefficient,
        timeconst_s=1.0 / omega,
        dampratio=1.0,
        impedance=(0.9, 0.95, 0.001),
    )


@dataclass(frozen=True)
class ReplayOptions:
    """How to run the replay. `duration_s` None: to the torque trajectory's end."""

    mjcf: MjcfOptions = field(default_factory=MjcfOptions)
    duration_s: float | None = None
    gravity_m_s2: float | None = None  # None: the robot model's gravity
    stop_at_apex: bool = False  # stop once the body falls after lift-off (the apex is known)
    joint_damping_nms_per_rad: dict[str, float] | None = None  # override the URDF's
    joint_friction_nm: dict[str, float] | None = None


@dataclass
class MujocoReplay:
    """A loaded MJCF model with the name lookups the replay needs."""

    robot: RobotModel
    model: object
    data: object
    body_site: int
    paw_sites: list[int]
    paw_radii: np.ndarray
    closure_sites: list[tuple[int, int]]
    actuated_v: np.ndarray
    actuators: list


def load_replay(robot: RobotModel, options: ReplayOptions | None = None) -> MujocoReplay:
    """Export `robot` to MJCF, load it in MuJoCo, and apply the loss overrides."""
    mujoco = _mujoco()
    opt = options or ReplayOptions()
    m = mujoco.MjModel.from_xml_string(to_mjcf(robot, opt.mjcf))
    site = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)  # noqa: E731
    for attr, overrides in (
        ("dof_damping", opt.joint_damping_nms_per_rad),
        ("dof_frictionloss", opt.joint_friction_nm),
    ):
        for name, value in (overrides or {}).items():
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j < 0:
                raise ValueError(f"joint override: robot {robot.name!r} has no joint {name!r}")
            getattr(m, attr)[m.jnt_dofadr[j]] = value
    if opt.gravity_m_s2 is not None:
        m.opt.gravity[:] = (0.0, 0.0, -opt.gravity_m_s2)
    return MujocoReplay(
        robot=robot,
        model=m,
        data=mujoco.MjData(m),
        body_site=site(BODY_FRAME),
        paw_sites=[site(leg["paw_frame"]) for leg in robot.legs],
        paw_radii=np.array([leg["paw_radius_m"] for leg in robot.legs]),
        closure_sites=[(site(c.frame1), site(c.frame2)) for c in robot.closures],
        actuated_v=np.array([a.idx_v for a in robot.actuators], dtype=int),
        actuators=list(robot.actuators),
    )


def replay(
    robot: RobotModel,
    torques: Trajectory,
    q0: np.ndarray,
    v0: np.ndarray | None = None,
    options: ReplayOptions | None = None,
    session: MujocoReplay | None = None,
    envelope: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> Trajectory:
    """Run MuJoCo from (q0, v0) (Pinocchio coordinates) applying `torques.series['tau']`
    (shape (N, nv) or (N, number of actuators)), zero-order hold.

    `envelope(tau_cmd, speed) -> tau` is the motor physics applied to the commanded actuator
    torques at MuJoCo's joint speeds every step (pass our simulator's `motor_torque` to give
    both engines the same motors); None clips at the peak torque only (MuJoCo's ctrlrange).

    Returns a Trajectory sampled at every MuJoCo step with series ``tau`` (applied),
    ``body_height_m``, ``body_vertical_velocity_m_s``, ``paw_height_m`` (lowest paw centre),
    ``closure_residual_m`` and ``contact_normal_force_n``; events ``liftoff``, ``apex``,
    ``touchdown`` when they happen; metrics ``apex_body_height_m``, ``liftoff_time_s``,
    ``liftoff_velocity_m_s``, ``paw_clearance_m``, ``max_closure_residual_m``, ``wall_time_s``.
    Raises if the state becomes non-finite.
    """
    mujoco = _mujoco()
    opt = options or ReplayOptions()
    s = session or load_replay(robot, opt)
    if "tau" not in torques.series:
        raise ValueError("the torque trajectory has no series 'tau'")
    tau_series = np.asarray(torques.series["tau"], dtype=float)
    n_act = len(s.actuators)
    if tau_series.ndim != 2 or tau_series.shape[1] not in (robot.nv, n_act):
        raise ValueError(
            f"series 'tau' must have shape (N, nv={robot.nv}) or (N, actuators={n_act}), "
            f"got {tau_series.shape}"
        )
    commands = tau_series if tau_series.shape[1] == n_act else tau_series[:, s.actuated_v]
    m, d = s.model, s.data
    mujoco.mj_resetData(m, d)
    v0 = np.zeros(robot.nv) if v0 is None else np.asarray(v0, dtype=float)
    d.qpos[:] = qpos_from_q(robot, np.asarray(q0, dtype=float))
    d.qvel[:] = qvel_from_v(robot, q0, v0)
    duration = opt.duration_s if opt.duration_s is not None else float(torques.t[-1])
    n_steps = int(round(duration / m.opt.timestep))
    dt = m.opt.timestep
    n_out = n_steps + 1
    t_out = np.arange(n_out) * dt
    qs = np.zeros((n_out, robot.nq))
    vs = np.zeros((n_out, robot.nv))
    taus = np.zeros((n_out, robot.nv))
    body_z = np.zeros(n_out)
    body_vz = np.zeros(n_out)
    paw_z = np.zeros(n_out)
    closure = np.zeros(n_out)
    normal = np.zeros(n_out)
    velocity = np.zeros(6)
    force6 = np.zeros(6)
    bounds = np.array([a.peak_torque_nm for a in s.actuators])
    t0 = time.perf_counter()
    end = n_out
    touching = np.zeros(n_out, dtype=bool)
    seen_contact, free_since, in_flight = False, None, False
    for k in range(n_out):
        mujoco.mj_step1(m, d)  # kinematics and velocities of state k are now current
        qs[k] = d.qpos
        vs[k] = d.qvel
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise FloatingPointError(f"MuJoCo replay diverged at t = {t_out[k]:.4f} s")
        body_z[k] = d.site_xpos[s.body_site, 2]
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, s.body_site, velocity, 0)
        body_vz[k] = velocity[5]
        paw_z[k] = np.min(d.site_xpos[s.paw_sites, 2])
        closure[k] = max(
            (np.linalg.norm(d.site_xpos[a] - d.site_xpos[b]) for a, b in s.closure_sites),
            default=0.0,
        )
        if opt.stop_at_apex and in_flight and k > 0 and body_vz[k] < 0.0 and body_vz[k - 1] >= 0.0:
            end = k + 1
            break
        cmd = commands[max(int(np.searchsorted(torques.t, t_out[k] + 1e-12, "right")) - 1, 0)]
        if envelope is not None:
            cmd = np.asarray(envelope(cmd, d.qvel[s.actuated_v]), dtype=float)
        cmd = np.clip(cmd, -bounds, bounds)
        taus[k, s.actuated_v] = cmd
        d.ctrl[:] = cmd
        mujoco.mj_step2(m, d)  # forces of state k (contacts included), then integrate
        fn = 0.0
        for c in range(d.ncon):
            mujoco.mj_contactForce(m, d, c, force6)
            fn += force6[0]
        normal[k] = fn
        touching[k] = d.ncon > 0  # geometry: a paw sphere overlaps the ground
        if touching[k]:
            seen_contact, free_since = True, None
        elif seen_contact and free_since is None:
            free_since = t_out[k]
        in_flight = free_since is not None and t_out[k] - free_since >= MIN_FLIGHT_S
    wall = time.perf_counter() - t0
    liftoff, touchdown = flight_interval(t_out[:end], touching[:end])
    sl = slice(0, end)
    q_pin = np.array([q_from_qpos(robot, q) for q in qs[sl]])
    traj = Trajectory(
        t=t_out[sl],
        q=q_pin,
        v=vs[sl],
        series={
            "tau": taus[sl],
            "body_height_m": body_z[sl],
            "body_vertical_velocity_m_s": body_vz[sl],
            "paw_height_m": paw_z[sl],
            "closure_residual_m": closure[sl],
            "contact_normal_force_n": normal[sl],
        },
        metadata={"engine": f"mujoco {mujoco.__version__}", "timestep_s": dt},
    )
    traj.metrics.update(jump_metrics(traj, liftoff, touchdown, s.paw_radii.min()))
    traj.metrics["wall_time_s"] = wall
    traj.metrics["simulated_time_s"] = float(traj.t[-1])
    for name, value in (("liftoff", liftoff), ("touchdown", touchdown)):
        if value is not None:
            traj.events[name] = float(value)
    if "apex_time_s" in traj.metrics:
        traj.events["apex"] = traj.metrics["apex_time_s"]
    return traj


def flight_interval(
    t: np.ndarray, touching: np.ndarray, min_flight_s: float = MIN_FLIGHT_S
) -> tuple[float | None, float | None]:
    """(lift-off, touchdown) of the first contact-free interval lasting >= `min_flight_s`
    after a contact (paw chatter during the push is not a lift-off); None when absent."""
    if not touching.any():
        return None, None
    k = int(np.argmax(touching))
    n = len(t)
    while k < n:
        free = np.flatnonzero(~touching[k:])
        if free.size == 0:
            return None, None
        start = k + int(free[0])
        back = np.flatnonzero(touching[start:])
        stop = start + int(back[0]) if back.size else None
        end_t = t[stop] if stop is not None else t[-1]
        if end_t - t[start] >= min_flight_s:
            return float(t[start]), (float(t[stop]) if stop is not None else None)
        if stop is None:
            return None, None
        k = stop
    return None, None


def jump_metrics(
    traj: Trajectory, liftoff: float | None, touchdown: float | None, paw_radius_m: float
) -> dict[str, float]:
    """Lift-off velocity, apex and paw clearance from the recorded series (quadratic apex)."""
    t = traj.t
    z = traj.series["body_height_m"]
    metrics = {"max_closure_residual_m": float(np.max(traj.series["closure_residual_m"]))}
    if liftoff is None:
        return metrics
    k0 = int(np.searchsorted(t, liftoff))
    k1 = int(np.searchsorted(t, touchdown)) if touchdown is not None else len(t)
    flight = slice(k0, k1)
    if k1 - k0 < 3:
        return metrics
    k = k0 + int(np.argmax(z[flight]))
    apex, t_apex = float(z[k]), float(t[k])
    if k0 < k < k1 - 1:  # parabola through three samples around the maximum
        za, zb, zc = z[k - 1], z[k], z[k + 1]
        den = za - 2 * zb + zc
        if den < 0.0:
            shift = 0.5 * (za - zc) / den
            apex = float(zb - 0.25 * (za - zc) * shift)
            t_apex = float(t[k] + shift * (t[1] - t[0]))
    paw = traj.series["paw_height_m"][flight]
    metrics.update(
        liftoff_time_s=float(liftoff),
        liftoff_velocity_m_s=float(traj.series["body_vertical_velocity_m_s"][k0]),
        apex_body_height_m=apex,
        apex_time_s=t_apex,
        paw_clearance_m=float(np.max(paw) - paw_radius_m),
    )
    return metrics


def with_timestep(options: ReplayOptions, timestep_s: float) -> ReplayOptions:
    """The same replay at another MuJoCo time step (for convergence studies)."""
    return replace(options, mjcf=replace(options.mjcf, timestep_s=timestep_s))


def grounded_posture(robot: RobotModel, theta_rad: float) -> np.ndarray:
    """Closed posture at squat `theta_rad` (every leg), lowered so the paws touch z = 0.

    A local helper until the simulator offers one: the base height coordinate (rail/planar
    `base_z`, free-flyer z) is set so the lowest paw sphere rests on the ground.
    """
    import pinocchio as pin

    from trajopt.model.closure import project_closure
    from trajopt.model.convention import leg_joint_angles
    from trajopt.model.fivebar import FiveBar

    q = pin.neutral(robot.model)
    for leg in robot.legs:
        for name, value in leg_joint_angles(theta_rad, FiveBar.from_leg(leg), 1, leg).items():
            q[robot.idx_q(name)] = float(value)
    q = project_closure(robot, q)
    pin.framesForwardKinematics(robot.model, robot.data, q)
    lowest = min(
        robot.data.oMf[robot.frame_id(leg["paw_frame"])].translation[2] - leg["paw_radius_m"]
        for leg in robot.legs
    )
    if robot.base_type == "free_flyer":
        q[2] -= lowest
    elif robot.base_type in ("rail", "planar"):
        q[robot.idx_q("base_z")] -= lowest
    else:
        raise ValueError(f"base type {robot.base_type!r} cannot leave the ground")
    return q


def push_profile(
    robot: RobotModel, torque_nm: float, push_s: float, duration_s: float, control_dt_s: float
) -> Trajectory:
    """Open-loop torques: every 5-bar motor at `torque_nm` extending the leg for `push_s`,
    then zero, sampled at the control rate (a saturated push from a squat)."""
    t = np.arange(0.0, duration_s + 0.5 * control_dt_s, control_dt_s)
    tau = np.zeros((t.size, robot.nv))
    on = t < push_s
    for leg in robot.legs:  # motor_front = -theta: extending (theta down) needs +tau front
        tau[on, robot.idx_v(leg["motor_front"])] = torque_nm
        tau[on, robot.idx_v(leg["motor_rear"])] = -torque_nm
    return Trajectory(
        t=t, q=np.zeros((t.size, robot.nq)), v=np.zeros((t.size, robot.nv)), series={"tau": tau}
    )


def run_lean(
    session: MujocoReplay,
    torques: Trajectory,
    q0: np.ndarray,
    v0: np.ndarray,
    duration_s: float,
    control_period_s: float = 0.002,
    envelope: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> float:
    """Wall seconds of MuJoCo simulating `duration_s` as a user would time it: per control
    period one torque update (the envelope at the current speeds), then `mj_step` with
    nstep; no recording. Returns the body height at the end (to keep the work observable)."""
    mujoco = _mujoco()
    m, d = session.model, session.data
    robot = session.robot
    mujoco.mj_resetData(m, d)
    d.qpos[:] = qpos_from_q(robot, q0)
    d.qvel[:] = qvel_from_v(robot, q0, v0)
    nstep = max(1, int(round(control_period_s / m.opt.timestep)))
    n_act = len(session.actuators)
    tau = np.asarray(torques.series["tau"], dtype=float)
    commands = tau if tau.shape[1] == n_act else tau[:, session.actuated_v]
    bounds = np.array([a.peak_torque_nm for a in session.actuators])
    iv = session.actuated_v
    t = 0.0
    while t < duration_s - 1e-12:
        k = max(int(np.searchsorted(torques.t, t + 1e-12, "right")) - 1, 0)
        cmd = commands[k]
        if envelope is not None:
            cmd = envelope(cmd, d.qvel[iv])
        d.ctrl[:] = np.clip(cmd, -bounds, bounds)
        mujoco.mj_step(m, d, nstep)
        t += nstep * m.opt.timestep
    if not np.all(np.isfinite(d.qpos)):
        raise FloatingPointError("MuJoCo lean run diverged")
    return float(d.qpos[0])
