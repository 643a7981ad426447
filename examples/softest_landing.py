"""A user cost: the softest landing of a jump to a given apex (the one-leg rail rig, Mars).

The built-in terms fix the jump (reach `APEX_M`, land, come to rest); the user term, a CasADi
expression of the contact force at every knot of the landing, makes the landing soft.
    python examples/softest_landing.py [APEX_M]
"""

import sys

from trajopt.model.olympus import OlympusParams, build_robot
from trajopt.ocp.sequence.problems import jump_and_land
from trajopt.ocp.sequence.solve import solve
from trajopt.ocp.sequence.terms import Term
from trajopt.robots.olympus import posture_term

APEX_M = float(sys.argv[1]) if len(sys.argv) > 1 else 1.5
robot = build_robot(OlympusParams(legs=1, base="rail", lock_hips=True, name="olympus_leg"))
weight = robot.total_mass_kg * 3.71


def landing_force(knot):  # squared normal force over the weight, at one knot of the landing
    return (knot.force("leg")[2] / weight) ** 2


highest = jump_and_land(robot, "mars", terms=[posture_term(robot)])  # first the highest jump
soft = jump_and_land(robot, "mars", terms=[posture_term(robot), Term("soft", weight=1e-2, phase="landing", function=landing_force)])
soft.terms[0] = Term("body_apex", lower=APEX_M, phase="rise")  # reach the apex, don't maximise it
result = solve(soft, warm_start=solve(highest))  # from the highest jump's knots
peak = max(abs(f[0, 2]) for f in result.phase("landing").force) / weight
print(f"{result.status}: apex {result.terms['body_apex']:.3f} m, peak landing force {peak:.2f} x weight")
sys.exit(0 if result.success else 1)
