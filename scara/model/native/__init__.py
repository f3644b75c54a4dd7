"""Pinocchio's C++ algorithms for compiled (Numba) code: a model handle and its functions.

:class:`NativeModel` is a :class:`~scara.robot.Robot`'s Pinocchio model inside the shim
(``shim_model.cpp`` and ``shim_algorithms.cpp``, built at first use by
:mod:`scara.model.native.build`), deserialised from ``Model.saveToString()``: the same
joints, inertias, armature and limits, number for number.
Its ``nat`` (the functions' addresses) and ``h`` (the handle) go to the Numba wrappers of
:mod:`scara.model.native.calls`, which call ABA, RNEA, CRBA, the regressor, the frame's
Jacobians and placement in nopython mode::

    >>> import numpy as np, scara
    >>> from scara.model.native import NativeModel, calls
    >>> robot = scara.load_robot()
    >>> native = NativeModel(robot)
    >>> q, v, tau, ddq = np.zeros(4), np.zeros(4), np.zeros(4), np.empty(4)
    >>> calls.aba(native.nat, native.h, q, v, tau, ddq)
    >>> print(np.round(ddq, 3))  # free fall of the quill
    [ 0.     0.    -1.762  0.   ]
"""

from __future__ import annotations

import ctypes

import numpy as np

from scara.core.errors import NativeBuildError
from scara.model.native import calls
from scara.model.native.build import library


class NativeModel:
    """The shim's copy of ``robot``'s model and data, freed with this object.

    Attributes:
        nat: (len(calls.FUNCTIONS),) int64, the shim's functions' addresses.
        h: the handle (an int), for the wrappers of :mod:`scara.model.native.calls`.
    """

    def __init__(self, robot) -> None:
        lib = library()
        new = lib.scara_model_new
        new.restype = ctypes.c_void_p
        new.argtypes = (ctypes.c_char_p, ctypes.c_long, ctypes.c_char_p, ctypes.c_long)
        err = ctypes.create_string_buffer(512)
        handle = new(robot.model.saveToString().encode(), int(robot.ee_frame_id), err, 512)
        if not handle:
            raise NativeBuildError(
                f"the Pinocchio shim refused the model of {robot.urdf_path.name}: "
                f"{err.value.decode(errors='replace')}"
            )
        self._free = lib.scara_model_free
        self._free.argtypes = (ctypes.c_void_p,)
        self.h = int(handle)
        self.nat = np.array(
            [ctypes.cast(getattr(lib, f), ctypes.c_void_p).value for f in calls.FUNCTIONS],
            dtype=np.int64,
        )
        self.nv = int(robot.model.nv)

    def __del__(self) -> None:
        h, self.h = getattr(self, "h", 0), 0
        if h:
            self._free(h)
