"""The presentation registry of the controllers: which :class:`ControllerView` shows a
controller class's runs (its figures and its report paragraph).

:data:`VIEWS` maps the package's controller classes to their views; :func:`view_of` finds
the view of any class (its own registration, else the nearest base class's, else the
default :class:`ControllerView`), and :func:`register` lets a controller of the user's bring
its own, in its own file.
"""

from __future__ import annotations

from collections.abc import Callable

from scara.motion.control.adaptive import AdaptiveController
from scara.motion.control.computed_torque import ComputedTorqueController
from scara.motion.control.operational_space import OperationalSpaceController
from scara.motion.control.robust import RobustController
from scara.views.controllers.adaptive import AdaptiveView
from scara.views.controllers.base import ControllerView
from scara.views.controllers.computed_torque import ComputedTorqueView
from scara.views.controllers.operational_space import OperationalSpaceView
from scara.views.controllers.robust import RobustView

__all__ = ["VIEWS", "ControllerView", "register", "view_of"]

#: Controller class -> the class of its view. A class not in it takes its nearest base
#: class's view, and in the end :class:`ControllerView`.
VIEWS: dict[type, type[ControllerView]] = {
    RobustController: RobustView,
    AdaptiveController: AdaptiveView,
    OperationalSpaceController: OperationalSpaceView,
    ComputedTorqueController: ComputedTorqueView,
}


def register(controller: type) -> Callable[[type[ControllerView]], type[ControllerView]]:
    """Class decorator: the decorated :class:`ControllerView` shows ``controller``'s runs."""

    def add(view: type[ControllerView]) -> type[ControllerView]:
        if not (isinstance(view, type) and issubclass(view, ControllerView)):
            raise TypeError(f"{view!r} is not a subclass of scara.views.controllers.ControllerView")
        VIEWS[controller] = view
        return view

    return add


def view_of(cls: type) -> ControllerView:
    """The view of the controller class ``cls`` (see :data:`VIEWS`)."""
    for klass in cls.__mro__:
        if klass in VIEWS:
            return VIEWS[klass](cls)
    return ControllerView(cls)
