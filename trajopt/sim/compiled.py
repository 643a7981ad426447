"""The simulator's right-hand side and control period as compiled C (`SimOptions.dynamics`).

Same physics as :meth:`trajopt.sim.simulator.Simulator._rhs`, written once with CasADi on the
:class:`~trajopt.dynamics.twin.CasadiTwin` of the simulator's model: motor torque-speed
envelope, joint damping and tanh Coulomb friction, tension-only knee springs
(:func:`trajopt.dynamics.forces.spring_law`), the compliant paw (Hunt-Crossley normal force and
elasto-plastic friction with its stick anchors as state) and the loop closures.

Closures: Pinocchio's `constraintDynamics` with LOCAL CONTACT_3D constraints imposes, in the
frame of the first calf tip, a_rel + kd v_rel + kp r = 0 with r = p1 - p2; multiplied by that
frame's rotation this is the world-axes condition J a + dJ/dt v + kd J v + kp r = 0. The
simulator's robots are planar (sagittal, x-z): the out-of-plane row is identically zero (which
is why Pinocchio needs its proximal mu), so here the x and z rows are solved exactly in the
KKT system [M J^T; J 0] [a; -lambda] = [tau - nle; -(dJ/dt v + kd J v + kp r)]. Pinocchio's
proximal iterations converge to the same solution (tests/test_sim_compiled.py measures the
agreement).

One compiled function per integration variant (scheme, substeps) runs a whole 2 ms control
period (zero-order hold on the commanded torques) in C, with the same stage order and friction
anchor updates as the Python loop, and returns the record of the period's first state (the
delivered torques, contact forces, paw heights, body position, closure residual) and the
kinematics of its last state that the run needs to choose the next period's variant. Python
then runs once per control period. The generated C is compiled once with gcc into the cache of
:mod:`trajopt.codegen` (a few seconds; later loads take milliseconds) and called through
ctypes on preallocated buffers.
"""

from __future__ import annotations

import ctypes
import hashlib
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pinocchio as pin

from trajopt.codegen import compile_c, generate, library_path, require_gcc
from trajopt.dynamics.forces import spring_law
from trajopt.dynamics.twin import CasadiTwin
from trajopt.sim.contact import anchor_after_slip, friction_force, normal_force
from trajopt.sim.simulator import integrate_period

COMPILE_FLAGS = ("-O2",)
IN_PLANE_ROWS = (0, 2)  # world x and z: the sagittal plane of the simulator's robots
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
LIBRARY = "trajopt_sim"
NEEDED_BY = "SimOptions.dynamics='compiled'"
# The modules whose code ends up in the generated C (a change in them is a new cache key).
_CODE = (
    "trajopt.sim.compiled",
    "trajopt.sim.contact",
    "trajopt.dynamics.twin",
    "trajopt.dynamics.forces",
)


@dataclass(frozen=True)
class Layout:
    """Offsets of the blocks of the flat input and output vectors of a period function."""

    nq: int
    nv: int
    n_act: int
    n_paws: int

    @property
    def n_in(self) -> int:  # q, v, tau_cmd, anchors (x, y per paw), anchor valid per paw
        return self.nq + self.nv + self.n_act + 3 * self.n_paws

    @property
    def n_state_out(self) -> int:  # q, v, anchors, valid at the end of the period
        return self.nq + self.nv + 3 * self.n_paws

    @property
    def n_out(self) -> int:
        # state, a1 (nv), tau_act, forces (3 per paw), anchors and valid after the first
        # record, paw lows, body (3), closure, sum of q and v (finite?), and at the end
        # state: the largest |v_i| and the lowest paw
        return self.n_state_out + self.nv + self.n_act + 7 * self.n_paws + 3 + 4


