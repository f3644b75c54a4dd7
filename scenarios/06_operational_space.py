"""Operational-space inverse dynamics with and without integral action against a 3 kg load."""

import sys
from pathlib import Path

import scara
from scara import plots
from scara.control import OperationalSpaceController
from scara.simulation import simulate

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/06_operational_space")
model, plant = scara.load_robot(), scara.load_robot(payload=3.0)
traj = scara.trajectory.load(scara.data_path("scenarios/seed_path.toml"))
runs = {
    f"k_i = {ki:g}": simulate(
        plant, OperationalSpaceController(model, kp=300.0, kd=30.0, ki=ki), traj
    )
    for ki in (1000.0, 0.0)
}
for name, run in runs.items():
    print(f"{name:10s} final z error {run.error()[-1, 2]:+.3e} m")
prefix = OperationalSpaceController.figure_prefix or OperationalSpaceController.name
for file, _, fig in OperationalSpaceController.figures(runs, model, prefix):  # the study's names
    print(plots.save(fig, out / file))
