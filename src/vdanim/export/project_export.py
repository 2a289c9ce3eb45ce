"""A project's shot as glTF 2.0: :func:`export_project` builds the project (its cached
stages), its camera path and timeline, and writes the baked or the rigged form."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

from vdanim.errors import InputError
from vdanim.export.baked import ExportReport, export_baked
from vdanim.export.extension import FORMS
from vdanim.export.gltf_buffers import FORMATS
from vdanim.export.rigged import export_rigged

if TYPE_CHECKING:   # the project is the caller's; importing it here would only be for types
    from vdanim.project import BuildResult, Project

__all__ = ["export_project", "check_export_path"]


def check_export_path(path: str | os.PathLike[str]) -> Path:
    """``path`` as a Path if it can take an export: a ``.glb`` or ``.gltf`` name in an
    existing folder, not a folder itself; else :class:`InputError` saying what to change."""
    p = Path(path)
    if p.suffix.lower() not in FORMATS:
        raise InputError(f"cannot export to {p}: the file must end in .glb (one binary file) "
                         "or .gltf (JSON, with its buffer in a .bin beside it)")
    if p.is_dir():
        raise InputError(f"cannot export to {p}: it is a folder; give a file name")
    if not p.parent.is_dir():
        raise InputError(f"cannot export to {p}: the folder {p.parent} does not exist; "
                         "create it first")
    return p


def export_project(project: Project, path: str | os.PathLike[str], form: str = "baked", *,
                   built: BuildResult | None = None, fps: float | None = None,
                   max_influences: int = 4) -> ExportReport:
    """Export the project's shot (its camera path and timeline) to ``path``.

    form: "baked" (:func:`vdanim.export.baked.export_baked`) or "rigged"
    (:func:`vdanim.export.rigged.export_rigged`). built: the project's
    :class:`~vdanim.project.BuildResult` if you have it (else built here, from the cache).
    fps: animation samples per second (default the project's render fps). max_influences:
    joint weights per vertex of the rigged form (4 or 8).
    """
    if not isinstance(form, str) or form not in FORMS:
        raise InputError(f"unknown export form {form!r}; use 'baked' (plays in any glTF "
                         "viewer) or 'rigged' (skin and key poses, for live cameras)")
    out = check_export_path(path)
    built = project.build() if built is None else built
    rig = project.rig()
    camera_path = project.camera_path()
    timeline = project.timeline(built, camera_path)
    rate = float(fps if fps is not None else project.render["fps"])
    if form == "baked":
        return export_baked(rig, built.models, built.sphere, camera_path, timeline, out,
                            fps=rate)
    return export_rigged(rig, built.models, built.sphere, camera_path, timeline, out,
                         max_influences=max_influences, fps=rate)
