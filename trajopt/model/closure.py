"""Loop-closure projection for any RobotModel: solve the passive joints so the loops close.

The unknowns are the *passive* joints: the joints on a closure's loop (between the two closure
frames and their common ancestor) that no actuator drives, the knees of the 5-bar. Actuated
joints and base coordinates are kept as given. Residuals are Pinocchio frame positions
p1 - p2 in the world, reduced to the two in-plane rows (x, z of `plane_frame`) for a planar
closure. The closed-form 5-bar solution (:mod:`trajopt.model.fivebar`) seeds a damped
Gauss-Newton iteration on those residuals, so any closure the closed form does not know still
converges from the current passive angles.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from trajopt.iteration import capped
from trajopt.model.robot import LoopClosure, RobotModel


class ClosureError(ValueError):
    """The loops cannot be closed for these actuated joint angles."""


def _ancestors(model: pin.Model, joint_id: int) -> list[int]:
    chain = []
    while joint_id > 0:
        chain.append(joint_id)
        joint_id = model.parents[joint_id]
    return chain


def loop_joints(robot: RobotModel, closure: LoopClosure) -> list[int]:
    """Joint ids on the closure's loop, below the common ancestor of its two frames."""
    model = robot.model
    a = _ancestors(model, model.frames[robot.frame_id(closure.frame1)].parentJoint)
    b = _ancestors(model, model.frames[robot.frame_id(closure.frame2)].parentJoint)
    return sorted(set(a) ^ set(b))


def passive_joints(robot: RobotModel) -> list[int]:
    """Joint ids of the unactuated joints on any loop (the knees)."""
    actuated = {a.joint_id if a.joint_id >= 0 else robot.joint_id(a.joint) for a in robot.actuators}
    loops = {j for c in robot.closures for j in loop_joints(robot, c)}
    return sorted(loops - actuated)


