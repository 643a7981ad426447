"""The rail vertical-jump OCP against physics it was not built from.

Facts asserted (tolerances could fail): the NLP's apex equals the apex recomputed with
Pinocchio's COM algorithms (1e-6 m); closures hold at every knot (1e-8 m); the compliant
stance paw obeys the simulator's own contact laws (trajopt.sim.contact) at every knot (1e-6 N),
starts compressed by the weight / (n_paws k) and lifts off with zero force; torques respect the
limit and the AK70-10 envelope (1e-6 Nm); the energy balance (motor work - joint losses + paw
contact work - energy gained) closes: RATTLE within 0.5 % of the motor work, implicit Euler
with a small positive numerical dissipation (a fake energy source would make it negative);
replaying the torques in the forward simulator (RK4, the same compliant paw) reproduces the
apex within 1.5 % open loop and with feedforward + PD; the rigid-paw OCP replays within 1 % on
a near-rigid paw (its own contact model).
"""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.ocp.library import vertical_jump
from trajopt.ocp.solve import InfeasibleRequest, solve
from trajopt.ocp.transcription import JumpTranscription
from trajopt.ocp.validate import energy_audit, replay, residuals


@pytest.fixture(scope="module")
def earth_870():
    # 50 knots: the compliant stance step (<= 2.2 ms) leaves Earth's ~0.11 s push its length
    problem = vertical_jump(gravity="earth", spring_n_per_m=870.0, knots=50)
    result = solve(problem)
    assert result.success, result.status
    return problem, result


def test_metrics_match_pinocchio_and_limits_hold(earth_870):
    problem, result = earth_870
    m = result.metrics
    assert abs(m["apex_body_height_m"] - m["nlp_apex_body_height_m"]) < 1e-6
    # a real jump: well above standing (0.47 m), below the 2 m no robot of this kind reaches
    assert 1.3 < m["apex_body_height_m"] < 2.2
    tr = JumpTranscription(problem)
    res = residuals(result, tr)
    assert res["max_closure_residual_m"] < 1e-8
    assert res["max_contact_law_residual_n"] < 1e-6
    assert res["min_paw_penetration_m"] > 0.0  # in contact until the lift-off knot
    # static start on the compressed paw: delta_0 = weight / (n_paws k)
    f = tr.fns
    k = problem.loss_model().contact.stiffness_n_per_m
    assert abs(m["initial_paw_penetration_m"] - f.weight_n / (f.n_paws * k)) < 1e-9
    assert abs(m["initial_normal_force_n"] - f.weight_n) < 1e-6
    traj = result.trajectory
    n = problem.stance.knots
    tau = traj.series["tau"][: n + 1]
    act = tr.fns.actuators
    for a in act:
        t_a, w = tau[1:, a.idx_v], traj.v[1 : n + 1, a.idx_v]
        k = a.peak_torque_nm / (a.no_load_speed_rad_s - a.full_torque_speed_rad_s)
        assert np.all(np.abs(t_a) <= problem.limits.torque_limit_nm + 1e-6)
        assert np.all(t_a <= k * (a.no_load_speed_rad_s - w) + 1e-6)
        assert np.all(-t_a <= k * (a.no_load_speed_rad_s + w) + 1e-6)
    fz = traj.series["contact_force"][: n + 1, 0, 2]
    assert np.all(fz >= -1e-6) and abs(fz[-1]) < 1e-6
    theta = np.degrees(0.5 * (traj.q[:, 3] - traj.q[:, 1]))
    assert theta.max() <= problem.limits.squat_deg + 1e-6


def test_energy_audit_closes_rattle(earth_870):
    problem, result = earth_870
    audit = energy_audit(result, JumpTranscription(problem).fns)
    work = audit["motor_work_j"]
    assert work > 30.0  # the motors do the jump
    assert abs(audit["numerical_dissipation_j"]) < 0.005 * work


