"""The computed-torque controller's paragraph: what the robust term adds against the payload."""

from __future__ import annotations

from scara.core.numbers import quantity
from scara.views.controllers.base import ControllerView


class ComputedTorqueView(ControllerView):
    def report(self, runs: dict[str, dict], summary: dict) -> list[str]:
        lines = super().report(runs, summary)
        robust = [
            (n, m) for n, m in summary.get("control", {}).items() if m.get("controller") == "robust"
        ]
        if robust:
            name, best = min(robust, key=lambda nm: nm[1]["max_position_error_m"])
            ct, rb = (
                max(m["max_position_error_m"] for m in runs.values()),
                best["max_position_error_m"],
            )
            payload = summary.get("study", {}).get("payload_kg", 0.0)
            against = f" against the {payload:g} kg payload the model misses" if payload else ""
            ratio = f", {quantity(ct / rb)} times as much" if rb > 0 and ct > 1.05 * rb else ""
            lines += [
                f"Without the robust term, the same inverse-dynamics law with PD leaves "
                f"{quantity(ct, 'm')}{against}; the best robust run ({name}) "
                f"{quantity(rb, 'm')}{ratio}.",
                "",
            ]
        return lines
