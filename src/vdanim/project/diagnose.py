"""Honest checks: a stage's RMS limit relative to the drawn figure's size (``--max-rms 1%``,
or absolute pixels ``5px``), and, when a stage fails it, what the residual comes from —
mis-clicks (a robust fit rejects them), proportions (the stretch fit removes it), or reach
(a chain cannot get to its mark) — found by running the stage the other way, so the message
does not blame the marks for bone lengths no pose can change.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from vdanim.errors import InputError, VdanimError
from vdanim.project.pipeline import StageReport
from vdanim.project.schema import SketchSpec
from vdanim.stages import camera_stage

if TYPE_CHECKING:
    from vdanim.project.workspace import Project

__all__ = ["RmsLimit", "figure_height_px", "diagnose", "DEFAULT_MAX_RMS"]


@dataclass(frozen=True)
class RmsLimit:
    """A stage's RMS limit: ``value`` pixels (``unit`` "px") or percent of the marked figure's
    height in the sketch (``unit`` "%"), so one limit means the same on a 480 px scan and a
    4032 px photo."""

    value: float
    unit: str = "%"

    @classmethod
    def parse(cls, text: str) -> RmsLimit:
        """``"1%"`` (of the figure's height), ``"5px"`` or ``"5"`` (pixels)."""
        t = str(text).strip().lower()
        unit = "%" if t.endswith("%") else "px"
        num = t[:-1] if unit == "%" else t.removesuffix("px")
        try:
            v = float(num)
        except ValueError:
            raise InputError(f"--max-rms must be a percentage of the figure's height (e.g. "
                             f"1%) or pixels (e.g. 5px), got {text!r}") from None
        if not (np.isfinite(v) and v > 0):
            raise InputError(f"--max-rms must be a positive, finite limit (e.g. 1% or 5px), "
                             f"got {text!r}")
        return cls(v, unit)

    def pixels(self, figure_px: float) -> float:
        """The limit in pixels for a figure ``figure_px`` pixels high."""
        return self.value if self.unit == "px" else self.value / 100.0 * figure_px

    def __str__(self) -> str:
        return f"{self.value:g}{'%' if self.unit == '%' else ' px'}"


DEFAULT_MAX_RMS = RmsLimit(1.0, "%")


def figure_height_px(s: SketchSpec) -> float:
    """The marked figure's height in the sketch: the vertical extent of all its marks
    (pixels; the sketch's height when fewer than two marks)."""
    ys = [xy[1] for xy in (*s.rigid_marks.values(), *s.joint_marks.values(),
                           *(xy for _, xy in s.point_marks))]
    return float(np.ptp(ys)) if len(ys) > 1 and np.ptp(ys) > 0 else float(s.size[1])


def diagnose(project: Project, report: StageReport) -> str:
    """One sentence saying what a failing stage's residual comes from, and what to do."""
    s = project.sketch(report.sketch)
    info = report.info
    if report.stage == "camera":
        return _camera(project, s, report)
    if report.stage == "pose":
        if info.get("unreachable"):
            return (f"reach: the chains of {', '.join(info['unreachable'])} cannot get to their "
                    "marks (the drawn limbs are longer than the skeleton's); the point marks "
                    "of the deformation stage can stretch them")
        worst = _worst(report.residuals)
        return (f"the marks of {worst} are the furthest from any pose ({report.max_px:.1f} px): "
                "check those marks, or mark the chains by hand")
    return ("the deformation could not meet every point mark (several marks pull one lattice "
            "cell): drop one, or a finer lattice")


def _camera(project: Project, s: SketchSpec, report: StageReport) -> str:
    if report.info.get("rejected"):
        return (f"mis-clicks: the robust fit already rejected {', '.join(report.info['rejected'])}"
                "; the marks left still disagree — check them")
    if not s.robust and len(s.rigid_marks) > 4:
        try:
            res = camera_stage(project.character(), s.sketch().with_options(robust=True))
        except VdanimError:
            res = None
        rejected = res.info.get("rejected") if res is not None else None
        if res is not None and rejected:
            kept = [v for k, v in res.residuals.items() if k not in rejected]
            rms = float(np.sqrt(np.mean(np.square(kept)))) if kept else 0.0
            if rms < 0.5 * report.rms_px:
                return (f"mis-clicks: a robust fit rejects {', '.join(rejected)} (off by "
                        f"{_worst({k: res.residuals[k] for k in rejected})}) and fits the "
                        f"other marks to {rms:.2f} px; re-click them, or set the sketch "
                        "robust (mark --robust)")
    worst = _worst(report.residuals)
    return (f"the rigid marks disagree with any {report.info.get('model', '')} camera "
            f"(worst: {worst}); check that they did not move from the rest pose, or try "
            "another camera model or a view hint")


def _worst(residuals: dict[str, float], n: int = 3) -> str:
    order: Sequence[str] = sorted(residuals, key=lambda k: -residuals[k])[:n]
    return ", ".join(f"{k} ({residuals[k]:.1f} px)" for k in order)