def test_energy_audit_implicit_euler_dissipates():
    problem = vertical_jump(spring_n_per_m=870.0, knots=30).with_(
        scheme="implicit-euler", paw_contact="rigid"
    )
    result = solve(problem)
    audit = energy_audit(result, JumpTranscription(problem).fns)
    work = audit["motor_work_j"]
    assert audit["numerical_dissipation_j"] >= -1e-6 * work
    assert audit["numerical_dissipation_j"] < 0.06 * work


def _stiff_paw():
    from trajopt.ocp.validate import loss_model_for, near_rigid_paw

    return near_rigid_paw(loss_model_for(vertical_jump()))


@pytest.mark.parametrize("mode", ["open-loop", "feedforward-pd", "feedforward-lqr"])
def test_simulator_replay(earth_870, mode):
    """The compliant-paw OCP and the simulator describe the same robot: same apex (1.5 %)."""
    _, result = earth_870
    compliant = replay(result, mode)
    assert abs(compliant["apex_relative_error"]) < 0.015, compliant


@pytest.fixture(scope="module")
def earth_870_rigid():
    problem = vertical_jump(gravity="earth", spring_n_per_m=870.0, knots=30)
    result = solve(problem.with_(paw_contact="rigid"))
    assert result.success, result.status
    return result


def test_rigid_paw_replays_on_a_near_rigid_paw(earth_870_rigid):
    """The rigid-paw option's transcription check: its own contact model in the simulator."""
    rigid = replay(earth_870_rigid, "open-loop", loss=_stiff_paw())
    assert abs(rigid["apex_relative_error"]) < 0.01, rigid
    lqr = replay(earth_870_rigid, "feedforward-lqr", loss=_stiff_paw())  # the paw pinned
    assert lqr["trajectory"].metadata["controller"]["lqr"]["stance"] == "pinned"
    assert abs(lqr["apex_relative_error"]) < 0.01, lqr
    res = residuals(earth_870_rigid, JumpTranscription(earth_870_rigid.problem))
    assert res["max_paw_drift_m"] < 1e-8 and res["max_paw_height_error_m"] < 1e-8


def test_compliant_stance_resolves_the_contact_mode(earth_870):
    """The stance step resolves the paw's contact mode (omega h <= 0.5), and the compliant
    paw compresses under the push: the peak penetration is the peak force / k."""
    from trajopt.ocp.transcription import CONTACT_MODE_RESOLUTION

    problem, result = earth_870
    tr = JumpTranscription(problem)
    n = problem.stance.knots
    h = result.metrics["stance_duration_s"] / n
    assert tr.contact_mode_rad_s() * h <= CONTACT_MODE_RESOLUTION * (1 + 1e-6)
    res = residuals(result, tr)
    fz = result.trajectory.series["contact_force"][: n + 1, 0, 2]
    k = problem.loss_model().contact.stiffness_n_per_m
    assert res["max_paw_penetration_m"] > 0.5 * fz.max() / k  # HC damping shifts the peak


def test_free_flight_posture_raises_body_and_tuck_raises_paw(earth_870):
    _, nominal = earth_870
    body = solve(vertical_jump(spring_n_per_m=870.0, knots=50, flight_posture="free"))
    paw = solve(
        vertical_jump(
            spring_n_per_m=870.0, knots=50, flight_posture="free", objective="paw-clearance"
        )
    )
    assert body.success and paw.success
    m0 = nominal.metrics
    # extending the legs at the apex raises the body (a few mm: the moving links are ~0.9 of
    # 3.95 kg and straighten by ~2 cm); tucking them raises the paw by decimetres
    assert body.metrics["apex_body_height_m"] > m0["apex_body_height_m"] + 0.001
    assert paw.metrics["paw_clearance_m"] > m0["paw_clearance_m"] + 0.05


