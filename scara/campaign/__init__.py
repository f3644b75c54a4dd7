"""Monte-Carlo robustness campaigns on the SCARA.

Now: the uncertain plant, :class:`Uncertainty` (distributions of mass scale, payload,
friction scales, initial-state offsets, sensor noise seeds, parsed from a scenario table) and
:func:`perturbed_plant` (one sample applied to a copy of the robot). Later: the Dask runner
that simulates many samples and gathers their results.
"""

from __future__ import annotations

from scara.campaign.uncertainty import Uncertainty, perturbed_plant

__all__ = ["Uncertainty", "perturbed_plant"]
