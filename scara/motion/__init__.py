"""Motion: trajectories, CLIK schemes, controllers (their laws, gains and metrics), the plant
and its sensors, the simulation loop, run files and uncertain plants.

Imports only :mod:`scara.model` and :mod:`scara.core`; never a figure, a report, Meshcat,
Dask or pyarrow.
"""