class _Laws:
    """The right-hand side of the simulator as CasADi SX expressions."""

    def __init__(self, sim) -> None:
        self.sim = sim
        self.twin = CasadiTwin(sim.model)
        self.contact = sim.loss.contact
        self._check_planar()

    def _check_planar(self) -> None:
        """The closure rows kept (world x, z) must carry the whole constraint: the others'
        Jacobian rows are zero at a generic configuration."""
        sim = self.sim
        model, data = sim.model, sim.model.createData()
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        off = [r for r in range(3) if r not in IN_PLANE_ROWS]
        for c in sim.closures:
            jac = pin.getFrameJacobian(model, data, c.frame1_id, LWA)
            jac = jac - pin.getFrameJacobian(model, data, c.frame2_id, LWA)
            if np.abs(jac[off, :]).max() > 1e-12:
                raise NotImplementedError(
                    f"SimOptions.dynamics='compiled': closure {c.name!r} is not planar in the "
                    "world x-z plane (its out-of-plane Jacobian row is not zero); use "
                    "dynamics='pinocchio'"
                )

    def motor(self, tau_cmd, speed):
        """Delivered motor torques (the torque-speed envelope of Simulator.motor_torque)."""
        out = []
        for i, (peak, w_full, w_free) in enumerate(self.sim._motors):
            t, w = tau_cmd[i], speed[i]
            taper = ca.fmin(peak, peak * ca.fmax(0.0, (w_free - ca.fabs(w)) / (w_free - w_full)))
            bound = ca.if_else(t * w > 0.0, taper, peak)
            out.append(ca.fmin(ca.fmax(t, -bound), bound))
        return ca.vertcat(*out)

    def rhs(self, q, v, tau_cmd, anchor, valid, record: bool):
        """(a, anchor, valid, tau_act, forces) like Simulator._rhs with `record`."""
        sim, twin, c = self.sim, self.twin, self.contact
        tau = -ca.DM(sim._damping) * v
        if sim._has_coulomb:
            tau = tau - ca.DM(sim._coulomb) * ca.tanh(v / sim._veps)
        tau_act = self.motor(tau_cmd, v[sim._actuated_v_list])
        for k, i in enumerate(sim._actuated_v_list):
            tau[i] = tau[i] + tau_act[k]
        for spring, f1, f2 in sim.springs:
            delta = twin.frame_position(q, f1) - twin.frame_position(q, f2)
            length = ca.sqrt(ca.dot(delta, delta))
            jac_rel = twin.frame_jacobian(q, f1)[:3, :] - twin.frame_jacobian(q, f2)[:3, :]
            jac = ca.mtimes((delta / length).T, jac_rel)
            tension = spring_law(length, ca.mtimes(jac, v), spring, None, ca)[1]
            tau = tau - tension * jac.T
        new_anchor, new_valid, forces = [], [], []
        for i, paw in enumerate(sim.paws):
            pos = twin.frame_position(q, paw.frame_id)
            jac = twin.frame_jacobian(q, paw.frame_id)[:3, :]
            vel = ca.mtimes(jac, v)
            pen = paw.radius_m - (pos[2] - sim._ground)
            touching = pen > 0.0
            was = valid[i] > 0.5
            # a paw touching without an anchor sticks where it is (any call, as in _rhs)
            ax = ca.if_else(touching * (1 - was), pos[0], anchor[2 * i])
            ay = ca.if_else(touching * (1 - was), pos[1], anchor[2 * i + 1])
            fn = normal_force(c, pen, -vel[2], ca)
            fx = friction_force(c, fn, pos[0] - ax, vel[0], ca)[0]
            fy = friction_force(c, fn, pos[1] - ay, vel[1], ca)[0]
            tau = tau + ca.mtimes(jac.T, ca.vertcat(fx, fy, fn))
            if record:  # the anchor slides to the friction limit; a paw in the air lets go
                ax = anchor_after_slip(c, fn, pos[0], ax, ca)
                ay = anchor_after_slip(c, fn, pos[1], ay, ca)
                new_valid.append(ca.if_else(touching, 1.0, 0.0))
            else:
                new_valid.append(ca.if_else(touching, 1.0, valid[i]))
            new_anchor += [ax, ay]
            forces += [fx, fy, fn]
        a = self.constrained_acceleration(q, v, tau)
        return a, ca.vertcat(*new_anchor), ca.vertcat(*new_valid), tau_act, ca.vertcat(*forces)

    def constrained_acceleration(self, q, v, tau):
        """Solve the KKT system of the closures (x, z rows) with Baumgarte stabilisation."""
        sim, twin = self.sim, self.twin
        o = sim.options
        rows = list(IN_PLANE_ROWS)
        jac, rhs = [], []
        for c in sim.closures:
            f1, f2 = c.frame1_id, c.frame2_id
            j = twin.frame_jacobian(q, f1)[:3, :] - twin.frame_jacobian(q, f2)[:3, :]
            drift = twin.frame_classical_acceleration(q, v, f1) - twin.frame_classical_acceleration(
                q, v, f2
            )
            r = twin.frame_position(q, f1) - twin.frame_position(q, f2)
            j = j[rows, :]
            jac.append(j)
            rhs.append(-(drift[rows] + o.baumgarte_kd * ca.mtimes(j, v) + o.baumgarte_kp * r[rows]))
        mass = twin.mass_matrix(q)
        nle = twin.nonlinear_effects(q, v)
        nv = sim.model.nv
        if not jac:
            return ca.solve(mass, tau - nle)
        jc = ca.vertcat(*jac)
        nc = jc.shape[0]
        kkt = ca.vertcat(ca.horzcat(mass, jc.T), ca.horzcat(jc, ca.SX.zeros(nc, nc)))
        sol = ca.solve(kkt, ca.vertcat(tau - nle, *rhs))
        return sol[:nv]

    def observe(self, q):
        """Paw lows, body position and the largest closure residual at q."""
        sim, twin = self.sim, self.twin
        lows = [twin.frame_position(q, p.frame_id)[2] - p.radius_m - sim._ground for p in sim.paws]
        closure = 0.0
        for c in sim.closures:
            r = twin.frame_position(q, c.frame1_id) - twin.frame_position(q, c.frame2_id)
            closure = ca.fmax(closure, ca.sqrt(ca.dot(r, r)))
        body = twin.frame_position(q, sim.body_frame_id)
        return ca.vertcat(*lows), body, closure


