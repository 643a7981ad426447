"""The paper's jump experiments as one function call: robot, start state, controller, run.

`simulate_jump` returns the full Trajectory; `simulate_paper_jump` is the fast entry point for
design grids: it returns a metrics dict, and a failure reason instead of numbers when the
design cannot squat, lift off or land.

Start state (authors' data): legs straight down (theta = 0) with the paw point 0.05 m above
the ground, at rest; the PID setpoint is the nominal 17.5 deg from t = 0, so the robot drops
onto its paws and settles before the squat.

Symmetry: the biped on the vertical rail with locked hips and both legs commanded alike moves
exactly like the one-leg rig (half the electronics, see `OlympusParams`), which has half the
degrees of freedom; `simulate_paper_jump(..., use_symmetry=True)` runs the rig (a test checks
the two agree). Heights are the same; forces and torques are per leg either way.

Forward jumps (`forward_deg` > 0) use a pitch-locked planar base (a gantry: x and z free, the
body stays level), and the paws push along a line `forward_deg` behind the vertical through
the body reference (see `paper_controllers.LegSetpoints`). The paper does not say how its Simscape
forward jump held the body attitude; locking pitch is the counterpart of its vertical rail.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
from lxml import etree

from trajopt.model.convention import leg_joint_angles
from trajopt.model.fivebar import FiveBar
from trajopt.model.load import load_robot
from trajopt.model.olympus import (
    MotorModel,
    OlympusParams,
    SpringModel,
    generate_urdf,
    housing_contact_spheres,
    params_dict,
)
from trajopt.model.robot import RobotModel
from trajopt.sim.controllers import PAPER_GAINS, Gains
from trajopt.sim.generic_protocols import run_jump
from trajopt.sim.losses import LossModel
from trajopt.sim.paper_controllers import JumpTiming, MaxEffort, PaperProtocol
from trajopt.sim.simulator import SimOptions, SimulationError, Simulator
from trajopt.trajectory import Trajectory
from trajopt.units import gravity_m_s2

PROTOCOLS = ("paper", "max-effort")
PEAK_TORQUE_NM = MotorModel().peak_torque_nm  # AK70-10 (paper)
DROP_HEIGHT_M = 0.05  # authors' data: paw point 0.05 m above the ground at the start
LANDING_TIME_S = 0.3  # simulated after touchdown
DEFAULT_GAINS = PAPER_GAINS
DEFAULT_TIMING = JumpTiming()


def paper_params(stiffness_n_per_m: float = 435.0, base: str = "rail") -> OlympusParams:
    """The paper's biped with hips locked (its rail simulations), spring k, given base."""
    return OlympusParams(
        base=base, lock_hips=True, spring=SpringModel(stiffness_n_per_m=stiffness_n_per_m)
    )


def build_sim_robot(params: OlympusParams, lock_pitch: bool = False) -> RobotModel:
    """Load the generated robot; `lock_pitch` turns a planar base's pitch joint into a fixed
    joint (the gantry of the forward jumps)."""
    text = generate_urdf(params)
    if lock_pitch:
        if params.base != "planar":
            raise ValueError(f"lock_pitch needs the planar base, got {params.base!r}")
        root = etree.fromstring(text.encode())
        for joint in root.findall("joint"):
            if joint.get("name") == "base_pitch":
                joint.set("type", "fixed")
                for tag in ("axis", "limit"):
                    el = joint.find(tag)
                    if el is not None:
                        joint.remove(el)
        text = etree.tostring(root, xml_declaration=True, encoding="utf-8").decode()
    robot = load_robot(f"<generated {params.name}{' gantry' if lock_pitch else ''}>", text=text)
    robot.parameters = params_dict(params)
    return robot


def leg_rig_params(params: OlympusParams) -> OlympusParams:
    """The one-leg rail rig that moves like `params`' biped on the rail (half of it)."""
    if params.legs != 2 or params.base != "rail" or not params.lock_hips:
        raise ValueError("the symmetric one-leg rig exists for the rail biped with locked hips")
    return replace(params, name="olympus_leg", legs=1)


def standing_q(robot: RobotModel, theta_rad: float, paw_height_m: float) -> np.ndarray:
    """Configuration with every leg at squat angle theta and the paw points (sphere centres)
    at `paw_height_m` above the ground, body level."""
    model = robot.model
    q = pin.neutral(model)
    paw_z = []
    for leg in robot.legs:
        geometry = FiveBar.from_leg(leg)
        for name, value in leg_joint_angles(theta_rad, geometry, 1, leg).items():
            q[robot.idx_q(name)] = float(value)
        paw_z.append(float(geometry.paw(-theta_rad, theta_rad)[1]))
    body_z = paw_height_m - min(paw_z)
    if robot.base_type in ("rail", "planar"):
        q[robot.idx_q("base_z")] = body_z
    elif robot.base_type == "free_flyer":
        q[2] = body_z
    return q


