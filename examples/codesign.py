"""Co-design: the thigh, calf and spring optimised together with the optimal vertical jump.

One NLP holds the design (l1, l3, k within the paper's grid box) and the jump's trajectory;
the robot's placements, inertias and spring are exact polynomials of the design, so IPOPT gets
exact derivatives of both. Started from the paper's design (0.18 / 0.30 m, 800 N/m); the
optimum is then re-solved with its design fixed, replayed in the simulator and jumped with
the paper's PID protocol (`validate`).
    python examples/codesign.py
"""

from trajopt.design.codesign import codesign, design_variables, validate
from trajopt.design.evaluate import JumpProtocol
from trajopt.design.ocp_grid import ocp_jump
from trajopt.design.space import make_design

protocol = JumpProtocol(gravity="mars")
paper = make_design(0.18, 0.30, 800.0)
fixed, _, _ = ocp_jump(paper, protocol)  # the optimal jump of the paper's design as it is
print(f"paper design: {fixed['status']}, optimal apex {fixed['body_max_m']:.3f} m")
result = codesign(protocol, [paper], design_variables())  # l1, l3, k
d = result.design
print(f"co-designed: l1 {d.l1_m:.3f} m, l3 {d.l3_m:.3f} m, k {d.k_n_per_m:.0f} N/m "
      f"(l1/l3 {d.ratio:.2f}): apex {result.apex_body_height_m:.3f} m")

check = validate(result, protocol)  # raises if the fixed-design re-solve fails
print(f"re-solved at the fixed design: {check['ocp_apex_body_height_m']:.3f} m; simulator "
      f"(feedforward + PD): {check['sim_feedforward_pd_apex_body_height_m']:.3f} m "
      f"({100 * check['sim_feedforward_pd_relative_error']:+.2f} %); energy bound "
      f"{check['energy_bound_apex_m']:.3f} m")
