"""Jump, fly, touch down and come to rest: OLYMPUS on the rail, on Mars.

Three phases: the push (stance), the flight and the landing, which starts with a plastic
impact through the 5-bar's closures and brakes to rest within the same torque, speed and
posture limits. The push is seeded by the same stance's jump with a closed-form flight
(`library.continuation`). The simulator replays it with an event-triggered landing: the
landing's torques start when its paw touches the ground.
    python examples/jump_and_land.py    # -> results/jump_and_land.html
"""

from trajopt.ocp.library import continuation, jump_and_land
from trajopt.ocp.solve import solve_continuation
from trajopt.ocp.validate import replay_landing
from trajopt.viz.replay import write_html

result = solve_continuation(continuation(jump_and_land("mars")))
print(f"{result.status}: apex {result.metrics['apex_body_height_m']:.3f} m, "
      f"touchdown at {result.trajectory.phases[1][2]:.3f} s, at rest at {result.trajectory.t[-1]:.3f} s")

sim = replay_landing(result)  # on the OCP's own (near-rigid) paw
print(f"simulator: apex {sim['sim_apex_body_height_m']:.3f} m, touchdown at "
      f"{sim['sim_touchdown_s']:.3f} s, rests {1e3 * (sim['sim_final_body_height_m'] - sim['ocp_rest_body_height_m']):+.1f} mm "
      "from the OCP's rest height")
page = write_html(result.trajectory, "results/jump_and_land.html", compare=sim["trajectory"],
                  labels=("OCP", "simulator"))
print(f"replay page: {page}")
raise SystemExit(0 if result.success else 1)
