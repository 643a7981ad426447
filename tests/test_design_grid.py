"""Grid machinery: design space, mass model, streaming/resumable store, backends, CLI."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from trajopt.cli import main
from trajopt.design.evaluate import JumpProtocol, failed
from trajopt.design.grid import run_grid
from trajopt.design.space import GridSpec, Sweep, design_params, make_design
from trajopt.design.store import StoreError, read_grid_csv
from trajopt.design.summary import summarize
from trajopt.model.olympus import build_robot

ROOT = Path(__file__).resolve().parents[1]
SMALL = GridSpec(l1=Sweep(0.14, 0.22, 0.04), l3=Sweep(0.26, 0.34, 0.04), k=Sweep(600, 1000, 400))


def toy_jump(design, protocol):
    """A closed-form stand-in: ballistic apex of a point mass launched by a fixed energy."""
    if design.l1_m > design.l3_m - 0.05:
        return failed("cannot_close_at_squat")
    nominal = design.l1_m * math.cos(0.3) + design.l3_m
    energy = 40.0 * design.l1_m / design.l3_m + 1e-3 * design.k_n_per_m
    apex = nominal + energy / (7.9 * protocol.gravity_m_s2)
    return {
        "body_max_m": apex,
        "body_min_m": 0.5 * nominal,
        "body_nominal_m": nominal,
        "paw_max_m": apex - nominal,
        "paw_min_m": 0.0,
        "squatted": True,
        "lifted_off": True,
        "landed": True,
        "status": "ok",
    }


def raising_jump(design, protocol):
    if design.k_n_per_m > 900:
        raise FloatingPointError("simulation diverged")
    return toy_jump(design, protocol)


# ---- design space and mass model -----------------------------------------------------------
def test_paper_grid_has_12505_designs_in_fixed_order():
    designs = GridSpec().designs()
    assert len(designs) == 41 * 61 * 5 == 12505
    assert designs[0].key == (
        "symmetric",
        "0.0900",
        "0.1000",
        "0.1000",
        "0.1500",
        "0.1500",
        "600.0",
    )
    assert designs[-1].key[2] == "0.3000" and designs[-1].key[4] == "0.4500"
    assert len({d.key for d in designs}) == 12505
    point = make_design(0.18, 0.30, 800)
    assert point.key in {d.key for d in designs}


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"l1": Sweep(0.10, 0.30, 0.007)}, "l1"),
        ({"k": Sweep(1000, 600, 100)}, "k"),
        ({"layout": "diamondish"}, "layout"),
        ({"l3": Sweep(0.0, 0.3, 0.1)}, "l3"),
    ],
)
def test_bad_grid_names_the_parameter(kwargs, word):
    with pytest.raises(ValueError, match=word):
        GridSpec(**kwargs)


def test_parallel_layout_keeps_reach_and_shortens_rear_thigh():
    d = make_design(0.20, 0.30, 800, layout="parallel", rear_thigh_ratio=0.5)
    assert d.l2_m == pytest.approx(0.10) and d.l4_m == pytest.approx(0.40)
    assert d.l1_m + d.l3_m == pytest.approx(d.l2_m + d.l4_m)
    robot = build_robot(design_params(d))
    assert robot.legs[0]["l2"] == pytest.approx(0.10) and robot.legs[0]["l4"] == pytest.approx(0.40)


@pytest.mark.parametrize("l1, l3", [(0.10, 0.15), (0.18, 0.30), (0.30, 0.45)])
def test_mass_model_keeps_biped_mass_and_scales_links_per_metre(l1, l3):
    robot = build_robot(design_params(make_design(l1, l3, 800)))
    assert robot.total_mass_kg == pytest.approx(7.9, abs=1e-6)
    m = robot.model
    thigh = m.inertias[m.getJointId("left_motor_front")]
    # Thigh: 0.20 kg per 0.18 m of aluminium, its centre of mass at mid-length.
    assert thigh.mass == pytest.approx(0.20 * l1 / 0.18, rel=1e-9)
    assert thigh.lever[2] == pytest.approx(-l1 / 2.0, rel=1e-9)


# ---- store: streaming, resume, determinism -------------------------------------------------
def _run(tmp_path, name, **kw):
    out = tmp_path / name
    kw.setdefault("evaluator", toy_jump)
    return run_grid(SMALL, JumpProtocol(gravity="mars"), out, progress=False, **kw), out


def test_interrupted_and_truncated_run_resumes_to_identical_file(tmp_path):
    full, ref = _run(tmp_path, "ref.csv")
    assert full.complete and full.evaluated == 18
    part, out = _run(tmp_path, "part.csv", max_designs=5)
    assert not part.complete and part.evaluated == 5
    # A kill mid-write leaves a cut last line: it must be dropped, not kept or misparsed.
    with open(out, "a") as f:
        f.write("symmetric,0.0900,0.2200,0.2200,0.3")
    again, _ = _run(tmp_path, "part.csv", workers=2)
    assert again.resumed == 5 and again.evaluated == 13 and again.complete
    assert out.read_bytes() == ref.read_bytes()
    # A finished sweep is not recomputed.
    third, _ = _run(tmp_path, "part.csv")
    assert third.evaluated == 0 and out.read_bytes() == ref.read_bytes()


def test_pool_and_serial_give_identical_files(tmp_path):
    _, a = _run(tmp_path, "serial.csv", workers=1)
    _, b = _run(tmp_path, "pool.csv", workers=2)
    assert a.read_bytes() == b.read_bytes()
    walls = (tmp_path / "pool.wall_time.csv").read_text().splitlines()
    assert walls[0].endswith("wall_time_s") and len(walls) == 19


def test_resume_with_another_protocol_is_refused(tmp_path):
    _, out = _run(tmp_path, "g.csv", max_designs=2)
    with pytest.raises(StoreError, match="protocol"):
        run_grid(SMALL, JumpProtocol(gravity="earth"), out, evaluator=toy_jump, progress=False)


def test_meta_records_every_code_version_that_wrote_rows(tmp_path):
    _, out = _run(tmp_path, "g.csv", max_designs=2)
    meta_path = out.with_name("g.meta.json")
    meta = json.loads(meta_path.read_text())
    (code,) = meta["code"]
    assert code["trajopt"] and code["pinocchio"] == pin.__version__
    if (ROOT / ".git").exists():
        assert len(code["git_commit"].split("+")[0]) == 40
    older = {**code, "git_commit": "0" * 40}
    meta_path.write_text(json.dumps({**meta, "code": [older]}))
    run_grid(SMALL, JumpProtocol(gravity="mars"), out, evaluator=toy_jump, progress=False)
    assert json.loads(meta_path.read_text())["code"] == [older, code]


def test_failed_designs_are_flagged_never_zero(tmp_path):
    run, out = _run(tmp_path, "f.csv", evaluator=raising_jump)
    rows = read_grid_csv(out)
    bad = [r for r in rows if r["k_n_per_m"] > 900]
    assert len(bad) == 9 and len(run.errors) == 9
    assert all(r["status"] == "error_FloatingPointError" for r in bad)
    assert all(math.isnan(r["body_max_m"]) and math.isnan(r["jump_height_m"]) for r in bad)
    text = out.read_text().splitlines()
    assert all(",,,,," in line for line in text if "error_" in line)
    assert all(not r["status"].startswith("error") for r in rows if r["k_n_per_m"] < 900)


def test_kill_9_midway_then_resume_loses_nothing(tmp_path):
    """A real SIGKILL of the CLI process group, then a resume: same file as a clean run."""
    args = [
        sys.executable, "-m", "trajopt.cli", "grid", "--evaluator", "energy-bound",
        "--l1", "0.10", "0.30", "0.02", "--l3", "0.15", "0.45", "0.03", "--k", "600", "1000", "400",
        "--workers", "2", "--no-progress", "--no-plot",
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    clean = tmp_path / "clean.csv"
    subprocess.run([*args, "--out", str(clean)], check=True, env=env, capture_output=True)
    killed = tmp_path / "killed.csv"
    proc = subprocess.Popen(
        [*args, "--out", str(killed)], env=env, start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if killed.exists() and killed.read_text().count("\n") > 40:
            break
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    n_done = killed.read_text().count("\n") - 1
    n_total = clean.read_text().count("\n") - 1
    assert 40 <= n_done < n_total, "the kill must land midway"
    subprocess.run([*args, "--out", str(killed)], check=True, env=env, capture_output=True)
    assert killed.read_bytes() == clean.read_bytes()


# ---- summary and CLI -----------------------------------------------------------------------
def test_summary_finds_best_design_point_and_ratio(tmp_path):
    spec = GridSpec(l1=Sweep(0.14, 0.22, 0.02), l3=Sweep(0.26, 0.34, 0.02), k=Sweep(600, 1000, 200))
    run_grid(spec, JumpProtocol(), tmp_path / "s.csv", evaluator=toy_jump, progress=False)
    rows = read_grid_csv(tmp_path / "s.csv")
    s = summarize(rows)
    ok = [r for r in rows if r["status"] == "ok"]
    top = max(ok, key=lambda r: r["body_max_m"])
    assert s["best"]["apex_body_height_m"] == top["body_max_m"]
    # toy apex grows with l1/l3 and k: best at the largest feasible ratio, k = 1000.
    assert s["best"]["k_n_per_m"] == 1000.0
    assert s["best"]["l1_m"] / s["best"]["l3_m"] == pytest.approx(
        max(r["l1_m"] / r["l3_m"] for r in ok)
    )
    assert s["design_point"]["l1_m"] == 0.18 and s["design_point"]["l3_m"] == 0.30
    assert 1 <= s["design_point"]["rank"] <= len(ok)
    assert [p["k_n_per_m"] for p in s["best_per_k"]] == [600.0, 800.0, 1000.0]
    assert s["failed"] == sum(r["status"] != "ok" for r in rows) > 0


def test_cli_json_summary_and_files(tmp_path, capsys):
    out = tmp_path / "grid_mars.csv"
    code = main([
        "grid", "--gravity", "mars", "--evaluator", "energy-bound", "--l1", "0.16", "0.20", "0.02",
        "--l3", "0.28", "0.32", "0.02", "--k", "700", "900", "100", "--out", str(out),
        "--workers", "1", "--no-progress", "--json",
    ])  # fmt: skip
    assert code == 0
    s = json.loads(capsys.readouterr().out)
    assert s["designs"] == 27 and s["failed"] == 0
    for key in ("l1_m", "l3_m", "k_n_per_m", "apex_body_height_m"):
        assert key in s["best"] and key in s["design_point"]
    assert s["wall_time_s"] > 0
    assert (tmp_path / "grid_mars.png").stat().st_size > 10_000
    assert (tmp_path / "grid_summary_mars.md").read_text().startswith("# Grid search, mars")
    protocol = json.loads((tmp_path / "grid_mars.meta.json").read_text())["protocol"]
    assert protocol["spring_natural_length"] == 0.2 and protocol["housing_contact"] is True
    header = out.read_text().splitlines()[0].split(",")
    for col in ("l1_m", "l3_m", "k_n_per_m", "body_max_m", "body_min_m", "body_nominal_m",
                "paw_max_m", "paw_min_m", "jump_height_m", "status"):  # fmt: skip
        assert col in header


@pytest.mark.parametrize(
    "argv, word",
    [
        (["grid", "--l1", "0.1", "0.3", "0.007"], "l1"),
        (["grid", "--torque-limit-nm", "30"], "torque_limit_nm"),
        (["grid", "--gravity", "jupiterish"], "gravity"),
        (["grid", "--workers", "0"], "workers"),
        (["grid", "--spring-natural-length", "long"], "spring_natural_length"),
        (["grid", "--spring-natural-length", "2"], "spring_natural_length"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(argv, word, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert word in err and len(err.splitlines()) == 1


def test_energy_bound_heights_match_closed_form_and_pinocchio():
    """Body heights of the bound from eqs 1-4 agree with the paw frame placed by Pinocchio."""
    from trajopt.design.energy_bound import energy_bound_jump, leg_posture_q

    d = make_design(0.18, 0.30, 800)
    rec = energy_bound_jump(d, JumpProtocol())
    th = math.radians(17.5)
    depth = 0.18 * math.cos(th) + math.sqrt(0.30**2 - (0.045 + 0.18 * math.sin(th)) ** 2)
    assert rec["body_nominal_m"] == pytest.approx(depth + 0.015, abs=1e-12)
    robot = build_robot(design_params(d))
    q = leg_posture_q(robot, math.radians(120.0))
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    front = data.oMf[robot.frame_id("left_paw_front")].translation
    rear = data.oMf[robot.frame_id("left_paw_rear")].translation
    assert np.linalg.norm(front - rear) < 1e-12  # the loop closes in the posture used
    assert rec["body_min_m"] == pytest.approx(0.015 - front[2], abs=1e-12)
    # The same energy lifts the robot by (energy / weight): apex = X + E / (m g) for one X.
    apex = {
        g: energy_bound_jump(d, JumpProtocol(gravity=g))["body_max_m"] for g in (9.81, 3.71, 1.62)
    }
    x = (9.81 * apex[9.81] - 3.71 * apex[3.71]) / (9.81 - 3.71)
    assert apex[1.62] == pytest.approx(x + (apex[9.81] - x) * 9.81 / 1.62, rel=1e-12)


def test_a_coarse_grid_seeds_a_finer_one(tmp_path):
    coarse = GridSpec(
        l1=Sweep(0.14, 0.22, 0.04), l3=Sweep(0.26, 0.34, 0.04), k=Sweep(600, 1000, 400)
    )
    fine = GridSpec(l1=Sweep(0.14, 0.22, 0.02), l3=Sweep(0.26, 0.34, 0.04), k=Sweep(600, 1000, 400))
    p = JumpProtocol(gravity="mars")
    run_grid(coarse, p, tmp_path / "coarse.csv", evaluator=toy_jump, progress=False)
    seeded = run_grid(
        fine, p, tmp_path / "fine.csv", evaluator=toy_jump, progress=False,
        reuse=(tmp_path / "coarse.csv",),
    )  # fmt: skip
    assert seeded.resumed == 18 and seeded.evaluated == 12 and seeded.complete
    run_grid(fine, p, tmp_path / "direct.csv", evaluator=toy_jump, progress=False)
    assert (tmp_path / "fine.csv").read_bytes() == (tmp_path / "direct.csv").read_bytes()
    with pytest.raises(StoreError, match="protocol"):
        run_grid(
            fine, JumpProtocol(), tmp_path / "other.csv", evaluator=toy_jump, progress=False,
            reuse=(tmp_path / "coarse.csv",),
        )  # fmt: skip


def test_squat_path_check_catches_a_leg_that_jams_mid_squat():
    """l1 = 0.12, l3 = 0.15 closes at 17.5 and 120 deg but not at 90 deg (knees too far)."""
    from trajopt.design.energy_bound import energy_bound_jump

    th = np.radians([17.5, 90.0, 120.0])
    knee = 0.09 + 2 * 0.12 * np.sin(th)  # must stay <= l3 + l4 = 0.30
    assert knee[0] < 0.30 and knee[2] < 0.30 < knee[1]
    rec = energy_bound_jump(make_design(0.12, 0.15, 800), JumpProtocol())
    assert rec["status"] == "cannot_close_during_squat"
    assert energy_bound_jump(make_design(0.10, 0.15, 800), JumpProtocol())["status"] == "ok"


def test_compare_maps_ranks_and_figure(tmp_path):
    from trajopt.design.heatmaps import plot_comparison
    from trajopt.design.summary import compare_maps

    run_grid(SMALL, JumpProtocol(), tmp_path / "a.csv", evaluator=toy_jump, progress=False)
    a = read_grid_csv(tmp_path / "a.csv")
    same = compare_maps(a, a)
    assert same["spearman_rank_correlation"] == pytest.approx(1.0)
    assert same["mean_gain_b_minus_a_m"] == 0.0 and same["top_a"][0]["rank_in_other"] == 1
    flipped = [dict(r, body_max_m=10.0 - r["body_max_m"]) for r in a]
    opposite = compare_maps(a, flipped)
    assert opposite["spearman_rank_correlation"] < -0.9
    png = plot_comparison([("a", a), ("b", flipped)], tmp_path / "c.png", "toy")
    assert png.stat().st_size > 10_000


def test_a_hop_that_never_reaches_standing_height_is_flagged():
    from trajopt.design.evaluate import check_record

    hop = toy_jump(make_design(0.18, 0.30, 800), JumpProtocol())
    hop["body_max_m"] = hop["body_nominal_m"] - 0.1
    rec = check_record(hop)
    assert rec["status"] == "apex_below_nominal" and rec["jump_height_m"] == pytest.approx(-0.1)
