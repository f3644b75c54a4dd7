"""Presentation: figures, reports, the comparison table, the deviations section, the Meshcat
replay and its servers, and each controller's figures and paragraph (:mod:`.controllers`).

Imports :mod:`scara.motion`, :mod:`scara.model` and :mod:`scara.core`, never an application.
"""
