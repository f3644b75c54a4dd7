"""Identification of the dynamic parameters from experiments, the steps of ``scara identify``.

Example::

    >>> import scara
    >>> from scara import dynamics as dyn
    >>> from scara.identification.pipeline import IdentifyOptions
    >>> robot = scara.load_robot()
    >>> basis = dyn.base_parameters(robot)  # what joint torques can determine
    >>> basis.rank, len(dyn.parameters(robot))  # of the 48 standard parameters
    (15, 48)
    >>> basis.names[:2]  # each named by the parameter that leads its combination
    ['joint3.m', 'joint4.Izz']
    >>> IdentifyOptions().payload  # the second experiment's payload [kg]
    3.0

``identify(IdentifyOptions())`` (:mod:`.pipeline`) runs the steps below in memory, about 10 s
for the SCARA; ``run_identify`` and ``scara identify`` write them to an output folder. The
simulated plant stands in for the arm, and each step is one module:

1. :mod:`.excitation`: a finite Fourier series per joint, starting and ending at rest,
   optimised (SciPy's SLSQP) for the condition number of the base regressor
   (:mod:`.regressor`) within the URDF's position, velocity and effort limits.
2. :mod:`.measurement`: the excitation on the plant in closed loop, through the sensor model
   (:mod:`scara.sensors`); the log holds only what a real controller has, the measured joint
   positions and the torque from the motor currents (a real arm's log enters here through
   ``MeasurementLog.from_arrays``).
3. :mod:`.estimation`: zero-phase filtering, differentiation, decimation and weighted least
   squares on the base parameters (:func:`scara.dynamics.base_parameters`), each estimate
   with its standard deviation.
4. :mod:`.consistency`: the physical consistency of the estimate and the closest consistent
   full parameter set, written as ``identified.urdf``.
5. :mod:`.validation`: the payload from a second experiment, the torque predicted along
   other paths, and computed torque on the nominal, identified and true models.

:mod:`scara.views.identification_report` draws the figures and writes the report; the step
modules are :mod:`scara.motion.identification`'s.
"""

# The step modules live in the motion layer (scara.motion.identification); they are also
# reachable here, where earlier releases had them (scara.identification.estimation, ...).
from scara.motion.identification import (  # noqa: E402, F401
    consistency,
    estimation,
    excitation,
    measurement,
    regressor,
    validation,
)


def __getattr__(name: str) -> object:
    """``report``: the identification's figures and report, in the presentation layer
    (:mod:`scara.views.identification_report`), imported on first use."""
    if name == "report":
        from scara.views import identification_report

        return identification_report
    raise AttributeError(f"module 'scara.identification' has no attribute {name!r}")
