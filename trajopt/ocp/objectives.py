"""Jump metrics from a take-off state, in closed form, computed with Pinocchio numerics.

After lift-off only gravity acts: the COM is ballistic and the angular momentum about it is
constant. The body's apex is the COM apex minus the COM's height above the body in the apex
posture; the paw clearance is the lowest point of the paw sphere at the apex. Forward jumps
(planar base) end when the body is back at its nominal standing height, where the distance
and the body pitch are measured. These are the same formulas the NLP uses on the CasADi twin;
here they are evaluated with Pinocchio's own centre-of-mass and centroidal algorithms, so the
two agree only if the twin and the transcription are right.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin


def _frame(model: pin.Model, data: pin.Data, q: np.ndarray, name: str) -> np.ndarray:
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(name)].translation.copy()


def flight_metrics(fns, problem, q0, q_takeoff, v_takeoff, q_apex) -> dict:
    """Apex body height, paw clearance, take-off velocity (and distance, pitch when planar)."""
    model, data = fns.model, fns.data
    g = fns.gravity_m_s2
    r = fns.paw_radius_m
    paw = fns.paw_frames[0]
    c = pin.centerOfMass(model, data, q_takeoff).copy()
    vc = pin.jacobianCenterOfMass(model, data, q_takeoff) @ v_takeoff
    c_a = pin.centerOfMass(model, data, q_apex).copy()
    body_a, paw_a = _frame(model, data, q_apex, "body"), _frame(model, data, q_apex, paw)
    vz = float(vc[2])
    com_apex = float(c[2] + max(vz, 0.0) ** 2 / (2 * g))
    body_apex = com_apex - float(c_a[2] - body_a[2])
    clearance = body_apex - float(body_a[2] - paw_a[2]) - r
    out = {
        "apex_body_height_m": body_apex,
        "paw_clearance_m": clearance,
        "com_apex_m": com_apex,
        "time_to_apex_s": max(vz, 0.0) / g,
        "takeoff_com_velocity_m_s": [float(vc[0]), float(vc[2])],
        "takeoff_speed_m_s": float(math.hypot(vc[0], vc[2])),
        "takeoff_body_height_m": float(_frame(model, data, q_takeoff, "body")[2]),
    }
    if "base_x" not in fns.base_idx:
        return out
    stand = r + float(body_a[2] - paw_a[2])
    drop = float(c[2] - (stand + c_a[2] - body_a[2]))
    t_flight = (vz + math.sqrt(max(vz * vz + 2 * g * max(drop, 0.0), 0.0))) / g
    body_x_td = float(c[0] + vc[0] * t_flight - (c_a[0] - body_a[0]))
    body_x0 = float(_frame(model, data, q0, "body")[0])
    pin.computeCentroidalMomentum(model, data, q_takeoff, v_takeoff)
    ang = float(data.hg.angular[1])
    pin.ccrba(model, data, q_apex, np.zeros(model.nv))
    inertia = float(data.Ig.inertia[1, 1])
    if "base_pitch" in fns.base_idx:
        pitch0 = float(q_takeoff[fns.base_idx["base_pitch"]])
    else:  # gantry: the pitch is locked, the gantry's moment absorbs the angular momentum
        pitch0, ang = 0.0, 0.0
    out.update(
        distance_m=body_x_td - body_x0,
        apogee_m=body_apex,
        flight_time_s=t_flight,
        pitch_touchdown_deg=math.degrees(pitch0 + ang / inertia * t_flight),
        takeoff_angle_deg=math.degrees(math.atan2(vc[0], vc[2])),
        angular_momentum_kg_m2_s=ang,
    )
    return out
