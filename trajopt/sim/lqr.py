"""Time-varying LQR (TVLQR) tracking of a reference trajectory, on the simulator's own dynamics.

Method: finite-horizon, time-varying LQR along a nominal trajectory (R. Tedrake,
*Underactuated Robotics*, MIT course notes, chapters "Linear Quadratic Regulators" and
"Trajectory Optimization": TVLQR stabilisation of a trajectory). Here:

* State: the tangent coordinates of the loop-closure manifold. With coordinate partitioning
  (Wehage & Haug, 1982) the columns of the closure Jacobian split into the passive joints (the
  knees, which the closures determine) and the independent ones (base and motors). The null
  space basis ``N(q) = [I; -J_p^-1 J_i]`` (independent rows the identity) maps independent
  increments to admissible ones, and its left inverse is the selection of the independent
  rows. So ``z = (dq_i, dv_i)``: ``dq = pin.difference(q_ref, q)`` and ``dv = v - v_ref`` on
  the independent joints; a chart point is the reference moved along ``N`` and projected back
  onto the closures (`ClosureChart.state`).
* Linearisation: central finite differences of `Simulator.acceleration` in the chart (the
  simulator's contact, spring, loss and closure forces as they are), with the actuators taken
  as ideal torque sources: the drift at zero command, the input matrix from braking-sign unit
  torques (the acceleration is affine in the delivered torque). The torque-speed envelope is
  not differentiated (it is not smooth at the bound); it stays in the simulation.
* Discretisation at the control period with the exact zero-order hold (`scipy.linalg.expm`
  of the augmented matrix), as the robot's 500 Hz controller holds its command.
* Stance model (`TvlqrController(stance=...)`): "compliant" linearises the simulator's paw
  law as it is (its stiff contact modes included); "pinned" adds the paws to the constraints
  (the rigid-paw OCP's own stance): the base translations become dependent coordinates too and
  `PinnedDynamics` adds the paw force that keeps the paw still (Gauss's principle on the
  simulator's acceleration), so the gains do not act on the paw's contact vibration.
* Backward Riccati recursion with Bryson-rule weights (`LqrWeights`), the torque effort
  normalised by the torque limit, on the affine model z_k+1 = A z_k + B du_k + e_k whose
  defects e_k are the reference's own mismatch with the simulator (the OCP's discretisation,
  interpolation, contact model); the control ``u = u_ff + K_k (x_ref - x) - k_k``, clipped to
  the torque limit (iLQR's backward pass without the forward one).

The paws' friction anchors are part of the simulator's state (elasto-plastic friction): the
linearisation holds them at the stance's stick point (`TvlqrController.design`).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import expm, solve_discrete_are

from trajopt.model.closure import closure_terms, passive_joints, project_closure
from trajopt.model.robot import RobotModel
from trajopt.sim.base import base_coordinates

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


STANCE_MODELS = ("pinned", "compliant")
# "scaled": final_factor x Q plus the COM velocity (a reference ending in flight, e.g. at
# lift-off); "dare": the infinite-horizon LQR cost at the final point (one ending at rest)
TERMINAL_COSTS = ("scaled", "dare")


def require_positive(weights) -> None:
    """Raise ValueError naming the first field of the dataclass `weights` that is not > 0."""
    for name, value in asdict(weights).items():
        if not value > 0.0:
            raise ValueError(f"{type(weights).__name__}.{name} must be > 0, got {value}")


@dataclass(frozen=True)
class LqrWeights:
    """Bryson's rule: each state weight is 1 / (acceptable error)^2 in its unit, the torque
    weight 1 / (`torque_fraction` x torque limit)^2; the terminal cost is `final_factor`
    times the running cost plus the COM velocity error weighted by 1 / `final_com_speed_m_s`^2
    (the state at the end of the reference, e.g. at lift-off, sets the whole ballistic
    flight through the COM velocity)."""

    base_position_m: float = 0.01
    base_angle_rad: float = 0.02
    joint_angle_rad: float = 0.05
    base_speed_m_s: float = 0.05
    base_rate_rad_s: float = 0.1
    joint_speed_rad_s: float = 1.0
    torque_fraction: float = 1.0
    final_factor: float = 10.0
    final_com_speed_m_s: float = 0.01

    def __post_init__(self) -> None:
        require_positive(self)


def coordinate_kinds(robot: RobotModel, idx_v: np.ndarray) -> list[str]:
    """'position' (a prismatic base joint or a free flyer's translation), 'angle' (a revolute
    base joint or a free flyer's rotation) or 'joint' for each velocity index."""
    model = robot.model
    actuated = {a.idx_v for a in robot.actuators}
    base = set(base_coordinates(robot).joint_ids)
    kinds = []
    for i in idx_v:
        j = next(
            j
            for j in range(1, model.njoints)
            if model.joints[j].idx_v <= i < model.joints[j].idx_v + model.joints[j].nv
        )
        short = model.joints[j].shortname()
        if int(i) in actuated or j not in base:
            kinds.append("joint")
        elif "JointModelP" in short:
            kinds.append("position")
        elif "JointModelR" in short:
            kinds.append("angle")
        elif short == "JointModelFreeFlyer":  # v: linear (local frame), then angular
            kinds.append("position" if i - model.joints[j].idx_v < 3 else "angle")
        else:
            raise ValueError(f"TVLQR supports rail, planar and free-flyer bases, got joint {short!r}")
    return kinds


class ClosureChart:
    """Tangent coordinates of the loop-closure manifold (see the module docstring):
    z = (dq, dv) of the independent joints, nz = 2 (nv - dependent).

    `pinned_paws` (frame ids): these paws also count as constraints, pinned to the ground in
    x and z (the stance as the rigid-paw OCP models it); the base translations then become
    dependent coordinates too, and the chart's dynamics add the paw's constraint force."""

    def __init__(self, robot: RobotModel, pinned_paws: tuple[int, ...] = ()):
        if robot.nq != robot.nv:
            raise ValueError(
                f"TVLQR needs nq == nv (rail or planar base), got nq {robot.nq}, nv {robot.nv}"
            )
        self.robot = robot
        self.pinned_paws = tuple(pinned_paws)
        dependent = []
        for j in passive_joints(robot):
            jm = robot.model.joints[j]
            dependent.extend(range(jm.idx_v, jm.idx_v + jm.nv))
        kinds = coordinate_kinds(robot, np.arange(robot.nv))
        # pinned paws: their x (with a horizontal base translation) and z rows; the base
        # translations follow
        self.paw_rows = [0, 2] if 0 in base_coordinates(robot).translation_v else [2]
        if self.pinned_paws:
            translations = [i for i, k in enumerate(kinds) if k == "position"]
            if len(translations) != len(self.paw_rows) * len(self.pinned_paws):
                raise ValueError(
                    f"pinned_paws needs {len(self.paw_rows)} base translations per paw "
                    f"(x, z: rail or planar, one paw), got {len(translations)}"
                )
            dependent.extend(translations)
        self.paw_pairs = [(k, r) for k in range(len(self.pinned_paws)) for r in self.paw_rows]
        self.dependent_v = np.array(sorted(dependent), dtype=int)
        self.independent_v = np.setdiff1d(np.arange(robot.nv), self.dependent_v)
        self.ni = len(self.independent_v)
        self.kinds = [kinds[i] for i in self.independent_v]
        self._data = robot.model.createData()

    def _terms(self, q: np.ndarray, paw_target: np.ndarray | None = None):
        """Constraint residual and Jacobian at q: closures, then the pinned paws' x, z (their
        residual against `paw_target`, rows (x, z) per paw)."""
        r, jac = closure_terms(self.robot, q)
        if not self.pinned_paws:
            return r, jac
        model, data = self.robot.model, self._data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        pos = self._paw_rows_of(data)
        res = pos - (pos if paw_target is None else paw_target)
        return np.concatenate([r, res]), np.vstack([jac, self.paw_jacobian(model, data)])

    def paw_jacobian(self, model, data) -> np.ndarray:
        """The pinned rows (`paw_pairs`: paw index, world axis) of the paws' world-aligned
        Jacobian (joint Jacobians and frame placements already computed in `data`)."""
        frames = {k: pin.getFrameJacobian(model, data, self.pinned_paws[k], LWA) for k, _ in self.paw_pairs}
        return np.array([frames[k][r] for k, r in self.paw_pairs]).reshape(-1, model.nv)

    def _paw_rows_of(self, data) -> np.ndarray:
        return np.array([data.oMf[self.pinned_paws[k]].translation[r] for k, r in self.paw_pairs])

    def paw_positions(self, q: np.ndarray) -> np.ndarray:
        """The pinned rows (`paw_pairs`) of the paws' positions at q."""
        pin.framesForwardKinematics(self.robot.model, self._data, q)
        return self._paw_rows_of(self._data)

    def basis(self, q: np.ndarray) -> np.ndarray:
        """N(q), nv x ni: a basis of the null space of the constraint Jacobian whose
        independent rows are the identity."""
        return self._basis(self._terms(q)[1])

    def _basis(self, jac: np.ndarray) -> np.ndarray:
        n = np.zeros((self.robot.nv, self.ni))
        n[self.independent_v] = np.eye(self.ni)
        if self.dependent_v.size:
            n[self.dependent_v] = -np.linalg.solve(
                jac[:, self.dependent_v], jac[:, self.independent_v]
            )
        return n

    def _close(self, q: np.ndarray, paw_target: np.ndarray | None) -> np.ndarray:
        """Newton on the dependent coordinates: closures closed, pinned paws at target."""
        if not self.pinned_paws:
            return project_closure(self.robot, q, closed_form=False, tol=1e-13)
        for _ in range(20):
            r, jac = self._terms(q, paw_target)
            if np.max(np.abs(r)) < 1e-13:
                return q
            step = np.zeros(self.robot.nv)
            step[self.dependent_v] = -np.linalg.solve(jac[:, self.dependent_v], r)
            q = pin.integrate(self.robot.model, q, step)
        raise RuntimeError(f"chart retraction did not converge: residual {np.max(np.abs(r)):.3g}")

    def state(
        self,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        z: np.ndarray,
        basis_ref: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The constrained state at chart coordinates z around (q_ref, v_ref); `basis_ref`:
        N(q_ref) if the caller has it."""
        ni = self.ni
        n_ref = self.basis(q_ref) if basis_ref is None else basis_ref
        if not z[:ni].any():
            return q_ref, n_ref @ (v_ref[self.independent_v] + z[ni:])
        target = self.paw_positions(q_ref) if self.pinned_paws else None
        q = self._close(pin.integrate(self.robot.model, q_ref, n_ref @ z[:ni]), target)
        return q, self.basis(q) @ (v_ref[self.independent_v] + z[ni:])

    def error(
        self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray
    ) -> np.ndarray:
        """Chart coordinates of (q, v) around (q_ref, v_ref): x - x_ref."""
        dq = pin.difference(self.robot.model, q_ref, q)[self.independent_v]
        return np.concatenate([dq, (v - v_ref)[self.independent_v]])

    def weights(self, w: LqrWeights) -> np.ndarray:
        """Diagonal of the running state cost Q in the chart coordinates."""
        scale = {
            "position": (w.base_position_m, w.base_speed_m_s),
            "angle": (w.base_angle_rad, w.base_rate_rad_s),
            "joint": (w.joint_angle_rad, w.joint_speed_rad_s),
        }
        pos = [scale[k][0] for k in self.kinds]
        vel = [scale[k][1] for k in self.kinds]
        return 1.0 / np.square(np.array(pos + vel))


class PinnedDynamics:
    """The simulator's acceleration with its pinned paws as rigid constraints (Gauss's
    principle): a = a_sim + R lam, R the closed-chain response to a paw force (Pinocchio's
    constrained dynamics with the simulator's closure models), lam such that the paws' x, z
    accelerations vanish. The compliant paw force the simulator adds is absorbed in lam."""

    def __init__(self, sim, chart: ClosureChart):
        self.sim, self.chart = sim, chart
        o = sim.options
        self.model = sim.model
        self.data = self.model.createData()
        self.cmodels = sim.robot.constraint_models(o.baumgarte_kp, o.baumgarte_kd)
        self.cdatas = pin.StdVec_RigidConstraintData()
        for cm in self.cmodels:
            self.cdatas.append(cm.createData())
        pin.initConstraintDynamics(self.model, self.data, self.cmodels, self.cdatas)
        self.prox = pin.ProximalSettings(o.proximal_accuracy, o.proximal_mu, o.proximal_max_iter)

    def __call__(self, q: np.ndarray, v: np.ndarray, tau_cmd: np.ndarray) -> np.ndarray:
        a = self.sim.acceleration(q, v, tau_cmd)
        if not self.chart.pinned_paws:
            self.force = np.zeros(0)
            return a
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        paws = self.chart.pinned_paws
        jac = self.chart.paw_jacobian(m, d)
        zero = np.zeros(m.nv)
        base = pin.constraintDynamics(m, d, q, zero, zero, self.cmodels, self.cdatas, self.prox)
        resp = np.column_stack(
            [
                pin.constraintDynamics(m, d, q, zero, row, self.cmodels, self.cdatas, self.prox)
                - base
                for row in jac
            ]
        )
        pin.forwardKinematics(m, d, q, v, a)
        linear = [pin.getFrameClassicalAcceleration(m, d, f, LWA).linear for f in paws]
        acc = np.array([linear[k][r] for k, r in self.chart.paw_pairs])
        lam = np.linalg.solve(jac @ resp, -acc)
        self.force = lam  # the pinned paws' constraint force (N, one per chart.paw_pairs)
        return a + resp @ lam


def linearise(
    dynamics,
    chart: ClosureChart,
    q: np.ndarray,
    v: np.ndarray,
    tau: np.ndarray,
    eps: float = 1e-6,
    output=None,
) -> tuple[np.ndarray, ...]:
    """Continuous-time (A, B, f0) in the chart at (q, v) under the delivered actuator torque
    `tau` (ideal torque sources, see the module docstring): dz/dt = f0 + A z + B du, f0 the
    chart velocity of the nominal state itself (independent v and acceleration).

    `dynamics(q, v, tau_cmd)`: `Simulator.acceleration` or a `PinnedDynamics`. Central
    differences (step `eps` in rad, m, rad/s, m/s); the simulator's paw stick anchors are those
    set in `sim.paws`. `output()`: a quantity affine in the torque that the last dynamics call
    left (e.g. `PinnedDynamics.force`); then (A, B, f0, C, D) with dy = C z + D du."""
    ni, idx = chart.ni, chart.independent_v
    tau = np.asarray(tau, dtype=float)
    m = len(tau)
    zero = np.zeros(m)
    n_ref = chart.basis(q)
    q, v = chart.state(q, v, np.zeros(2 * ni), n_ref)  # v on the constraints' tangent space
    def call(q_, v_, cmd_):  # the acceleration, and the output the call left
        acc = dynamics(q_, v_, cmd_)[idx]
        return acc, (np.asarray(output(), dtype=float) if output is not None else np.zeros(0))

    a = np.zeros((ni, 2 * ni))
    a0, y0 = call(q, v, zero)
    c = np.zeros((len(y0), 2 * ni))
    for j in range(2 * ni):
        dz = np.zeros(2 * ni)
        dz[j] = eps
        qp, vp = chart.state(q, v, dz, n_ref)
        qm, vm = chart.state(q, v, -dz, n_ref)
        # q columns: at the nominal torque (actuated speeds unchanged: the envelope is inactive
        # on a torque delivered at that speed); v columns: the drift, the torque term does not
        # depend on v
        cmd = tau if j < ni else zero
        (ap, yp), (am, ym) = call(qp, vp, cmd), call(qm, vm, cmd)
        a[:, j] = (ap - am) / (2 * eps)
        c[:, j] = (yp - ym) / (2 * eps)
    # input: affine in the delivered torque; braking-sign unit torques stay inside the envelope
    b = np.zeros((ni, m))
    d = np.zeros((len(y0), m))
    speeds = v[[act.idx_v for act in chart.robot.actuators]]
    for i in range(m):
        step = zero.copy()
        step[i] = -1.0 if speeds[i] > 0.0 else 1.0
        ai, yi = call(q, v, step)
        b[:, i] = (ai - a0) / step[i]
        d[:, i] = (yi - y0) / step[i]
    big_a = np.zeros((2 * ni, 2 * ni))
    big_a[:ni, ni:] = np.eye(ni)  # d(dq_i)/dt = dv_i on the independent (nq = nv) joints
    big_a[ni:] = a
    f0 = np.concatenate([v[idx], a0 + b @ tau])
    big_b = np.vstack([np.zeros((ni, m)), b])
    if output is None:
        return big_a, big_b, f0
    return big_a, big_b, f0, c, d


def discretise(a: np.ndarray, b: np.ndarray, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: (expm(A T), int_0^T expm(A s) ds B)."""
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a, b
    e = expm(aug * period_s)
    return e[:n, :n], e[:n, n:]


def riccati_gains(
    a_d: list[np.ndarray],
    b_d: list[np.ndarray],
    q: np.ndarray | list[np.ndarray],
    r: np.ndarray | list[np.ndarray],
    q_final: np.ndarray,
    defects: list[np.ndarray] | None = None,
) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """Backward Riccati recursion of the finite-horizon discrete LQR on
    z_k+1 = A_k z_k + B_k u_k + e_k: gains K_k and offsets k_k (u_k = -K_k z_k - k_k) for
    k = 0..N-1 and the cost-to-go matrix P_0. The defects e_k (default zero) are the
    reference's own mismatch with the linearised dynamics (`TvlqrController.design`); their
    offsets are the affine LQR's feedforward correction. `q`: one running cost, or one per
    step (a chart whose dimension changes along the horizon: A_k is n_k+1 x n_k, q[k] n_k x n_k)."""
    n = len(a_d)
    qs = q if isinstance(q, list) else [q] * n
    rs = r if isinstance(r, list) else [r] * n
    e = defects if defects is not None else [np.zeros(a.shape[0]) for a in a_d]
    p_mat, p_vec = q_final, np.zeros(len(q_final))
    gains, offsets = [None] * n, [None] * n
    for k in range(n - 1, -1, -1):
        a, b = a_d[k], b_d[k]
        bp = b.T @ p_mat
        s = rs[k] + bp @ b
        gain = np.linalg.solve(s, bp @ a)
        offset = np.linalg.solve(s, b.T @ (p_mat @ e[k] + p_vec))
        closed = a - b @ gain
        p_vec = gain.T @ rs[k] @ offset + closed.T @ (p_mat @ (e[k] - b @ offset) + p_vec)
        p_mat = qs[k] + a.T @ p_mat @ closed
        p_mat = 0.5 * (p_mat + p_mat.T)
        gains[k], offsets[k] = gain, offset
    return gains, offsets, p_mat


def com_velocity_cost(sim, chart: ClosureChart, q: np.ndarray, w: LqrWeights) -> np.ndarray:
    """C^T C / speed^2 with C the chart's COM-velocity Jacobian at q (d v_com / d dv)."""
    jcom = pin.jacobianCenterOfMass(sim.model, sim.model.createData(), q)
    c = np.zeros((3, 2 * chart.ni))
    c[:, chart.ni :] = jcom @ chart.basis(q)
    return c.T @ c / w.final_com_speed_m_s**2


@dataclass
class TrackingReference:
    """A reference on the control grid: q[k], v[k] at t = k * period_s (on the closures), the
    commanded feedforward torque tau[k] over [t_k, t_k+1) (actuator order), k < N; `anchors`:
    the paws' friction stick points (x, y) in m, one per paw (None: the paws at q[0])."""

    period_s: float
    q: np.ndarray  # (N + 1, nq)
    v: np.ndarray  # (N + 1, nv)
    tau: np.ndarray  # (N, n_actuators)
    anchors: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.tau)
        if n < 1 or len(self.q) != n + 1 or len(self.v) != n + 1:
            raise ValueError(
                f"TrackingReference needs N >= 1 torques and N + 1 states, got "
                f"{len(self.tau)} torques, {len(self.q)} q, {len(self.v)} v"
            )


class TvlqrController:
    """Simulator controller: feedforward plus TVLQR feedback along a `TrackingReference`.

    `reset(sim, ...)` linearises the simulator it is given along the reference (the paws' stick
    anchors at the reference's first paw positions) and runs the Riccati recursion; after the
    reference's end it regulates to its last state with the last gain. `stance`: the paws
    pinned (a rigid stance, `PinnedDynamics`) or the simulator's compliant contact law as
    it is; `affine`: the reference's defects enter the recursion (its feedforward correction);
    `terminal`: see TERMINAL_COSTS."""

    def __init__(
        self,
        reference: TrackingReference,
        torque_limit_nm: float,
        weights: LqrWeights | None = None,
        eps: float = 1e-6,
        stance: str = "pinned",
        affine: bool = True,
        terminal: str = "scaled",
    ):
        if stance not in STANCE_MODELS:
            raise ValueError(f"stance must be one of {STANCE_MODELS}, got {stance!r}")
        if terminal not in TERMINAL_COSTS:
            raise ValueError(f"terminal must be one of {TERMINAL_COSTS}, got {terminal!r}")
        if not torque_limit_nm > 0.0:
            raise ValueError(f"torque_limit_nm must be > 0, got {torque_limit_nm}")
        self.reference = reference
        self.limit = float(torque_limit_nm)
        self.weights = weights or LqrWeights()
        self.eps, self.stance, self.affine, self.terminal = eps, stance, affine, terminal
        self.gains: list[np.ndarray] = []
        self.linearisation_s = None

    def design(self, sim) -> None:
        """Linearise `sim` along the reference and compute the gains."""
        wall = time.perf_counter()
        ref = self.reference
        pinned = tuple(p.frame_id for p in sim.paws) if self.stance == "pinned" else ()
        self.chart = chart = ClosureChart(sim.robot, pinned)
        dynamics = PinnedDynamics(sim, chart)
        anchors = ref.anchors
        if anchors is None:
            pin.framesForwardKinematics(sim.model, sim.data, ref.q[0])
            anchors = [sim.data.oMf[p.frame_id].translation[:2].copy() for p in sim.paws]
        a_d, b_d, defects = [], [], []
        iv = [a.idx_v for a in sim.robot.actuators]
        try:
            for k in range(len(ref.tau)):
                for paw, anchor in zip(sim.paws, anchors, strict=True):
                    paw.anchor = list(anchor)
                tau = sim.motor_torque(ref.tau[k], ref.v[k][iv])
                a_c, b_c, f0 = linearise(dynamics, chart, ref.q[k], ref.v[k], tau, self.eps)
                ad, bd = discretise(a_c, np.column_stack([b_c, f0]), ref.period_s)
                step = chart.error(ref.q[k + 1], ref.v[k + 1], ref.q[k], ref.v[k])
                a_d.append(ad)
                b_d.append(bd[:, :-1])
                defects.append(bd[:, -1] - step)  # where the nominal goes minus the reference
        finally:
            for paw in sim.paws:
                paw.anchor = None
        w = self.weights
        q = np.diag(chart.weights(w))
        r = np.eye(len(iv)) / (w.torque_fraction * self.limit) ** 2
        if self.terminal == "dare":  # the infinite-horizon cost-to-go at the final point
            q_final = solve_discrete_are(a_d[-1], b_d[-1], q, r)
        else:
            q_final = w.final_factor * q + com_velocity_cost(sim, chart, ref.q[-1], w)
        self.gains, self.offsets, self.cost_to_go = riccati_gains(
            a_d, b_d, q, r, q_final, defects if self.affine else None
        )
        self.defects = defects
        self.a_d, self.b_d = a_d, b_d
        self.linearisation_s = time.perf_counter() - wall

    def reset(self, sim, q0, v0) -> None:
        self.design(sim)

    def __call__(self, t, q, v, contact) -> np.ndarray:
        ref = self.reference
        k = int(round(t / ref.period_s))
        kk = min(k, len(ref.tau) - 1)
        ks = min(k, len(ref.tau))
        z = self.chart.error(q, v, ref.q[ks], ref.v[ks])
        u = ref.tau[kk] - self.gains[kk] @ z - (self.offsets[kk] if k < len(ref.tau) else 0.0)
        return np.clip(u, -self.limit, self.limit)

    def settings(self) -> dict:
        return {
            **asdict(self.weights),
            "stance": self.stance,
            "affine": self.affine,
            "linearisation_s": self.linearisation_s,
        }
