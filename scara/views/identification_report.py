"""The figures and the report of ``scara identify`` (:mod:`scara.identification.pipeline`).

:func:`~scara.views.identification.figures.write_figures` draws, from an
:class:`~scara.identification.pipeline.Identification`: the excitation over one period against
its unoptimised start, with the joint limits; the torque measured on each validation path
against the identified model's prediction; the base parameters' errors in standard deviations
and their relative standard deviations; the tracking errors of computed torque on the nominal,
identified and true models. :func:`~scara.views.identification.report.write_report` writes
``report.md`` and its rendering ``report.html`` (atomically, as the campaign's report does),
every number from the identification's summary.

They live in :mod:`scara.views.identification`, a module per concept: the names and units
(:mod:`~scara.views.identification.words`), the figures
(:mod:`~scara.views.identification.figures`), the report
(:mod:`~scara.views.identification.report`) and its sections
(:mod:`~scara.views.identification.experiment_sections`,
:mod:`~scara.views.identification.result_sections`). This module, also
``scara.identification.report``, keeps their names where earlier releases had them.
"""

from __future__ import annotations

from scara.views.identification.figures import (  # noqa: F401 (scara.identification.report's)
    base_parameter_figure,
    excitation_figure,
    torque_validation_figure,
    tracking_curves,
    tracking_figure,
    write_figures,
)
from scara.views.identification.report import (  # noqa: F401 (scara.identification.report's)
    build_markdown,
    key_results,
    write_report,
)
from scara.views.identification.words import (  # noqa: F401 (scara.identification.report's)
    BASE_FIGURE,
    EXCITATION_FIGURE,
    KIND_WORDS,
    PATH_LABELS,
    TRACKING_FIGURE,
    TRACKING_RUNS,
    _mm,
    in_std,
    parameter_unit,
    path_label,
    payload_text,
    position_units,
    significant,
    to_std,
    torque_unit,
    validation_figure,
)
