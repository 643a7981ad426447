"""The highest vertical jump of OLYMPUS on Mars, replayed, against the paper's grid optimum.

The one-leg rail rig (it jumps like half of the biped on the paper's vertical rail) under the
AK70-10 torque-speed envelope and the paper's posture limits (squat <= 120 deg); the optimal
torques are replayed in the forward simulator with feedforward + PD, and the page shows both.
    python examples/vertical_jump.py    # -> results/vertical_jump.html
"""

import json
from pathlib import Path

from trajopt.model.load import load_robot
from trajopt.model.olympus import committed_path
from trajopt.ocp.sequence.problems import vertical_jump
from trajopt.ocp.sequence.replay import replay, to_trajectory
from trajopt.ocp.sequence.solve import solve
from trajopt.robots.olympus import posture_term
from trajopt.viz.replay import write_html

robot = load_robot(committed_path("olympus_leg.urdf"))  # or your .urdf, .yaml side file, .xml
problem = vertical_jump(robot, "mars", terms=[posture_term(robot)])
result = solve(problem)  # IPOPT; result.success, result.status, result.terms
run, sim = replay(result, "ffpd", paw="rigid")  # the OCP's torques + PD in the simulator
page = write_html(to_trajectory(result), "results/vertical_jump.html", compare=run,
                  labels=("OCP", "simulator"), robots=(robot, robot))

grid = Path(__file__).resolve().parents[1] / "results" / "grid_summary_mars.json"
best = json.loads(grid.read_text())["best"]  # the paper's PID protocol over 12,505 designs
print(f"{result.status}: optimal apex {result.terms['body_apex']:.3f} m, simulator "
      f"{sim['apex_body_height_m']:.3f} m; the PID grid's best design (l1 {best['l1_m']} m, "
      f"l3 {best['l3_m']} m, k {best['k_n_per_m']:.0f} N/m) {best['apex_body_height_m']:.3f} m")
print(f"replay page: {page}")
raise SystemExit(0 if result.success else 1)
