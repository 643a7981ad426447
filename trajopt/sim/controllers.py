"""Controllers for the simulator, all with one interface (see `simulator.Controller`).

Each is called once per control period (500 Hz, zero-order hold) with (t, q, v, contact) and
returns the commanded torque of every actuator (order of `robot.actuators`). The simulator
then applies the motors' physics (peak torque and torque-speed envelope).

* `JointPD`: PD(+I) to fixed joint targets, torque-saturated (standing, statics checks).
* `PaperProtocol`: the paper's jump: PID to nominal 17.5 deg, squat over 1.3 s, hold 0.5 s,
  setpoint back to nominal with the torque saturated at the chosen limit; in flight the legs
  hold nominal (the same setpoint).
* `MaxEffort`: the same squat, then full torque towards the nominal posture until lift-off,
  then PD hold of nominal.
* `TorqueReplay`: open-loop replay of a Trajectory's `tau` series (zero-order hold on its grid).
* `FeedforwardPD`: a Trajectory's torques plus PD tracking of its q, v.

Gains (the paper gives none): kp = 85 Nm/rad, kd = 2 Nms/rad, the authors' later simulators.
The paper's protocol is a PID ("PID at 500 Hz"): `PAPER_GAINS` adds ki = 400 Nm/(rad s), an
integral time kp/ki = 0.21 s. Under the static spring and body load a PD squat goes deeper
than commanded (92.5 deg for 90, ~126 for 120 at k 435); with this integral the error left at
the end of the 0.5 s hold is below 0.2 deg at 90-120 deg and k 435-870 (a ramp load of
a Nm/s leaves a/ki rad at the end of the 1.3 s squat, which then decays with kp/ki). On the
design grid's corner designs (l1 0.1-0.3 m, l3 0.15-0.45 m, k 600-1000 N/m) the PID and the PD
succeed or fail alike; none diverges.
Anti-windup: the integral only changes while the command is inside the torque limit (or where
the change moves a saturated command back towards it), and its torque ki * I is clamped to
the torque limit. At the jump command the integral is reset to zero: it held the squat's
static load, which the jump leaves behind, and kept it would act as a bias of that load at
the end of the push and in flight. The push is saturated either way; where it desaturates
just before lift-off the integral acts again. The integrator runs only while a paw touches
the ground (the contact flags the controller gets): a static load to remove exists only in
stance; in flight the integral is zero and the PD part holds the nominal posture exactly
(nothing loads the joints in free fall, the knee spring is slack at nominal).
`integrate_in_flight=True` gives the always-on PID instead: it changes the apex by ~0.1 mm and
the paw clearance by ~1 mm (tests/test_sim_controllers.py), but its slow integral mode keeps
the legs moving through an Earth flight, which disables the simulator's ballistic
fast-forward. `JointPD` and `FeedforwardPD` default to PD (ki = 0).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from trajopt.model.convention import MAX_SQUAT_DEG, NOMINAL_THETA_DEG
from trajopt.model.fivebar import FiveBar
from trajopt.trajectory import Trajectory

KP_NM_PER_RAD = 85.0
KD_NMS_PER_RAD = 2.0
KI_NM_PER_RAD_S = 400.0


@dataclass(frozen=True)
class Gains:
    """Joint-space PID gains, the same on every motor."""

    kp_nm_per_rad: float = KP_NM_PER_RAD
    kd_nms_per_rad: float = KD_NMS_PER_RAD
    ki_nm_per_rad_s: float = 0.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not value >= 0.0:
                raise ValueError(f"Gains.{name} must be >= 0, got {value}")


PAPER_GAINS = Gains(ki_nm_per_rad_s=KI_NM_PER_RAD_S)  # the paper protocol's PID


def _floats(x, n: int) -> list[float]:
    """`x` (a scalar or n numbers) as a list of n Python floats."""
    if isinstance(x, np.ndarray):
        return np.broadcast_to(x, (n,)).tolist()
    if isinstance(x, (list, tuple)):
        return [float(e) for e in x]
    return [float(x)] * n


class _JointController:
    """Shared plumbing: actuator indices, saturated PD(+I) law.

    The law runs once per control period on a few actuators: it is written on Python floats
    (element by element the same arithmetic as the array form, a fraction of its cost)."""

    def __init__(self, gains: Gains, torque_limit_nm: float):
        if not (torque_limit_nm > 0.0 and math.isfinite(torque_limit_nm)):
            raise ValueError(f"torque_limit_nm must be a positive number, got {torque_limit_nm}")
        self.gains = gains
        self.torque_limit_nm = float(torque_limit_nm)
        self._iq = self._iv = np.zeros(0, dtype=int)
        self._integral: list[float] = []
        self._t_last = 0.0

    def _bind(self, sim) -> None:
        acts = sim.robot.actuators
        self._iq = np.array([a.idx_q for a in acts], dtype=int)
        self._iv = np.array([a.idx_v for a in acts], dtype=int)
        self._integral = [0.0] * len(acts)
        self._t_last = 0.0
        self.robot = sim.robot

    def _pid(self, t, q, v, q_ref, v_ref, integrate: bool = True) -> np.ndarray:
        """Saturated PID; `integrate=False` holds the integral (its clock restarts).
        `q_ref`, `v_ref`: per actuator (or one number for all)."""
        g = self.gains
        lim = self.torque_limit_nm
        kp, kd, ki = g.kp_nm_per_rad, g.kd_nms_per_rad, g.ki_nm_per_rad_s
        n = len(self._integral)
        q_now, v_now = q[self._iq].tolist(), v[self._iv].tolist()
        err = [r - x for r, x in zip(_floats(q_ref, n), q_now, strict=True)]
        tau = [kp * e + kd * (r - x) for e, r, x in zip(err, _floats(v_ref, n), v_now, strict=True)]
        integral = self._integral
        if ki > 0.0 and integrate:
            bound = lim / ki  # clamp: the integral torque never exceeds the torque limit
            dt = t - self._t_last
            for i, e in enumerate(err):
                candidate = min(max(integral[i] + e * dt, -bound), bound)
                u = tau[i] + ki * candidate
                # conditional integration (anti-windup): integrate while the command is inside
                # the limit, or where integrating moves a saturated command back towards it
                if abs(u) < lim or e * u < 0.0:
                    integral[i] = candidate
        self._t_last = t
        return np.array(
            [min(max(x + ki * i, -lim), lim) for x, i in zip(tau, integral, strict=True)]
        )

    def reset_integral(self, t: float) -> None:
        """Forget the integral (and restart its clock at t)."""
        self._integral = [0.0] * len(self._integral)
        self._t_last = t

    @property
    def integral_torque_nm(self) -> np.ndarray:
        """The integral term's torque ki * I per actuator (diagnostics, tests)."""
        return self.gains.ki_nm_per_rad_s * np.array(self._integral)

    def settings(self) -> dict:
        return {"torque_limit_nm": self.torque_limit_nm, **asdict(self.gains)}


