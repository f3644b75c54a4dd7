"""The steps of an identification of the dynamic parameters, each one module: the regressor
along a trajectory (:mod:`.regressor`), the exciting trajectory (:mod:`.excitation`), the
closed-loop measurement (:mod:`.measurement`), least squares on the base parameters
(:mod:`.estimation`), physical consistency (:mod:`.consistency`) and validation
(:mod:`.validation`). The application that runs them and writes an output folder is
:mod:`scara.apps.identification` (``scara identify``).
"""
