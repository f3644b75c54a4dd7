"""Robust control at eps = 0.005, 0.001, 0.01 against a 3 kg payload: errors, accelerations, torques."""

import sys
from pathlib import Path

from scara.control import RobustController
from scara.simulation import simulate

import scara
from scara import clik, plots
from scara.views.controllers import view_of

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/04_robust")
model, plant = scara.load_robot(), scara.load_robot(payload=3.0)
traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
ref = clik.solve(model, traj, "second_order", dt=1e-3)
runs = {
    f"eps = {eps:g}": simulate(
        plant, RobustController(model, kp=50.0, kd=150.0, rho=10.0, eps=eps), ref
    )
    for eps in (0.005, 0.001, 0.01)
}
for name, run in runs.items():
    m = run.metrics()
    print(f"{name:12s} max |e_p| {m['max_position_error_m']:.3e} m  peak tau {m['peak_torque']}")
view = view_of(RobustController)  # the study's file names
for file, _, fig in view.figures(runs, model, view.prefix):
    print(plots.save(fig, out / file))