class JointPD(_JointController):
    """Hold fixed joint targets `q_target` (full configuration vector) with saturated PD."""

    def __init__(self, q_target, gains: Gains = Gains(), torque_limit_nm: float = 24.8):
        super().__init__(gains, torque_limit_nm)
        self.q_target = np.asarray(q_target, dtype=float)

    def reset(self, sim, q0, v0) -> None:
        self._bind(sim)

    def __call__(self, t, q, v, contact) -> np.ndarray:
        return self._pid(t, q, v, self.q_target[self._iq], 0.0)


@dataclass(frozen=True)
class JumpTiming:
    """The paper's protocol times (s) and angles (deg)."""

    settle_s: float = 0.5  # at nominal after the start (paper: not given)
    squat_s: float = 1.3  # paper
    hold_s: float = 0.5  # paper
    nominal_deg: float = NOMINAL_THETA_DEG

    @property
    def jump_time_s(self) -> float:
        return self.settle_s + self.squat_s + self.hold_s


def check_squat_deg(squat_deg: float, nominal_deg: float = NOMINAL_THETA_DEG) -> None:
    if not (nominal_deg < squat_deg <= MAX_SQUAT_DEG):
        raise ValueError(
            f"squat angle must be in ({nominal_deg:g}, {MAX_SQUAT_DEG:g}] deg, got {squat_deg}"
        )


