"""Checks of a sketch's marks against the character and the sketch, run when marks are set
(``vdanim mark``, the editor) rather than at ``build``: every name is a joint or surface
point, every point mark is on the mesh, every chain is a parent → child run, every mark is on
the sketch. Each refusal is a :class:`~vdanim.project.ProjectError` naming the mark and
saying what to do; nothing is saved.
"""

from __future__ import annotations

from vdanim.character import Character
from vdanim.dffd import parse_points
from vdanim.errors import VdanimError
from vdanim.ik import validate_chain
from vdanim.project.schema import ProjectError, SketchSpec
from vdanim.stages import check_mark_names

__all__ = ["check_marks"]


def check_marks(character: Character, s: SketchSpec, source: str) -> None:
    """Raise :class:`ProjectError` (its message starting with ``source``, e.g. the marks
    file) unless every mark of sketch ``s`` is one ``build`` can use."""
    where = f"{source}: sketch {s.name!r}"
    check_mark_names(character, s.rigid_marks, f"{where}: rigid mark", error=ProjectError)
    check_mark_names(character, s.joint_marks, f"{where}: joint mark", joints_only=True,
                     error=ProjectError)
    surface = character.surface_points
    for k, (p, _) in enumerate(s.point_marks):
        if isinstance(p, str):
            if p not in surface.names:
                known = ", ".join(surface.names) or "none: add them in project.json"
                raise ProjectError(f"{where}: point mark {k} names the surface point {p!r}, "
                                   f"which the character does not have (it has: {known})")
            continue
        try:
            parse_points([p], character.n_vertices, len(character.faces))
        except VdanimError as exc:
            raise ProjectError(f"{where}: point mark {k}: {exc}") from None
    for chain in s.chains or ():
        try:
            validate_chain(character.skeleton, chain)
        except VdanimError as exc:
            raise ProjectError(f"{where}: {exc}") from None
    w, h = s.size
    marks = ([(f"rigid mark {n!r}", xy) for n, xy in s.rigid_marks.items()]
             + [(f"joint mark {n!r}", xy) for n, xy in s.joint_marks.items()]
             + [(f"point mark {k}", xy) for k, (_, xy) in enumerate(s.point_marks)])
    outside = [(what, xy) for what, xy in marks if not (0 <= xy[0] <= w and 0 <= xy[1] <= h)]
    if outside:
        what, xy = outside[0]
        more = f" (and {len(outside) - 1} more)" if len(outside) > 1 else ""
        raise ProjectError(
            f"{source}: {what} at ({xy[0]:g}, {xy[1]:g}) px{more} is outside the {w}×{h} px "
            f"sketch {s.name!r}; marks are pixels of the sketch (x right, y down from its "
            "top-left corner) — if you clicked on a resized copy, give that copy's size as "
            "\"image_size\"; nothing was saved")
