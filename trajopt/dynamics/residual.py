"""The constrained inverse-dynamics residual both OCPs impose, written once.

    rnea(q, v, a) - S^T tau - J_c(q)^T lam - sum_i J_i(q)^T f_i - tau_passive

(rnea includes gravity and the motors' armature; `point_forces` are (frame, world force)
pairs; `passive` the springs' and joints' generalised forces).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from trajopt.dynamics.twin import CasadiTwin


def dynamics_residual(
    twin: CasadiTwin,
    q: Any,
    v: Any,
    a: Any,
    point_forces,
    selection: np.ndarray,
    tau: Any,
    closure_jacobian: Any,
    lam: Any,
    passive: Any,
) -> Any:
    """Generalised-force balance (nv column) that is zero on a trajectory of the robot."""
    return (
        twin.rnea(q, v, a, point_forces)
        - ca.mtimes(ca.DM(selection).T, tau)
        - ca.mtimes(closure_jacobian.T, lam)
        - passive
    )
