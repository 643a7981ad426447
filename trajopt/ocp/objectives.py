"""Jump metrics from a take-off state, in closed form, computed with Pinocchio numerics.

After lift-off only gravity acts: the COM is ballistic and the angular momentum about it is
constant. The body's apex is the COM apex minus the COM's height above the body in the apex
posture; the paw clearance is the lowest point of the paw sphere at the apex. Forward jumps
(planar base) end when the body is back at its nominal standing height, where the distance
and the body pitch are measured. These are the same formulas the NLP uses on the CasADi twin;
here they are evaluated with Pinocchio's own centre-of-mass and centroidal algorithms, so the
two agree only if the twin and the transcription are right.

:func:`ballistic_flight` samples the flight this closed form implies, so that a saved result
shows it (see its docstring for the interpolation rule of the legs, which the closed form does
not fix).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import brentq, minimize_scalar

from trajopt.iteration import bounded_step, capped
from trajopt.model.closure import passive_joints, project_closure, project_velocity

FLIGHT_RATE_HZ = 200.0  # sampling rate of the interpolated closed-form flight
MAX_FLIGHT_SAMPLES = 5000  # at most: a longer flight is sampled coarser (25 s at 200 Hz)
# Min-jerk blend of the legs to the apex posture (at most the time to apex): about as fast as
# the simulator's PD hold (kp 85, kd 2) brings the motors to rest after lift-off.
FLIGHT_BLEND_S = 0.05
# An apex paw clearance this far below zero is still the NLP's clearance >= 0 within IPOPT's
# constraint tolerance (1e-8 scaled): the paws touch down at the apex.
APEX_CLEARANCE_TOL_M = 1e-6


def _frame(model: pin.Model, data: pin.Data, q: np.ndarray, name: str) -> np.ndarray:
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(name)].translation.copy()


def _flight_pitch(fns, q_takeoff, v_takeoff, q_apex) -> tuple[float, float, float]:
    """(take-off pitch, angular momentum about the COM, pitch rate) of the closed-form flight.

    The angular momentum about the COM is constant in flight; the closed form spins the body at
    L / I(q_apex), the rigid apex posture's inertia. Gantry (planar base, pitch locked) and rail:
    no pitch, the mount absorbs the angular momentum.
    """
    if "base_pitch" not in fns.base_idx:
        return 0.0, 0.0, 0.0
    model, data = fns.model, fns.data
    pin.computeCentroidalMomentum(model, data, q_takeoff, v_takeoff)
    ang = float(data.hg.angular[1])
    pin.ccrba(model, data, q_apex, np.zeros(model.nv))
    inertia = float(data.Ig.inertia[1, 1])
    return float(q_takeoff[fns.base_idx["base_pitch"]]), ang, ang / inertia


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
    t_flight = (vz + math.sqrt(max(vz * vz + 2 * g * drop, 0.0))) / g  # drop < 0: crouched
    body_x_td = float(c[0] + vc[0] * t_flight - (c_a[0] - body_a[0]))
    body_x0 = float(_frame(model, data, q0, "body")[0])
    pitch0, ang, rate = _flight_pitch(fns, q_takeoff, v_takeoff, q_apex)
    out.update(
        distance_m=body_x_td - body_x0,
        apogee_m=body_apex,
        flight_time_s=t_flight,
        pitch_touchdown_deg=math.degrees(pitch0 + rate * t_flight),
        takeoff_angle_deg=math.degrees(math.atan2(vc[0], vc[2])),
        angular_momentum_kg_m2_s=ang,
    )
    return out


@dataclass
class FlightSamples:
    """The sampled closed-form flight; times `t` from lift-off (> 0), touchdown last."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    apex_s: float
    touchdown_s: float
    blend_s: float
    rate_hz: float
    min_paw_clearance_m: float  # lowest paw-sphere point over the samples up to the apex
    rule: str
    body_apex_m: float = math.nan  # the body's highest point over the flight (refined)
    body_apex_s: float = math.nan  # when it is reached, from lift-off
    body_apex_paw_clearance_m: float = math.nan  # lowest paw-sphere point then
    touchdown_body_x_m: float = math.nan  # the body's x at touchdown (planar bases)


