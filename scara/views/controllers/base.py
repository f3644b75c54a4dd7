"""How the study shows a controller's runs: its figures and its report paragraph.

A controller's module holds its law, gains and metrics (numbers); what a person sees of its
runs lives here, in the presentation layer. :class:`ControllerView` is the default for any
controller (errors, torques and accelerations; the largest and RMS error of each run); a
package controller's own view is registered in :data:`scara.views.controllers.VIEWS`, and a
controller of the user's brings its own with :func:`scara.views.controllers.register` in
its own file::

    from scara.views.controllers import ControllerView, register

    @register(JointPD)
    class JointPDView(ControllerView):
        figure_kinds = ("errors", "torques")
"""

from __future__ import annotations

from typing import Any

from scara.core.numbers import quantity
from scara.model.robot import Robot
from scara.views import plots


class ControllerView:
    """The figures and the paragraph of one controller class's runs (``cls``)."""

    #: File prefix of the study's figures (``<prefix>_errors.png``); default the class's name.
    figure_prefix: str | None = None
    #: The study's standard figures of the runs: ``errors``, ``torques``, ``accelerations``.
    figure_kinds: tuple[str, ...] = ("errors", "torques", "accelerations")

    def __init__(self, cls: type) -> None:
        self.cls = cls

    @property
    def prefix(self) -> str:
        """The file prefix of the figures (:attr:`figure_prefix`, else the class's name)."""
        return self.figure_prefix or self.cls.name

    def figures(
        self, runs: dict, model: Robot, prefix: str | None = None
    ) -> list[tuple[str, str, Any]]:
        """The study's figures of this controller's runs ``{name: SimResult}``: a list of
        (file name, caption, Matplotlib figure); by default those of :attr:`figure_kinds`.
        ``prefix`` starts every file name (the study's: :attr:`prefix`, made unique among the
        study's controllers)."""
        prefix = prefix or self.prefix
        each = " for each run" if len(runs) > 1 else ""
        kinds = {
            "errors": ("errors", "position and orientation errors", plots.control_error_figure),
            "torques": ("torques", "joint torques", plots.torque_figure),
            "accelerations": ("accelerations", "joint accelerations",
                              plots.joint_acceleration_figure),
        }  # fmt: skip
        out = []
        for kind in self.figure_kinds:
            suffix, what, make = kinds[kind]
            caption = f"{self.cls.title}: {what}{each}"
            out.append((f"{prefix}_{suffix}.png", caption, make(runs, caption)))
        return out

    def report(self, runs: dict[str, dict], summary: dict) -> list[str]:
        """Markdown lines for the study report on this controller's runs, from their metrics
        ``{name: summary["control"][name]}`` (``summary``: the whole study's, for comparisons);
        by default the largest and the RMS position error of each run."""
        parts = "; ".join(
            f"{name}: {quantity(m['max_position_error_m'], 'm')} "
            f"(RMS {quantity(m['rms_position_error_m'], 'm')})"
            for name, m in runs.items()
        )
        return [f"**Conclusion.** Largest position error {parts}.", ""]
