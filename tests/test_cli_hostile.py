"""Hostile input through the `trajopt` command (issue 22): every bad input fails cleanly.

Each case runs the CLI in a subprocess and asserts the exit status (1 = the work failed,
2 = bad input), exactly one line on stderr naming the problem, no traceback, and that no file
was written or overwritten (a snapshot of the working folder before and after).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
LEG_URDF = ROOT / "urdf" / "olympus_leg.urdf"
BIPED_URDF = ROOT / "urdf" / "olympus_biped.urdf"
TINY_GRID = [
    "--l1", "0.18", "0.18", "0", "--l3", "0.30", "0.30", "0", "--k", "700", "800", "100",
    "--no-plot", "--no-progress", "--workers", "1",
]  # fmt: skip


def clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "TRAJOPT_TRACEBACK"}
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # problem scripts must not leave __pycache__ behind
    return env


def trajopt(*args: str, cwd: Path, timeout: float = 120.0) -> subprocess.CompletedProcess:
    env = clean_env()
    return subprocess.run(
        [sys.executable, "-m", "trajopt.cli", *map(str, args)],
        cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env,
    )  # fmt: skip


def snapshot(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def refused(cwd: Path, status: int, *args: str, names: tuple[str, ...] = (), timeout=120.0):
    """Run `args`; assert status, one stderr line containing every text of `names`, no
    traceback and an unchanged `cwd`. Returns the stderr line."""
    before = snapshot(cwd)
    proc = trajopt(*args, cwd=cwd, timeout=timeout)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == status, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr
    assert len(lines) == 1, lines
    for text in names:
        assert text in lines[0], (text, lines[0])
    assert snapshot(cwd) == before, "a refused run wrote or changed files"
    return lines[0]


@pytest.fixture(scope="module")
def solved(tmp_path_factory) -> Path:
    """A solved vertical jump (one-leg rail rig, Earth): NAME.npz + .json + .warm.npz."""
    folder = tmp_path_factory.mktemp("solved")
    proc = trajopt("solve", "vertical-jump", "--no-sim", "--out", "vj.npz", "--json", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    return folder / "vj.npz"


def copy_result(solved: Path, folder: Path, name: str, q=None, t=None, side=None) -> Path:
    data = dict(np.load(solved))
    if q is not None:
        data["q"] = q
    if t is not None:
        data["t"] = t
    np.savez(folder / f"{name}.npz", **data)
    side_text = solved.with_suffix(".json").read_text() if side is None else side
    (folder / f"{name}.json").write_text(side_text)
    return folder / f"{name}.npz"


# ---- 1. dotted file names keep their dots ------------------------------------------------


def test_dotted_out_names_are_kept_and_never_overwrite_each_other(tmp_path):
    results = {}
    for torque in ("15", "18"):
        out = f"d/tl_{torque[0]}.{torque[1]}.npz"
        proc = trajopt(
            "solve", "vertical-jump", "--no-sim", "--torque-limit", torque, "--out", out,
            "--json", cwd=tmp_path,
        )  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        results[torque] = json.loads(proc.stdout)
        assert results[torque]["result_file"] == out
    names = sorted(p.name for p in (tmp_path / "d").iterdir())
    assert names == sorted(
        f"tl_{a}.{b}{s}" for a, b in ("15", "18") for s in (".npz", ".json", ".warm.npz")
    )
    for torque in ("15", "18"):  # each file is its own solve (18 Nm jumps higher)
        meta = json.loads((tmp_path / f"d/tl_{torque[0]}.{torque[1]}.json").read_text())
        assert meta["metrics"]["apex_body_height_m"] == pytest.approx(
            results[torque]["apex_body_height_m"], rel=1e-12
        )
    assert results["18"]["apex_body_height_m"] > results["15"]["apex_body_height_m"] + 0.05


def test_simulate_out_keeps_dots(tmp_path):
    proc = trajopt("simulate", "--one-leg", "--json", "--out", "s_1.5", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s_1.5.json", "s_1.5.npz"]


# ---- 2. a run that ends before its event says so -----------------------------------------


def test_simulation_ending_before_the_apex_fails(tmp_path):
    line = refused(
        tmp_path, 1, "simulate", "--one-leg", "--gravity", "0.1", "--json", "--out", "low.npz",
        names=("before the apex", "still rising"),
    )  # fmt: skip
    assert "nothing saved" in line


# ---- 3. gravity bounded, flights sampled by a bounded count ------------------------------


@pytest.mark.parametrize(
    ("command", "gravity"),
    [
        ("solve vertical-jump --no-sim", "0.01"),
        ("solve vertical-jump --no-sim", "nan"),
        ("simulate --one-leg", "1e-9"),
        ("simulate --one-leg", "31"),
    ],
)
def test_gravity_outside_its_range_is_refused(tmp_path, command, gravity):
    refused(
        tmp_path, 2, *command.split(), "--gravity", gravity, names=("--gravity", "[0.1, 30]"),
        timeout=30,
    )  # fmt: skip


@pytest.mark.slow  # ~10 s: a 100 s flight sampled
def test_low_gravity_flight_has_a_bounded_sample_count(tmp_path):
    from trajopt.ocp.objectives import MAX_FLIGHT_SAMPLES

    t0 = time.perf_counter()
    proc = trajopt(
        "solve", "vertical-jump", "--no-sim", "--gravity", "0.1", "--out", "g.npz", "--json",
        cwd=tmp_path,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    t = np.load(tmp_path / "g.npz")["t"]
    # the stance's knots, then at most MAX_FLIGHT_SAMPLES flight samples (+ apex, touchdown)
    assert t.size <= 60 + 1 + MAX_FLIGHT_SAMPLES + 2, t.size
    assert t.size > MAX_FLIGHT_SAMPLES / 2  # the flight (~100 s) is sampled, not skipped
    # the ballistic apex of the body's rise is 137 m at 0.1 m/s^2 (as many x the Earth's)
    assert out["apex_body_height_m"] > 100.0
    assert wall < 120.0  # before: 21,000 samples; at 0.01 m/s^2 209,209 and a minute


# ---- 4. a hostile warm start fails in bounded time ---------------------------------------


def test_warm_start_scaled_by_1e12_fails_in_bounded_time(solved, tmp_path):
    raw = dict(np.load(solved.with_name("vj.warm.npz")))
    raw["x"] = raw["x"] * 1e12
    np.savez(tmp_path / "big.warm.npz", **raw)
    for suffix in (".npz", ".json"):
        (tmp_path / f"big{suffix}").write_bytes(solved.with_suffix(suffix).read_bytes())
    line = refused(
        tmp_path, 1, "solve", "vertical-jump", "--no-sim", "--warm-start", "big.npz",
        "--max-iter", "5", "--out", "o.npz", names=("did not converge", "nothing saved"),
        timeout=90,
    )  # fmt: skip
    assert "Maximum_Iterations_Exceeded" in line


def test_capped_iteration_raises_its_failure():
    from trajopt.iteration import IterationLimitError, bounded_step, capped

    seen = []
    with pytest.raises(IterationLimitError, match="search: no result within 3 iterations"):
        for i in capped(3, "search"):
            seen.append(i)
    assert seen == [0, 1, 2]
    for i in capped(5, "never raised"):
        if i == 1:
            break
    assert bounded_step(100.0, 0.005, 5000) == pytest.approx(0.02)
    assert bounded_step(4.0, 0.005, 5000) == 0.005


def test_closure_projection_reports_its_iteration_cap():
    from trajopt.model.closure import ClosureError, project_closure
    from trajopt.model.convention import NOMINAL_THETA, posture_q
    from trajopt.model.load import load_robot

    robot = load_robot(LEG_URDF)
    q = posture_q(robot, NOMINAL_THETA)
    q[robot.idx_q(robot.legs[0]["knee_front"])] += 1.0  # far from closed
    with pytest.raises(ClosureError, match="after 1 Gauss-Newton iterations"):
        project_closure(robot, q, closed_form=False, max_iter=1)
    closed = project_closure(robot, q, closed_form=False)  # 50 iterations close it
    from trajopt.model.closure import closure_residual

    assert np.max(np.abs(closure_residual(robot, closed))) < 1e-12
    q[0] = np.inf
    with pytest.raises(ValueError, match="finite"):
        project_closure(robot, q, closed_form=False)


# ---- 5. accepted nonsense ----------------------------------------------------------------


@pytest.mark.parametrize("friction", ["nan", "inf", "-1", "11"])
def test_export_mjcf_friction_must_be_a_coefficient(tmp_path, friction):
    refused(
        tmp_path, 2, "export-mjcf", str(LEG_URDF), "--out", "leg.xml", "--friction", friction,
        names=("--friction", "[0, 10]"), timeout=30,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["--objective", "energy", "--target-height", "-1"], ("standing body height", "-1")),
        (["--objective", "energy", "--target-height", "0.3"], ("standing body height",)),
        (["--target-height", "1.0"], ("--objective energy",)),
        (["--target-distance", "1.0"], ("--objective energy",)),
        (["--out", ""], ("--out", "empty")),
    ],
)
def test_solve_refuses_nonsense_before_solving(tmp_path, args, names):
    refused(tmp_path, 2, "solve", "vertical-jump", "--no-sim", *args, names=names, timeout=60)


def test_codesign_grid_must_exist(tmp_path):
    refused(
        tmp_path, 2, "codesign", "--grid", "missing.csv", "--no-validate",
        names=("missing.csv", "no such"), timeout=30,
    )  # fmt: skip


def test_trajectories_are_validated_on_load(solved, tmp_path):
    t = np.load(solved)["t"]
    q = np.load(solved)["q"].copy()
    q[5, 0] = np.nan
    copy_result(solved, tmp_path, "reversed", t=t[::-1].copy())
    copy_result(solved, tmp_path, "nanq", q=q)
    refused(tmp_path, 2, "plot", "reversed.npz", "--out", "r.png",
            names=("reversed.npz", "time goes backwards"))  # fmt: skip
    refused(tmp_path, 2, "replay", "nanq.npz", "--html", "n.html",
            names=("nanq.npz", "q is not finite at sample 5"))  # fmt: skip


def test_trajectory_check_samples_allows_a_phase_boundary_repeat():
    from trajopt.trajectory import TrajectoryFormatError, check_samples

    t = np.array([0.0, 0.5, 1.0, 1.0 - 1e-16, 1.5])  # a boundary repeated to rounding
    check_samples(t, np.zeros((5, 2)), np.zeros((5, 2)), "x")
    with pytest.raises(TrajectoryFormatError, match="backwards at sample 2"):
        check_samples(np.array([0.0, 1.0, 0.5]), np.zeros((3, 2)), np.zeros((3, 2)), "x")
    with pytest.raises(TrajectoryFormatError, match="v is not finite at sample 1"):
        check_samples(np.arange(3.0), np.zeros((3, 2)), np.array([[0, 0], [np.inf, 0], [0, 0]]), "x")


def test_leg_without_its_closure_is_a_warning(tmp_path):
    text = LEG_URDF.read_text()
    start = text.index("<loop_closure")
    end = text.index("/>", start) + 2
    (tmp_path / "open_leg.urdf").write_text(text[:start] + text[end:])
    proc = trajopt("model", "open_leg.urdf", "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    facts = json.loads(proc.stdout)
    assert facts["loop_closures"] == 0
    assert len(facts["warnings"]) == 1 and "no loop closure at it" in facts["warnings"][0]
    assert proc.stderr.strip() == f"warning: {facts['warnings'][0]}"
    closed = json.loads(trajopt("model", str(LEG_URDF), "--json", cwd=tmp_path).stdout)
    assert closed["loop_closures"] == 1 and closed["warnings"] == []


# ---- 6. output paths are checked before any work -----------------------------------------


def test_output_paths_checked_before_the_solve(tmp_path):
    (tmp_path / "afile").write_text("not a folder\n")
    t0 = time.perf_counter()
    refused(tmp_path, 2, "solve", "vertical-jump", "--no-sim", "--html", "x.txt",
            names=("--html", ".html"))  # fmt: skip
    refused(tmp_path, 2, "solve", "vertical-jump", "--no-sim", "--out", "afile/r.npz",
            names=("--out", "afile is a file"))  # fmt: skip
    refused(tmp_path, 2, "simulate", "--one-leg", "--out", "afile/r.npz",
            names=("--out", "afile is a file"))  # fmt: skip
    refused(tmp_path, 2, "export-mjcf", str(LEG_URDF), "--out", "afile/x.xml",
            names=("--out", "afile is a file"))  # fmt: skip
    refused(tmp_path, 2, "codesign", "--out", "afile/c.json", names=("--out", "afile"))
    assert time.perf_counter() - t0 < 60.0  # no solve ran (one takes ~3 s, a codesign minutes)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_unwritable_out_folder_refused_before_the_solve(tmp_path):
    locked = tmp_path / "ro"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        refused(tmp_path, 2, "solve", "vertical-jump", "--no-sim", "--out", "ro/r.npz",
                names=("--out", "not writable"))  # fmt: skip
    finally:
        locked.chmod(0o700)


# ---- 7. a finished grid with a foreign row names it --------------------------------------


@pytest.fixture
def tiny_grid(tmp_path) -> Path:
    proc = trajopt("grid", *TINY_GRID, "--out", "g/grid_t.csv", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "2 designs, 0 failed" in proc.stdout
    return tmp_path / "g" / "grid_t.csv"


def test_grid_with_an_off_grid_row_names_it(tiny_grid):
    lines = tiny_grid.read_text().splitlines()
    off = lines[-1].replace("0.1800,0.1800", "0.1900,0.1900", 1)
    tiny_grid.write_text("\n".join([*lines, off]) + "\n")
    refused(
        tiny_grid.parents[1], 2, "grid", *TINY_GRID, "--out", "g/grid_t.csv",
        names=("grid_t.csv", "line 4", "not a design of this grid", "--restart"),
    )  # fmt: skip


def test_a_grid_refused_on_other_code_keeps_its_metadata(tiny_grid):
    """A resume by other code records its version only once accepted: refused, it writes nothing."""
    meta = tiny_grid.with_name("grid_t.meta.json")
    data = json.loads(meta.read_text())
    data["code"] = [dict(data["code"][0], git_commit="0" * 40)]  # written by another commit
    meta.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    lines = tiny_grid.read_text().splitlines()
    tiny_grid.write_text("\n".join([*lines, lines[-1].replace("0.1800,0.1800", "0.1900,0.1900", 1)]) + "\n")
    refused(
        tiny_grid.parents[1], 2, "grid", *TINY_GRID, "--out", "g/grid_t.csv",
        names=("grid_t.csv", "not a design of this grid"),
    )  # fmt: skip


def test_grid_row_that_is_not_numbers_names_it(tiny_grid):
    lines = tiny_grid.read_text().splitlines()
    fields = lines[1].split(",")
    fields[8] = "garbage"
    tiny_grid.write_text("\n".join([lines[0], ",".join(fields), *lines[2:]]) + "\n")
    refused(
        tiny_grid.parents[1], 2, "grid", *TINY_GRID, "--out", "g/grid_t.csv",
        names=("grid_t.csv", "line 2", "'garbage' is not a number"),
    )  # fmt: skip


def test_grid_meta_that_is_not_json_names_it(tiny_grid):
    meta = tiny_grid.with_name("grid_t.meta.json")
    meta.write_text("{ not json")
    refused(tiny_grid.parents[1], 2, "grid", *TINY_GRID, "--out", "g/grid_t.csv",
            names=("grid_t.meta.json", "not valid JSON"))  # fmt: skip


# ---- 8. tracebacks that were one line ----------------------------------------------------


def test_replay_of_broken_files_is_one_line(solved, tmp_path):
    (tmp_path / "cut.npz").write_bytes(solved.read_bytes()[:500])
    (tmp_path / "cut.json").write_text(solved.with_suffix(".json").read_text())
    copy_result(solved, tmp_path, "listmeta", side="[1, 2]\n")
    refused(tmp_path, 2, "replay", "cut.npz", "--html", "o.html",
            names=("cut.npz", "not a readable trajectory"))  # fmt: skip
    refused(tmp_path, 2, "replay", "listmeta.npz", "--html", "o.html",
            names=("listmeta.json", "JSON object"))  # fmt: skip


def test_grid_unreachable_scheduler_and_directory_out(tmp_path):
    t0 = time.perf_counter()
    refused(tmp_path, 2, "grid", *TINY_GRID, "--out", "x.csv", "--scheduler", "tcp://127.0.0.1:1",
            names=("--scheduler", "cannot connect"))  # fmt: skip
    assert time.perf_counter() - t0 < 15.0  # Dask waited 20 s, then raised OSError
    refused(tmp_path, 2, "grid", *TINY_GRID, "--out", "x.csv", "--scheduler", "localhost",
            names=("--scheduler", "tcp://HOST:PORT"))  # fmt: skip
    (tmp_path / "d").mkdir()
    refused(tmp_path, 2, "grid", *TINY_GRID, "--out", "d", "--restart",
            names=("--out", "is a directory"))  # fmt: skip


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["--knots", "100000"], ("--knots", "[4, 500]")),
        (["--objective", "energy", "--target-height", "nan"], ("--target-height", "finite")),
    ],
)
def test_solve_sizes_and_nan_targets(tmp_path, args, names):
    refused(tmp_path, 2, "solve", "vertical-jump", "--no-sim", *args, names=names, timeout=60)


@pytest.mark.parametrize("returned", ["None", "42", "'vertical-jump'"])
def test_problem_script_returning_no_problem(tmp_path, returned):
    (tmp_path / "p.py").write_text(f"def build_problem(**options):\n    return {returned}\n")
    refused(tmp_path, 2, "solve", "p.py", "--no-sim",
            names=("p.py", "build_problem returned", "not a JumpProblem"))  # fmt: skip


def test_problem_script_that_fails_to_import(tmp_path):
    (tmp_path / "p.py").write_text("raise ImportError('needs a missing module')\n")
    refused(tmp_path, 2, "solve", "p.py", names=("p.py", "fails to import", "missing module"))


# ---- 9. caps on huge inputs --------------------------------------------------------------


def test_urdf_with_too_many_visuals_is_refused_fast(tmp_path):
    from trajopt.model.load import MAX_GEOMETRIES

    box = '<visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual>'
    inertial = (
        '<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" '
        'izz="0.1"/></inertial>'
    )
    text = f'<robot name="v"><link name="base">{inertial}{box * 400_000}</link></robot>'
    (tmp_path / "many.urdf").write_text(text)
    t0 = time.perf_counter()
    refused(tmp_path, 2, "model", "many.urdf",
            names=("many.urdf", "400000 <visual>/<collision>", str(MAX_GEOMETRIES)))  # fmt: skip
    assert time.perf_counter() - t0 < 30.0  # before: > 120 s and 2.4 GB


def test_grid_sweeps_are_capped(tmp_path):
    refused(tmp_path, 2, "grid", "--l1", "0.1", "0.3", "1e-9", "--out", "g.csv",
            names=("l1", "more than 1000"), timeout=30)  # fmt: skip
    refused(tmp_path, 2, "grid", "--l1", "0.1", "0.3", "0.0005", "--l3", "0.15", "0.45", "0.0005",
            "--out", "g.csv", names=("designs, more than 100000",), timeout=30)  # fmt: skip


def test_solve_knots_are_capped(tmp_path):
    for option in ("--knots", "--flight-knots"):
        refused(tmp_path, 2, "solve", "forward-jump", "--no-sim", option, "3000",
                names=(option, "[", "500]"), timeout=60)  # fmt: skip


# ---- 10. one-liners that name the problem ------------------------------------------------


def test_pendulum_urdf_is_described_with_a_warning(tmp_path):
    (tmp_path / "pend.urdf").write_text(
        '<robot name="pendulum"><link name="base"/><link name="arm"><inertial><mass value="1"/>'
        '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial><visual>'
        '<geometry><box size="0.1 0.1 1"/></geometry></visual></link><joint name="j" '
        'type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 1 0"/><limit '
        'lower="-3" upper="3" effort="10" velocity="10"/></joint></robot>'
    )
    proc = trajopt("model", "pend.urdf", "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    facts = json.loads(proc.stdout)
    assert facts["legs"] == 0 and facts["standing_height_m"] is None and facts["nq"] == 1
    assert len(facts["warnings"]) == 1 and "pend.urdf: no standing height" in facts["warnings"][0]
    assert "no contacts" in facts["warnings"][0]


def test_unreadable_urdfs_name_the_file(tmp_path):
    (tmp_path / "bin.urdf").write_bytes(bytes(range(256)) * 8)
    (tmp_path / "folder.urdf").mkdir()
    refused(tmp_path, 2, "model", "bin.urdf", names=("bin.urdf", "not UTF-8"))  # fmt: skip
    refused(tmp_path, 2, "model", "folder.urdf", names=("folder.urdf", "is a folder"))
    refused(tmp_path, 2, "export-mjcf", "bin.urdf", "--out", "x.xml", names=("bin.urdf",))


def test_text_file_named_npz_is_not_offered_to_pickle(solved, tmp_path):
    (tmp_path / "t.npz").write_text("hello\n")
    (tmp_path / "t.json").write_text(solved.with_suffix(".json").read_text())
    line = refused(tmp_path, 2, "plot", "t.npz", "--out", "t.png", names=("t.npz", "not an .npz"))
    assert "pickle" not in line


def test_malformed_json_inputs_name_the_file(solved, tmp_path):
    (tmp_path / "loss.json").write_text('{"loss_model": ')
    (tmp_path / "list.json").write_text("[1]")
    refused(tmp_path, 2, "simulate", "--loss", "loss.json",
            names=("loss.json", "not valid JSON", "line 1"))  # fmt: skip
    refused(tmp_path, 2, "simulate", "--loss", "list.json", names=("list.json", "JSON object"))
    copy_result(solved, tmp_path, "badside", side='{"format_version": ')
    refused(tmp_path, 2, "plot", "badside.npz", "--out", "b.png",
            names=("badside.json", "not valid JSON"))  # fmt: skip


def test_nan_warm_start_names_the_file(solved, tmp_path):
    raw = dict(np.load(solved.with_name("vj.warm.npz")))
    raw["x"] = raw["x"] * np.nan
    np.savez(tmp_path / "w.warm.npz", **raw)
    line = refused(tmp_path, 2, "solve", "vertical-jump", "--no-sim", "--warm-start", "w.npz",
                   names=("w.warm.npz", "not finite"))  # fmt: skip
    assert "CasADi" not in line


def test_wrong_robot_is_not_told_to_pass_robot(solved, tmp_path):
    line = refused(tmp_path, 2, "replay", str(solved), "--robot", str(BIPED_URDF), "--html",
                   "o.html", names=("not the robot the result was computed on",))  # fmt: skip
    assert "pass --robot" not in line


# ---- 11. two runs on one --out -----------------------------------------------------------


def test_second_run_on_the_same_out_is_refused(tmp_path):
    env = clean_env()
    first = subprocess.Popen(
        [sys.executable, "-m", "trajopt.cli", "solve", "vertical-jump", "--no-sim", "--out",
         "r.npz", "--json"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    try:
        lock = tmp_path / "r.npz.lock"
        deadline = time.monotonic() + 60.0
        while not lock.exists() and first.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert lock.exists(), "the first run never took the lock"
        second = trajopt("solve", "vertical-jump", "--no-sim", "--out", "r.npz", cwd=tmp_path)
        assert second.returncode == 2
        lines = [ln for ln in second.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and "another trajopt run is writing it" in lines[0], lines
        assert "Traceback" not in second.stderr
        stdout, stderr = first.communicate(timeout=120)
    finally:
        first.kill() if first.poll() is None else None
    assert first.returncode == 0, stderr
    assert json.loads(stdout)["result_file"] == "r.npz"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json", "r.npz", "r.warm.npz"]


def test_exclusive_lock_is_released_and_leaves_nothing(tmp_path):
    from trajopt.paths import OutputBusyError, exclusive

    target = tmp_path / "new" / "deeper" / "r.npz"
    with exclusive(target, "--out"):
        assert (target.parent / "r.npz.lock").exists()
        with pytest.raises(OutputBusyError, match="another trajopt run"), exclusive(target, "--out"):
            pass
    assert not (tmp_path / "new").exists()  # the folders made for the lock, removed again
    with exclusive(target, "--out"):
        target.write_text("x")
    assert sorted(p.name for p in target.parent.iterdir()) == ["r.npz"]


def test_trajectory_files_keep_dots():
    from trajopt.paths import trajectory_files

    assert trajectory_files("d/tl_1.5.npz") == (Path("d/tl_1.5.npz"), Path("d/tl_1.5.json"))
    assert trajectory_files("d/tl_1.5") == (Path("d/tl_1.5.npz"), Path("d/tl_1.5.json"))
    assert trajectory_files("a.b.json") == (Path("a.b.npz"), Path("a.b.json"))
