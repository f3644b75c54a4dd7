"""``scara identify``: the whole identification of an arm, from excitation to validation.

:func:`identify` runs it in memory and returns an :class:`Identification`;
:func:`run_identify` writes it to an output folder (atomically, like the study):
``identification.json``, ``identified.urdf``, the run files of every experiment (replayable
with ``scara replay``) and their logs, figures and ``report.md``/``report.html``.

The arm of ``urdf`` is the truth of the simulation (the plant) and also the nominal model:
the estimator uses only the model's structure, and the "true" column of the results is the
plant's, which a real arm would not give.

Steps: (1) the seed path's condition number, then the optimised Fourier excitation
(:mod:`.excitation`); (2) the excitation on the plant in closed loop with sensors, logged
(:mod:`.measurement`), once without and once with the payload; (3) the estimates
(:mod:`.estimation`); (4) their physical consistency, and the closest consistent full
parameter set as ``identified.urdf`` (:mod:`.consistency`); (5) the payload from the two
experiments, the torque predicted along the seed study's and the demanding cycle's paths,
and computed torque on the nominal, identified and true models on the plant with the
payload, along the seed path (:mod:`.validation`).

A module per concept: the options and their checks (:mod:`.options`), the steps
(:mod:`.steps`), the result and its summary (:mod:`.result`); this module runs them
(:func:`identify`) and writes the output folder (:func:`run_identify`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from scara.apps.identification.options import (  # noqa: F401 (also this module's names, as before)
    EXPERIMENT_COLUMNS,
    MAX_COUNTS,
    MAX_DT,
    MAX_EXPERIMENT_S,
    MAX_HARMONICS,
    MAX_ITERATIONS,
    MAX_NOISE_SCALE,
    MAX_PAYLOAD,
    MAX_SEED,
    VALIDATION_STUDIES,
    IdentifyOptions,
    _flag,
    _options,
    _out_path,
)
from scara.apps.identification.result import Identification
from scara.apps.identification.steps import _reference, run_steps  # noqa: F401 (_reference: as before)
from scara.core.errors import OutputError


def identify(options: IdentifyOptions | None = None, out: Path | None = None,
             progress: bool = False) -> Identification:  # fmt: skip
    """Identify the arm (see the module docstring); ``out``: where ``identified.urdf`` is
    written (if None, a temporary folder removed before returning: the result's
    ``identified_urdf`` is then None).

    Raises:
        InputError: ``options`` is not an :class:`IdentifyOptions` (or None), or one of them
            is refused by :meth:`IdentifyOptions.checked`, before any work.
        OutputError: ``out`` is not an existing folder.
    """
    import tempfile

    o = _options(options)  # before any work, and before the temporary folder
    progress = _flag(progress, "progress")
    if out is not None:
        folder = _out_path(out)
        if not folder.is_dir():
            raise OutputError(f"out must be an existing folder (identified.urdf is written "
                              f"there), got {str(folder)!r}")  # fmt: skip
        return run_steps(o, folder, progress)
    with tempfile.TemporaryDirectory(prefix="scara-identify-") as tmp:
        result = run_steps(o, Path(tmp), progress)
    result.identified_urdf = None
    return result


def run_identify(options: IdentifyOptions | None = None, out: str | Path = "results/identify",
                 overwrite: bool = False, progress: bool = False,
                 figures: bool = True) -> Identification:  # fmt: skip
    """:func:`identify`, written to ``out`` (replaced atomically with ``overwrite``); the
    options (and the types of the other arguments) are checked before the folder is touched."""
    from scara import data as shipped
    from scara.apps import outdir, provenance

    o = _options(options)  # before any work, and before the output folder is touched
    out = _out_path(out)
    overwrite = _flag(overwrite, "overwrite")
    progress = _flag(progress, "progress")
    figures = _flag(figures, "figures")
    with outdir.replacing(out, overwrite=overwrite, kind="identify") as work:
        result = identify(o, out=work, progress=progress)
        model = result.model
        result.summary["provenance"] = provenance.collect(
            model.urdf_path, shipped.path(VALIDATION_STUDIES["seed_path"]),
            shipped.path(shipped.SEED_PATH))  # fmt: skip
        runs_dir = work / "runs"
        runs_dir.mkdir()
        for name, run in result.runs.items():
            run.save(runs_dir / f"{name}.npz")
        for name, log in result.logs.items():
            log.save(runs_dir / f"{name}_log.npz")
        result.summary["files"] = {
            "identified_urdf": "identified.urdf" if result.identified_urdf else None,
            "runs": sorted(f"runs/{p.name}" for p in runs_dir.iterdir()),
        }
        from scara.views import identification_report as report

        # without figures (--no-figures) the report keeps its tables and text
        result.summary["figures"] = report.write_figures(result, work) if figures else []
        report.write_report(result, work)
        text = json.dumps(result.summary, indent=2, allow_nan=False, default=_jsonable)
        (work / "identification.json").write_text(text + "\n")
    return result


def _jsonable(x: object) -> object:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON: {type(x).__name__}")
