"""Velocity and force manipulability ellipses at th2 = 90, 45, 20, 5 deg, and w against th2."""

import sys
from pathlib import Path

import numpy as np

import scara
from scara import plots

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results/01_kinematics")
robot = scara.load_robot()
th2_deg = [90.0, 45.0, 20.0, 5.0]
for path in plots.save_ellipsoid_figures(robot, th2_deg, out):
    print(path)
print(plots.save_manipulability_figure(robot, out))
for th2 in th2_deg:
    q = np.array([0.0, np.radians(th2), 0.7, 0.0])
    print(f"th2 = {th2:4.0f} deg   w = {scara.kinematics.manipulability(robot, q):.4f} m^2")
