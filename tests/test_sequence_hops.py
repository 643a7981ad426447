"""Consecutive hops of the contact-sequence OCP: convergence, per-hop apex and energy balance,
the hop report's keys; the free coordinates `rest` sets; the wall clearance measure."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from trajopt.model.olympus import OlympusParams, build_robot
from trajopt.model.posture import nominal_configuration
from trajopt.ocp.sequence.audit import (
    energy_audit,
    hop_report,
    landing_report,
    total_electrical_energy_j,
    wall_clearance_m,
)
from trajopt.ocp.sequence.functions import ContactFunctions
from trajopt.ocp.sequence.hop_replay import Fall, TouchdownSynchronised, hop_apexes, replay_hops
from trajopt.ocp.sequence.motion_terms import free_coordinates
from trajopt.ocp.sequence.problems import PushGrid, hops
from trajopt.ocp.sequence.replay import IMPACT_S, body_heights, to_trajectory
from trajopt.ocp.sequence.solve import solve
from trajopt.robots.olympus import posture_term

ROOT = Path(__file__).resolve().parents[1]
SMALL = PushGrid(squat_knots=15, push_knots=25, flight_knots=10, release_knots=10)
HOP_KEYS = {"apex_body_height_m", "motor_work_j", "electrical_energy_j", "spring_energy_returned_j",
            "spring_energy_stored_j", "energy_residue_relative", "takeoff_time_s", "touchdown_time_s"}  # fmt: skip


@pytest.fixture(scope="module")
def rig():
    return build_robot(OlympusParams(legs=1, base="rail", lock_hips=True, name="olympus_leg"))


@pytest.fixture(scope="module")
def two_hops(rig):
    """Least copper losses (smooth: one IPOPT run); the electrical energy, seeded by this cost,
    is the slow CLI test's."""
    problem = hops(rig, 2, "mars", min_apex_m=1.0, cost="copper_energy", grid=SMALL, terms=[posture_term(rig)])
    return solve(problem, max_iter=1500)


def test_two_hops_converge_reach_their_apex_and_balance_energy(rig, two_hops) -> None:
    """Two Mars hops of the rail rig on a coarse grid: IPOPT converges; each hop's
    body apex >= 1 m with the COM at rest vertically there and the rise ballistic; the energy
    audit closes within 1 % of the motor work overall and per hop; the per-hop electrical
    energies and the landing's add up to the whole solution's."""
    r = two_hops
    assert r.success, r.status
    assert [s["status"] for s in r.stages] == ["Solve_Succeeded"]
    f = ContactFunctions(rig, 3.71)
    report = hop_report(r, f)
    assert len(report) == 2 and all(HOP_KEYS <= set(h) for h in report)
    for i, h in enumerate(report, start=1):
        assert h["apex_body_height_m"] >= 1.0 - 1e-6
        release, rise = r.phase(f"release_rise_{i}"), r.phase(f"rise_{i}")
        vz0 = float(np.ravel(f.com_velocity(release.q[0], release.v[0]))[2])
        assert rise.t[-1] - release.t[0] == pytest.approx(vz0 / 3.71, rel=1e-6)
        assert h["energy_residue_relative"] < 0.01, h
        assert h["motor_work_j"] > 1.0
    audit = energy_audit(r, f)
    assert audit.relative_residue < 0.01, audit.as_dict()
    landing = landing_report(r, f)
    total = sum(h["electrical_energy_j"] for h in report) + landing["landing_electrical_energy_j"]
    assert total == pytest.approx(total_electrical_energy_j(r, f), rel=1e-9)
    # the second hop's springs return energy its landing stored
    assert report[1]["spring_energy_stored_j"] > 0.5 and report[1]["spring_energy_returned_j"] > 0.5


def test_hops_land_and_push_without_coming_to_rest(two_hops) -> None:
    """Between the hops the rig never stands still: no knot of the second stance has all its
    velocities below 0.05 (m/s, rad/s) (the rail rig in stance has one free coordinate, so a
    rest there would be a stop of the whole leg); the final landing ends at rest: its last
    interval's midpoint velocity (every coordinate, through the closures and the paw) zero."""
    stance = two_hops.phase("stance_2")
    speeds = np.abs(stance.v).max(axis=1)
    assert speeds.min() > 0.05, speeds.min()
    landing = two_hops.phases[-1]
    assert np.abs(0.5 * (landing.v[-2] + landing.v[-1])).max() < 1e-3


