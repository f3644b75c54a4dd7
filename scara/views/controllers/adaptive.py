"""The adaptive controller's figures (the standard three and the parameter estimates) and its
paragraph: the base parameters' errors, the drift, the error by thirds."""

from __future__ import annotations

from typing import Any

from scara.core.numbers import quantity
from scara.model.dynamics import parameter_names
from scara.model.robot import Robot
from scara.views import plots
from scara.views.controllers.base import ControllerView
from scara.views.estimates_report import estimate_paragraph


class AdaptiveView(ControllerView):
    def figures(
        self, runs: dict, model: Robot, prefix: str | None = None
    ) -> list[tuple[str, str, Any]]:

        prefix = prefix or self.prefix
        out = super().figures(runs, model, prefix)
        names = parameter_names(model)
        for name, run in runs.items():
            stem = f"{prefix}_parameters" if len(runs) == 1 else f"{name}_parameters"
            caption = (
                f"{self.cls.title}: parameter estimates (solid) against the plant's true values "
                "(dashed)" + ("" if len(runs) == 1 else f", {name}")
            )
            figs = plots.parameter_estimate_figures(run, names, model=model)
            for k, fig in enumerate(figs):  # every panel shown: more figures, not fewer panels
                file = f"{stem}.png" if k == 0 else f"{stem}_{k + 1}.png"
                part = "" if len(figs) == 1 else f" ({k + 1} of {len(figs)})"
                out.append((file, caption + part, fig))
        return out

    def report(self, runs: dict[str, dict], summary: dict) -> list[str]:
        """Per run: the base parameters' errors (a table) and what converged, the drift of
        the non-identifiable coordinates, then the error by thirds; every number from the
        run's metrics (:meth:`metrics`; the payload is the run's plant's, else the study's
        ``payload_kg``)."""

        out = []
        payload = float(summary.get("study", {}).get("payload_kg", 0.0) or 0.0)
        for name, m in runs.items():
            who = "" if len(runs) == 1 else f" ({name})"
            lines, why = estimate_paragraph(m, float(m.get("pi_payload_kg", payload)), who)
            out += lines
            thirds = m["max_position_error_by_third_m"]
            trend = "falls from" if thirds[-1] < thirds[0] else "does not fall: it goes from"
            out += [
                f"**Conclusion{who}.** The maximum position error {trend} "
                f"{quantity(thirds[0], 'm')} in the first third of the run to "
                f"{quantity(thirds[-1], 'm')} in the last{why}.",
                "",
            ]
        return out