def _functions(sim, variants) -> list[ca.Function]:
    """The functions to compile: `rhs` (for `acceleration`) and, per variant, a period from
    its first state and one resumed after the first record (MX graphs calling the SX
    right-hand sides: a small C file, compiled in seconds)."""
    laws = _Laws(sim)
    lay = Layout(sim.model.nq, sim.model.nv, len(sim.robot.actuators), len(sim.paws))
    nq, nv, na, npw = lay.nq, lay.nv, lay.n_act, lay.n_paws
    x = ca.MX.sym("x", lay.n_in)
    q, v = x[:nq], x[nq : nq + nv]
    tau_cmd = x[nq + nv : nq + nv + na]
    anchor = x[nq + nv + na : nq + nv + na + 2 * npw]
    valid = x[nq + nv + na + 2 * npw :]
    opts = {"cse": True}
    rhs_args = [ca.SX.sym(n, k) for n, k in (("q", nq), ("v", nv), ("u", na))]
    rhs_args += [ca.SX.sym("anchor", 2 * npw), ca.SX.sym("valid", npw)]
    stage = ca.Function("stage", rhs_args, list(laws.rhs(*rhs_args, record=False)[:3]), opts)
    rec = ca.Function("rec", rhs_args, list(laws.rhs(*rhs_args, record=True)), opts)
    qs, vs = ca.SX.sym("q", nq), ca.SX.sym("v", nv)
    integrate = ca.Function("integrate", [qs, vs], [laws.twin.integrate(qs, vs)], opts)
    observe = ca.Function("observe", [qs], list(laws.observe(qs)), opts)
    out = [ca.Function("rhs", [x], [stage(q, v, tau_cmd, anchor, valid)[0]])]
    period = sim.options.control_period_s
    a_given = ca.MX.sym("a1", nv)
    for scheme, n_sub in variants:
        for resume in (False, True):
            held = {"anchor": anchor, "valid": valid}  # the friction anchors, stage to stage

            def record(qk, vk, held=held):
                a, held["anchor"], held["valid"], tau_act, forces = rec(
                    qk, vk, tau_cmd, held["anchor"], held["valid"]
                )
                return a, tau_act, forces

            def at_stage(qk, vk, held=held):
                a, held["anchor"], held["valid"] = stage(
                    qk, vk, tau_cmd, held["anchor"], held["valid"]
                )
                return a

            if resume:  # the record of the first state was taken before: a1 is given
                a1, tau_act, forces = a_given, ca.MX.zeros(na), ca.MX.zeros(3 * npw)
            else:
                a1, tau_act, forces = record(q, v)
            first = (a1, tau_act, forces, held["anchor"], held["valid"])
            qk, vk = integrate_period(
                lambda qk, vk: record(qk, vk)[0], at_stage, integrate,
                q, v, a1, scheme, n_sub, period,
            )  # fmt: skip
            an, va = held["anchor"], held["valid"]
            lows, body, closure = observe(q)
            end_lows = observe(qk)[0]
            end_low = end_lows[0]
            for i in range(1, npw):
                end_low = ca.fmin(end_low, end_lows[i])
            state_sum = ca.sum1(q) + ca.sum1(v)
            end_speed = ca.mmax(ca.fabs(vk))
            y = ca.vertcat(qk, vk, an, va, *first, lows, body, closure, state_sum, end_speed,
                           end_low)  # fmt: skip
            assert y.numel() == lay.n_out
            name = variant_name(scheme, n_sub, resume)
            inputs = [ca.vertcat(x, a_given)] if resume else [x]
            out.append(ca.Function(name, inputs, [y], opts))
    return out


