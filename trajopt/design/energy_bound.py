"""An energy upper bound on the paper-protocol jump: a fast, independent design evaluator.

From the static squat (paws on the ground, or the body sitting on its housings with the protocol's
`housing_contact`; everything at rest) to the apex (legs held at the
nominal posture, body on the rail at rest), energy conservation with losses dropped gives

    m g (z_com,apex - z_com,squat) <= W_motors + E_spring(squat) - E_spring(nominal),

where each 5-bar motor sweeps from the squat angle back to nominal at most at the torque limit,
W_motors <= n_motors * tau_limit * (theta_squat - theta_nominal) (no torque-speed taper, no
friction, no leg kinetic energy left at take-off). Heights come from the closed-form 5-bar
(:class:`trajopt.model.fivebar.FiveBar`) and the centre of mass from Pinocchio on the design's
generated robot, so the bound uses the same mass model as the simulator. Every simulated jump
of the same design and protocol must stay below it: a physics check of the simulator, and a
cheap stand-in evaluator for the grid machinery. Landing is not modelled: `landed`
mirrors `lifted_off`.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from trajopt.design.evaluate import JumpProtocol, failed
from trajopt.design.space import Design
from trajopt.model.convention import posture_q
from trajopt.model.fivebar import FiveBar
from trajopt.model.olympus import build_robot, housing_contact_spheres
from trajopt.units import deg


def leg_posture_q(robot, theta_rad: float, base_z_m: float = 0.0) -> np.ndarray:
    """Configuration with every leg at the symmetric squat `theta_rad`, body at `base_z_m`."""
    q = posture_q(robot, theta_rad)
    if robot.model.existJointName("base_z"):
        q[robot.idx_q("base_z")] = base_z_m
    return q


SQUAT_PATH_SAMPLES = 241  # 0.5 deg steps over the paper's 17.5-120 deg squat


def squat_path_status(fivebar: FiveBar, nominal_rad: float, squat_rad: float) -> str:
    """Whether the 5-bar closes at nominal, at the squat, and at every angle between.

    The knee distance l0 + 2 l1 sin(theta) peaks at 90 deg: a leg that closes at both ends
    may still not pass through the middle of the squat (the calves would have to stretch).
    """
    if not bool(fivebar.closes(-nominal_rad, nominal_rad)):
        return "cannot_close_at_nominal"
    if not bool(fivebar.closes(-squat_rad, squat_rad)):
        return "cannot_close_at_squat"
    th = np.linspace(nominal_rad, squat_rad, SQUAT_PATH_SAMPLES)
    th = np.union1d(th, [math.pi / 2] if nominal_rad < math.pi / 2 < squat_rad else [])
    if not np.all(fivebar.closes(-th, th)):
        return "cannot_close_during_squat"
    return "ok"


def housing_floor_m(robot, params, theta_rad: float) -> float:
    """Lowest body height at squat `theta_rad` with every housing/body sphere above ground
    (:func:`trajopt.model.olympus.housing_contact_spheres`, frames from Pinocchio)."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, leg_posture_q(robot, theta_rad))
    return max(
        radius - float(data.oMf[robot.frame_id(frame)].translation[2])
        for frame, radius in housing_contact_spheres(params)
    )


def spring_energy_j(robot, q: np.ndarray) -> float:
    """Elastic energy of the tension-only knee springs at `q`."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    energy = 0.0
    for s in robot.springs:
        d = np.linalg.norm(
            data.oMf[robot.frame_id(s.frame1)].translation
            - data.oMf[robot.frame_id(s.frame2)].translation
        )
        stretch = d - s.natural_length_m
        if stretch > 0.0 or not s.tension_only:
            energy += 0.5 * s.stiffness_n_per_m * stretch**2
    return energy


def energy_bound_jump(design: Design, protocol: JumpProtocol) -> dict:
    """Upper bounds of the protocol jump of `design` as a record (see `evaluate`)."""
    params = protocol.robot_params(design)
    robot = build_robot(params)
    leg = robot.legs[0]
    fivebar = FiveBar.from_leg(leg)
    radius = float(leg["paw_radius_m"])
    th_n, th_s = deg(protocol.nominal_deg), deg(protocol.squat_deg)
    status = squat_path_status(fivebar, th_n, th_s)
    if status != "ok":
        return failed(status)
    paw_s = float(fivebar.fk(-th_s, th_s).paw[1])
    paw_n = float(fivebar.fk(-th_n, th_n).paw[1])
    h_squat, h_nominal = radius - paw_s, radius - paw_n  # body heights with paws on the ground
    data = robot.model.createData()
    if protocol.housing_contact:  # a squat this deep sits on the housings, paws in the air
        h_squat = max(h_squat, housing_floor_m(robot, params, th_s))
    com = {}
    springs = {}
    for name, th in (("squat", th_s), ("nominal", th_n)):
        q = leg_posture_q(robot, th)
        com[name] = float(pin.centerOfMass(robot.model, data, q)[2])
        springs[name] = spring_energy_j(robot, q)
    tau = min(protocol.torque_limit_nm, min(a.peak_torque_nm for a in robot.actuators))
    work = len(robot.actuators) * tau * (th_s - th_n)
    weight = robot.total_mass_kg * protocol.gravity_m_s2
    com_apex = h_squat + com["squat"] + (work + springs["squat"] - springs["nominal"]) / weight
    body_apex = com_apex - com["nominal"]
    if not math.isfinite(body_apex):
        raise FloatingPointError(f"energy bound of {design} is not finite")
    lifted = body_apex > h_nominal
    return {
        "body_max_m": body_apex if lifted else h_nominal,
        "body_min_m": h_squat,
        "body_nominal_m": h_nominal,
        "paw_max_m": body_apex + paw_n - radius if lifted else 0.0,
        "paw_min_m": 0.0,
        "squatted": True,
        "lifted_off": lifted,
        "landed": lifted,
        "status": "ok" if lifted else "no_liftoff",
    }
