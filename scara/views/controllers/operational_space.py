"""The operational-space controller's figures (errors, torques) and paragraph: the z offset
with and without integral action."""

from __future__ import annotations

from scara.core.numbers import quantity
from scara.views.controllers.base import ControllerView


class OperationalSpaceView(ControllerView):
    figure_prefix = "osc"
    figure_kinds = ("errors", "torques")

    def report(self, runs: dict[str, dict], summary: dict) -> list[str]:
        plain = {n: m for n, m in runs.items() if not any(m["gains"].get("KI", [0.0]))}
        integral = {n: m for n, m in runs.items() if n not in plain}
        if not plain or not integral:
            return super().report(runs, summary)

        op, oi = next(iter(plain.values())), next(iter(integral.values()))
        return [
            "**Conclusion.** Against the uncompensated payload, the plain law keeps a z offset of "
            f"{quantity(op['z_error_last_10pct_max_m'], 'm')} over the last tenth of the run; "
            f"with integral action it is {quantity(oi['z_error_last_10pct_max_m'], 'm')}.",
            "",
        ]