def _min_jerk(s: float) -> tuple[float, float]:
    """Quintic smoothstep on [0, 1] and its derivative (zero slope and curvature at both ends)."""
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s * (1.0 - s) ** 2


def ballistic_flight(
    fns,
    q_takeoff: np.ndarray,
    v_takeoff: np.ndarray,
    q_apex: np.ndarray,
    rate_hz: float = FLIGHT_RATE_HZ,
    blend_s: float = FLIGHT_BLEND_S,
    max_samples: int = MAX_FLIGHT_SAMPLES,
) -> FlightSamples:
    """Sample the flight of a closed-form solution from lift-off to touchdown.

    The COM is exactly ballistic from the take-off state: c(t) = c0 + vc0 t - g t^2 / 2 (only
    z on a rail, which holds x). The closed form says only that the legs hold the apex posture
    at the apex, not how they get there; the rule here: every actuated leg coordinate follows a
    min-jerk (quintic smoothstep) blend from its lift-off value to the apex posture over
    min(`blend_s`, time to apex), the passive knees are re-projected onto the closures
    (`project_closure`, velocities by `project_velocity`), the body pitch turns at the closed
    form's constant rate L / I(q_apex), and the body is placed so that the COM of the current
    posture is on the parabola (velocities: the analytic derivatives, the base's chosen so that
    J_com v equals the ballistic COM velocity). The legs' relative velocity jumps at lift-off
    from the OCP's take-off velocity to the blend's zero (the COM velocity is continuous).
    After the apex the apex posture is held until the lowest paw point reaches the ground.
    At most `max_samples` steps cover the touchdown search's horizon: a longer flight (low
    gravity, a wild iterate) is sampled coarser, at the rate the metadata's rule states.
    """
    if not (rate_hz > 0.0 and blend_s > 0.0):
        raise ValueError(f"rate_hz and blend_s must be > 0, got {rate_hz}, {blend_s}")
    robot, model, data = fns.robot, fns.model, fns.data
    g, r = fns.gravity_m_s2, fns.paw_radius_m
    base = fns.base_idx
    c0 = pin.centerOfMass(model, data, q_takeoff).copy()
    vc0 = pin.jacobianCenterOfMass(model, data, q_takeoff) @ v_takeoff
    pitch0, _, rate = _flight_pitch(fns, q_takeoff, v_takeoff, q_apex)
    passive = {model.joints[j].idx_q for j in passive_joints(robot)}
    legs = np.array([i for i in range(fns.nq) if i not in passive and i not in base.values()])
    dq = np.asarray(q_apex, dtype=float)[legs] - q_takeoff[legs]
    t_apex = max(float(vc0[2]), 0.0) / g
    t_blend = min(blend_s, t_apex) if t_apex > 0.0 else blend_s
    placed = [i for i in (base.get("base_x"), base.get("base_z")) if i is not None]
    axes = [0 if i == base.get("base_x") else 2 for i in placed]
    paw_ids = [model.getFrameId(name) for name in fns.paw_frames]

    def state(tau: float) -> tuple[np.ndarray, np.ndarray]:
        sig, dsig = _min_jerk(tau / t_blend)
        q = np.array(q_takeoff, dtype=float)
        v = np.zeros(fns.nv)
        q[list(base.values())] = 0.0
        q[legs] += dq * sig
        v[legs] = dq * dsig / t_blend
        if "base_pitch" in base:
            q[base["base_pitch"]] = pitch0 + rate * tau
            v[base["base_pitch"]] = rate
        q = project_closure(robot, q)
        v = project_velocity(robot, q, v)
        c = pin.centerOfMass(model, data, q)
        vc = pin.jacobianCenterOfMass(model, data, q) @ v
        c_ball = c0 + vc0 * tau
        c_ball[2] -= 0.5 * g * tau * tau
        vc_ball = vc0.copy()
        vc_ball[2] -= g * tau
        for i, ax in zip(placed, axes, strict=True):
            q[i] += c_ball[ax] - c[ax]
            v[i] += vc_ball[ax] - vc[ax]
        return q, v

    body_id = model.getFrameId("body")

    def heights(qk: np.ndarray) -> tuple[np.ndarray, float]:
        """(body position, lowest paw-sphere point above the ground) at qk."""
        pin.framesForwardKinematics(model, data, qk)
        lowest = min(float(data.oMf[f].translation[2]) for f in paw_ids) - r
        return data.oMf[body_id].translation.copy(), lowest

    def clearance(tau: float) -> float:
        return heights(state(tau)[0])[1]

    horizon = t_apex + math.sqrt(2.0 * (float(c0[2]) + vc0[2] ** 2 / (2 * g) + 1.0) / g) + 1.0
    # a bounded sample count: a long flight (low gravity, a wild iterate) is sampled coarser
    step = bounded_step(horizon, 1.0 / rate_hz, max_samples)
    if step > 1.0 / rate_hz:
        rate_hz = 1.0 / step
    lo = t_apex
    touchdown = None
    at_apex = clearance(lo)
    if at_apex <= -APEX_CLEARANCE_TOL_M:
        raise RuntimeError(
            f"the interpolated flight has a paw below the ground at the apex "
            f"(clearance {at_apex:.3g} m): the closed form's apex posture does not clear"
        )
    if at_apex <= 0.0:  # the NLP's apex clearance >= 0 is active: touchdown at the apex
        touchdown = lo
    for _ in capped(max_samples + 2, "the interpolated flight's touchdown search"):
        if touchdown is not None or lo >= horizon:
            break
        hi = lo + step
        if clearance(hi) <= 0.0:
            touchdown = brentq(clearance, lo, hi, xtol=1e-12, rtol=1e-12)
            break
        lo = hi
    if touchdown is None:
        raise RuntimeError(f"the paws never reach the ground within {horizon:.2f} s of lift-off")
    grid = np.arange(1, int(touchdown * rate_hz) + 1) * step
    grid = grid[(np.abs(grid - t_apex) > 1e-9) & (touchdown - grid > 1e-9)]
    t = np.sort(np.concatenate([grid, [t_apex, touchdown]]))
    t = t[t > 0.0]
    states = [state(x) for x in t]
    q = np.array([s[0] for s in states]).reshape(t.size, model.nq)  # (0, nq): no descent
    v = np.array([s[1] for s in states]).reshape(t.size, model.nv)
    sampled = [heights(qk) for qk in q]
    # the paws while the legs blend (after the apex the rigid posture only descends)
    lowest = [low for (_, low), tk in zip(sampled, t, strict=True) if tk <= t_apex + 1e-12]
    # the body's apex: a pitching body's highest point is not at the COM's apex; refined
    # between the samples around the highest one
    if t.size:
        z = [float(body[2]) for body, _ in sampled]
        k = int(np.argmax(z))
        lo_s = float(t[k - 1]) if k > 0 else 0.0
        hi_s = float(t[min(k + 1, t.size - 1)])
        best = minimize_scalar(
            lambda x: -heights(state(x)[0])[0][2], bounds=(lo_s, hi_s), method="bounded",
            options={"xatol": 1e-9},
        )  # fmt: skip
        apex_s = float(best.x) if -best.fun >= z[k] else float(t[k])
    else:
        apex_s = 0.0
    apex_body, apex_clearance = heights(state(apex_s)[0])
    body_apex = float(apex_body[2])
    touchdown_x = float(heights(state(touchdown)[0])[0][0])
    rule = (
        f"flight interpolated from the closed form: COM ballistic from the take-off state; "
        f"actuated leg joints min-jerk from lift-off to the apex posture over {t_blend:.4g} s, "
        f"knees projected onto the closures; body pitch at the constant rate L / I(q_apex) = "
        f"{rate:.4g} rad/s; apex posture held to touchdown (lowest paw point on the ground); "
        f"sampled at {rate_hz:g} Hz plus the apex and touchdown instants"
    )
    return FlightSamples(
        t=t,
        q=q,
        v=v,
        apex_s=t_apex,
        touchdown_s=float(touchdown),
        blend_s=t_blend,
        rate_hz=rate_hz,
        min_paw_clearance_m=float(min(lowest)) if lowest else math.nan,
        rule=rule,
        body_apex_m=body_apex,
        body_apex_s=apex_s,
        body_apex_paw_clearance_m=apex_clearance,
        touchdown_body_x_m=touchdown_x,
    )