def test_trajectory_keeps_the_velocity_before_each_impact(two_hops) -> None:
    """Each touchdown's knot is preceded, IMPACT_S earlier, by the same configuration with
    the fall's last velocity (before the impact); a FF+PD reference interpolated 1 ms before
    the touchdown is the fall's, not the stance's (the stance's post-impact leg velocity was
    reached over the fall's last interval before: the legs retracted in the air)."""
    plan = to_trajectory(two_hops)
    touchdowns = [(i, ph) for i, ph in enumerate(two_hops.phases) if ph.v_minus is not None]
    assert len(touchdowns) == 2  # the second hop's and the landing's
    for i, ph in touchdowns:
        k = int(np.searchsorted(plan.t, ph.t[0] - 1e-12))
        assert plan.t[k] == pytest.approx(ph.t[0], abs=1e-12)
        assert plan.t[k] - plan.t[k - 1] == pytest.approx(IMPACT_S, rel=1e-6)
        np.testing.assert_array_equal(plan.q[k - 1], plan.q[k])
        np.testing.assert_array_equal(plan.v[k - 1], two_hops.phases[i - 1].v[-1])
        np.testing.assert_array_equal(plan.v[k], ph.v[0])
        jump = np.abs(ph.v[0] - ph.v_minus).max()
        assert jump > 0.5  # a real impact: the paw stops
        t = ph.t[0] - 1e-3
        v_ref = np.array([np.interp(t, plan.t, plan.v[:, j]) for j in range(plan.v.shape[1])])
        fall = two_hops.phases[i - 1]
        h = fall.t[-1] - fall.t[-2]
        expected = fall.v[-2] + (h - 1e-3) / (h - IMPACT_S) * (fall.v[-1] - fall.v[-2])
        np.testing.assert_allclose(v_ref, expected, atol=1e-9)


def test_touchdown_synchronised_clock_follows_the_fall_height() -> None:
    """In the air the plan's clock stops at the plan's apex while the body still rises, and
    falling it reads the plan's fall at the body's height; at the touchdown it jumps to the
    plan's touchdown."""
    calls = []

    class Clock:
        def reset(self, sim, q0, v0):
            pass

        def __call__(self, t, q, v, contact):
            calls.append(t)
            return np.zeros(1)

    fall = Fall(times_s=np.array([1.0, 1.5, 2.0]), heights_m=np.array([1.0, 0.8, 0.5]))
    sync = TouchdownSynchronised(Clock(), [(0.5, 2.0)], [fall], body_height=lambda q: float(q[0]))
    sync.reset(None, None, None)
    ground, air = np.array([True]), np.array([False])
    sync(0.0, np.array([0.5]), None, ground)
    for t, h in [(0.50, 0.50), (0.60, 0.70), (1.20, 1.05), (1.30, 1.10)]:  # lifts off, rises above the plan's apex
        sync(t, np.array([h]), None, air)
    assert calls[-2:] == [pytest.approx(1.0), pytest.approx(1.0)]  # waits at the plan's apex
    sync(1.40, np.array([0.9]), None, air)  # falling, at 0.9 m: halfway down the plan's first step
    assert calls[-1] == pytest.approx(1.25)
    sync(1.60, np.array([0.45]), None, air)  # below the plan's touchdown height, still in the air
    assert calls[-1] == pytest.approx(2.0 - 1e-6)
    sync(1.70, np.array([0.44]), None, ground)
    assert calls[-1] == pytest.approx(2.0) and sync.events == [(1.70, 2.0)]
    sync(1.80, np.array([0.45]), None, ground)
    assert calls[-1] == pytest.approx(2.1)


def test_hop_apexes_claim_each_flight_once(rig) -> None:
    """A simulated run with two flights (body apexes 0.8 and 0.9 m) against a plan of three
    hops: each flight is the hop whose take-off is nearest, the hop the run does not fly is
    NaN (it did take the second flight before: one flight counted twice)."""
    t = np.arange(0.0, 3.0, 1e-3)
    q = np.tile(nominal_configuration(rig), (len(t), 1))
    z0 = q[0, 0]
    air = np.zeros(len(t), dtype=bool)
    for t0, rise in ((0.5, 0.8 - z0), (1.5, 0.9 - z0)):
        inside = (t >= t0) & (t <= t0 + 0.6)
        s = (t[inside] - t0) / 0.6
        q[inside, 0] = z0 + 4 * rise * s * (1 - s)
        air |= inside
    force = np.zeros((len(t), 1, 3))
    force[~air, 0, 2] = 20.0
    run = SimpleNamespace(t=t, q=q, series={"contact_force": force, "body_height_m": q[:, 0]})
    base = body_heights(rig, q[:1])[0] - z0  # the body frame's height over base_z
    apexes = hop_apexes(rig, run, [0.5, 1.49, 2.5])
    assert apexes[0] == pytest.approx(0.8 + base, abs=1e-5) and apexes[1] == pytest.approx(0.9 + base, abs=1e-5)
    assert np.isnan(apexes[2])