def cache_key(sim, variants) -> str:
    """Hash of everything the generated code depends on: the Pinocchio model (with gravity
    and armature), the losses and contact law, springs, paws, closures, motor envelopes, the
    options it bakes in, the variants, and the code that writes it (and CasADi's version)."""
    import importlib

    o = sim.options
    parts = [
        sim.model.saveToString(),
        sim._damping.tolist(), sim._coulomb.tolist(), sim._veps, sim._has_coulomb,
        repr(sim.loss.contact), [(repr(s), f1, f2) for s, f1, f2 in sim.springs],
        [(p.frame_id, p.radius_m) for p in sim.paws],
        [(c.name, c.frame1_id, c.frame2_id) for c in sim.closures],
        sim._motors, sim._actuated_v_list, sim.body_frame_id, sim._ground,
        o.baumgarte_kp, o.baumgarte_kd, o.control_period_s, list(variants),
        ca.__version__, COMPILE_FLAGS,
    ]  # fmt: skip
    digest = hashlib.sha256(repr(parts).encode())
    for module in _CODE:
        digest.update(Path(importlib.import_module(module).__file__).read_bytes())
    return digest.hexdigest()


def variant_name(scheme: str, n_sub: int, resume: bool = False) -> str:
    """Name of the C function of a period variant; `resume`: the one that starts from a
    given first-stage acceleration and the anchors after the first record (see `finish`)."""
    return f"{'resume' if resume else 'period'}_{scheme}_{n_sub}"


class _Compiled:
    """One generated C function called through ctypes on preallocated flat buffers."""

    def __init__(self, lib: ctypes.CDLL, name: str, n_in: int, n_out: int) -> None:
        self.fn = getattr(lib, name)
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(lib, f"{name}_work")(*[ctypes.byref(s) for s in sizes])
        n_arg, n_res, n_iw, n_w = (s.value for s in sizes)
        self.x = np.zeros(n_in)
        self.y = np.zeros(n_out)
        ptr = ctypes.POINTER(ctypes.c_double)
        self._arg = (ptr * max(n_arg, 1))(self.x.ctypes.data_as(ptr))
        self._res = (ptr * max(n_res, 1))(self.y.ctypes.data_as(ptr))
        self._iw = (ctypes.c_longlong * max(n_iw, 1))()
        self._w = (ctypes.c_double * max(n_w, 1))()
        self.fn.restype = ctypes.c_int

    def __call__(self) -> np.ndarray:
        """Evaluate on `self.x` (filled by the caller); the result is in `self.y`."""
        if self.fn(self._arg, self._res, self._iw, self._w, 0):
            raise RuntimeError("compiled simulator function failed")
        return self.y