def make_controller(
    protocol: str,
    torque_limit_nm: float,
    squat_deg: float,
    gains: Gains = DEFAULT_GAINS,
    timing: JumpTiming = DEFAULT_TIMING,
    forward_deg: float = 0.0,
):
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")
    cls = PaperProtocol if protocol == "paper" else MaxEffort
    return cls(torque_limit_nm, squat_deg, gains=gains, timing=timing, forward_deg=forward_deg)


def simulate_jump(
    params: OlympusParams | None = None,
    torque_limit_nm: float = PEAK_TORQUE_NM,
    squat_deg: float = 120.0,
    gravity: str | float = "earth",
    loss: LossModel | None = None,
    protocol: str = "paper",
    forward_deg: float = 0.0,
    gains: Gains = DEFAULT_GAINS,
    timing: JumpTiming = DEFAULT_TIMING,
    options: SimOptions | None = None,
    use_symmetry: bool = False,
    full_series: bool = True,
    landing_time_s: float = LANDING_TIME_S,
    robot: RobotModel | None = None,
    progress=None,
    ballistic_flight: bool = False,
    housing_contact: bool = False,
) -> Trajectory:
    """One jump with the paper's protocol (or max-effort); returns the Trajectory.

    `params` default: the paper's biped on the vertical rail, hips locked, k = 435 N/m
    (planar gantry when `forward_deg` > 0). `loss` default: the calibrated LossModel.
    `ballistic_flight`: fill the flight in analytically once the legs are at rest (see
    `Simulator.run`; same metrics, faster).
    `housing_contact`: the motor housings and the body meet the ground too (contact spheres
    of :func:`trajopt.model.olympus.housing_contact_spheres`, the paws' contact law), so a
    squat that would put them into the ground sits on them; needs `params` (not `robot`).
    """
    if not (torque_limit_nm > 0.0 and math.isfinite(torque_limit_nm)):
        raise ValueError(f"torque_limit_nm must be a positive number, got {torque_limit_nm}")
    g = gravity_m_s2(gravity)
    if params is None:
        params = paper_params(base="planar" if forward_deg > 0.0 else "rail")
    if forward_deg > 0.0 and params.base != "planar":
        raise ValueError("forward jumps need base='planar' (the pitch-locked gantry)")
    if robot is None:
        if use_symmetry:
            params = leg_rig_params(params)
        robot = build_sim_robot(params, lock_pitch=forward_deg > 0.0)
    elif housing_contact:
        raise ValueError("housing_contact needs params to place the housings, not a robot")
    loss = LossModel.calibrated() if loss is None else loss
    options = options or SimOptions()
    spheres = housing_contact_spheres(params) if housing_contact else ()
    sim = Simulator(robot, loss, g, options, contact_spheres=spheres)
    controller = make_controller(protocol, torque_limit_nm, squat_deg, gains, timing, forward_deg)
    q0 = standing_q(robot, 0.0, DROP_HEIGHT_M)
    traj = run_jump(
        sim, controller, q0, timing, landing_time_s, full_series, progress, ballistic_flight
    )
    traj.metrics.update(
        {
            "protocol": protocol,
            "torque_limit_nm": float(torque_limit_nm),
            "squat_deg": float(squat_deg),
            "gravity_m_s2": g,
            "spring_n_per_m": float(params.spring.stiffness_n_per_m),
            "forward_deg": float(forward_deg),
            "symmetric_leg_rig": bool(use_symmetry),
        }
    )
    traj.metrics.update(posture_metrics(traj, sim, controller))
    traj.metadata["jump"] = dict(traj.metrics)
    return traj


