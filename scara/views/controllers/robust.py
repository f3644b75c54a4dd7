"""The robust controller's paragraph: the error and chattering against eps, the sweep of P."""

from __future__ import annotations

from scara.core.numbers import quantity
from scara.views.controllers.base import ControllerView


class RobustView(ControllerView):
    def report(self, runs: dict[str, dict], summary: dict) -> list[str]:
        by_eps = sorted(runs.items(), key=lambda kv: kv[1]["gains"]["eps"])
        errs = ", ".join(
            f"eps = {m['gains']['eps']:g}: {quantity(m['max_position_error_m'], 'm')}"
            for _, m in by_eps
        )
        chat = ", ".join(quantity(sum(m["chatter_index"])) for _, m in by_eps)
        out = [f"Maximum position error {errs}; chatter index (sum over joints) {chat}.", ""]
        sweep = next((summary[f"{n}_p_sweep"] for n in runs if f"{n}_p_sweep" in summary), None)
        if sweep:
            ps = sorted(sweep.values(), key=lambda m: m["p"])
            out += [
                f"**Conclusion.** P scales Q and so z: raising p from {ps[0]['p']:g} to "
                f"{ps[-1]['p']:g} cuts the error from "
                f"{quantity(ps[0]['max_position_error_m'], 'm')} to "
                f"{quantity(ps[-1]['max_position_error_m'], 'm')} at the same eps. The smaller "
                f"eps, the smaller the error ({errs}).",
                "",
            ]
        return out
