"""The seed path in 3-D with numbered waypoints; position, velocity, acceleration against time."""

import sys
from pathlib import Path

import scara
from scara import plots

scenario = scara.data_path("scenarios/seed_path.toml")
out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/02_trajectory")
traj = scara.trajectory.load(scenario)
report = traj.check_feasible(scara.load_robot())
print(
    f"{traj.name}: {traj.duration:g} s, {len(traj.primitives)} segments, blends at waypoints "
    f"{[k + 1 for k in traj.blended]}"
)
print(
    f"feasible; closest to a singularity at t = {report.time_of_min:.2f} s "
    f"(sigma_min = {report.min_singularity_distance:.3f} m/rad, "
    f"|sin th2| >= {report.min_abs_sin_th2:.3f})"
)
print(plots.save(plots.trajectory_3d_figure(traj), out / "trajectory_3d.png"))
print(plots.save(plots.trajectory_time_figure(traj), out / "trajectory_time.png"))
