"""The CasADi twin's interface on `pinocchio.casadi`'s own templated algorithms (conda builds
of Pinocchio only; the PyPI wheel has none): the reference the native twin is checked against
where it exists. `trajopt.dynamics.twin.make_twin(model, backend="pinocchio")` builds it."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import pinocchio as pin

from trajopt.dynamics.spatial import Expr, dm
from trajopt.dynamics.twin import CasadiTwin, cpin


class PinocchioCasadiTwin(CasadiTwin):
    """Same interface on `pinocchio.casadi` (conda builds); no design-parameter overrides.

    Each primitive is compiled once from SX symbols with Pinocchio's algorithms and then called
    on the inputs, so SX, MX and DM inputs all work; the closure methods are inherited.
    """

    backend = "pinocchio"

    def __init__(self, model: pin.Model, **overrides: Any) -> None:  # pragma: no cover
        if cpin is None:
            raise ImportError("pinocchio.casadi is not available in this installation")
        if any(overrides.values()):
            raise NotImplementedError(
                "the pinocchio.casadi backend has no design-parameter overrides; "
                "use CasadiTwin (backend='native')"
            )
        super().__init__(model)
        self._cmodel = cpin.Model(model)
        self._cdata = self._cmodel.createData()
        self._cache: dict[tuple, ca.Function] = {}

    def _call(self, key: tuple, build: Callable[..., Any], *inputs: Expr):  # pragma: no cover
        """Compile `build(*SX symbols)` once per key, then evaluate it on `inputs`."""
        if key not in self._cache:
            syms = [ca.SX.sym(f"x{k}", dm(x).shape[0]) for k, x in enumerate(inputs)]
            out = build(*syms)
            outs = list(out) if isinstance(out, tuple) else [out]
            self._cache[key] = ca.Function(key[0], syms, [ca.SX(o) for o in outs])
        res = self._cache[key](*[dm(x) for x in inputs])
        return tuple(res) if isinstance(res, tuple) else res

    def _fk(self, q, v=None, a=None):  # pragma: no cover
        m, d = self._cmodel, self._cdata
        if v is None:
            cpin.forwardKinematics(m, d, q)
        else:
            cpin.forwardKinematics(m, d, q, v, a if a is not None else ca.SX.zeros(self.nv))
        cpin.updateFramePlacements(m, d)
        return d

    def frame_placement(self, q, frame):  # pragma: no cover
        k = self.frame_index(frame)

        def build(qs):
            om = self._fk(qs).oMf[k]
            return om.rotation, om.translation

        return self._call(("frame_placement", k), build, q)

    def joint_placement(self, q, joint):  # pragma: no cover
        i = self._joint_index(joint)

        def build(qs):
            om = self._fk(qs).oMi[i]
            return om.rotation, om.translation

        return self._call(("joint_placement", i), build, q)

    def frame_jacobian(self, q, frame):  # pragma: no cover
        k = self.frame_index(frame)

        def build(qs):
            cpin.computeJointJacobians(self._cmodel, self._cdata, qs)
            cpin.updateFramePlacements(self._cmodel, self._cdata)
            return cpin.getFrameJacobian(
                self._cmodel, self._cdata, k, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )

        return self._call(("frame_jacobian", k), build, q)

    def _frame_kin(self, name, getter, q, v, frame, a):  # pragma: no cover
        k = self.frame_index(frame)
        a = ca.DM.zeros(self.nv) if a is None else a

        def build(qs, vs, as_):
            d = self._fk(qs, vs, as_)
            mo = getter(self._cmodel, d, k, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            return ca.vertcat(mo.linear, mo.angular)

        return self._call((name, k), build, q, v, a)

    def frame_velocity(self, q, v, frame):  # pragma: no cover
        return self._frame_kin("frame_velocity", cpin.getFrameVelocity, q, v, frame, None)[:3]

    def frame_acceleration(self, q, v, frame, a=None):  # pragma: no cover
        return self._frame_kin("frame_acceleration", cpin.getFrameAcceleration, q, v, frame, a)

    def frame_classical_acceleration(self, q, v, frame, a=None):  # pragma: no cover
        return self._frame_kin(
            "frame_classical_acceleration", cpin.getFrameClassicalAcceleration, q, v, frame, a
        )[:3]

    def com(self, q):  # pragma: no cover
        return self._call(
            ("com",), lambda qs: cpin.centerOfMass(self._cmodel, self._cdata, qs, False), q
        )

    def integrate(self, q, v_dt):  # pragma: no cover
        return self._call(
            ("integrate",), lambda qs, vs: cpin.integrate(self._cmodel, qs, vs), q, v_dt
        )

    def rnea(self, q, v, a, point_forces=()):  # pragma: no cover
        tau = self._call(
            ("rnea",),
            lambda qs, vs, as_: cpin.rnea(self._cmodel, self._cdata, qs, vs, as_),
            q,
            v,
            a,
        )
        for frame, f_world in point_forces:
            tau = tau - ca.mtimes(self.frame_jacobian(q, frame)[:3, :].T, dm(f_world))
        return tau

    def mass_matrix(self, q):  # pragma: no cover
        def build(qs):
            m = cpin.crba(self._cmodel, self._cdata, qs)
            upper = ca.triu(ca.SX(m))
            return upper + upper.T - ca.diag(ca.diag(upper))

        return self._call(("mass_matrix",), build, q)