def test_mars_jumps_higher_by_the_gravity_ratio():
    # 50 knots: the compliant stance step (<= 2.2 ms) must cover Earth's ~0.1 s push
    earth = solve(vertical_jump(gravity="earth", knots=50))
    mars = solve(vertical_jump(gravity="mars", knots=50))
    assert earth.success and mars.success
    # the rise above take-off scales like 1/g if the push were gravity-free; gravity during the
    # push makes Mars slightly better than the ratio 9.81/3.71 = 2.64
    rise_e = earth.metrics["com_apex_m"] - 0.45
    rise_m = mars.metrics["com_apex_m"] - 0.45
    assert 2.4 < rise_m / rise_e < 3.2


def test_weak_motors_get_an_explanation():
    with pytest.raises(InfeasibleRequest, match="torque_limit_nm"):
        solve(vertical_jump(torque_limit_nm=0.5))


def test_failed_solve_is_reported_not_saved(tmp_path):
    result = solve(vertical_jump(knots=30), max_iter=3)
    assert not result.success
    assert "Maximum_Iterations" in result.status
    with pytest.raises(RuntimeError, match="refusing"):
        result.save(tmp_path / "x")


def test_warm_start_converges_fast(earth_870, tmp_path):
    problem, result = earth_870
    result.save(tmp_path / "r")
    from trajopt.ocp.solve import load_warm_start

    again = solve(problem, warm_start=load_warm_start(tmp_path / "r.npz"))
    assert again.success
    assert again.iterations < max(10, result.iterations // 2)
    assert abs(again.metrics["apex_body_height_m"] - result.metrics["apex_body_height_m"]) < 1e-5


def test_continuation_reports_the_cost_of_all_its_solves():
    """`solve_continuation`: the last stage's result, with the iterations and solver time
    summed over the stages (a warm-started Mars jump after an Earth one)."""
    from trajopt.ocp.solve import solve_continuation

    earth = vertical_jump(gravity="earth", knots=40)
    result = solve_continuation((earth, earth.with_(gravity="mars")))
    stages = result.metrics["continuation"]
    assert result.success and [s["status"] for s in stages] == ["Solve_Succeeded"] * 2
    assert result.problem.gravity_m_s2 == pytest.approx(3.71, abs=0.01)
    assert result.iterations == sum(s["iterations"] for s in stages) > stages[-1]["iterations"]
    assert result.solve_time_s == pytest.approx(sum(s["time_s"] for s in stages), rel=1e-12)


def test_least_energy_jump_to_a_target_height(earth_870_rigid):
    """Reaching 90 % of the best apex costs less electrical energy than the best jump, and the
    height constraint is active (spending more would only raise the jump). Rigid paw: with the
    compliant paw this 30-knot energy problem hits IPOPT's iteration limit (a known gap)."""
    best = earth_870_rigid
    target = 0.9 * best.metrics["apex_body_height_m"]
    cheap = solve(
        vertical_jump(
            spring_n_per_m=870.0, knots=30, objective="energy", target_height_m=target
        ).with_(paw_contact="rigid")
    )
    assert cheap.success, cheap.status
    assert abs(cheap.metrics["apex_body_height_m"] - target) < 1e-4
    assert cheap.metrics["electrical_energy_j"] < 0.95 * best.metrics["electrical_energy_j"]


def test_planar_compliant_start_has_independent_constraints():
    """The planar compliant start (statics on the paw, the paw's compliant law at rest) states
    the horizontal balance once: at the optimum IPOPT's multipliers stay bounded (< 1e4; the
    duplicated f_x = 0 row drove two of them to 1e13-1e15) and the paw's static f_x is zero."""
    problem = vertical_jump(gravity="earth", base="planar")
    result = solve(problem)
    assert result.success, result.status
    lam = np.asarray(result.raw["lam_g"])
    assert np.max(np.abs(lam)) < 1e4
    tr = JumpTranscription(problem)
    tr.set_warm_start(result.raw)
    fx0 = np.atleast_1d(tr.opti.debug.value(tr.expr["initial_force"], tr.opti.initial()))[0::2]
    assert np.max(np.abs(fx0)) < 1e-8 * tr.fns.weight_n
