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
from trajopt.sim.controllers import (
    PAPER_GAINS,
    Gains,
    JointController,
    SquatJump,
    SquatMaxEffort,
    SquatTiming,
)


@dataclass(frozen=True)
class JumpTiming(SquatTiming):
    """The paper's protocol times (s) and angles (deg)."""

    nominal_deg: float = NOMINAL_THETA_DEG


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


class PaperProtocol(SquatJump):
    """The paper's jump: squat, hold, then setpoint back to nominal at saturated torque.

    The generic `SquatJump` with the setpoints of the squat angle theta of every 5-bar leg
    (`LegSetpoints`). PID with `PAPER_GAINS` by default; the integral is reset at the jump
    command and runs only in stance unless `integrate_in_flight` (see
    :mod:`trajopt.sim.controllers`)."""

    def __init__(
        self,
        torque_limit_nm: float,
        squat_deg: float,
        gains: Gains = PAPER_GAINS,
        timing: JumpTiming = JumpTiming(),
        forward_deg: float = 0.0,
        integrate_in_flight: bool = False,
    ):
        if torque_limit_nm is None:
            raise ValueError("torque_limit_nm must be a positive number, got None")
        super().__init__(
            torque_limit_nm=torque_limit_nm,
            gains=gains,
            timing=timing,
            integrate_in_flight=integrate_in_flight,
        )
        check_squat_deg(squat_deg, timing.nominal_deg)
        if not (0.0 <= forward_deg < 60.0):
            raise ValueError(f"forward_deg must be in [0, 60) deg, got {forward_deg}")
        self.squat_deg = float(squat_deg)
        self.forward_deg = float(forward_deg)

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

    def setpoints(self, t: float) -> tuple[list[float], list[float]]:
        return self._refs(*self.theta_ref(t))

    def nominal_setpoints(self) -> list[float]:
        return self._refs(math.radians(self.timing.nominal_deg), 0.0)[0]

    def settings(self) -> dict:
        return {
            **JointController.settings(self),
            "squat_deg": self.squat_deg,
            "forward_deg": self.forward_deg,
            "integrate_in_flight": self.integrate_in_flight,
            **asdict(self.timing),
        }


class MaxEffort(SquatMaxEffort, PaperProtocol):
    """Paper squat, then full torque towards nominal until lift-off, then hold nominal
    (`SquatMaxEffort` on the paper's squat-angle setpoints)."""
