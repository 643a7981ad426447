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
    from trajopt.ocp.sequence.effort_terms import COPPER_FACTOR

    h = np.diff(ph.t)
    v_mid = 0.5 * (ph.v[:-1] + ph.v[1:])
    total = 0.0
    for i, act in enumerate(fns.actuators):
        power = ph.tau[:, i] * v_mid[:, act.idx_v]
        if act.torque_constant_nm_per_a is not None and act.phase_resistance_ohm is not None:
            power = power + COPPER_FACTOR * act.phase_resistance_ohm * (ph.tau[:, i] / act.torque_constant_nm_per_a) ** 2
        total += float(np.sum(h * np.maximum(power, 0.0)))
    return total


def total_electrical_energy_j(result, fns: ContactFunctions | None = None) -> float:
    """Battery energy (J) of every phase of a `SequenceResult` (exact: no smoothing)."""
    if fns is None:
        p = result.problem
        fns = ContactFunctions(p.robot, p.gravity_m_s2, p.losses)
    return sum(electrical_energy_j(fns, ph) for ph in result.phases)


def spring_energy_j(fns: ContactFunctions, q: np.ndarray) -> float:
    """Elastic energy (J) of every spring at q (the exact tension-only law)."""
    from trajopt.dynamics.forces import spring_energy_numeric

    data = fns.model.createData()
    return sum(spring_energy_numeric(fns.model, data, q, s) for s in fns.robot.springs)


def hop_phases(result) -> list[list]:
    """The solved phases of each hop of a `hops` problem (phases named *_1, *_2, ...)."""
    out, i = [], 1
    while any(ph.name.endswith(f"_{i}") for ph in result.phases):
        out.append([ph for ph in result.phases if ph.name.endswith(f"_{i}")])
        i += 1
    return out


def hop_report(result, fns: ContactFunctions | None = None) -> list[dict]:
    """Per hop of a `hops` problem: its apex, motor work, losses, electrical energy (exact,
    no smoothing), the kinetic energy its touchdown impact took (hop 2 on: the touchdown that
    starts its stance), the energy balance over its phases (`energy_residue_j`: energy gained
    - motor work - losses; relative: of the motor work), and its springs' energy: stored in
    its stance (the largest less the value at its start: the touchdown, or rest for hop 1),
    returned in its push (the largest less the value at take-off), the returned fraction of
    the stored, and the springs' share of the push (returned / (returned + the stance's
    motor work))."""
    if fns is None:
        p = result.problem
        fns = ContactFunctions(p.robot, p.gravity_m_s2, p.losses)
    audit = energy_audit(result, fns)
    hops = []
    for i, phases in enumerate(hop_phases(result), start=1):
        stance = [ph for ph in phases if ph.contacts]
        energy = [spring_energy_j(fns, q) for ph in stance for q in ph.q]
        works = [phase_work(fns, ph) for ph in phases]
        stance_work = sum(phase_work(fns, ph)[0] for ph in stance)
        motor = sum(w[0] for w in works)
        residue = sum(audit.phase_residues_j[ph.name] for ph in phases)
        first = phases[0]
        impact = 0.0
        if first.v_minus is not None:
            impact = float(fns.kinetic_energy(first.q[0], first.v[0])) - float(fns.kinetic_energy(first.q[0], first.v_minus))
        stored = max(energy) - energy[0]
        returned = max(energy) - energy[-1]
        hops.append(
            {
                "hop": i,
                "apex_body_height_m": result.terms.get(f"apex_{i}"),
                "motor_work_j": motor,
                "loss_work_j": sum(w[1] for w in works),
                "electrical_energy_j": sum(electrical_energy_j(fns, ph) for ph in phases),
                "impact_j": impact,
                "energy_residue_j": residue,
                "energy_residue_relative": abs(residue) / max(abs(motor), 1e-12),
                "spring_energy_stored_j": stored,
                "spring_energy_returned_j": returned,
                "spring_returned_fraction": returned / stored if stored > 1e-9 else float("nan"),
                "spring_share_of_push": returned / (returned + stance_work) if returned + stance_work > 1e-9 else float("nan"),
                "stance_s": float(stance[-1].t[-1] - stance[0].t[0]),
                "takeoff_time_s": float(stance[-1].t[-1]),
                "touchdown_time_s": float(phases[-1].t[-1]),
            }
        )
    return hops


def landing_report(result, fns: ContactFunctions | None = None) -> dict:
    """Motor work and electrical energy (J) of the phases after the last hop (the landing to
    rest), which no hop's figures include."""
    if fns is None:
        p = result.problem
        fns = ContactFunctions(p.robot, p.gravity_m_s2, p.losses)
    in_hops = {ph.name for phases in hop_phases(result) for ph in phases}
    rest = [ph for ph in result.phases if ph.name not in in_hops]
    return {
        "landing_motor_work_j": sum(phase_work(fns, ph)[0] for ph in rest),
        "landing_electrical_energy_j": sum(electrical_energy_j(fns, ph) for ph in rest),
    }


def wall_clearance_m(robot, q: np.ndarray, distance_m: float, height_m: float, width_m: float,
                     heading_deg: float = 0.0) -> float:
    """Smallest height (m) of a contact sphere's bottom over a wall `height_m` high whose
    centre is `distance_m` ahead of the body's start (along `heading_deg`) and `width_m`
    thick, over the configurations `q` (a trajectory's samples): the `clearance` term's
    measure (a sphere counts while its centre is over the wall), without its smoothed edges.
    Infinite when no sample has a contact over the wall."""
    import pinocchio as pin

    model, data = robot.model, robot.model.createData()
    psi = np.radians(heading_deg)
    d = np.array([np.cos(psi), np.sin(psi), 0.0])
    pin.framesForwardKinematics(model, data, q[0])
    start = d @ data.oMf[robot.base_frame_id].translation
    best = np.inf
    for qk in q:
        pin.framesForwardKinematics(model, data, qk)
        for c in robot.contacts:
            p = data.oMf[c.frame_id].translation
            if abs(d @ p - start - distance_m) <= 0.5 * width_m:
                best = min(best, p[2] - c.radius_m - height_m)
    return float(best)
