"""The longest forward jump of OLYMPUS on Mars at the paper's 30 deg take-off angle.

`trajopt.ocp.library` holds OLYMPUS's own problems (the planar rig with the simulator's
compliant paw); on the gantry the body's pitch is locked, as the rail locks it for a vertical
jump. A forward jump leans before it pushes, so it is solved by continuation (a coarse lean
first). The optimum is replayed in the simulator with feedforward + PD.
    python examples/forward_jump.py     # -> results/forward_jump.html
"""

from trajopt.ocp.library import continuation, forward_jump
from trajopt.ocp.solve import solve_continuation
from trajopt.ocp.validate import replay
from trajopt.viz.replay import write_html

problem = forward_jump("mars", takeoff_angle_deg=30.0, gantry=True)
result = solve_continuation(continuation(problem))
m = result.metrics
print(f"{result.status}: {m['distance_m']:.3f} m forward, apex {m['apex_body_height_m']:.3f} m,"
      f" take-off {m['takeoff_speed_m_s']:.2f} m/s after a {m['lean_duration_s']:.2f} s lean")

sim = replay(result, "feedforward-pd")  # sim_* metrics and the simulated trajectory
print(f"simulator: {sim['sim_distance_m']:.3f} m forward, apex {sim['sim_apex_body_height_m']:.3f} m")
page = write_html(result.trajectory, "results/forward_jump.html", compare=sim["trajectory"],
                  labels=("OCP", "simulator"))
print(f"replay page: {page}")
raise SystemExit(0 if result.success else 1)
