"""TVLQR along a reference whose contacts switch: free-flyer bases, several paws pinned in 3D.

The generalisation of :mod:`trajopt.sim.lqr` (its linearisation, zero-order-hold
discretisation, Gauss's-principle pinned stance and affine Riccati recursion are reused as
they are) to the contact-sequence OCP's robots:

* `ContactChart`: the tangent coordinates of the closures and of any set of paws pinned to
  the ground in x, y and z. The passive loop joints are dependent as in `ClosureChart`; each
  pinned paw adds three dependent coordinates, chosen among the non-base joints by a
  column-pivoted QR of the paws' Jacobian on the closures' tangent space (for a 5-bar leg:
  its hip and motors), so that the base (a free flyer's six coordinates) stays independent
  whatever the number of paws. The chart's independent coordinates are the base and the legs
  of the unpinned paws; ``dq = pin.difference(q_ref, q)`` on them (the free flyer's SE(3)
  logarithm), ``d(dq)/dt = dv`` to first order (the ad(v_ref) coupling of the base's
  rotation, a few percent over a 2 ms period at the push's body rates, is neglected).
* `ContactReference`: the reference on the control grid with the paws pinned at each step
  (those the OCP's phase puts on the ground and loads above a threshold: a paw the OCP
  leaves unloaded would need a pull the ground cannot give).
* `SwitchingTvlqr`: one chart per segment of constant pinned set (its partition chosen at the
  segment's first state); at a switch the state maps through the earlier chart's basis,
  z' = N(q)[independent'] z, so the Riccati recursion runs on A_k of n_k+1 x n_k. The terminal
  cost (the end of the reference: a lift-off) adds the centroidal momentum: the take-off COM
  velocity sets the flight's parabola, the angular momentum its attitude at touchdown.
  The linearisation sees only the pinned paws' contacts (an unpinned paw at zero
  penetration sits on the contact law's kink); after the reference the controller hands over
  to `after` (the OCP's flight replay).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import asdict, dataclass
from functools import partial

import numpy as np
import pinocchio as pin
from scipy.linalg import qr

from trajopt.model.closure import closure_terms, passive_joints
from trajopt.model.robot import RobotModel
from trajopt.sim.base import base_coordinates
from trajopt.sim.lqr import (
    LWA,
    ClosureChart,
    LqrWeights,
    PinnedDynamics,
    coordinate_kinds,
    discretise,
    linearise,
    require_positive,
    riccati_gains,
)
from trajopt.sim.simulator import SimulationError

BASE_LAST = 1e-3  # column scale of the base coordinates in the dependent-coordinate pivoting


class ContactChart(ClosureChart):
    """Tangent coordinates of the closures and of the paws `pinned_paws` (frame ids) pinned
    in x, y, z, any base (module docstring), less the rows that constrain nothing new
    (`paw_pairs` keeps the others); the dependent coordinates are chosen at `q`."""

    def __init__(self, robot: RobotModel, pinned_paws: tuple[int, ...], q: np.ndarray):
        self.robot = robot
        self.pinned_paws = tuple(pinned_paws)
        self._data = robot.model.createData()
        self.paw_pairs: list[tuple[int, int]] = []  # (paw index, world axis) of each pinned row
        dependent = []
        for j in passive_joints(robot):
            jm = robot.model.joints[j]
            dependent.extend(range(jm.idx_v, jm.idx_v + jm.nv))
        self._set_partition(dependent)
        if self.pinned_paws:
            dependent.extend(self._paw_coordinates(q))
            self._set_partition(dependent)
        self.kinds = [coordinate_kinds(robot, np.arange(robot.nv))[i] for i in self.independent_v]

    def _set_partition(self, dependent: list[int]) -> None:
        self.dependent_v = np.array(sorted(dependent), dtype=int)
        self.independent_v = np.setdiff1d(np.arange(self.robot.nv), self.dependent_v)
        self.ni = len(self.independent_v)

    def _paw_coordinates(self, q: np.ndarray) -> list[int]:
        """Three non-base coordinates per pinned paw whose columns of the paws' Jacobian
        (on the closures' tangent space) are best conditioned (pivoted QR)."""
        model, data = self.robot.model, self._data
        closure_basis = self._basis(closure_terms(self.robot, q)[1])
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        jac = np.vstack([pin.getFrameJacobian(model, data, f, LWA)[:3] for f in self.pinned_paws])
        reduced = jac @ closure_basis
        # a planar robot's paws never move out of its plane: those rows are not constraints
        moving = [r for r in range(3) if np.abs(reduced[r::3]).max() > 1e-9]
        pairs = [(k, r) for k in range(len(self.pinned_paws)) for r in moving]
        reduced = np.array([reduced[3 * k + r] for k, r in pairs]).reshape(len(pairs), -1)
        # rows that repeat others are no constraints either: a free-flyer biped with locked
        # hips has its two paws' lateral rows equal (both legs move in their sagittal planes)
        if pairs:
            _, rr, piv = qr(reduced.T, pivoting=True, mode="economic")
            diag = np.abs(np.diag(rr))
            rank = int(np.sum(diag > 1e-9 * diag[0])) if diag.size and diag[0] > 0 else 0
            keep = sorted(piv[:rank])
            pairs, reduced = [pairs[i] for i in keep], reduced[keep]
        self.paw_pairs = pairs
        base = set(base_coordinates(self.robot).idx_v)
        # the legs' joints first: a base coordinate becomes dependent only where the legs'
        # joints cannot hold the paws (e.g. a free-flyer biped with locked hips: 4 motors for
        # 6 paw rows); its column scaled down, pivoting picks it last
        scale = np.array([BASE_LAST if int(i) in base else 1.0 for i in self.independent_v])
        _, r, order = qr(reduced * scale, pivoting=True, mode="economic")
        n = len(reduced)
        if n > len(scale) or abs(r[n - 1, n - 1]) < 1e-9 * abs(r[0, 0]):
            raise SimulationError(
                f"ContactChart: the {len(self.pinned_paws)} pinned paws' Jacobian is singular "
                "at this configuration (a leg stretched, or more paw rows than coordinates)"
            )
        return [int(self.independent_v[c]) for c in order[:n]]


@dataclass
class ContactReference:
    """A reference on the control grid: q[k], v[k] at t = k * period_s, the commanded
    feedforward tau[k] over [t_k, t_k+1) (actuator order) and `pinned[k]`, the frame ids of
    the paws pinned over that step (k < N)."""

    period_s: float
    q: np.ndarray  # (N + 1, nq)
    v: np.ndarray  # (N + 1, nv)
    tau: np.ndarray  # (N, n_actuators)
    pinned: list[tuple[int, ...]]

    def __post_init__(self) -> None:
        n = len(self.tau)
        if n < 1 or len(self.q) != n + 1 or len(self.v) != n + 1 or len(self.pinned) != n:
            raise ValueError(
                f"ContactReference needs N >= 1 torques and pinned sets and N + 1 states, got "
                f"{n} torques, {len(self.pinned)} pinned sets, {len(self.q)} q, {len(self.v)} v"
            )


@dataclass(frozen=True)
class ContactWeights:
    """The costs the contacts add to `LqrWeights`: at the reference's end the centroidal
    momentum, 1 / (tolerance)^2 on the COM velocity (m/s) and on the angular momentum about
    the COM (kg m^2/s); at every step the change of each pinned paw's force (its three rows)
    against a tolerance of `force_share` x the paw's nominal normal force plus
    `force_floor_fraction` x the robot's weight: a paw that carries little may not be asked to
    pull (the ground cannot) nor to shear (its friction bound is small)."""

    com_speed_m_s: float = 0.01
    angular_momentum: float = 0.01
    force_share: float = 0.5
    force_floor_fraction: float = 0.02

    def __post_init__(self) -> None:
        require_positive(self)


def momentum_cost(sim, chart: ClosureChart, q: np.ndarray, w: ContactWeights) -> np.ndarray:
    """C^T W C on the chart's state, C the centroidal momentum's Jacobian in the chart's
    velocity coordinates at q (COM velocity and angular momentum rows)."""
    data = sim.model.createData()
    ag = pin.computeCentroidalMap(sim.model, data, q) @ chart.basis(q)
    mass = data.mass[0]
    c = np.zeros((6, 2 * chart.ni))
    c[:3, chart.ni :] = ag[:3] / mass
    c[3:, chart.ni :] = ag[3:]
    scale = np.repeat([1.0 / w.com_speed_m_s**2, 1.0 / w.angular_momentum**2], 3)
    return c.T @ (scale[:, None] * c)


@contextlib.contextmanager
def only_contacts(sim, frame_ids: tuple[int, ...]):
    """The simulator's contact law on these paws only (the others lifted out of reach)."""
    kept = [(p, p.radius_m) for p in sim.paws]
    try:
        for paw in sim.paws:
            if paw.frame_id not in frame_ids:
                paw.radius_m = -1e9
        yield
    finally:
        for paw, radius in kept:
            paw.radius_m = radius


class SwitchingTvlqr:
    """Simulator controller: feedforward plus TVLQR feedback along a `ContactReference`
    (module docstring), then `after` (any controller) from the reference's end on.
    `torque_limits_nm`: per actuator."""

    def __init__(
        self,
        reference: ContactReference,
        torque_limits_nm: np.ndarray,
        after,
        weights: LqrWeights | None = None,
        contact: ContactWeights | None = None,
        eps: float = 1e-6,
        paw_hold: tuple[float, float] = (2000.0, 50.0),
        affine: bool = True,
    ):
        self.reference, self.after = reference, after
        self.limits = np.asarray(torque_limits_nm, dtype=float)
        self.weights = weights or LqrWeights()
        self.contact = contact or ContactWeights()
        self.eps = eps
        self.paw_hold = paw_hold
        self.affine = affine
        self.gains: list[np.ndarray] = []
        self.linearisation_s = None
        self.end_s = len(reference.tau) * reference.period_s

    def design(self, sim) -> None:
        """Linearise `sim` along the reference (one chart per pinned segment) and compute
        the gains."""
        wall = time.perf_counter()
        self.linearise(sim)
        self.compute_gains(sim)
        self.linearisation_s = time.perf_counter() - wall

    def linearise(self, sim) -> None:
        """The affine discrete model z_k+1 = A_k z_k + B_k du_k + e_k along the reference."""
        ref = self.reference
        iv = [a.idx_v for a in sim.robot.actuators]
        charts, chart_of = [], []
        for k, pinned in enumerate(ref.pinned):
            if not charts or pinned != charts[-1][0].pinned_paws:
                chart = ContactChart(sim.robot, pinned, ref.q[k])
                charts.append((chart, PinnedDynamics(sim, chart)))
            chart_of.append(len(charts) - 1)
        a_d, b_d, defects, outputs = [], [], [], []
        for paw in sim.paws:
            paw.anchor = None
        for k in range(len(ref.tau)):
            chart, dynamics = charts[chart_of[k]]
            tau = sim.motor_torque(ref.tau[k], ref.v[k][iv])
            with only_contacts(sim, chart.pinned_paws):
                a_c, b_c, f0, c_f, d_f = linearise(
                    dynamics, chart, ref.q[k], ref.v[k], tau, self.eps, partial(getattr, dynamics, "force")
                )
                dynamics(*chart.state(ref.q[k], ref.v[k], np.zeros(2 * chart.ni)), tau)
            normal = {k: f for f, (k, r) in zip(dynamics.force, chart.paw_pairs, strict=True) if r == 2}
            outputs.append((c_f, d_f, np.array([normal.get(k, 0.0) for k, _ in chart.paw_pairs])))
            ad, bd = discretise(a_c, np.column_stack([b_c, f0]), ref.period_s)
            step = chart.error(ref.q[k + 1], ref.v[k + 1], ref.q[k], ref.v[k])
            ad, bd, defect = ad, bd[:, :-1], bd[:, -1] - step
            if k + 1 < len(ref.tau) and chart_of[k + 1] != chart_of[k]:  # a contact switch
                nxt = charts[chart_of[k + 1]][0]
                basis = chart.basis(ref.q[k + 1])[nxt.independent_v]
                t = np.block([[basis, np.zeros_like(basis)], [np.zeros_like(basis), basis]])
                ad, bd, defect = t @ ad, t @ bd, t @ defect
            a_d.append(ad)
            b_d.append(bd)
            defects.append(defect)
        self.charts = [charts[i][0] for i in chart_of]
        self.defects, self.a_d, self.b_d, self.outputs = defects, a_d, b_d, outputs

    def compute_gains(self, sim) -> None:
        """The Riccati recursion on the linearised model with the current weights; the paw
        force cost y^T W y, y = C z + D du, is a cross term, removed by du = du' - R^-1 S^T z
        (R = R_u + D^T W D, S = C^T W D)."""
        w, cw = self.weights, self.contact
        r_u = np.diag(1.0 / (w.torque_fraction * self.limits) ** 2)
        floor = cw.force_floor_fraction * pin.computeTotalMass(sim.model) * sim.gravity_m_s2
        a_t, costs, rs, shifts = [], [], [], []
        for chart, a, b, (c, d, fn) in zip(self.charts, self.a_d, self.b_d, self.outputs, strict=True):
            q = np.diag(chart.weights(w))
            tol = cw.force_share * np.maximum(fn, 0.0) + floor
            wf = 1.0 / tol**2
            r = r_u + d.T @ (wf[:, None] * d)
            s = c.T @ (wf[:, None] * d)
            shift = np.linalg.solve(r, s.T)
            a_t.append(a - b @ shift)
            costs.append(q + c.T @ (wf[:, None] * c) - s @ shift)
            rs.append(r)
            shifts.append(shift)
        end = momentum_cost(sim, self.charts[-1], self.reference.q[-1], cw)
        q_end = w.final_factor * np.diag(self.charts[-1].weights(w)) + end
        gains, self.offsets, self.cost_to_go = riccati_gains(
            a_t, self.b_d, costs, rs, q_end, self.defects if self.affine else None
        )
        self.gains = [g + sh for g, sh in zip(gains, shifts, strict=True)]

    def reset(self, sim, q0, v0) -> None:
        if not self.gains:  # the gains once per controller
            self.design(sim)
        self._hold_robot, self._hold_data = sim.robot, sim.robot.model.createData()
        self._closures = ContactChart(sim.robot, (), q0)
        cols = list(self._closures.independent_v)
        self._act_cols = [cols.index(a.idx_v) for a in sim.robot.actuators]
        self.after.reset(sim, q0, v0)

    def __call__(self, t, q, v, contact) -> np.ndarray:
        ref = self.reference
        k = int(round(t / ref.period_s))
        if k >= len(ref.tau):
            return self.after(t, q, v, contact)
        chart = self.charts[k]
        z = chart.error(q, v, ref.q[k], ref.v[k])
        u = ref.tau[k] - self.gains[k] @ z - self.offsets[k] + self._hold(chart, k, q, v)
        return np.clip(u, -self.limits, self.limits)

    def _hold(self, chart: ContactChart, k: int, q, v) -> np.ndarray:
        """Actuator torques of a spring-damper (`paw_hold`: N/m, N s/m) that holds each pinned
        paw at the reference's: the chart's error sees the base and the free legs only, so a
        pinned paw that leaves the ground (the ground cannot pull) is brought back."""
        kp, kd = self.paw_hold
        if not chart.pinned_paws or not (kp or kd):
            return 0.0
        robot, data = self._hold_robot, self._hold_data
        model = robot.model
        pin.forwardKinematics(model, data, self.reference.q[k])
        target = [pin.updateFramePlacement(model, data, f).translation.copy() for f in chart.pinned_paws]
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        basis = self._closures.basis(q)
        tau = np.zeros(len(self.limits))
        for f, p_ref in zip(chart.pinned_paws, target, strict=True):
            jac = pin.getFrameJacobian(model, data, f, LWA)[:3] @ basis
            force = -kp * (data.oMf[f].translation - p_ref) - kd * (jac @ v[self._closures.independent_v])
            tau += (jac[:, self._act_cols].T @ force)
        return tau

    def settings(self) -> dict:
        return {
            **asdict(self.weights),
            **{f"contact_{k}": v for k, v in asdict(self.contact).items()},
            "end_s": self.end_s,
            "affine": self.affine,
            "paw_hold": list(self.paw_hold),
            "segments": len({id(c) for c in self.charts}),
            "linearisation_s": self.linearisation_s,
        }
