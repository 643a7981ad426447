"""Your own robot: a plain URDF + a YAML side file, standing and jumping on Mars.

`robots/fourbar_hopper.urdf` is what a CAD exporter writes (no trajopt elements); the side
file `robots/fourbar_hopper.yaml` adds its base, the knee's loop closure, the actuators' limits,
the foot and the standing posture. The simulator first drops it and holds it standing; then
the contact-sequence OCP finds its highest vertical jump, checked by its energy balance and
by replaying the torques in the simulator.
    python examples/own_robot.py        # -> results/own_robot_jump.html
"""

from pathlib import Path

from trajopt.model.load import load_robot
from trajopt.ocp.sequence.audit import energy_audit
from trajopt.ocp.sequence.problems import vertical_jump
from trajopt.ocp.sequence.replay import replay, to_trajectory
from trajopt.ocp.sequence.solve import solve
from trajopt.sim.generic_protocols import stand
from trajopt.viz.replay import write_html

robot = load_robot(Path(__file__).parent / "robots" / "fourbar_hopper.yaml")
print(f"{robot.name}: {robot.total_mass_kg:.2f} kg, {len(robot.closures)} loop closure,",
      f"contacts {[c.name for c in robot.contacts]}, actuators {[a.joint for a in robot.actuators]}")

standing = stand(robot, "mars", drop_height_m=0.03, duration_s=1.5)
print(f"stands on Mars: {standing.metrics['stands']} (contact force "
      f"{standing.metrics['contact_force_weight_ratio']:.4f} x its weight)")

result = solve(vertical_jump(robot, "mars"))  # IPOPT; never raises on non-convergence
audit = energy_audit(result)
print(f"{result.status} in {result.iterations} iterations: body apex "
      f"{result.terms['body_apex']:.3f} m, energy residue {100 * audit.relative_residue:.2f} % "
      "of the motor work")

run, metrics = replay(result, "ffpd", paw="rigid")  # the OCP's torques + PD, in the simulator
error = metrics["apex_body_height_m"] / result.terms["body_apex"] - 1
print(f"simulator: apex {metrics['apex_body_height_m']:.3f} m ({100 * error:+.2f} %)")
page = write_html(to_trajectory(result), "results/own_robot_jump.html", compare=run,
                  labels=("OCP", "simulator"), robots=(robot, robot))
print(f"replay page: {page}")
raise SystemExit(0 if result.success else 1)
