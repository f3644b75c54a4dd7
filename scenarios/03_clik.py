"""The four CLIK schemes on the seed path: error figures, manipulability, metrics table."""

import sys
from pathlib import Path

import scara
from scara import clik, plots

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/03_clik")
robot = scara.load_robot()
traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
runs = {s: clik.solve(robot, traj, s, dt=1e-3, progress=True) for s in clik.SCHEMES}

print(
    f"{'scheme':14s} {'max |e_p| [m]':>14s} {'rms |e_p| [m]':>14s} "
    f"{'max |e_phi|':>12s} {'mean w':>8s}"
)
for name, res in runs.items():
    m = res.metrics()
    print(
        f"{name:14s} {m['max_position_error_m']:14.3e} {m['rms_position_error_m']:14.3e} "
        f"{m['max_orientation_error_rad']:12.3e} {m['mean_manipulability_reduced']:8.4f}"
    )
print(plots.save(plots.clik_error_figure(runs), out / "clik_errors.png"))
pair = {k: runs[k] for k in ("inverse", "pseudoinverse")}
print(plots.save(plots.clik_manipulability_figure(pair), out / "clik_manipulability.png"))