class LegSetpoints:
    """Motor setpoints (q_front, q_rear) of a 5-bar leg for a squat angle theta.

    Vertical (`forward_deg` = 0): the paper's symmetric opening, q_front = -theta, q_rear =
    +theta. Forward jump: both thighs are rotated backwards by the same angle phi(theta),
    q_front = -theta + phi, q_rear = theta + phi, with phi chosen so that the paw sits on the
    line `forward_deg` behind the vertical through the body reference; squatting and extending
    then move the paw along that line, and the leg pushes the body along it. (Keeping the
    vertical pose's leg length on the tilted line is not possible: at nominal the front chain
    would need 0.488 m of its 0.48 m reach.) phi is solved on a grid and interpolated.
    """

    def __init__(self, leg: dict, forward_deg: float = 0.0):
        self.geometry = FiveBar.from_leg(leg)
        self.forward_rad = math.radians(forward_deg)
        if forward_deg != 0.0:
            grid = np.radians(np.linspace(NOMINAL_THETA_DEG - 5.0, MAX_SQUAT_DEG + 15.0, 251))
            self._grid = grid
            self._phi = np.array([self._solve_phi(th) for th in grid])

    def _paw_angle(self, theta: float, phi: float) -> float:
        px, pz = self.geometry.paw(-theta + phi, theta + phi)
        return math.atan2(-float(px), -float(pz))  # > 0: paw behind the body reference

    def _solve_phi(self, theta: float) -> float:
        from scipy.optimize import brentq

        f = lambda phi: self._paw_angle(theta, phi) - self.forward_rad  # noqa: E731
        return brentq(f, -0.2, 3.0 * self.forward_rad + 0.3, xtol=1e-12)

    def __call__(self, theta_rad: float) -> tuple[float, float]:
        if self.forward_rad == 0.0:
            return -theta_rad, theta_rad
        phi = float(np.interp(theta_rad, self._grid, self._phi))
        return -theta_rad + phi, theta_rad + phi