def _passive_split(robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """Velocity indices of the passive joints and of all others; cached on the robot (the
    simulator projects many times per run), keyed by what they depend on: the actuated
    joints and the loops."""
    key = (
        tuple(a.joint_id if a.joint_id >= 0 else a.joint for a in robot.actuators),
        tuple((c.frame1, c.frame2) for c in robot.closures),
        robot.nv,
    )
    cached = getattr(robot, "_passive_split_cache", None)
    if cached is not None and cached[0] == key:
        return cached[1]
    idx = []
    for j in passive_joints(robot):
        jm = robot.model.joints[j]
        idx.extend(range(jm.idx_v, jm.idx_v + jm.nv))
    vp = np.array(idx, dtype=int)
    other = np.setdiff1d(np.arange(robot.nv), vp)
    for a in (vp, other):
        a.setflags(write=False)
    robot._passive_split_cache = (key, (vp, other))
    return vp, other


def _passive_v(robot: RobotModel) -> np.ndarray:
    return _passive_split(robot)[0]


def _least_squares(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """argmin |A x - b| (minimum norm); a square regular A is solved directly (same x, a
    fraction of lstsq's cost on these small systems)."""
    if A.shape[0] == A.shape[1]:
        try:
            return np.linalg.solve(A, b)
        except np.linalg.LinAlgError:
            pass  # singular: the least-squares solution below
    return np.linalg.lstsq(A, b, rcond=None)[0]


def _frame(robot: RobotModel, frame_id: int, name: str) -> int:
    return frame_id if frame_id >= 0 else robot.frame_id(name)


def _rows(
    robot: RobotModel, closure: LoopClosure, data: pin.Data, model: pin.Model | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(residual, Jacobian rows) of one closure; kinematics and Jacobians already computed."""
    model = robot.model if model is None else model
    f1 = _frame(robot, closure.frame1_id, closure.frame1)
    f2 = _frame(robot, closure.frame2_id, closure.frame2)
    oMf = data.oMf
    r = oMf[f1].translation - oMf[f2].translation
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    J = (pin.getFrameJacobian(model, data, f1, lwa) - pin.getFrameJacobian(model, data, f2, lwa))[
        :3
    ]
    if closure.plane_frame is not None:
        plane = _frame(robot, closure.plane_frame_id, closure.plane_frame)
        St = oMf[plane].rotation.T[::2]  # the plane's x and z axes (rows 0 and 2 of R^T)
        return St.dot(r), St.dot(J)
    return r, J


def terms_from_data(
    robot: RobotModel, data: pin.Data, model: pin.Model | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """`closure_terms` from `data` on which the joint Jacobians and frame placements are
    already computed (`model`: the model of `data`, a copy of the robot's, default its own)."""
    rows = [_rows(robot, c, data, model) for c in robot.closures]
    if not rows:
        return np.zeros(0), np.zeros((0, robot.nv))
    if len(rows) == 1:
        return rows[0]
    return np.concatenate([r for r, _ in rows]), np.vstack([J for _, J in rows])


def closure_terms(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stacked closure residuals (m) and their Jacobian (rows x nv) at q."""
    data = robot.data
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    return terms_from_data(robot, data)


def closure_residual(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Stacked closure residuals at q (2 rows per planar closure, 3 otherwise), in m."""
    return closure_terms(robot, q)[0]


FIVEBAR_ROLES = ("motor_front", "motor_rear", "knee_front", "knee_rear")


def closed_form_legs(robot: RobotModel) -> list[dict]:
    """The 5-bar legs (`robot.legs`) whose motor and knee joints turn about +y of their frames,
    the convention of the closed form; a leg with another axis (a mirrored CAD part) is left
    to the Gauss-Newton iteration. Cached on the robot."""
    key = tuple(id(leg) for leg in robot.legs)
    cached = getattr(robot, "_closed_form_legs_cache", None)
    if cached is not None and cached[0] == key:
        return cached[1]
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, pin.neutral(robot.model))
    legs = []
    for leg in robot.legs:
        axes = [np.asarray(data.joints[robot.joint_id(leg[r])].S).ravel() for r in FIVEBAR_ROLES]
        if all(np.allclose(s, [0, 0, 0, 0, 1, 0], atol=1e-12) for s in axes):
            legs.append(leg)
    robot._closed_form_legs_cache = (key, legs)
    return legs


def closed_form_guess(robot: RobotModel, q: np.ndarray, branch: int = 1) -> np.ndarray:
    """q with every 5-bar leg's knees set by the closed form from its motor angles (the legs
    of :func:`closed_form_legs`; the others keep q's knees)."""
    q = np.array(q, dtype=float, copy=True)
    legs = closed_form_legs(robot)
    if legs:  # the 5-bar closed form (imported only for robots that have such legs)
        from trajopt.model.fivebar import FiveBar
    for leg in legs:
        g = FiveBar.from_leg(leg)
        q_front, q_rear = q[robot.idx_q(leg["motor_front"])], q[robot.idx_q(leg["motor_rear"])]
        try:
            pose = g.fk(q_front, q_rear, branch)
        except ValueError as exc:
            names = [c.name for c in robot.closures if leg["paw_frame"] in (c.frame1, c.frame2)]
            raise ClosureError(
                f"closure {names or leg['name']!r} of leg {leg['name']!r}: {exc}"
            ) from None
        q[robot.idx_q(leg["knee_front"])] = pose.knee_front_angle
        q[robot.idx_q(leg["knee_rear"])] = pose.knee_rear_angle
    return q


def project_closure(
    robot: RobotModel,
    q: np.ndarray,
    branch: int = 1,
    closed_form: bool = True,
    tol: float = 1e-12,
    max_iter: int = 50,
) -> np.ndarray:
    """q with the passive joints solved so that every loop closes (residual < `tol` m).

    Starts from the closed form (assembly `branch`, see fivebar) when `closed_form` and the
    robot has 5-bar legs, else from q's own passive angles (Gauss-Newton then keeps the
    nearest assembly mode). Raises ClosureError naming the closures that stay open.
    """
    if not np.all(np.isfinite(q)):
        raise ValueError(f"q must be finite, got {q}")
    q = closed_form_guess(robot, q, branch) if closed_form else np.array(q, dtype=float)
    return _gauss_newton(robot, q, *closure_terms(robot, q), tol, max_iter)[0]


def _gauss_newton(
    robot: RobotModel, q: np.ndarray, r: np.ndarray, J: np.ndarray, tol: float, max_iter: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Damped Gauss-Newton on the passive joints from q (residual r, Jacobian J at q);
    returns the closed q with its residual and Jacobian, or raises ClosureError."""
    vp = _passive_v(robot)
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(r))):
        raise ClosureError(f"cannot close the loops from a non-finite configuration q = {q}")

    def stuck(n: int) -> ClosureError:
        return ClosureError(f"{_open_message(robot, r, tol)} after {n} Gauss-Newton iterations")

    for _ in capped(max_iter, stuck):
        if r.size == 0 or np.max(np.abs(r)) < tol:
            return q, r, J
        step = np.zeros(robot.nv)
        step[vp] = -_least_squares(J[:, vp], r)
        norm = np.linalg.norm(r)
        for alpha in 0.5 ** np.arange(12):  # backtracking on |r|
            q_try = pin.integrate(robot.model, q, alpha * step)
            r_try, J_try = closure_terms(robot, q_try)
            if np.linalg.norm(r_try) < norm:
                q, r, J = q_try, r_try, J_try
                break
        else:
            break
    if r.size and np.max(np.abs(r)) < tol:
        return q, r, J
    raise ClosureError(_open_message(robot, r, tol))


def _open_message(robot: RobotModel, r: np.ndarray, tol: float) -> str:
    parts, i = [], 0
    for c in robot.closures:
        n = np.linalg.norm(r[i : i + c.rows])
        i += c.rows
        if n >= tol:
            parts.append(f"{c.name!r} ({c.frame1} - {c.frame2}: {n:.3g} m)")
    return "cannot close " + ", ".join(parts) + f" (tolerance {tol:g} m)"


def project_velocity(robot: RobotModel, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v with the passive joint velocities solved so that J_closure v = 0 (q must be closed)."""
    return _velocity(robot, closure_terms(robot, q)[1], v)


def _velocity(robot: RobotModel, J: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v with the passive velocities solved so that J v = 0 (J: the closure Jacobian)."""
    v = np.array(v, dtype=float, copy=True)
    if J.shape[0] == 0:
        return v
    vp, other = _passive_split(robot)
    v[vp] = -_least_squares(J[:, vp], J[:, other] @ v[other])
    err = np.linalg.norm(J @ v)
    if err > 1e-9 * max(1.0, np.linalg.norm(v)):
        raise ClosureError(f"closure Jacobian is singular here: |J v| = {err:.3g} after projection")
    return v


def project_state(
    robot: RobotModel,
    q: np.ndarray,
    v: np.ndarray,
    tol: float = 1e-12,
    data: pin.Data | None = None,
    model: pin.Model | None = None,
    max_iter: int = 50,
) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) projected onto the closures: `project_closure` from q's own passive angles
    (Gauss-Newton), then `project_velocity` with the Jacobian of its last iterate (one
    kinematics pass fewer). `data` (of `model`): kinematics and Jacobians already computed at
    q (the simulator's), saves another pass."""
    if data is None:
        r, J = closure_terms(robot, q)
    else:
        r, J = terms_from_data(robot, data, model)
    q, _, J = _gauss_newton(robot, np.array(q, dtype=float), r, J, tol, max_iter)
    return q, _velocity(robot, J, v)
