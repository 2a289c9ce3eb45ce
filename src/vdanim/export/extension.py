"""The glTF extension ``VDANIM_view_dependent``: what a runtime needs to make an exported
character respond to a live camera (schema: docs/export.md, "The extension").

It sits in the document's top-level ``extensions`` and is listed in ``extensionsUsed`` but not
``extensionsRequired``, so any viewer shows the file without it. Common fields (both forms):

- ``version`` 1; ``form`` "baked" | "rigged"; ``mode``, the blend the runtime does: "vertex"
  (baked: morph targets are the key meshes) or "layered" (rigged: key poses blended as
  quaternions, key offsets as morph targets);
- ``mesh``: the node of the character's mesh; ``origin`` (3,): the point (scene frame) view
  directions are measured from — direction = camera position − origin;
- ``keys[]``: ``{name, viewpoint (3,), morph (index or null), pose (index or null), camera
  (node or null)}``; ``bases[]``: ``{morph, pose}``; ``spheres[]``: ``{viewSphere (the
  view-sphere data, :mod:`vdanim.export.viewsphere_data`), keys (the shot key of each of
  its keys), base}`` — sphere 0 is the project's view sphere, the static view-dependent model;
- ``segments[]``: the timeline — ``{kind: "view_dependent", start, end, keyframes:
  [{time, sphere}]}`` or ``{kind: "ik", start, end, …}`` (form-specific, below);
- ``cameraPath``: ``{node, animation, fovRangeDeg}`` — the animated camera of the project's
  path.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vdanim.export.shot import Shot
from vdanim.export.viewsphere_data import view_sphere_data

__all__ = ["EXTENSION", "EXTENSION_VERSION", "FORMS", "common_fields", "vec"]

#: the extension's name and the version of its layout
EXTENSION = "VDANIM_view_dependent"
EXTENSION_VERSION = 1
#: the two export forms
FORMS = ("baked", "rigged")


def vec(a: Any) -> list[float]:
    """A flat list of Python floats (JSON) from an array."""
    return [float(x) for x in np.asarray(a, dtype=np.float64).reshape(-1)]


def common_fields(shot: Shot, form: str, mode: str, mesh_node: int,
                  key_morph: list[int | None], key_pose: list[int | None],
                  key_camera: list[int | None], base_morph: list[int | None],
                  base_pose: list[int | None]) -> dict[str, Any]:
    """The fields both forms write (module docstring), the segments' view-dependent entries
    included; IK entries are the form's (``segments`` holds None there for the caller)."""
    segments: list[Any] = []
    for i, seg in enumerate(shot.plan):
        if seg.kind == "view_dependent":
            assert seg.times is not None
            segments.append({"kind": "view_dependent", "start": seg.start, "end": seg.end,
                             "keyframes": [{"time": float(t), "sphere": int(s)} for t, s in
                                           zip(seg.times, shot.segment_spheres[i], strict=True)]})
        else:
            segments.append(None)
    return {
        "version": EXTENSION_VERSION,
        "form": form,
        "mode": mode,
        "mesh": mesh_node,
        "origin": vec(shot.origin),
        "keys": [{"name": name, "viewpoint": vec(m.viewpoint), "morph": key_morph[k],
                  "pose": key_pose[k], "camera": key_camera[k]}
                 for k, (name, m) in enumerate(shot.keys)],
        "bases": [{"morph": base_morph[b], "pose": base_pose[b]} for b in range(len(shot.bases))],
        "spheres": [{"viewSphere": view_sphere_data(e.sphere), "keys": list(e.keys),
                     "base": e.base} for e in shot.spheres],
        "segments": segments,
    }
