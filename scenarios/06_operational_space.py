"""Operational-space inverse dynamics with and without integral action against a 3 kg load."""

import sys
from pathlib import Path

from scara.control import OperationalSpaceController
from scara.simulation import simulate

import scara
from scara import plots
from scara.views.controllers import view_of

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
view = view_of(OperationalSpaceController)
for file, _, fig in view.figures(runs, model, view.prefix):  # the study's names
    print(plots.save(fig, out / file))
