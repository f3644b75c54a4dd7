"""Adaptive (Slotine-Li) control against a 3 kg payload: errors, torques, accelerations, estimates."""

import sys
from pathlib import Path

from scara.control import AdaptiveController
from scara.simulation import simulate

import scara
from scara import clik, plots
from scara.views.controllers import view_of

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/05_adaptive")
model, plant = scara.load_robot(), scara.load_robot(payload=3.0)
traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
ref = clik.solve(model, traj, "second_order", dt=1e-3)
run = simulate(plant, AdaptiveController(model, lam=1.0, kd=1250.0, gamma=10.0), ref)
m = run.metrics()
print(f"max |e_p| {m['max_position_error_m']:.3e} m, final {m['final_position_error_m']:.3e} m")
view = view_of(AdaptiveController)  # the study's file names
for file, _, fig in view.figures({"adaptive": run}, model, view.prefix):
    print(plots.save(fig, out / file))