def posture_metrics(traj: Trajectory, sim: Simulator, controller) -> dict:
    """Body heights at nominal and in the squat, the squat angle reached."""
    t = traj.t
    robot = sim.robot
    leg = robot.legs[0]
    theta = 0.5 * (
        traj.q[:, robot.idx_q(leg["motor_rear"])] - traj.q[:, robot.idx_q(leg["motor_front"])]
    )
    z = traj.series["body_height_m"]
    n_legs = len(robot.legs)
    paw = np.min(traj.series["paw_height_m"][:, :n_legs], axis=1)
    tm = controller.timing
    k_nom = int(np.searchsorted(t, tm.settle_s)) - 1
    k_jump = min(int(np.searchsorted(t, tm.jump_time_s)), len(t) - 1)
    out = {
        "body_nominal_height_m": float(z[max(k_nom, 0)]),
        "body_min_height_m": float(np.min(z[: k_jump + 1])),
        "body_max_height_m": float(np.max(z)),
        "paw_max_height_m": float(np.max(paw)),
        "paw_min_height_m": float(np.min(paw)),
        "squat_reached_deg": float(np.degrees(theta[k_jump])),
        "jump_time_s": tm.jump_time_s,
    }
    extra = traj.series["paw_height_m"][: k_jump + 1, n_legs:]
    # lowest point of the housings and body up to the jump command (<= 0: sat on them)
    out["housing_min_height_m"] = float(np.min(extra)) if extra.size else None
    if "liftoff" in traj.events:
        k0 = int(np.searchsorted(t, traj.events["liftoff"]))
        out["liftoff_theta_deg"] = float(np.degrees(theta[k0]))
        out["push_duration_s"] = float(t[k0] - tm.jump_time_s)
    return out


def simulate_paper_jump(
    params: OlympusParams,
    torque_limit_nm: float,
    squat_deg: float,
    gravity: str | float = "earth",
    loss: LossModel | None = None,
    protocol: str = "paper",
    use_symmetry: bool = True,
    options: SimOptions | None = None,
    timing: JumpTiming = DEFAULT_TIMING,
    landing_time_s: float = LANDING_TIME_S,
    gains: Gains = DEFAULT_GAINS,
    housing_contact: bool = False,
) -> dict:
    """Metrics of one rail jump of design `params`, for design grids (no series kept).

    Keys: `ok` (squatted, lifted off and landed without penetrating or diverging),
    `failure` (None or the reason), `apex_body_height_m`, `paw_clearance_m`, body
    nominal/min/max heights, paw min/max heights, `squat_reached_deg`, lift-off time and
    velocity, `wall_time_s`, ... . A failed design has None heights, never 0, except a
    squat that fell short (failure "could not squat: ..."): it keeps the apex of the jump
    from the squat it reached (the paper's data keeps every design), with `partial_squat`.
    `housing_contact`: see `simulate_jump`.
    `gains`: the joint PID (default the paper protocol's, `controllers.PAPER_GAINS`).
    `landing_time_s` is simulated after the first touchdown (long enough for the landing's
    penetration peak); the flight is filled in ballistically once the legs are at rest.
    """
    base = {
        "ok": False,
        "failure": None,
        "apex_body_height_m": None,
        "paw_clearance_m": None,
        "torque_limit_nm": float(torque_limit_nm),
        "squat_deg": float(squat_deg),
        "spring_n_per_m": float(params.spring.stiffness_n_per_m),
        "l1_m": params.geometry.l1,
        "l3_m": params.geometry.l3,
    }
    rig = params
    if use_symmetry and params.legs == 2 and params.base == "rail" and params.lock_hips:
        rig = leg_rig_params(params)
        use_symmetry = False
    try:
        traj = simulate_jump(
            rig,
            torque_limit_nm,
            squat_deg,
            gravity,
            loss,
            protocol,
            options=options,
            full_series=False,
            use_symmetry=use_symmetry,
            ballistic_flight=True,
            timing=timing,
            landing_time_s=landing_time_s,
            gains=gains,
            housing_contact=housing_contact,
        )
    except SimulationError as exc:
        base["failure"] = f"simulation: {exc}"
        return base
    except ValueError as exc:  # geometry that cannot close, squat out of reach, ...
        base["failure"] = f"design: {exc}"
        return base
    m = traj.metrics
    base.update({k: v for k, v in m.items() if not isinstance(v, list)})
    squat_short = squat_deg - m["squat_reached_deg"]
    if not m["lifted_off"]:
        base["failure"] = "no lift-off within 1 s of the jump command"
    elif not m["landed"]:
        base["failure"] = "did not land within the simulated time"
    elif squat_short > 10.0:
        base["failure"] = (
            f"could not squat: reached {m['squat_reached_deg']:.1f} of {squat_deg:g} deg"
        )
    base["ok"] = base["failure"] is None
    base["partial_squat"] = bool(m["lifted_off"] and m["landed"] and squat_short > 10.0)
    if not (base["ok"] or base["partial_squat"]):
        base["apex_body_height_m"] = None
        base["paw_clearance_m"] = None
    return base
