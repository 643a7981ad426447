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


def electrical_energy_j(fns: ContactFunctions, ph) -> float:
    """Battery energy (J) of one solved phase: per motor max(0, tau w + copper losses), no
    regeneration; copper losses 1.5 R (tau / k_t)^2 where the actuator states its constants."""
    from trajopt.ocp.sequence.terms import COPPER_FACTOR

    h = np.diff(ph.t)
    v_mid = 0.5 * (ph.v[:-1] + ph.v[1:])
    total = 0.0
    for i, act in enumerate(fns.actuators):
        power = ph.tau[:, i] * v_mid[:, act.idx_v]
        if act.torque_constant_nm_per_a is not None and act.phase_resistance_ohm is not None:
            power = power + COPPER_FACTOR * act.phase_resistance_ohm * (ph.tau[:, i] / act.torque_constant_nm_per_a) ** 2
        total += float(np.sum(h * np.maximum(power, 0.0)))
    return total


def spring_energy_j(fns: ContactFunctions, q: np.ndarray) -> float:
    """Elastic energy (J) of every spring at q (the exact tension-only law)."""
    from trajopt.dynamics.forces import spring_energy_numeric

    data = fns.model.createData()
    return sum(spring_energy_numeric(fns.model, data, q, s) for s in fns.robot.springs)


def hop_report(result, fns: ContactFunctions | None = None) -> list[dict]:
    """Per hop of a `hops` problem (phases named *_1, *_2, ...): apex, motor work, electrical
    energy, and the springs' energy stored in its stance (from the touchdown, or from rest
    for the first hop, to its largest) and returned in its push (from the largest to the
    take-off)."""
    if fns is None:
        p = result.problem
        fns = ContactFunctions(p.robot, p.gravity_m_s2, p.losses)
    hops = []
    i = 1
    while any(ph.name.endswith(f"_{i}") for ph in result.phases):
        phases = [ph for ph in result.phases if ph.name.endswith(f"_{i}")]
        stance = [ph for ph in phases if ph.contacts]
        energy = [spring_energy_j(fns, q) for ph in stance for q in ph.q]
        works = [phase_work(fns, ph) for ph in phases]
        hops.append(
            {
                "hop": i,
                "apex_body_height_m": result.terms.get(f"apex_{i}"),
                "motor_work_j": sum(w[0] for w in works),
                "loss_work_j": sum(w[1] for w in works),
                "electrical_energy_j": sum(electrical_energy_j(fns, ph) for ph in phases),
                "spring_energy_stored_j": max(energy) - energy[0],
                "spring_energy_returned_j": max(energy) - energy[-1],
                "takeoff_time_s": float(stance[-1].t[-1]),
                "touchdown_time_s": float(phases[-1].t[-1]),
            }
        )
        i += 1
    return hops
