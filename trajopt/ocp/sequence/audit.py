"""The energy balance of a solved sequence: motor work - losses + impacts = energy gained.

Computed on the solution's knots with the scheme's own quantities (midpoint velocities over
each interval), so a transcription that let constraint forces do work, or a discretisation
the optimiser exploits, shows up as a residue.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trajopt.ocp.sequence.functions import ContactFunctions


@dataclass(frozen=True)
class EnergyAudit:
    motor_work_j: float  # sum over intervals of h tau . w_mid
    loss_work_j: float  # joint friction and damping (<= 0)
    impact_j: float  # kinetic energy change at plastic touchdowns (<= 0)
    energy_change_j: float  # kinetic + gravity + spring, end - start
    residue_j: float  # energy_change - (motor + loss + impact)
    phase_residues_j: dict[str, float]  # the same balance within each phase

    @property
    def relative_residue(self) -> float:
        return abs(self.residue_j) / max(abs(self.motor_work_j), 1e-12)

    def as_dict(self) -> dict[str, float]:
        return {
            "motor_work_j": self.motor_work_j,
            "loss_work_j": self.loss_work_j,
            "impact_j": self.impact_j,
            "energy_change_j": self.energy_change_j,
            "energy_residue_j": self.residue_j,
            "energy_residue_relative": self.relative_residue,
            "phase_energy_residues_j": dict(self.phase_residues_j),
        }


def phase_work(fns: ContactFunctions, ph) -> tuple[float, float]:
    """(motor work, loss work) in J of one solved phase."""
    h = np.diff(ph.t)
    v_mid = 0.5 * (ph.v[:-1] + ph.v[1:])
    idx = [a.idx_v for a in fns.actuators]
    motor = float(np.sum(h * np.sum(ph.tau * v_mid[:, idx], axis=1)))
    loss = np.asarray(fns.loss_force.map(len(h))(v_mid.T)).T
    return motor, float(np.sum(h * np.sum(loss * v_mid, axis=1)))


def energy_audit(result, fns: ContactFunctions | None = None) -> EnergyAudit:
    """The audit of a `SequenceResult` (its own functions rebuilt when not given)."""
    if fns is None:
        p = result.problem
        fns = ContactFunctions(p.robot, p.gravity_m_s2, p.losses)
    motor = loss = impact = 0.0
    residues = {}
    for ph in result.phases:
        m, lw = phase_work(fns, ph)
        motor, loss = motor + m, loss + lw
        gained = float(fns.energy(ph.q[-1], ph.v[-1])) - float(fns.energy(ph.q[0], ph.v[0]))
        residues[ph.name] = gained - m - lw
        if ph.v_minus is not None:
            q = ph.q[0]
            impact += float(fns.kinetic_energy(q, ph.v[0])) - float(fns.kinetic_energy(q, ph.v_minus))
    first, last = result.phases[0], result.phases[-1]
    change = float(fns.energy(last.q[-1], last.v[-1])) - float(fns.energy(first.q[0], first.v[0]))
    return EnergyAudit(motor, loss, impact, change, change - (motor + loss + impact), residues)
