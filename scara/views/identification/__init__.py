"""The figures and the report of ``scara identify``, one module per concept.

:mod:`~scara.views.identification.words` names the paths, runs and figures and writes each
quantity with its unit and its digits; :mod:`~scara.views.identification.figures` draws the
figures (:func:`~scara.views.identification.figures.write_figures`);
:mod:`~scara.views.identification.report` writes ``report.md`` and ``report.html``
(:func:`~scara.views.identification.report.write_report`) from the key results and the
sections of :mod:`~scara.views.identification.experiment_sections` (the excitation, the
measurement, the estimation) and :mod:`~scara.views.identification.result_sections` (the
physical consistency, the payload, the validation, the tracking, the provenance).
:mod:`scara.views.identification_report` (also ``scara.identification.report``) re-exports
their names.
"""
