"""Jump events (lift-off, apex, touchdown) and metrics, read from a simulated Trajectory.

Contact is "normal force > 0" per paw (the compliant contact law decides it; nothing here is
scripted). The jump's flight is the longest run of samples without any paw contact after the jump
command (after the first contact if there is no command), at least `MIN_FLIGHT_S` long:
lift-off is its first sample, touchdown the first contact after it; the apex is the highest body sample
in between, refined by the parabola through it and its neighbours.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from trajopt.trajectory import Trajectory

MIN_FLIGHT_S = 0.01  # shorter losses of contact are chatter, not a jump


def _contact(traj: Trajectory) -> np.ndarray:
    return np.any(traj.series["contact_force"][:, :, 2] > 0.0, axis=1)


def _vertex(t: np.ndarray, y: np.ndarray, k: int) -> tuple[float, float]:
    """(time, value) of the parabola through samples k-1, k, k+1 (or sample k at an end)."""
    if k <= 0 or k >= len(y) - 1:
        return float(t[k]), float(y[k])
    y0, y1, y2 = y[k - 1], y[k], y[k + 1]
    denom = y0 - 2.0 * y1 + y2
    if denom >= 0.0:  # not a maximum
        return float(t[k]), float(y1)
    s = 0.5 * (y0 - y2) / denom  # offset in samples, within [-1, 1]
    h = t[k + 1] - t[k]
    return float(t[k] + s * h), float(y1 - 0.25 * (y0 - y2) * s)


def detect_events(traj: Trajectory, jump_time_s: float | None = None) -> dict[str, float]:
    """Times of `first_contact`, `liftoff`, `apex` and `touchdown` (those that happened)."""
    contact = _contact(traj)
    t = traj.t
    events: dict[str, float] = {}
    if not contact.any():
        return events
    first = int(np.argmax(contact))
    events["first_contact"] = float(t[first])
    start = first
    if jump_time_s is not None:
        start = max(start, int(np.searchsorted(t, jump_time_s)))
    # Flights: maximal runs without contact after `start`; the jump is the longest one
    # (brief losses of contact while the paw unloads, or bounces after landing, are shorter).
    free = ~contact[start:]
    edges = np.flatnonzero(np.diff(np.concatenate(([0], free.astype(np.int8), [0]))))
    runs = edges.reshape(-1, 2) + start  # [first no-contact sample, first contact sample after]
    if len(runs) == 0:
        return events
    lengths = runs[:, 1] - runs[:, 0]
    k, end = (int(x) for x in runs[int(np.argmax(lengths))])
    n = len(t)
    period = float(t[1] - t[0]) if n > 1 else 1.0
    if (end - k) * period < MIN_FLIGHT_S and end < n:
        return events
    events["liftoff"] = float(t[k])
    if end < n:
        events["touchdown"] = float(t[end])
    z = traj.series["body_height_m"]
    top = k + int(np.argmax(z[k:end]))
    if end == n and top == n - 1:  # the run ended with the body still rising: no apex yet
        return events
    events["apex"] = _vertex(t, z, top)[0]
    return events


def jump_metrics(traj: Trajectory, sim) -> dict:
    """Metrics of one simulated jump (heights in m above the ground, SI units).

    `apex_body_height_m`: the base frame's origin (OLYMPUS: the motor axes) at the apex;
    `paw_clearance_m`: apex of the lowest paw point; lift-off time and body velocity; for a base that moves
    horizontally, `distance_m` (body travel from lift-off to touchdown) and `apogee_m`.
    Values that do not exist (no lift-off) are None, never 0.
    """
    t, z = traj.t, traj.series["body_height_m"]
    paw = np.min(traj.series["paw_height_m"], axis=1)
    ev = traj.events
    out: dict = {
        "max_closure_residual_m": float(np.max(traj.series["closure_residual_m"])),
        "simulated_time_s": float(t[-1] - t[0]),
        "lifted_off": "liftoff" in ev,
        "landed": "touchdown" in ev,
        "max_penetration_m": float(max(0.0, -np.min(paw))),
        "peak_motor_speed_rad_s": float(np.max(np.abs(traj.v[:, sim.actuated_v]))),
        "peak_motor_torque_nm": float(np.max(np.abs(traj.series["tau"]))),
        "max_normal_force_n": float(np.max(traj.series["contact_force"][:, :, 2])),
    }
    for key in ("apex_body_height_m", "paw_clearance_m", "liftoff_time_s", "liftoff_velocity_m_s"):
        out[key] = None
    out["apex_reached"] = "apex" in ev
    if "liftoff" not in ev:
        return out
    k0 = int(np.searchsorted(t, ev["liftoff"]))
    k1 = int(np.searchsorted(t, ev["touchdown"])) if "touchdown" in ev else len(t)
    if "apex" in ev:  # else the run ended before the apex: its last sample is no apex
        ka = k0 + int(np.argmax(z[k0:k1]))
        out["apex_body_height_m"] = _vertex(t, z, ka)[1]
        kp = k0 + int(np.argmax(paw[k0:k1]))
        out["paw_clearance_m"] = _vertex(t, paw, kp)[1]
    out["liftoff_time_s"] = float(t[k0])
    if "apex" in ev:
        out["apex_time_s"] = ev["apex"]
    out["flight_time_s"] = float(t[k1 - 1] - t[k0]) if "touchdown" in ev else None
    m, d = sim.model, sim.data
    q, v = traj.q[k0], traj.v[k0]
    pin.forwardKinematics(m, d, q, v)
    pin.updateFramePlacements(m, d)
    body_v = pin.getFrameVelocity(m, d, sim.body_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    out["liftoff_velocity_m_s"] = float(np.linalg.norm(body_v.linear))
    out["liftoff_vertical_velocity_m_s"] = float(body_v.linear[2])
    pin.centerOfMass(m, d, q, v)
    out["liftoff_com_height_m"] = float(d.com[0][2] - sim.options.ground_height_m)
    out["liftoff_com_velocity_m_s"] = [float(d.vcom[0][0]), float(d.vcom[0][2])]
    out["ballistic_com_apex_m"] = out["liftoff_com_height_m"] + max(0.0, d.vcom[0][2]) ** 2 / (
        2.0 * sim.gravity_m_s2
    )
    body = traj.series["body_position_m"]
    if sim.robot.base_type in ("planar", "free_flyer") and "apex" in ev:
        out["apogee_m"] = out["apex_body_height_m"]
        out["distance_m"] = float(body[k1, 0] - body[k0, 0]) if "touchdown" in ev else None
    return out
