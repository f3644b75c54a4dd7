"""Adaptive (Slotine-Li) control against a 3 kg payload: errors, torques, parameter estimates."""

import sys
from pathlib import Path

import scara
from scara import clik, plots
from scara.control import AdaptiveController
from scara.dynamics import parameter_names
from scara.simulation import simulate

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/05_adaptive")
model, plant = scara.load_robot(), scara.load_robot(payload=3.0)
traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
ref = clik.solve(model, traj, "second_order", dt=1e-3)
run = simulate(plant, AdaptiveController(model, lam=1.0, kd=1250.0, gamma=10.0), ref)
m = run.metrics()
print(f"max |e_p| {m['max_position_error_m']:.3e} m, final {m['final_position_error_m']:.3e} m")
runs = {"adaptive": run}
print(
    plots.save(
        plots.control_error_figure(runs, "Adaptive control: errors"), out / "adaptive_errors.png"
    )
)
print(
    plots.save(plots.torque_figure(runs, "Adaptive control: torques"), out / "adaptive_torques.png")
)
print(
    plots.save(
        plots.parameter_estimate_figure(run, parameter_names(model)), out / "adaptive_params.png"
    )
)
