"""A design sweep: the paper's PID jump for thigh/calf lengths around the paper's design.

Each design is a generated biped on the vertical rail (hips locked) jumped with the paper's
protocol in the simulator: squat to 120 deg, then the PID pushes back to 17.5 deg saturated at
21.6 Nm. Rows stream to a resumable CSV (interrupt and re-run: finished designs are kept);
the summary ranks the designs that squatted fully. `trajopt grid` runs the paper's full grid.
    python examples/design_sweep.py     # -> results/sweep_mars.csv, results/sweep_mars.png
"""

from trajopt.design.evaluate import JumpProtocol
from trajopt.design.grid import run_grid
from trajopt.design.heatmaps import plot_heatmaps
from trajopt.design.space import GridSpec, Sweep
from trajopt.design.store import read_grid_csv
from trajopt.design.summary import summarize

spec = GridSpec(l1=Sweep(0.14, 0.22, 0.04), l3=Sweep(0.26, 0.34, 0.04), k=Sweep(800.0, 800.0, 0.0))
protocol = JumpProtocol(gravity="mars")  # 21.6 Nm, 120 deg squat, spring natural length 0.2 m
run = run_grid(spec, protocol, "results/sweep_mars.csv", workers=2, progress=False)
rows = read_grid_csv(run.path)
plot_heatmaps(rows, "results/sweep_mars.png", "Mars, paper protocol, body apex (m)")

for r in rows:
    apex = f"{r['body_max_m']:.3f} m" if r["status"] in ("ok", "partial_squat") else "-"
    print(f"l1 {r['l1_m']:.2f}  l3 {r['l3_m']:.2f}  l1/l3 {r['l1_m'] / r['l3_m']:.2f}  "
          f"{r['status']:<24} apex {apex}")
best = summarize(rows)["best"]
print(f"best: l1 {best['l1_m']} m, l3 {best['l3_m']} m (l1/l3 {best['ratio_l1_l3']:.2f}),"
      f" apex {best['apex_body_height_m']:.3f} m; the paper chose 0.18 / 0.30 (l1/l3 0.60)")
raise SystemExit(0 if run.complete and not run.errors else 1)
