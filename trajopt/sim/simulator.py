"""Forward simulation of a closed-chain legged robot: Pinocchio constrained dynamics + contact.

Any loaded robot (see `Simulator`). Dynamics: ``pin.constraintDynamics`` with one legacy
CONTACT_3D constraint per loop closure (OLYMPUS: the two calf tips at the paw), proximal
regularisation mu (default 1e-8) so the all-zero out-of-plane row of a planar loop is
harmless, and Baumgarte stabilisation of the closure drift. Everything else enters as a
generalised force: the motors' torques (saturated by each actuator's torque-speed envelope
from the description), joint friction and damping (:class:`~trajopt.sim.losses.LossModel`),
the tension-only springs (:func:`trajopt.dynamics.forces.spring_law`) and the compliant
contact of each contact sphere with the ground (:mod:`trajopt.sim.contact`) through its
Jacobian.
Lift-off and touchdown emerge from the contact law; they are detected as events afterwards.

Integration: classical RK4 on (q, v) (``pin.integrate`` for the configuration), the control
torque held constant over each 2 ms control period (zero-order hold, as on the robot's 500 Hz
controller). A period is one RK4 step in flight and `contact_substeps` steps when a paw is
within `contact_margin_m` of the ground. A run that produces NaN, lets a closure drift beyond
`max_closure_residual_m` or a paw penetrate beyond the contact model's bound raises
:class:`SimulationError`; it never returns numbers.

Cheaper options (`SimOptions.scheme`, `flight_scheme`, `quiet_scheme`): the explicit midpoint
rule, two right-hand sides per step instead of four. Second order, and exact for a ballistic
flight (constant acceleration) like RK4; its closure drift is larger (more projections). As
`flight_scheme` it keeps the apex of the paper jump as close to the converged value as RK4 does
(tests/test_sim_schemes.py asserts the bound) with fewer right-hand sides; RK4 stays the
default everywhere (the results in results/ are made with it).

Compiled dynamics (`SimOptions.dynamics="compiled"`, :mod:`trajopt.sim.compiled`): the same
right-hand side written with CasADi on the model's twin and each control period (all its
substeps) generated as C, compiled once with gcc (cached) and called once per period: less
wall time at the same settings (benchmarks/bench_sim.py -> results/benchmarks.md), the same
trajectory to round-off (closures solved as
an exact KKT system of their in-plane rows, which is what Pinocchio's proximal solve converges
to). It needs gcc (a clear error names the option otherwise); `acceleration` and the default
stay on Pinocchio. In the compiled runs the friction anchors live in the compiled state, not
in the paws of this object.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
import pinocchio as pin

from trajopt.dynamics.forces import spring_law
from trajopt.model.closure import passive_joints, project_state
from trajopt.model.robot import Contact, RobotModel
from trajopt.scalar_math import SCALAR_MATH
from trajopt.sim.base import base_coordinates
from trajopt.sim.contact import anchor_after_slip, friction_force, normal_force
from trajopt.sim.losses import LossModel
from trajopt.trajectory import Trajectory, provenance
from trajopt.units import gravity_m_s2

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
SCHEMES = ("rk4", "midpoint")
DYNAMICS = ("pinocchio", "compiled")
STAGES = {"rk4": 4, "midpoint": 2}  # right-hand sides per step


def integrate_period(record, stage, integrate, q, v, a1, scheme: str, n_sub: int, period: float):
    """(q, v) after one control period of `n_sub` steps of `scheme` (the torques held).

    `a1` is the acceleration at (q, v); `record(q, v)` the acceleration at the start of a
    later step (it updates the friction anchors), `stage(q, v)` at an intermediate stage,
    `integrate(q, dq)` the configuration reached along dq. Written once for the Pinocchio
    path (numpy) and the compiled one (CasADi expressions)."""
    h = period / n_sub
    hh = 0.5 * h
    for s in range(n_sub):
        if s > 0:
            a1 = record(q, v)
        if scheme == "midpoint":
            v2 = v + hh * a1
            a2 = stage(integrate(q, v * hh), v2)
            q = integrate(q, h * v2)
            v = v + h * a2
            continue
        q2 = integrate(q, v * hh)
        v2 = v + hh * a1
        a2 = stage(q2, v2)
        q3 = integrate(q, v2 * hh)
        v3 = v + hh * a2
        a3 = stage(q3, v3)
        q4 = integrate(q, v3 * h)
        v4 = v + h * a3
        a4 = stage(q4, v4)
        q = integrate(q, (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4))
        v = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return q, v


class SimulationError(RuntimeError):
    """The simulation diverged or violated a constraint; the message says where and how."""


class Controller(Protocol):
    """What the simulator calls every control period (500 Hz by default).

    `reset(sim, q0, v0)` is called once before the run. `__call__(t, q, v, contact)` returns
    the commanded torque of every actuator, in the order of `robot.actuators`; `contact` is a
    bool per paw (normal force > 0 at the previous period, as a contact sensor would say).
    A controller may expose `jump_time_s` (the jump command) and `phases` [(name, t0, t1)].
    """

    def reset(self, sim: Simulator, q0: np.ndarray, v0: np.ndarray) -> None: ...

    def __call__(
        self, t: float, q: np.ndarray, v: np.ndarray, contact: np.ndarray
    ) -> np.ndarray: ...


@dataclass(frozen=True)
class SimOptions:
    """Integrator and safety settings."""

    control_period_s: float = 0.002  # the robot's 500 Hz controller
    scheme: str = "rk4"  # rk4 | midpoint (see the module docstring)
    quiet_scheme: str | None = None  # in quiet stance (near the ground, slow); None: scheme
    flight_scheme: str | None = None  # every paw above the contact margin; None: scheme
    contact_substeps: int = 2  # integration steps per control period near the ground
    flight_substeps: int = 1
    contact_margin_m: float = 0.02  # "near the ground": lowest paw point below this height
    quiet_speed: float = 2.0  # in contact, but every |v_i| below this (rad/s, m/s): one step
    baumgarte_kp: float = 2500.0  # closure drift correction (1/s^2)
    baumgarte_kd: float = 100.0  # (1/s)
    proximal_mu: float = 1e-8
    proximal_accuracy: float = 1e-12
    proximal_max_iter: int = 10
    max_closure_residual_m: float = 1e-4  # beyond this the run raises
    closure_projection_m: float = 1e-8  # beyond this q, v are projected back onto the closure
    ground_height_m: float = 0.0
    min_flight_s: float = 0.05  # stop condition: a flight at least this long is the jump
    ballistic_joint_speed: float = 1e-4  # rad/s: "legs at rest" for the ballistic fast-forward
    ballistic_joint_accel: float = 1e-2  # rad/s^2
    dynamics: str = "pinocchio"  # pinocchio | compiled (see the module docstring)

    def __post_init__(self) -> None:
        if not self.control_period_s > 0.0:
            raise ValueError(f"control_period_s must be > 0, got {self.control_period_s}")
        for name in ("contact_substeps", "flight_substeps"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {self.scheme!r}")
        if self.dynamics not in DYNAMICS:
            raise ValueError(f"dynamics must be one of {DYNAMICS}, got {self.dynamics!r}")
        for name in ("quiet_scheme", "flight_scheme"):
            value = getattr(self, name)
            if value is not None and value not in SCHEMES:
                raise ValueError(f"{name} must be None or one of {SCHEMES}, got {value!r}")


@dataclass
class _Paw:
    name: str
    frame_id: int
    radius_m: float
    anchor: list[float] | None = None  # stick point (x, y) of the elasto-plastic friction


@dataclass
class _Closure:
    name: str
    frame1_id: int
    frame2_id: int
    plane_frame_id: int


@dataclass
class _Record:
    """Per-control-period samples filled during the run."""

    n: int
    nq: int
    nv: int
    n_act: int
    n_paws: int
    t: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = self.n
        self.t = np.zeros(n)
        self.q = np.zeros((n, self.nq))
        self.v = np.zeros((n, self.nv))
        self.tau = np.zeros((n, self.n_act))
        self.force = np.zeros((n, self.n_paws, 3))
        self.paw_z = np.zeros((n, self.n_paws))  # lowest point of each paw sphere
        self.body = np.zeros((n, 3))
        self.closure = np.zeros(n)


class Simulator:
    """A robot, its losses and a gravity: runs controllers and returns Trajectories.

    Everything robot-specific comes from the loaded `RobotModel`: the body whose height is
    reported (`robot.base_frame`, or `base_frame`), the contact spheres (`robot.contacts`, or
    `contacts`), the loop closures, the passive loop joints (which get the LossModel's knee
    losses), the actuators and their envelopes, the springs, and the base coordinates (from
    the joint structure, :mod:`trajopt.sim.base`)."""

    def __init__(
        self,
        robot: RobotModel,
        loss: LossModel | None = None,
        gravity: str | float = "earth",
        options: SimOptions | None = None,
        base_frame: str | None = None,
        contacts: list[Contact] | None = None,
        contact_spheres: tuple[tuple[str, float], ...] = (),
    ):
        """`base_frame`, `contacts`: another body and other contact spheres than the
        description's; `contact_spheres`: extra (frame, radius) spheres that meet the ground
        with the paws' contact law (e.g. motor housings that a deep squat puts on the ground);
        they follow the paws in every per-paw series and contact flag."""
        self.robot = robot
        self.loss = loss if loss is not None else LossModel()
        self.options = options or SimOptions()
        self.gravity_m_s2 = gravity_m_s2(gravity)
        model = pin.Model(robot.model)
        model.gravity.linear = np.array([0.0, 0.0, -self.gravity_m_s2])
        self.model, self.data = model, model.createData()
        nv = model.nv
        # the body whose height a jump reports
        self.base_frame = robot.base_frame if base_frame is None else base_frame
        self.body_frame_id = robot.frame_id(self.base_frame)

        # Joint losses: motors and passive loop joints (the 5-bar knees) from the LossModel
        # (the URDF's <dynamics> values are not added on top: the LossModel is the one
        # description of the losses).
        self._damping = np.zeros(nv)
        self._coulomb = np.zeros(nv)
        self.actuated_v = np.array([a.idx_v for a in robot.actuators], dtype=int)
        self.knee_v = np.array(
            sorted(model.joints[j].idx_v for j in passive_joints(robot)), dtype=int
        )
        self._damping[self.actuated_v] = self.loss.motor_damping_nms_per_rad
        self._coulomb[self.actuated_v] = self.loss.motor_friction_nm
        self._damping[self.knee_v] = self.loss.knee_damping_nms_per_rad
        self._coulomb[self.knee_v] = self.loss.knee_friction_nm
        self._neg_damping = -self._damping
        self._actuated_v_list = self.actuated_v.tolist()
        self._veps = self.loss.coulomb_velocity_rad_s
        self._has_coulomb = bool(np.any(self._coulomb > 0.0))

        acts = robot.actuators
        self._motors = [
            (a.peak_torque_nm, a.full_torque_speed_rad_s, a.no_load_speed_rad_s) for a in acts
        ]

        self.springs = [
            (
                s,
                s.frame1_id if s.frame1_id >= 0 else robot.frame_id(s.frame1),
                s.frame2_id if s.frame2_id >= 0 else robot.frame_id(s.frame2),
            )
            for s in robot.springs
        ]
        contacts = robot.contacts if contacts is None else contacts
        if not contacts:
            raise ValueError(
                f"robot {robot.name!r} declares no contacts: the simulator needs at least one "
                "contact sphere (side file 'contacts', or <contact> in the URDF)"
            )
        self.paws = [
            _Paw(c.name, c.frame_id if c.frame_id >= 0 else robot.frame_id(c.frame), c.radius_m)
            for c in contacts
        ] + [_Paw(frame, robot.frame_id(frame), float(radius)) for frame, radius in contact_spheres]
        self.closures = [
            _Closure(c.name, c.frame1_id, c.frame2_id, c.plane_frame_id) for c in robot.closures
        ]
        o = self.options
        self._cmodels = robot.constraint_models(o.baumgarte_kp, o.baumgarte_kd)
        self._cdatas = pin.StdVec_RigidConstraintData()
        for cm in self._cmodels:
            self._cdatas.append(cm.createData())
        pin.initConstraintDynamics(model, self.data, self._cmodels, self._cdatas)
        self._prox = pin.ProximalSettings(o.proximal_accuracy, o.proximal_mu, o.proximal_max_iter)
        self._ground = o.ground_height_m
        # Base coordinates from the joint structure (not names): the 1-dof root joints above
        # the base frame. When they are all world-axis translations (rail: z; gantry: x, z)
        # a flight at rest is rigid-body motion along them (the ballistic fast-forward).
        base = base_coordinates(robot, self.body_frame_id)
        self._base_q = [base.translation_q.get(axis, -1) for axis in range(3)]
        self._base_v = [base.translation_v.get(axis, -1) for axis in range(3)]
        self._translational_base = base.translational and self._base_v[2] >= 0
        self._joint_v = np.array([i for i in range(nv) if i not in set(base.idx_v)], dtype=int)
        self._contact = self.loss.contact
        self._info: tuple | None = None
        self.compiled = None  # trajopt.sim.compiled.CompiledDynamics with dynamics="compiled"
        if o.dynamics == "compiled":
            from trajopt.sim.compiled import CompiledDynamics

            self.compiled = CompiledDynamics(self, self._variants())

    def _variants(self) -> list[tuple[str, int]]:
        """The (scheme, substeps) pairs a control period can be integrated with."""
        o = self.options
        return [
            (o.scheme, o.contact_substeps),
            (o.quiet_scheme or o.scheme, o.flight_substeps),
            (o.flight_scheme or o.scheme, o.flight_substeps),
        ]

    def _variant(self, min_low: float, v: np.ndarray, speed: float | None = None):
        """(scheme, substeps) of a period from its lowest paw point and velocity: the flight
        setting above the contact margin, the contact one near the ground, the quiet one
        near the ground with every |v_i| below `quiet_speed` (`speed`: max |v_i| if known)."""
        o = self.options
        if not min_low < o.contact_margin_m:
            return o.flight_scheme or o.scheme, o.flight_substeps
        if (abs(v).max() if speed is None else speed) > o.quiet_speed:
            return o.scheme, o.contact_substeps
        return o.quiet_scheme or o.scheme, o.flight_substeps

    # ------------------------------------------------------------------ forces and dynamics
    def motor_torque(self, tau_cmd: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """Torque the motors deliver: peak-limited, and within the torque-speed envelope when
        motoring (torque and speed of the same sign). Braking is limited by the peak only: the
        taper comes from back-EMF against the battery voltage, which helps when braking."""
        return np.array(
            self._motor_torques(np.asarray(tau_cmd).tolist(), np.asarray(speed).tolist())
        )

    def _motor_torques(self, tau_cmd: list[float], speed: list[float]) -> list[float]:
        """`motor_torque` on Python floats (the right-hand side's path)."""
        out = []
        for t, w, (peak, w_full, w_free) in zip(tau_cmd, speed, self._motors, strict=True):
            bound = peak
            if t * w > 0.0:
                aw = abs(w)
                if aw > w_full:
                    bound = peak * max(0.0, (w_free - aw) / (w_free - w_full))
            out.append(bound if t > bound else (-bound if t < -bound else t))
        return out

    def passive_torque(self, v: np.ndarray) -> np.ndarray:
        """Joint friction and damping at motors and knees (generalised force, nv)."""
        tau = self._neg_damping * v
        if self._has_coulomb:
            tau -= self._coulomb * np.tanh(v / self._veps)
        return tau

    def _rhs(self, q, v, tau_cmd, record: bool = False):
        """Acceleration at (q, v) under the commanded actuator torques (a list of floats, one
        per actuator); `record` also updates the friction anchors (start of a step) and keeps
        the forces for the record.

        Written for few Python-level operations per call (it runs four times per RK4 step):
        frame Jacobians are fetched only for a taut spring or a paw in contact, and the
        scalar force laws run on Python floats."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)
        if record:  # the run reads the body, paw and closure frames after this call
            pin.updateFramePlacements(m, d)
        place = pin.updateFramePlacement
        tau = self.passive_torque(v)
        tau_act = self._motor_torques(tau_cmd, v[self.actuated_v].tolist())
        for i, t_i in zip(self._actuated_v_list, tau_act, strict=True):
            tau[i] += t_i
        jacobian = pin.getFrameJacobian
        for spring, f1, f2 in self.springs:
            delta = place(m, d, f1).translation - place(m, d, f2).translation
            length = math.sqrt(delta.dot(delta))
            if spring.tension_only and length <= spring.natural_length_m:
                continue
            # d(length)/dq: the unit vector from frame 2 to frame 1 on the two Jacobians
            jac = (delta / length).dot((jacobian(m, d, f1, LWA) - jacobian(m, d, f2, LWA))[:3])
            tension = spring_law(length, float(jac.dot(v)), spring, None, SCALAR_MATH)[1]
            tau -= tension * jac
        forces = None
        contact = self._contact
        for i, paw in enumerate(self.paws):
            x, y, z = place(m, d, paw.frame_id).translation.tolist()
            pen = paw.radius_m - (z - self._ground)
            if pen <= 0.0:
                if record:
                    paw.anchor = None
                continue
            if paw.anchor is None:
                paw.anchor = [x, y]
            anchor = paw.anchor
            jac = jacobian(m, d, paw.frame_id, LWA)
            vx, vy, vz = jac[:3].dot(v).tolist()
            fn = normal_force(contact, pen, -vz)
            fx = friction_force(contact, fn, x - anchor[0], vx)[0]
            fy = friction_force(contact, fn, y - anchor[1], vy)[0]
            tau += np.array((fx, fy, fn, 0.0, 0.0, 0.0)).dot(jac)
            if record:
                anchor[0] = anchor_after_slip(contact, fn, x, anchor[0])
                anchor[1] = anchor_after_slip(contact, fn, y, anchor[1])
                if forces is None:
                    forces = np.zeros((len(self.paws), 3))
                forces[i] = (fx, fy, fn)
        a = pin.constraintDynamics(m, d, q, v, tau, self._cmodels, self._cdatas, self._prox)
        if record:
            self._info = (tau_act, forces)
        return a

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau_cmd: np.ndarray) -> np.ndarray:
        """Constrained acceleration for commanded actuator torques (no anchor update)."""
        tau_cmd = np.asarray(tau_cmd, dtype=float).tolist()
        return self._rhs(np.asarray(q, float), np.asarray(v, float), tau_cmd)

    # ------------------------------------------------------------------ ballistic flight
    def _ballistic_periods(self, height_m: float, v: np.ndarray, period: float, left: int) -> int:
        """Whole control periods before the paws, `height_m` above the contact margin and
        moving with the base, get there under gravity (one period kept in reserve)."""
        vz, g = float(v[self._base_v[2]]), self.gravity_m_s2
        t_hit = (vz + math.sqrt(vz * vz + 2.0 * g * height_m)) / g
        return min(int(t_hit / period) - 1, left)

    def _fill_ballistic(self, rec: _Record, k: int, n: int, q, v, period: float) -> None:
        """Samples k+1 .. k+n of a rigid flight from sample k (base translations only)."""
        g = self.gravity_m_s2
        iz = self._base_q[2]
        vz = float(v[self._base_v[2]])
        tau = np.arange(1, n + 1) * period
        dz = vz * tau - 0.5 * g * tau * tau
        sl = slice(k + 1, k + n + 1)
        rec.t[sl] = rec.t[k] + tau
        rec.q[sl] = q
        rec.q[sl, iz] += dz
        rec.v[sl] = v
        rec.v[sl, self._base_v[2]] = vz - g * tau
        rec.tau[sl] = rec.tau[k]
        rec.force[sl] = 0.0
        rec.body[sl] = rec.body[k]
        for axis in (0, 1):  # horizontal translations: uniform motion
            ix = self._base_q[axis]
            if ix >= 0:
                dx = float(v[self._base_v[axis]]) * tau
                rec.q[sl, ix] += dx
                rec.body[sl, axis] += dx
        rec.body[sl, 2] += dz
        rec.paw_z[sl] = rec.paw_z[k] + dz[:, None]
        rec.closure[sl] = rec.closure[k]

    # ------------------------------------------------------------------ kinematics helpers
    def paw_heights(self, q: np.ndarray) -> np.ndarray:
        """Height above the ground of each paw's lowest point (sphere centre minus radius)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array(
            [
                self.data.oMf[p.frame_id].translation[2] - p.radius_m - self._ground
                for p in self.paws
            ]
        )

    def closure_residual(self, q: np.ndarray) -> float:
        """Largest distance between the two calf tips of any closure (m)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self._closure_now()

    def _closure_now(self) -> float:
        oMf = self.data.oMf
        worst = 0.0
        for c in self.closures:
            r = oMf[c.frame1_id].translation - oMf[c.frame2_id].translation
            worst = max(worst, math.sqrt(r.dot(r)))
        return worst

    def energies(self, q: np.ndarray, v: np.ndarray) -> dict[str, float]:
        """Kinetic, gravitational, knee-spring and paw-contact elastic energies (J)."""
        m, d = self.model, self.data
        kinetic = float(pin.computeKineticEnergy(m, d, q, v))  # includes the armature
        potential = float(pin.computePotentialEnergy(m, d, q))
        pin.updateFramePlacements(m, d)
        elastic = 0.0
        for spring, f1, f2 in self.springs:
            length = float(np.linalg.norm(d.oMf[f1].translation - d.oMf[f2].translation))
            elastic += float(spring_law(length, 0.0, spring, None, np)[0])
        contact = 0.0
        for paw in self.paws:
            pen = paw.radius_m - (d.oMf[paw.frame_id].translation[2] - self._ground)
            if pen > 0.0:
                contact += 0.5 * self._contact.stiffness_n_per_m * pen * pen
        return {
            "kinetic_j": kinetic,
            "gravity_j": potential,
            "spring_j": elastic,
            "contact_j": contact,
            "total_j": kinetic + potential + elastic + contact,
        }

    # ------------------------------------------------------------------ the run
    def run(
        self,
        controller: Controller,
        q0: np.ndarray,
        v0: np.ndarray | None = None,
        duration_s: float = 1.0,
        stop_after_touchdown_s: float | None = None,
        liftoff_deadline_s: float | None = None,
        full_series: bool = True,
        ballistic_flight: bool = False,
        progress=None,
    ) -> Trajectory:
        """Simulate `duration_s` from (q0, v0) under `controller`; returns a Trajectory.

        With `stop_after_touchdown_s`, the run ends that long after the first touchdown that
        follows a lift-off (after the controller's `jump_time_s`, if it has one); with
        `liftoff_deadline_s` it ends at that time if the robot has not lifted off by then.
        `full_series` adds energies and spring forces (post-processing, slower).
        `ballistic_flight`: once in flight with every joint at rest (below
        `ballistic_joint_speed` and `ballistic_joint_accel`) and a controller that declares
        `holds_posture_in_flight`, the flight until the paws are `contact_margin_m` above the
        ground is filled in analytically (a rigid body under gravity on a translational base:
        the rail or the gantry); the samples stay on the 500 Hz grid.
        `progress` is called as progress(t, duration_s) every simulated 0.1 s.
        """
        if not duration_s > 0.0:
            raise ValueError(f"duration_s must be > 0, got {duration_s}")
        wall0 = time.perf_counter()
        m, o = self.model, self.options
        q = np.array(q0, dtype=float)
        v = np.zeros(m.nv) if v0 is None else np.array(v0, dtype=float)
        if q.shape != (m.nq,) or v.shape != (m.nv,):
            raise ValueError(f"q0 must have shape ({m.nq},) and v0 ({m.nv},)")
        for paw in self.paws:
            paw.anchor = None
        controller.reset(self, q, v)
        self.projections = 0
        steps = dict.fromkeys(SCHEMES, 0)  # integration steps per scheme
        scheme = o.scheme
        quiet_scheme = o.quiet_scheme or scheme
        flight_scheme = o.flight_scheme or scheme
        ballistic_periods = 0
        ballistic_ok = ballistic_flight and self._translational_base
        period = o.control_period_s
        n_steps = int(math.ceil(duration_s / period - 1e-9))
        rec = _Record(n_steps + 1, m.nq, m.nv, len(self.robot.actuators), len(self.paws))
        jump_time = getattr(controller, "jump_time_s", None)
        contact_flags = np.zeros(len(self.paws), dtype=bool)
        had_contact, lifted, touchdown_t = False, False, None
        free_since: float | None = None
        integrate = pin.integrate
        max_pen = self._contact.max_penetration_m
        margin = o.contact_margin_m
        compiled = self.compiled
        if compiled is not None:
            compiled.reset()
            next_low, next_speed = float(self.paw_heights(q).min()), float(abs(v).max())
        oMf = self.data.oMf
        paw_frames = [(i, p.frame_id, p.radius_m + self._ground) for i, p in enumerate(self.paws)]
        no_contact = np.zeros(len(self.paws), dtype=bool)
        next_report = 0.1
        k = 0
        t = 0.0
        while True:
            t = k * period
            tau_cmd = np.asarray(controller(t, q, v, contact_flags), dtype=float).tolist()
            rec.t[k] = t
            rec.q[k] = q
            rec.v[k] = v
            if compiled is None:
                a1 = self._rhs(q, v, tau_cmd, record=True)
                tau_act, forces = self._info
                rec.body[k] = oMf[self.body_frame_id].translation
                min_low = math.inf
                for i, frame_id, offset in paw_frames:
                    low = oMf[frame_id].translation[2] - offset
                    rec.paw_z[k, i] = low
                    if low < min_low:
                        min_low = low
                closure = self._closure_now()
            else:  # the whole period runs now, from the variant its start state calls for
                started = self._variant(next_low, v, next_speed)
                a1, tau_act, forces, lows, rec.body[k], closure, state_sum = compiled.start(
                    q, v, tau_cmd, started
                )
                rec.paw_z[k] = lows
                min_low = min(lows)
            rec.tau[k] = tau_act
            rec.closure[k] = closure
            if forces is not None:
                rec.force[k] = forces
                contact_flags = forces[:, 2] > 0.0
            else:
                contact_flags = no_contact
            # ---- safety checks (a sum is finite only if every entry is: NaN and inf propagate)
            if compiled is None:
                state_sum = float(v.sum()) + float(q.sum())
            if not math.isfinite(state_sum):
                raise SimulationError(f"state is not finite at t = {t:.4f} s (diverged)")
            if closure > o.max_closure_residual_m:
                raise SimulationError(
                    f"loop closure drifted {closure:.3g} m at t = {t:.4f} s "
                    f"(bound {o.max_closure_residual_m:g} m)"
                )
            if -min_low > max_pen:
                raise SimulationError(
                    f"paw penetrates the ground by {-min_low:.4f} m at t = {t:.4f} s "
                    f"(bound {max_pen:g} m): the contact cannot hold this load"
                )
            projected = closure > o.closure_projection_m
            if projected:
                # the record call left the kinematics at q in self.data (not the compiled one)
                data = self.data if compiled is None else None
                q, v = project_state(self.robot, q, v, tol=1e-13, data=data, model=m)
                self.projections += 1
            # ---- online events for the stop condition
            any_contact = bool(contact_flags.any())
            if any_contact:
                had_contact = True
                free_since = None
                if lifted and touchdown_t is None:
                    touchdown_t = t
            elif had_contact and (jump_time is None or t >= jump_time):
                free_since = t if free_since is None else free_since
                if t - free_since >= o.min_flight_s:  # a jump, not a paw unloading
                    lifted = True
            if (
                stop_after_touchdown_s is not None
                and touchdown_t is not None
                and t >= touchdown_t + stop_after_touchdown_s
            ):
                break
            if liftoff_deadline_s is not None and not lifted and t >= liftoff_deadline_s:
                break
            if k == n_steps:
                break
            if progress is not None and t >= next_report:
                progress(t, duration_s)
                next_report += 0.1
            # ---- ballistic fast-forward: in flight with the legs at rest, holding a posture
            if (
                ballistic_ok
                and touchdown_t is None  # the jump's flight only, not bounces after it
                and not any_contact
                and min_low > margin
                and t >= (jump_time or 0.0)
                and getattr(controller, "holds_posture_in_flight", False)
                and np.max(np.abs(v[self._joint_v])) < o.ballistic_joint_speed
                and np.max(np.abs(a1[self._joint_v])) < o.ballistic_joint_accel
            ):
                n_skip = self._ballistic_periods(min_low - margin, v, period, n_steps - k)
                if n_skip >= 2:
                    self._fill_ballistic(rec, k, n_skip, q, v, period)
                    q, v = rec.q[k + n_skip].copy(), rec.v[k + n_skip].copy()
                    ballistic_periods += n_skip
                    k += n_skip
                    next_low, next_speed = float(rec.paw_z[k].min()), float(abs(v).max())
                    continue
            # ---- integrate one control period (zero-order hold on tau_cmd)
            if compiled is not None and not projected and min_low == next_low:
                step, n_sub = started  # the same state: the variant the period ran with
            else:
                step, n_sub = self._variant(min_low, v)
            steps[step] += n_sub
            k += 1
            if compiled is not None:
                q, v, next_speed, next_low = compiled.finish(q, v, (step, n_sub), projected)
                continue
            q, v = integrate_period(
                lambda q, v, u=tau_cmd: self._rhs(q, v, u, record=True),
                lambda q, v, u=tau_cmd: self._rhs(q, v, u),
                lambda q, dq: integrate(m, q, dq),
                q, v, a1, step, n_sub, period,
            )  # fmt: skip
        n = k + 1
        traj = self._trajectory(rec, n, controller, full_series)
        traj.metrics["wall_time_s"] = time.perf_counter() - wall0
        traj.metrics["closure_projections"] = self.projections
        traj.metrics["scheme"] = scheme
        traj.metrics["quiet_scheme"] = quiet_scheme
        traj.metrics["flight_scheme"] = flight_scheme
        traj.metrics["integration_steps"] = sum(steps.values())
        traj.metrics["rk4_steps"] = steps["rk4"]
        traj.metrics["rhs_evaluations"] = sum(n * STAGES[name] for name, n in steps.items())
        traj.metrics["control_periods"] = n
        traj.metrics["ballistic_periods"] = ballistic_periods
        return traj

    def _trajectory(self, rec: _Record, n: int, controller, full_series: bool) -> Trajectory:
        from trajopt.sim.events import detect_events, jump_metrics

        series = {
            "tau": rec.tau[:n],
            "contact_force": rec.force[:n],
            "body_position_m": rec.body[:n],
            "body_height_m": rec.body[:n, 2] - self._ground,
            "paw_height_m": rec.paw_z[:n],
            "closure_residual_m": rec.closure[:n],
        }
        if full_series:
            springs = np.zeros((n, len(self.springs)))
            energy = {k: np.zeros(n) for k in ("kinetic_j", "gravity_j", "spring_j", "contact_j")}
            for i in range(n):
                e = self.energies(rec.q[i], rec.v[i])
                for key in energy:
                    energy[key][i] = e[key]
                for j, (spring, f1, f2) in enumerate(self.springs):
                    length = float(
                        np.linalg.norm(
                            self.data.oMf[f1].translation - self.data.oMf[f2].translation
                        )
                    )
                    springs[i, j] = spring_law(length, 0.0, spring, None, np)[1]
            series["spring_force_n"] = springs
            series.update({f"energy_{k}": e for k, e in energy.items()})
            series["energy_total_j"] = sum(energy.values())
        traj = Trajectory(t=rec.t[:n], q=rec.q[:n], v=rec.v[:n], series=series)
        traj.phases = list(getattr(controller, "phases", []))
        traj.events = detect_events(traj, getattr(controller, "jump_time_s", None))
        traj.metrics = jump_metrics(traj, self)
        traj.metadata = provenance(
            self.robot.urdf_text,
            source="trajopt.sim.simulator",
            robot=self.robot.name,
            robot_params=self.robot.parameters or None,
            base=self.robot.base_type,
            gravity_m_s2=self.gravity_m_s2,
            loss_model=self.loss.to_dict(),
            controller=describe(controller),
            actuators=[a.name for a in self.robot.actuators],
            paws=[p.name for p in self.paws],
            base_frame=self.base_frame,
            options=self.options.__dict__,
        )
        traj.metadata["urdf_text"] = self.robot.urdf_text  # the replay rebuilds the robot
        description = self.robot.description_file
        if description is not None:  # a side file says what the URDF text alone does not
            traj.metadata["description_file"] = str(Path(description).resolve())
            traj.metadata["description_form"] = "side file" if self.robot.side_file else "file"
        return traj


def describe(controller) -> dict:
    """A JSON-able description of a controller (its class and dataclass-like settings)."""
    out = {"type": type(controller).__name__}
    settings = getattr(controller, "settings", None)
    if callable(settings):
        out.update(settings())
    return out