def pitched_flight_metrics(fns, q0: np.ndarray, flight: FlightSamples) -> dict:
    """A body free in pitch: the jump's metrics from the sampled flight, which turns the body
    at L / I(q_apex) (`flight_metrics` keeps the apex posture level: the NLP's objective, a
    little above the pitched apex and short of the pitched distance on the forward jumps).
    Keys as flight_metrics'
    apex_body_height_m, paw_clearance_m and, planar, distance_m and apogee_m."""
    out = {
        "apex_body_height_m": flight.body_apex_m,
        "paw_clearance_m": flight.body_apex_paw_clearance_m,
    }
    if "base_x" in fns.base_idx:
        body_x0 = float(_frame(fns.model, fns.data, q0, "body")[0])
        out.update(distance_m=flight.touchdown_body_x_m - body_x0, apogee_m=flight.body_apex_m)
    return out


def transcribed_flight_metrics(
    fns, q0: np.ndarray, t: np.ndarray, q: np.ndarray, v: np.ndarray, samples: int = 2000
) -> dict:
    """A transcribed (RATTLE) flight's metrics, knots `t`, `q`, `v` from lift-off to
    touchdown (the last knot): the body's apex on the scheme's interpolant between knots
    (the cubic Hermite through the knots' configurations and velocities, second order like
    the scheme), refined around the highest of `samples` points; the paw clearance then (the
    lowest paw-sphere point); planar, the distance (the body's travel from `q0` to the
    touchdown knot), the flight time and the body pitch at touchdown. Keys as flight_metrics'."""
    from scipy.interpolate import CubicHermiteSpline

    model, data = fns.model, fns.data
    spline = CubicHermiteSpline(t, q, v, axis=0)
    body_id = model.getFrameId("body")
    paw_ids = [model.getFrameId(name) for name in fns.paw_frames]

    def body(x: float) -> np.ndarray:
        pin.framesForwardKinematics(model, data, spline(x))
        return data.oMf[body_id].translation.copy()

    grid = np.linspace(t[0], t[-1], samples + 1)
    z = np.array([body(x)[2] for x in grid])
    k = int(np.argmax(z))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, samples)]
    best = minimize_scalar(lambda x: -body(x)[2], bounds=(lo, hi), method="bounded",
                           options={"xatol": 1e-9})  # fmt: skip
    apex_s = float(best.x) if -best.fun >= z[k] else float(grid[k])
    apex = body(apex_s)
    lowest = min(float(data.oMf[i].translation[2]) for i in paw_ids) - fns.paw_radius_m
    out = {
        "apex_body_height_m": float(apex[2]),
        "paw_clearance_m": lowest,
        "body_apex_time_s": apex_s - float(t[0]),
    }
    if "base_x" in fns.base_idx:
        x0 = float(_frame(model, data, q0, "body")[0])
        out.update(
            distance_m=float(_frame(model, data, q[-1], "body")[0]) - x0,
            apogee_m=float(apex[2]),
            flight_time_s=float(t[-1] - t[0]),
        )
        if "base_pitch" in fns.base_idx:
            out["pitch_touchdown_deg"] = math.degrees(float(q[-1, fns.base_idx["base_pitch"]]))
    return out
