"""Monte-Carlo robustness campaigns on the SCARA.

Example::

    >>> import numpy as np
    >>> import scara
    >>> from scara.campaign import Uncertainty, perturbed_plant
    >>> payload = {"dist": "uniform", "low": 0.0, "high": 2.0}  # [kg]
    >>> table = {"payload": payload, "viscous_scale": 1.2}  # a scenario's [uncertainty]
    >>> uncertainty = Uncertainty.from_dict(table)
    >>> sample = uncertainty.draw(seed=0, i=3)  # sample 3 of campaign seed 0
    >>> sorted(sample), uncertainty.draw(seed=0, i=3) == sample  # the same in any order
    (['payload_kg', 'viscous_scale'], True)
    >>> robot = scara.load_robot()
    >>> plant = perturbed_plant(robot, sample)  # a copy: robot is unchanged
    >>> 0.0 <= plant.payload <= 2.0, robot.payload
    (True, 0.0)
    >>> bool(np.allclose(plant.viscous_friction, 1.2 * robot.viscous_friction))
    True

Now: the uncertain plant, :class:`Uncertainty` (distributions of mass scale, payload,
friction scales, initial-state offsets, sensor noise seeds, parsed from a scenario table) and
:func:`perturbed_plant` (one sample applied to a copy of the robot). Later: the Dask runner
that simulates many samples and gathers their results.
"""

from __future__ import annotations

from scara.model.uncertainty import Uncertainty, perturbed_plant

__all__ = ["Uncertainty", "perturbed_plant"]


def __getattr__(name: str) -> object:
    """``figures``, ``report`` and ``uncertainty``: the campaign's modules in the layers they
    moved to (the figures and the report are presentation, the uncertain plant the model's),
    still reachable where earlier releases had them; imported on first use."""
    if name == "figures":
        from scara.views import campaign_figures

        return campaign_figures
    if name == "report":
        from scara.views import campaign_report

        return campaign_report
    if name == "uncertainty":
        from scara.model import uncertainty

        return uncertainty
    raise AttributeError(f"module 'scara.campaign' has no attribute {name!r}")
