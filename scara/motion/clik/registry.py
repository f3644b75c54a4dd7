"""The CLIK schemes by name: :data:`SCHEMES` (a name -> its :class:`~.base.Scheme` class),
the one table the solver, the run files, the study and the tests iterate over."""

from __future__ import annotations

from scara.motion.clik.base import Scheme
from scara.motion.clik.inverse import Inverse
from scara.motion.clik.pseudoinverse import Pseudoinverse
from scara.motion.clik.second_order import SecondOrder
from scara.motion.clik.transpose import Transpose

SCHEMES: dict[str, type[Scheme]] = {
    cls.name: cls for cls in (Inverse, Transpose, Pseudoinverse, SecondOrder)
}