class PaperProtocol(_JointController):
    """The paper's jump: squat, hold, then setpoint back to nominal at saturated torque.

    PID with `PAPER_GAINS` by default; the integral is reset at the jump command and runs
    only in stance unless `integrate_in_flight` (module docstring)."""

    def __init__(
        self,
        torque_limit_nm: float,
        squat_deg: float,
        gains: Gains = PAPER_GAINS,
        timing: JumpTiming = JumpTiming(),
        forward_deg: float = 0.0,
        integrate_in_flight: bool = False,
    ):
        super().__init__(gains, torque_limit_nm)
        check_squat_deg(squat_deg, timing.nominal_deg)
        self.integrate_in_flight = bool(integrate_in_flight)
        self._jumped = False  # the jump command has been given (reset() clears it)
        if not (0.0 <= forward_deg < 60.0):
            raise ValueError(f"forward_deg must be in [0, 60) deg, got {forward_deg}")
        self.squat_deg = float(squat_deg)
        self.timing = timing
        self.forward_deg = float(forward_deg)
        self.jump_time_s = timing.jump_time_s
        tm = timing
        t1 = tm.settle_s
        t2 = t1 + tm.squat_s
        self.phases = [
            ("settle", 0.0, t1),
            ("squat", t1, t2),
            ("hold", t2, tm.jump_time_s),
            ("jump", tm.jump_time_s, math.inf),
        ]

    @property
    def holds_posture_in_flight(self) -> bool:
        """After the jump command the setpoint is constant (nominal). In flight nothing loads
        the joints (free fall, the knee spring slack at nominal), so at rest the PID error is
        zero, its integral stands still and the torque is constant: a flight at rest is
        rigid-body motion (tested against the full integration)."""
        return self._jumped

    def reset(self, sim, q0, v0) -> None:
        self._bind(sim)
        self._jumped = False
        self._legs = [
            (
                LegSetpoints(leg, self.forward_deg),
                self.robot.idx_q(leg["motor_front"]),
                self.robot.idx_q(leg["motor_rear"]),
            )
            for leg in self.robot.legs
        ]
        slot = {int(i): k for k, i in enumerate(self._iq)}
        self._leg_slots = [(setpoints, slot[f], slot[r]) for setpoints, f, r in self._legs]

    def theta_ref(self, t: float) -> tuple[float, float]:
        """Squat-angle setpoint (rad) and its rate (rad/s) at time t."""
        tm = self.timing
        nominal, squat = math.radians(tm.nominal_deg), math.radians(self.squat_deg)
        if t < tm.settle_s or t >= tm.jump_time_s:
            return nominal, 0.0
        s = (t - tm.settle_s) / tm.squat_s
        if s >= 1.0:
            return squat, 0.0
        rate = (squat - nominal) / tm.squat_s
        return nominal + s * (squat - nominal), rate

    def _refs(self, theta: float, rate: float) -> tuple[list[float], list[float]]:
        """Motor setpoints and their rates (per actuator) for squat angle theta and its rate."""
        n = len(self._iq)
        q_ref = [0.0] * n
        v_ref = [0.0] * n
        h = 1e-4
        for setpoints, front_slot, rear_slot in self._leg_slots:
            front, rear = setpoints(theta)
            q_ref[front_slot], q_ref[rear_slot] = float(front), float(rear)
            if rate != 0.0:
                f2, r2 = setpoints(theta + h)
                v_ref[front_slot] = float((f2 - front) / h * rate)
                v_ref[rear_slot] = float((r2 - rear) / h * rate)
        return q_ref, v_ref

    def _jump_command(self, t: float) -> None:
        """Called every period; at the first period at or after the jump command it resets
        the integral (see the module docstring)."""
        if not self._jumped and t >= self.jump_time_s:
            self._jumped = True
            self.reset_integral(t)

    def __call__(self, t, q, v, contact) -> np.ndarray:
        self._jump_command(t)
        stance = any(contact)
        if not (stance or self.integrate_in_flight):
            self.reset_integral(t)  # airborne: no static load, the integral is zero
        theta, rate = self.theta_ref(t)
        q_ref, v_ref = self._refs(theta, rate)
        return self._pid(t, q, v, q_ref, v_ref, integrate=stance or self.integrate_in_flight)

    def settings(self) -> dict:
        return {
            **super().settings(),
            "squat_deg": self.squat_deg,
            "forward_deg": self.forward_deg,
            "integrate_in_flight": self.integrate_in_flight,
            **asdict(self.timing),
        }


