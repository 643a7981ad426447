"""Built-in terms of effort: motor and electrical energy, torque and acceleration regularisers,
contact forces (registered in `terms.BUILTIN_TERMS`)."""

from __future__ import annotations

import casadi as ca

from trajopt.ocp.sequence.terms import Term, phases_of, register_term
from trajopt.ocp.sequence.transcription import PhaseVariables, SequenceTranscription

COPPER_FACTOR = 1.5  # 3-phase PMSM, amplitude-invariant dq currents: P_cu = 1.5 R I_q^2


def _powers(tr: SequenceTranscription, ph: PhaseVariables) -> ca.MX:
    """Mechanical power tau_i w_i (W) of each actuator over each interval (na x N)."""
    idx = [a.idx_v for a in tr.fns.actuators]
    return ph.tau * ph.v_mid[idx, :]


POWER_SMOOTHING_W = 0.1  # default `smoothing_w` of the positive-power terms


def smooth_positive(x, eps: float = 1e-3):
    """max(x, 0), smoothed over eps (same units as x): above max(x, 0) by at most eps / 2
    (at x = 0), by ~eps^2 / (4 |x|) away from it."""
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


def _smoothing(term: Term) -> float:
    """The positive-power terms' smoothing (W, params `smoothing_w`). 0.1 W: with 1e-3 W the
    kink at every sign change of a motor's power stalled IPOPT on the hops and on a
    least-energy vertical jump (0.01 W too, from the 0.1 W optimum), while 0.1 W adds at most
    0.05 W per motor; the audit reports the exact (unsmoothed) energy beside it."""
    eps = float(term.params.get("smoothing_w", POWER_SMOOTHING_W))
    if not eps > 0.0:
        raise ValueError(f"term {term.name!r}: smoothing_w must be > 0 W, got {eps}")
    return eps


@register_term("motor_energy", "positive mechanical work of the motors (J)")
def motor_energy(tr: SequenceTranscription, term: Term) -> ca.MX:
    eps = _smoothing(term)
    return sum(ph.step * ca.sum2(ca.sum1(smooth_positive(_powers(tr, ph), eps))) for ph in phases_of(tr, term))


def copper_power(tr: SequenceTranscription, ph: PhaseVariables) -> ca.MX:
    """Copper losses 1.5 R (tau / k_t)^2 (W) of each actuator over each interval."""
    rows = []
    for i, act in enumerate(tr.fns.actuators):
        if act.torque_constant_nm_per_a is None or act.phase_resistance_ohm is None:
            raise ValueError(
                f"actuator {act.name!r} has no torque_constant_nm_per_a / phase_resistance_ohm: "
                "electrical energy needs both"
            )
        current = ph.tau[i, :] / act.torque_constant_nm_per_a
        rows.append(COPPER_FACTOR * act.phase_resistance_ohm * current**2)
    return ca.vertcat(*rows)


@register_term("copper_energy", "copper losses (J) of the motors: 1.5 R (tau / k_t)^2 over time")
def copper_energy(tr: SequenceTranscription, term: Term) -> ca.MX:
    """Smooth (a sum of squares): the seed cost of the energy problems (`SequenceProblem.seed_costs`)."""
    return sum(ph.step * ca.sum2(ca.sum1(copper_power(tr, ph))) for ph in phases_of(tr, term))


@register_term("electrical_energy", "battery energy (J): motor power plus copper losses, no regeneration")
def electrical_energy(tr: SequenceTranscription, term: Term) -> ca.MX:
    total, eps = 0, _smoothing(term)
    for ph in phases_of(tr, term):
        power = _powers(tr, ph) + copper_power(tr, ph)
        total = total + ph.step * ca.sum2(ca.sum1(smooth_positive(power, eps)))
    return total


@register_term("torque_rate", "mean squared torque change per knot, relative to the limit")
def torque_rate(tr: SequenceTranscription, term: Term) -> ca.MX:
    bound = ca.DM(tr.torque_bounds)
    total, count = 0, 0
    for ph in phases_of(tr, term):
        d = (ph.tau[:, 1:] - ph.tau[:, :-1]) / ca.repmat(bound, 1, ph.knots - 1)
        total = total + ca.sumsqr(d)
        count += d.numel()
    return total / max(count, 1)


@register_term(
    "joint_acceleration",
    "integral over time of the squared accelerations ((rad/s^2)^2 s) of the non-base joints",
)
def joint_acceleration(tr: SequenceTranscription, term: Term) -> ca.MX:
    """A smoothness regulariser: the implicit midpoint rule's knot velocities can alternate
    from knot to knot while its positions stay smooth (an odd-even mode, free in a cost that
    only sees the intervals' mean velocities); an energy-optimal bound's legs swung at +-5
    rad/s knot to knot, which no replay follows."""
    joints = list(range(tr.fns.base_nv, tr.fns.nv))
    total = 0
    for ph in phases_of(tr, term):
        dv = ph.v[joints, 1:] - ph.v[joints, :-1]
        total = total + ca.sumsqr(dv) / ph.step
    return total


@register_term("peak_contact_force", "largest normal contact force (N) in the phase (default: all)")
def peak_contact_force(tr: SequenceTranscription, term: Term) -> ca.MX:
    peak = tr.opti.variable()
    tr.opti.set_initial(peak, tr.fns.weight_n)
    for ph in phases_of(tr, term):
        if ph.spec.contacts:
            fz = tr.fns.weight_n * ph.force[2::3, :]
            tr.opti.subject_to(ca.vec(fz) <= peak)
    return peak


@register_term(
    "contact_load",
    "smallest normal force of a stance contact over its equal share of the weight (default: "
    "the quasi-static squats, phases named squat*)",
)
def contact_load(tr: SequenceTranscription, term: Term) -> ca.MX:
    """With a lower bound, no stance contact rests on the ground carrying (almost) nothing: an
    unloaded paw is a contact the rigid OCP may keep but a compliant ground lets go of. Not in
    the push, whose forces must reach zero at lift-off."""
    phases = phases_of(tr, term) if term.phase is not None else [
        ph for ph in tr.phases if ph.spec.name.startswith("squat")
    ]
    phases = [ph for ph in phases if ph.spec.contacts]
    if not phases:
        raise ValueError("contact_load needs a stance phase (by default those named squat*)")
    rows = []
    for ph in phases:
        share = 1.0 / len(ph.spec.contacts)  # forces are in units of the weight
        rows.append(ca.vec(ph.force[2::3, :]) / share)
    return ca.vertcat(*rows)
