"""The examples run as a user would run them, from another directory, and print facts that
are checked here against physics (an apex above standing height, a replay close to the OCP,
the energy balance), not against a stored run."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
NUMBER = r"([-+]?[0-9.]+)"


def run_example(name: str, tmp_path: Path, *args: str) -> str:
    run = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        cwd=tmp_path, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    return run.stdout


def grab(pattern: str, text: str) -> list[float]:
    m = re.search(pattern, text)
    assert m, f"{pattern!r} not in:\n{text}"
    return [float(g) for g in m.groups()]


def test_every_example_is_tested_and_short() -> None:
    """Each script reads like the method (at most 60 lines) and has a test below."""
    tested = set(re.findall(r'"(\w+\.(?:py|ipynb))"', Path(__file__).read_text()))
    for path in EXAMPLES.glob("*.py"):
        assert len(path.read_text().splitlines()) <= 60, path.name
        assert path.name in tested, f"examples/{path.name} has no test"
    assert "replay_in_notebook.ipynb" in tested


def test_own_robot_stands_and_jumps(tmp_path: Path) -> None:
    out = run_example("own_robot.py", tmp_path)
    assert grab(r"contact force ([0-9.]+) x its weight", out)[0] == pytest.approx(1.0, abs=0.01)
    apex, residue = grab(rf"(?:Solve_Succeeded|Solved_To_Acceptable_Level) in \d+ iterations: body apex {NUMBER} m, energy residue {NUMBER} %", out)
    assert apex > 0.6 and residue < 1.0  # above its standing torso; motor work balanced
    sim_apex, error = grab(rf"simulator: apex {NUMBER} m \({NUMBER} %\)", out)
    assert abs(error) < 10.0
    assert (tmp_path / "results" / "own_robot_jump.html").stat().st_size > 10_000


def test_vertical_jump_beats_the_pid_grid_optimum_design(tmp_path: Path) -> None:
    """The optimal jump of the paper's leg under the full envelope against the simulator and
    the PID grid's best design (an optimal controller on the paper's leg reaches about what
    the best PID design does)."""
    out = run_example("vertical_jump.py", tmp_path)
    ocp, sim = grab(rf"optimal apex {NUMBER} m, simulator {NUMBER} m", out)
    assert sim == pytest.approx(ocp, rel=0.02)
    grid = grab(rf"N/m\) {NUMBER} m", out)[0]
    assert 0.8 * grid < ocp < 1.5 * grid
    assert (tmp_path / "results" / "vertical_jump.html").is_file()


def test_forward_jump_travels_and_the_simulator_agrees(tmp_path: Path) -> None:
    out = run_example("forward_jump.py", tmp_path)
    distance, apex, speed = grab(rf"Solve_Succeeded: {NUMBER} m forward, apex {NUMBER} m, take-off {NUMBER} m/s", out)
    # ballistic: a 30 deg take-off at `speed` on Mars travels about v^2 sin(60 deg) / g
    assert distance == pytest.approx(speed**2 * 0.8660 / 3.71, rel=0.1)
    sim_distance, sim_apex = grab(rf"simulator: {NUMBER} m forward, apex {NUMBER} m", out)
    assert sim_distance == pytest.approx(distance, rel=0.03)
    assert sim_apex == pytest.approx(apex, rel=0.03)


def test_jump_and_land_comes_to_rest_where_the_ocp_rests(tmp_path: Path) -> None:
    out = run_example("jump_and_land.py", tmp_path)
    apex = grab(rf"Solve_Succeeded: apex {NUMBER} m", out)[0]
    sim_apex, _, rest_mm = grab(rf"simulator: apex {NUMBER} m, touchdown at {NUMBER} s, rests {NUMBER} mm", out)
    assert sim_apex == pytest.approx(apex, rel=0.02)
    assert abs(rest_mm) < 2.0


def test_design_sweep_ranks_full_squats(tmp_path: Path) -> None:
    out = run_example("design_sweep.py", tmp_path)
    assert len(re.findall(r"^l1 ", out, re.M)) == 9
    best = grab(rf"apex {NUMBER} m; the paper", out)[0]
    apexes = [float(a) for a in re.findall(r"ok\s+apex ([0-9.]+) m", out)]
    assert best == pytest.approx(max(apexes), abs=1e-3)
    assert (tmp_path / "results" / "sweep_mars.csv").is_file()


def test_codesign_improves_on_the_paper_design_and_validates(tmp_path: Path) -> None:
    out = run_example("codesign.py", tmp_path)
    paper = grab(rf"paper design: ok, optimal apex {NUMBER} m", out)[0]
    best = grab(rf"\): apex {NUMBER} m", out)[0]
    fixed, sim, _, bound = grab(rf"fixed design: {NUMBER} m; simulator \(feedforward \+ PD\): {NUMBER} m \({NUMBER} %\); energy bound {NUMBER} m", out)
    assert best > paper and fixed == pytest.approx(best, rel=1e-5)
    assert sim == pytest.approx(best, rel=0.02) and best < bound


def test_softest_landing_reaches_its_apex_with_a_user_cost(tmp_path: Path) -> None:
    out = run_example("softest_landing.py", tmp_path, "1.5")
    apex, peak = grab(rf"Solve_Succeeded: apex {NUMBER} m, peak landing force {NUMBER} x weight", out)
    assert apex >= 1.5 - 1e-4
    assert 1.0 < peak < 50.0  # it carries the robot: more than its weight


def test_the_notebook_solves_and_shows_the_replay_inline(tmp_path: Path) -> None:
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(EXAMPLES / "replay_in_notebook.ipynb", as_version=4)
    nbclient.NotebookClient(nb, timeout=600, resources={"metadata": {"path": str(tmp_path)}}).execute()
    text = "".join(o.get("text", "") for c in nb.cells for o in c.get("outputs", []))
    apex = grab(rf"Solve_Succeeded apex {NUMBER} m", text)[0]
    sim = grab(rf"simulator apex {NUMBER} m", text)[0]
    assert sim == pytest.approx(apex, rel=0.02)
    shown = [o for o in nb.cells[-1].outputs if "data" in o]
    html = shown[0]["data"]["text/html"]
    assert html.startswith("<iframe srcdoc=") and "meshcat" in html


def test_the_readme_example_is_the_vertical_jump_example() -> None:
    """The README's Python block is examples/vertical_jump.py's code, in its order, so that
    the tested example keeps the README's code true."""
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"```python\n(.*?)```", readme, re.S).group(1).splitlines()
    lines = iter((EXAMPLES / "vertical_jump.py").read_text().splitlines())
    for line in filter(None, block):
        assert any(line == other for other in lines), f"README line not in the example: {line}"


def test_the_generated_docs_are_current() -> None:
    """docs/cli.md, docs/studies.md and the README's blocks as `python docs/generate.py`
    writes them from the parsers and results/."""
    run = subprocess.run([sys.executable, str(ROOT / "docs" / "generate.py"), "--check"],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert run.returncode == 0, run.stderr