class MaxEffort(PaperProtocol):
    """Paper squat, then full torque towards nominal until lift-off, then hold nominal.

    The squat and the hold use the paper protocol's PID (`PAPER_GAINS` by default); the
    integral is reset at the jump command and the hold after the push starts from zero.

    "Full torque" is the torque limit in the direction that extends the leg (the sign of each
    motor's error to the nominal setpoint at the jump command); the motors' torque-speed
    envelope is applied by the simulator. The push also ends if a motor reaches its nominal
    angle before the paws leave the ground.
    """

    def reset(self, sim, q0, v0) -> None:
        super().reset(sim, q0, v0)
        self._pushing: bool | None = None  # None: jump command not yet given

    @property
    def holds_posture_in_flight(self) -> bool:
        return self._pushing is False

    def __call__(self, t, q, v, contact) -> np.ndarray:
        if t < self.jump_time_s or self._pushing is False:
            return super().__call__(t, q, v, contact)
        self._jump_command(t)
        self._t_last = t  # the integral restarts (from zero) when the PID hold takes over
        q_nom, _ = self._refs(math.radians(self.timing.nominal_deg), 0.0)
        err = np.array(q_nom) - q[self._iq]
        if self._pushing is None:
            self._sign0 = np.sign(err)
            self._pushing = True
        if not any(contact) or np.any(err * self._sign0 <= 0.0):
            self._pushing = False
            return super().__call__(t, q, v, contact)
        return self.torque_limit_nm * self._sign0


def _actuated_columns(traj: Trajectory, key: str, sim) -> np.ndarray:
    arr = np.asarray(traj.series[key], dtype=float)
    n_act = len(sim.robot.actuators)
    if arr.ndim != 2:
        raise ValueError(f"trajectory series {key!r} must be 2-D, got shape {arr.shape}")
    if arr.shape[1] == n_act:
        return arr
    if arr.shape[1] == sim.model.nv:
        return arr[:, sim.actuated_v]
    raise ValueError(
        f"trajectory series {key!r} has {arr.shape[1]} columns; expected {n_act} (actuators) "
        f"or {sim.model.nv} (nv)"
    )


class TorqueReplay:
    """Open-loop torques from a Trajectory's `tau` series, zero-order hold on its time grid."""

    def __init__(self, trajectory: Trajectory, time_offset_s: float = 0.0):
        if "tau" not in trajectory.series:
            raise ValueError("trajectory has no 'tau' series to replay")
        self.trajectory = trajectory
        self.time_offset_s = float(time_offset_s)

    def reset(self, sim, q0, v0) -> None:
        self._tau = _actuated_columns(self.trajectory, "tau", sim)
        self._t = self.trajectory.t

    def __call__(self, t, q, v, contact) -> np.ndarray:
        k = int(np.searchsorted(self._t, t - self.time_offset_s + 1e-12, side="right")) - 1
        return self._tau[min(max(k, 0), len(self._t) - 1)]

    def settings(self) -> dict:
        return {"time_offset_s": self.time_offset_s, "samples": len(self.trajectory)}


class FeedforwardPD(_JointController):
    """Trajectory torques plus PD tracking of its actuated q and v (linear interpolation)."""

    def __init__(self, trajectory: Trajectory, gains: Gains = Gains(), torque_limit_nm=24.8):
        super().__init__(gains, torque_limit_nm)
        self.trajectory = trajectory

    def reset(self, sim, q0, v0) -> None:
        self._bind(sim)
        tr = self.trajectory
        if tr.q.shape[1] != sim.model.nq:
            raise ValueError(
                f"reference q has {tr.q.shape[1]} columns, the robot nq={sim.model.nq}"
            )
        self._ff = (
            _actuated_columns(tr, "tau", sim)
            if "tau" in tr.series
            else np.zeros((len(tr), len(self._iq)))
        )
        self._qr, self._vr = tr.q[:, self._iq], tr.v[:, self._iv]

    def __call__(self, t, q, v, contact) -> np.ndarray:
        tr = self.trajectory
        k = min(max(int(np.searchsorted(tr.t, t, side="right")) - 1, 0), len(tr) - 1)
        q_ref = np.array([np.interp(t, tr.t, self._qr[:, j]) for j in range(self._qr.shape[1])])
        v_ref = np.array([np.interp(t, tr.t, self._vr[:, j]) for j in range(self._vr.shape[1])])
        pd = self._pid(t, q, v, q_ref, v_ref)
        lim = self.torque_limit_nm
        return np.clip(self._ff[k] + pd, -lim, lim)