class CompiledDynamics:
    """The compiled right-hand side and period functions of one Simulator.

    Built from the simulator's model, losses, gravity and options; `variants` are the
    (scheme, substeps) pairs its run can choose. Raises RuntimeError naming the option when gcc
    is missing.
    """

    def __init__(self, sim, variants) -> None:
        self.layout = Layout(sim.model.nq, sim.model.nv, len(sim.robot.actuators), len(sim.paws))
        self.variants = tuple(dict.fromkeys(variants))
        require_gcc(NEEDED_BY)
        key = cache_key(sim, self.variants)
        self.library = library_path(LIBRARY, key)
        self.build_time_s = self.compile_time_s = 0.0
        if not self.library.exists():  # generate the code (a second or so) and compile it
            t0 = time.perf_counter()
            funcs = _functions(sim, self.variants)
            self.build_time_s = time.perf_counter() - t0

            def write(fname: str) -> None:
                gen = ca.CodeGenerator(fname, {"casadi_int": "long long int"})
                for f in funcs:
                    gen.add(f)
                gen.generate()

            source = generate(write, LIBRARY)
            try:
                self.library, self.compile_time_s = compile_c(
                    source, LIBRARY, flags=COMPILE_FLAGS, needed_by=NEEDED_BY, digest=key
                )
            finally:
                shutil.rmtree(source.parent, ignore_errors=True)
        lib = ctypes.CDLL(str(self.library))
        lay = self.layout
        self._rhs = _Compiled(lib, "rhs", lay.n_in, lay.nv)
        self.periods = {
            var: _Compiled(lib, variant_name(*var), lay.n_in, lay.n_out) for var in self.variants
        }
        self._slices = self._offsets(lay)
        self.resumes = {
            var: _Compiled(lib, variant_name(*var, resume=True), lay.n_in + lay.nv, lay.n_out)
            for var in self.variants
        }

    def acceleration(self, q, v, tau_cmd, anchors=None) -> np.ndarray:
        """Constrained acceleration; `anchors` (x, y per paw, NaN: none) like the paws' state
        (None: no paw has an anchor, as in a fresh Simulator)."""
        lay = self.layout
        x = self._rhs.x
        x[: lay.nq] = q
        x[lay.nq : lay.nq + lay.nv] = v
        x[lay.nq + lay.nv : lay.nq + lay.nv + lay.n_act] = tau_cmd
        self._set_anchors(x, anchors)
        return self._rhs().copy()

    def _set_anchors(self, x, anchors) -> None:
        lay = self.layout
        k = lay.nq + lay.nv + lay.n_act
        npw = lay.n_paws
        if anchors is None:
            x[k : k + 3 * npw] = 0.0
            return
        a = np.asarray(anchors, dtype=float).reshape(npw, 2)
        ok = np.isfinite(a[:, 0])
        x[k : k + 2 * npw] = np.where(ok[:, None], a, 0.0).ravel()
        x[k + 2 * npw : k + 3 * npw] = ok

    # ------------------------------------------------------------------ the run's periods
    @staticmethod
    def _offsets(lay: Layout) -> SimpleNamespace:
        """Slices of the blocks of the input and output vectors (see Layout)."""
        nq, nv, na, npw = lay.nq, lay.nv, lay.n_act, lay.n_paws
        k_in = nq + nv + na
        k = lay.n_state_out
        blocks = {}
        for name, size in (("a1", nv), ("tau_act", na), ("forces", 3 * npw),
                           ("recorded_anchors", 3 * npw), ("lows", npw), ("body", 3)):  # fmt: skip
            blocks[name] = slice(k, k + size)
            k += size
        return SimpleNamespace(
            q=slice(0, nq),
            v=slice(nq, nq + nv),
            tau=slice(nq + nv, k_in),
            anchors=slice(k_in, k_in + 3 * npw),
            given_a1=slice(lay.n_in, lay.n_in + nv),
            end_anchors=slice(nq + nv, lay.n_state_out),
            closure=k,
            state_sum=k + 1,
            end_speed=k + 2,
            n_paws=npw,
            **blocks,
        )

    def reset(self) -> None:
        """No paw has a friction anchor (the start of a run)."""
        lay = self.layout
        self._anchors = np.zeros(3 * lay.n_paws)
        self._started = None

    def start(self, q, v, tau_cmd, variant):
        """Run one period from (q, v) with `variant` and return the record of its first state:
        (a1, delivered torques, contact forces (n_paws x 3), paw lows, body position,
        closure residual, sum of q and v), views valid until the next `start`. The end state
        is kept for `finish`."""
        s = self._slices
        fn = self.periods[variant]
        x = fn.x
        x[s.q] = q
        x[s.v] = v
        x[s.tau] = tau_cmd
        x[s.anchors] = self._anchors
        y = fn()
        self._started = variant
        return (y[s.a1], y[s.tau_act].tolist(), y[s.forces].reshape(s.n_paws, 3),
                y[s.lows].tolist(), y[s.body], float(y[s.closure]), float(y[s.state_sum]))  # fmt: skip

    def finish(self, q, v, variant, rerun: bool):
        """End state (q, v) of the period begun by `start`, its largest |v_i| and its lowest
        paw height.

        With `rerun` (the run projected the state onto the closures after the record) or a
        `variant` other than the one started, the period is integrated again from (q, v) as
        the Python loop does: first stage with the recorded acceleration, anchors as the
        record left them."""
        s = self._slices
        y = self.periods[self._started].y
        if rerun or variant != self._started:
            fn = self.resumes[variant]
            x = fn.x
            x[s.q] = q
            x[s.v] = v
            x[s.tau] = self.periods[self._started].x[s.tau]
            x[s.anchors] = y[s.recorded_anchors]
            x[s.given_a1] = y[s.a1]
            y = fn()
        self._anchors = y[s.end_anchors]  # read by the next `start` before any call
        return y[s.q].copy(), y[s.v].copy(), float(y[s.end_speed]), float(y[-1])
