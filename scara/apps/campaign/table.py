"""The campaign's table and its summary: the rows of the campaign's pairs in order
(:func:`_final_rows`), the table's columns (:func:`columns`), and per run the failures and
the percentiles of each metric (:func:`summarise`), with what the campaign was
(:func:`_info`) and where it came from (:func:`_provenance`). The Parquet files themselves
are :mod:`scara.apps.campaign.store`'s.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from scara.apps.campaign.config import CampaignConfig
from scara.apps.campaign.tasks import METRICS
from scara.core.stats import PERCENTILES, describe  # noqa: F401 (PERCENTILES: as before)


def _final_rows(cfg: CampaignConfig, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows of the campaign's pairs, each once, sorted by (sample, run order)."""
    order = {r.name: k for k, r in enumerate(cfg.runs)}
    rows = [r for r in rows if r["run"] in order and 0 <= r["sample"] < cfg.samples]
    rows.sort(key=lambda r: (r["sample"], order[r["run"]]))
    return rows


def columns(cfg: CampaignConfig, rows: list[dict[str, Any]]) -> list[str]:
    """The table's columns in a fixed order: sample, run, status, message, the sampled
    parameters, the metrics, then the controllers' own metrics sorted by name."""
    first = ["sample", "run", "status", "message", *cfg.uncertainty.draw(cfg.seed, 0), *METRICS]
    rest = sorted({k for r in rows for k in r} - set(first))
    return first + rest


FAILURES = ("diverged", "saturated-out", "error")


def summarise(cfg: CampaignConfig, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per run: samples, failures by class (:data:`FAILURES`), and of each metric over the
    rows that have it (the ``ok`` and the ``saturated-out`` ones; a diverged or failed run
    has no metrics) its count ``n``, ``min``, the 5/50/95/99 percentiles that the count
    supports (:func:`scara.core.stats.describe`: p5 and p95 from 20 values, p99 from 100)
    and ``max`` (also as ``worst``)."""
    out: dict[str, Any] = {}
    for run in cfg.runs:
        mine = [r for r in rows if r["run"] == run.name]
        entry: dict[str, Any] = {
            "samples": len(mine),
            "ok": sum(r["status"] == "ok" for r in mine),
            "failures": {s: sum(r["status"] == s for r in mine) for s in FAILURES},
        }
        for key in METRICS:
            values = np.array([r[key] for r in mine if r.get(key) is not None], dtype=float)
            stats = describe(values)
            if stats is not None:
                entry[key] = stats
        out[run.name] = entry
    return out


def _info(cfg: CampaignConfig) -> dict[str, Any]:
    return {
        "samples": cfg.samples,
        "seed": cfg.seed,
        "runs": [r.name for r in cfg.runs],
        "parameters": list(cfg.uncertainty.draw(cfg.seed, 0)),
        "saturated_out": cfg.saturated_out,
        "config": str(cfg.source),
    }


def _provenance(cfg: CampaignConfig) -> dict[str, Any]:
    """The study's provenance record (:func:`scara.provenance.collect`), the campaign file's
    and the versions of Dask and pyarrow."""
    from importlib.metadata import version

    from scara.apps import provenance
    from scara.model.robot import load_robot

    st = cfg.study
    urdf = load_robot(None if st.urdf is None else st.urdf).urdf_path
    out = provenance.collect(urdf, st.source, st.path_file)
    out["campaign_file"] = provenance.file_record(cfg.source)
    for lib in ("dask", "distributed", "pyarrow"):
        out[lib] = version(lib)
    return out
