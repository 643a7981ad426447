"""The OLYMPUS paper's jump controllers: its squat-angle protocol and the max-effort push.

OLYMPUS-specific (the squat angle theta of a 5-bar leg, the paper's nominal 17.5 deg and its
timing): generic code uses :mod:`trajopt.sim.generic_protocols` instead. The PID law, its
anti-windup and its gains are those of :mod:`trajopt.sim.controllers` (see its docstring).

* `PaperProtocol`: the paper's jump: PID to nominal 17.5 deg, squat over 1.3 s, hold 0.5 s,
  setpoint back to nominal with the torque saturated at the chosen limit; in flight the legs
  hold nominal (the same setpoint).
* `MaxEffort`: the same squat, then full torque towards the nominal posture until lift-off,
  then PD hold of nominal.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from trajopt.model.convention import MAX_SQUAT_DEG, NOMINAL_THETA_DEG
from trajopt.model.fivebar import FiveBar
from trajopt.sim.controllers import PAPER_GAINS, Gains, JointController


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


class PaperProtocol(JointController):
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
        return self.torque_limits_nm * self._sign0