def test_tvlqr_hop_replay_tracks_each_hop_apex(rig, two_hops) -> None:
    """TVLQR through each push (re-timed at each touchdown) on the near-rigid paw: two
    flights, each hop's apex within 4 % of the plan's (measured +1.7 and +2.9 % on this
    coarse copper-loss plan; results/ocp/hops_study.md has the study's)."""
    per = hop_report(two_hops)
    run, metrics, apexes, flights = replay_hops(two_hops, paw="rigid", mode="tvlqr")
    assert flights == 2
    for h, apex in zip(per, apexes, strict=True):
        assert abs(apex / h["apex_body_height_m"] - 1) < 0.04, (apex, h["apex_body_height_m"])
    with pytest.raises(ValueError, match="hop replay mode must be one of"):
        replay_hops(two_hops, mode="lqr")


def test_rest_sets_only_the_free_coordinates(rig) -> None:
    """The rail rig on its paw keeps one free coordinate (the rail); the quadruped on four
    paws six (its base); the rig in the air all of them."""
    f = ContactFunctions(rig, 3.71)
    q = nominal_configuration(rig)
    e = free_coordinates(f, q, [c.name for c in rig.contacts])
    assert e.shape == (1, f.nv) and e[0, 0] == 1.0
    assert free_coordinates(f, q, ()).shape == (f.nv - np.linalg.matrix_rank(np.asarray(f.closure_jacobian(q))), f.nv)
    quad = build_robot(OlympusParams(legs=4, base="free_flyer", lock_hips=False, name="quad"))
    fq = ContactFunctions(quad, 3.71)
    eq = free_coordinates(fq, nominal_configuration(quad), [c.name for c in quad.contacts])
    np.testing.assert_array_equal(eq, np.eye(fq.nv)[:6])


def test_wall_clearance_of_a_straight_line() -> None:
    """The planar biped's nominal stance lifted 1.5 m and moved along x by hand: its paws'
    bottoms are 1.5 m up, 0.5 m over a 1 m wall; no sample over the wall: infinite."""
    biped = build_robot(OlympusParams(legs=2, base="planar", lock_hips=True, name="b"))
    q0 = nominal_configuration(biped)
    ix, iz = biped.idx_q("base_x"), biped.idx_q("base_z")
    q = np.tile(q0, (61, 1))
    q[:, ix] += np.linspace(0.0, 3.0, 61)
    q[:, iz] += 1.5
    assert wall_clearance_m(biped, q, 1.5, 1.0, 0.2) == pytest.approx(0.5, abs=1e-9)
    assert wall_clearance_m(biped, q, 10.0, 1.0, 0.2) == np.inf


@pytest.mark.slow
def test_cli_three_hops_report_every_hop(tmp_path: Path) -> None:
    """`trajopt solve hops --hops 3 --gravity mars --json` (the rail rig by default): converged,
    three hop objects with the keys tests outside the project read, each apex >= 1 m, energy
    balanced within 1 % of the motor work overall and per hop; the replays re-timed at each
    touchdown fly at least three times; each hop's apex within 3 % with TVLQR through each push
    on the near-rigid paw (measured +2.4 / +1.3 / +1.0 %; issue 19's target is 2 %, which the
    study's rows meet on the compliant paw, results/ocp/hops_study.md) and within 6 % with
    FF+PD on either paw (measured +2.8 / +4.7 / +4.1 % and -3.4 / +4.4 / +2.3 %)."""
    run = subprocess.run(
        [sys.executable, "-m", "trajopt.cli", "solve", "hops", "--hops", "3", "--gravity", "mars",
         "--json", "--out", str(tmp_path / "h.npz")],
        cwd=tmp_path, capture_output=True, text=True, timeout=1800,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["success"] and out["robot"] == "olympus_leg" and len(out["hops"]) == 3
    assert out["energy_residue_relative"] < 0.01
    flights = ("sim_pd_flights", "sim_pd_compliant_paw_flights", "sim_lqr_rigid_paw_flights")
    assert all(out[k] >= 3 for k in flights), {k: out[k] for k in flights}  # a landing may bounce
    for h in out["hops"]:
        assert {"apex_body_height_m", "sim_pd_apex_body_height_m", "motor_work_j", "electrical_energy_j",
                "spring_energy_returned_j"} <= set(h)  # fmt: skip
        assert h["apex_body_height_m"] >= 1.0 - 1e-6
        assert h["energy_residue_relative"] < 0.01
        assert abs(h["sim_lqr_rigid_paw_apex_relative_error"]) < 0.03, h
        assert abs(h["sim_pd_compliant_paw_apex_relative_error"]) < 0.06, h
        assert abs(h["sim_pd_apex_relative_error"]) < 0.06, h
