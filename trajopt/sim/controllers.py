"""Controllers for the simulator, all with one interface (see `simulator.Controller`).

Each is called once per control period (500 Hz, zero-order hold) with (t, q, v, contact) and
returns the commanded torque of every actuator (order of `robot.actuators`). The simulator
then applies the motors' physics (peak torque and torque-speed envelope).

* `JointPD`: PD(+I) to fixed joint targets, torque-saturated (standing, statics checks).
* `TorqueReplay`: open-loop replay of a Trajectory's `tau` series (zero-order hold on its grid).
* `FeedforwardPD`: a Trajectory's torques plus PD tracking of its q, v.

The OLYMPUS paper's squat-angle jump controllers (`PaperProtocol`, `MaxEffort`) live in
:mod:`trajopt.sim.paper_controllers`; the generic squat jump of any robot in
:mod:`trajopt.sim.generic_protocols`. Torque limits default to each actuator's
`peak_torque_nm` from the robot description.

Gains (the paper gives none): kp = 85 Nm/rad, kd = 2 Nms/rad, the authors' later simulators.
The paper's protocol is a PID ("PID at 500 Hz"): `PAPER_GAINS` adds ki = 400 Nm/(rad s), an
integral time kp/ki = 0.21 s. Under the static spring and body load a PD squat goes deeper
than commanded; with this integral the squat reaches the commanded angle by the end of the
0.5 s hold (a ramp load of a Nm/s leaves a/ki rad at the end of the 1.3 s squat, which then
decays with kp/ki; tests/test_sim_controllers.py asserts both). On the design grid's corner
designs (l1 0.1-0.3 m, l3 0.15-0.45 m, k 600-1000 N/m) the PID and the PD succeed or fail
alike; none diverges.
Anti-windup: the integral only changes while the command is inside the torque limit (or where
the change moves a saturated command back towards it), and its torque ki * I is clamped to
the torque limit. At the jump command the integral is reset to zero: it held the squat's
static load, which the jump leaves behind, and kept it would act as a bias of that load at
the end of the push and in flight. The push is saturated either way; where it desaturates
just before lift-off the integral acts again. The integrator runs only while a paw touches
the ground (the contact flags the controller gets): a static load to remove exists only in
stance; in flight the integral is zero and the PD part holds the nominal posture exactly
(nothing loads the joints in free fall, the knee spring is slack at nominal).
`integrate_in_flight=True` gives the always-on PID instead: it barely changes the apex and
the paw clearance (tests/test_sim_controllers.py bounds the change), but its slow integral mode keeps
the legs moving through an Earth flight, which disables the simulator's ballistic
fast-forward. `JointPD` and `FeedforwardPD` default to PD (ki = 0).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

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


class JointController:
    """Shared plumbing: actuator indices, saturated PD(+I) law.

    `torque_limit_nm`: one saturation for every actuator, or None for each actuator's
    `peak_torque_nm` from the robot description (known once bound to a simulator).
    The law runs once per control period on a few actuators: it is written on Python floats
    (element by element the same arithmetic as the array form, a fraction of its cost)."""

    def __init__(self, gains: Gains, torque_limit_nm: float | None = None):
        if torque_limit_nm is not None and not (
            torque_limit_nm > 0.0 and math.isfinite(torque_limit_nm)
        ):
            raise ValueError(f"torque_limit_nm must be a positive number, got {torque_limit_nm}")
        self.gains = gains
        self.torque_limit_nm = None if torque_limit_nm is None else float(torque_limit_nm)
        self._iq = self._iv = np.zeros(0, dtype=int)
        self._integral: list[float] = []
        self._limits: list[float] = []
        self._t_last = 0.0

    def _bind(self, sim) -> None:
        acts = sim.robot.actuators
        self._iq = np.array([a.idx_q for a in acts], dtype=int)
        self._iv = np.array([a.idx_v for a in acts], dtype=int)
        self._integral = [0.0] * len(acts)
        lim = self.torque_limit_nm
        self._limits = [a.peak_torque_nm if lim is None else lim for a in acts]
        self._t_last = 0.0
        self.robot = sim.robot

    @property
    def torque_limits_nm(self) -> np.ndarray:
        """The saturation of each actuator (after `reset`)."""
        return np.array(self._limits)

    def _pid(self, t, q, v, q_ref, v_ref, integrate: bool = True) -> np.ndarray:
        """Saturated PID; `integrate=False` holds the integral (its clock restarts).
        `q_ref`, `v_ref`: per actuator (or one number for all)."""
        g = self.gains
        limits = self._limits
        kp, kd, ki = g.kp_nm_per_rad, g.kd_nms_per_rad, g.ki_nm_per_rad_s
        n = len(self._integral)
        q_now, v_now = q[self._iq].tolist(), v[self._iv].tolist()
        err = [r - x for r, x in zip(_floats(q_ref, n), q_now, strict=True)]
        tau = [kp * e + kd * (r - x) for e, r, x in zip(err, _floats(v_ref, n), v_now, strict=True)]
        integral = self._integral
        if ki > 0.0 and integrate:
            dt = t - self._t_last
            for i, e in enumerate(err):
                lim = limits[i]
                bound = lim / ki  # clamp: the integral torque never exceeds the torque limit
                candidate = min(max(integral[i] + e * dt, -bound), bound)
                u = tau[i] + ki * candidate
                # conditional integration (anti-windup): integrate while the command is inside
                # the limit, or where integrating moves a saturated command back towards it
                if abs(u) < lim or e * u < 0.0:
                    integral[i] = candidate
        self._t_last = t
        return np.array(
            [
                min(max(x + ki * i, -lim), lim)
                for x, i, lim in zip(tau, integral, limits, strict=True)
            ]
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


class JointPD(JointController):
    """Hold fixed joint targets `q_target` (full configuration vector) with saturated PD."""

    def __init__(self, q_target, gains: Gains = Gains(), torque_limit_nm: float | None = None):
        super().__init__(gains, torque_limit_nm)
        self.q_target = np.asarray(q_target, dtype=float)

    def reset(self, sim, q0, v0) -> None:
        self._bind(sim)

    def __call__(self, t, q, v, contact) -> np.ndarray:
        return self._pid(t, q, v, self.q_target[self._iq], 0.0)


@dataclass(frozen=True)
class SquatTiming:
    """Times (s) of a squat jump: settle at nominal, squat (a ramp), hold, then jump."""

    settle_s: float = 0.5  # at nominal after the start (paper: not given)
    squat_s: float = 1.3  # paper
    hold_s: float = 0.5  # paper

    @property
    def jump_time_s(self) -> float:
        return self.settle_s + self.squat_s + self.hold_s


class SquatJump(JointController):
    """Squat, hold, then setpoint back to nominal at saturated torque (the paper's protocol
    in joint space, for any robot).

    The actuated joints follow a ramp from `q_nominal` to `q_squat` (one angle per actuator,
    in the order of `robot.actuators`) during the squat, hold it, and at the jump command the
    setpoint steps back to nominal: the PID error saturates every motor, which pushes. PID
    with `PAPER_GAINS` by default; the integral is reset at the jump command and runs only in
    stance unless `integrate_in_flight` (module docstring). Subclasses may compute the
    setpoints otherwise (`setpoints`, `nominal_setpoints`)."""

    def __init__(
        self,
        q_nominal=(),
        q_squat=(),
        torque_limit_nm: float | None = None,
        gains: Gains = PAPER_GAINS,
        timing: SquatTiming = SquatTiming(),
        integrate_in_flight: bool = False,
    ):
        super().__init__(gains, torque_limit_nm)
        self.q_nominal = [float(x) for x in q_nominal]
        self.q_squat = [float(x) for x in q_squat]
        if len(self.q_nominal) != len(self.q_squat):
            raise ValueError(
                f"q_nominal has {len(self.q_nominal)} angles, q_squat {len(self.q_squat)}"
            )
        self.integrate_in_flight = bool(integrate_in_flight)
        self._jumped = False  # the jump command has been given (reset() clears it)
        self.timing = timing
        self.jump_time_s = timing.jump_time_s
        t1 = timing.settle_s
        t2 = t1 + timing.squat_s
        self.phases = [
            ("settle", 0.0, t1),
            ("squat", t1, t2),
            ("hold", t2, timing.jump_time_s),
            ("jump", timing.jump_time_s, math.inf),
        ]

    @property
    def holds_posture_in_flight(self) -> bool:
        """After the jump command the setpoint is constant (nominal). In flight nothing loads
        the joints (free fall), so at rest the PID error is zero, its integral stands still
        and the torque is constant: a flight at rest is rigid-body motion (tested against
        the full integration)."""
        return self._jumped

    def reset(self, sim, q0, v0) -> None:
        self._bind(sim)
        self._jumped = False
        if self.q_nominal and len(self.q_nominal) != len(self._iq):
            raise ValueError(
                f"{len(self.q_nominal)} setpoints for {len(self._iq)} actuators of "
                f"robot {sim.robot.name!r}"
            )

    def nominal_setpoints(self) -> list[float]:
        """The nominal angle of every actuator."""
        return list(self.q_nominal)

    def setpoints(self, t: float) -> tuple[list[float], list[float]]:
        """Setpoint angle and rate of every actuator at time t."""
        tm = self.timing
        n = len(self.q_nominal)
        if t < tm.settle_s or t >= tm.jump_time_s:
            return list(self.q_nominal), [0.0] * n
        s = (t - tm.settle_s) / tm.squat_s
        if s >= 1.0:
            return list(self.q_squat), [0.0] * n
        pairs = list(zip(self.q_nominal, self.q_squat, strict=True))
        return [a + s * (b - a) for a, b in pairs], [(b - a) / tm.squat_s for a, b in pairs]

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
        q_ref, v_ref = self.setpoints(t)
        return self._pid(t, q, v, q_ref, v_ref, integrate=stance or self.integrate_in_flight)

    def settings(self) -> dict:
        return {
            **super().settings(),
            "q_nominal": self.q_nominal,
            "q_squat": self.q_squat,
            "integrate_in_flight": self.integrate_in_flight,
            **asdict(self.timing),
        }


class SquatMaxEffort(SquatJump):
    """The same squat, then full torque towards nominal until lift-off, then hold nominal.

    The squat and the hold use the PID (`PAPER_GAINS` by default); the integral is reset at
    the jump command and the hold after the push starts from zero. "Full torque" is the
    torque limit in the direction of each motor's error to its nominal setpoint at the jump
    command; the motors' torque-speed envelope is applied by the simulator. The push also
    ends if a motor reaches its nominal angle before the contacts leave the ground.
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
        err = np.array(self.nominal_setpoints()) - q[self._iq]
        if self._pushing is None:
            self._sign0 = np.sign(err)
            self._pushing = True
        if not any(contact) or np.any(err * self._sign0 <= 0.0):
            self._pushing = False
            return super().__call__(t, q, v, contact)
        return self.torque_limits_nm * self._sign0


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


class FeedforwardPD(JointController):
    """Trajectory torques plus PD tracking of its actuated q and v (linear interpolation)."""

    def __init__(self, trajectory: Trajectory, gains: Gains = Gains(), torque_limit_nm=None):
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
        lim = self.torque_limits_nm
        return np.clip(self._ff[k] + pd, -lim, lim)
