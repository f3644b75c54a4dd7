"""Motion controllers, one module each, and their registry.

Example::

    >>> import scara
    >>> from scara.control import CONTROLLERS, RobustController, controller_class
    >>> sorted(CONTROLLERS)
    ['adaptive', 'computed_torque', 'operational_space', 'pd_gravity', 'robust']
    >>> controller_class("robust") is RobustController
    True
    >>> ctrl = RobustController(scara.load_robot(), eps=0.005)  # built on the model
    >>> ctrl.name, ctrl.reference_kind  # tracks a CLIK result's joint references
    ('robust', 'joint')

:data:`CONTROLLERS` maps a name to its class; the study, its workers, figures and report,
and the tests iterate over it. A study file names a controller by its registry name or, for
a class outside the package, as ``"package.module:ClassName"`` (:func:`controller_class`).
To add a controller to the package: write its module (a subclass of :class:`Controller` or
:class:`JointSpaceController`) and add one line below.
"""

from __future__ import annotations

import importlib
import inspect
import sys
from pathlib import Path

from scara.core.errors import InputError
from scara.motion.control.adaptive import AdaptiveController
from scara.motion.control.base import ConstantTorque, Controller, JointSpaceController
from scara.motion.control.computed_torque import ComputedTorqueController
from scara.motion.control.operational_space import OperationalSpaceController
from scara.motion.control.pd_gravity import PDGravityController
from scara.motion.control.robust import RobustController

__all__ = [
    "CONTROLLERS",
    "AdaptiveController",
    "ComputedTorqueController",
    "ConstantTorque",
    "Controller",
    "JointSpaceController",
    "OperationalSpaceController",
    "PDGravityController",
    "RobustController",
    "controller_class",
]

#: The package's controllers by name: name -> class.
CONTROLLERS: dict[str, type[Controller]] = {
    cls.name: cls
    for cls in (
        RobustController,
        AdaptiveController,
        OperationalSpaceController,
        ComputedTorqueController,
        PDGravityController,
    )
}


def controller_class(name: str, search_path: str | Path | None = None) -> type[Controller]:
    """The class a study file names: a key of :data:`CONTROLLERS`, or
    ``"package.module:ClassName"`` for a :class:`Controller` subclass outside the package.

    ``search_path``: a folder to import the module from as well (the study file's folder),
    tried after ``sys.path``.

    Raises:
        InputError: an unknown name (listing the known ones), a module that cannot be
            imported, a missing class, or a class that is not a Controller.
    """
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"a controller name must be a non-empty string, got {name!r}")
    if ":" not in name:
        if name in CONTROLLERS:
            return CONTROLLERS[name]
        raise InputError(
            f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)} "
            "(or 'package.module:ClassName' for a class of your own)"
        )
    module_name, _, qualname = name.partition(":")
    if not module_name or not qualname or ":" in qualname:
        raise InputError(f"controller {name!r}: write a plug-in as 'package.module:ClassName'")
    module = _import(module_name, name, search_path)
    obj: object = module
    for part in qualname.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise InputError(f"controller {name!r}: module {module_name!r} has no {qualname!r}")
    if not (isinstance(obj, type) and issubclass(obj, Controller)):
        raise InputError(
            f"controller {name!r} is not a subclass of scara.control.Controller "
            f"(got {type(obj).__name__})"
        )
    if inspect.isabstract(obj):
        missing = ", ".join(sorted(getattr(obj, "__abstractmethods__", ())))
        raise InputError(f"controller {name!r} is abstract: it does not define {missing}")
    return obj


_FROM_FILES: dict[tuple[str, int, int], object] = {}  # (file, mtime_ns, size) -> module


def _import(module_name: str, name: str, search_path: str | Path | None):
    """The plug-in's module: a top-level module whose file is in ``search_path`` (the study
    file's folder) is executed from that file, once per version of the file (a second study
    with another ``my_controllers.py``, or the file edited, gets its own code, not the first
    one's from ``sys.modules``); any other module is imported from ``sys.path``, then from
    ``search_path``. Any failure (the module missing, or an error inside it) is an
    InputError naming the plug-in."""
    folder = None if search_path is None else Path(search_path).resolve()
    try:
        file = None if folder is None or "." in module_name else folder / f"{module_name}.py"
        if file is not None and file.is_file():
            return _from_file(module_name, file)
        try:
            return importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if folder is None or exc.name not in (module_name.split(".")[0], module_name):
                raise
        sys.path.insert(0, str(folder))
        try:
            return importlib.import_module(module_name)
        finally:
            if str(folder) in sys.path:
                sys.path.remove(str(folder))
    except (Exception, SystemExit) as exc:  # a module may call exit() as it loads
        where = "sys.path" + ("" if folder is None else f" and {folder}")
        raise InputError(
            f"controller {name!r}: cannot import {module_name!r} (searched {where}): "
            f"{type(exc).__name__}: {exc}"
        ) from None


def _from_file(module_name: str, file: Path):
    import importlib.util

    st = file.stat()
    key = (str(file), st.st_mtime_ns, st.st_size)
    if key not in _FROM_FILES:
        spec = importlib.util.spec_from_file_location(module_name, file)
        if spec is None or spec.loader is None:  # pragma: no cover - a .py file always has one
            raise ImportError(f"no loader for {file}")
        module = importlib.util.module_from_spec(spec)
        previous = sys.modules.get(module_name)
        sys.modules[module_name] = module  # dataclasses and pickle look the module up here
        try:
            spec.loader.exec_module(module)
        except BaseException:
            if previous is None:
                sys.modules.pop(module_name, None)
            else:
                sys.modules[module_name] = previous
            raise
        _FROM_FILES[key] = module
    module = _FROM_FILES[key]
    sys.modules[module_name] = module
    return module
