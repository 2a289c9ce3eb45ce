"""The project's cache: derived results stored under ``cache/``, each in a file named by a hash
of everything it depends on, so that an edit anywhere upstream makes it miss and the stage
runs again. Deleting ``cache/`` is always safe.

::

    cache/lattice-KEY.npz                 the character's lattice
    cache/SKETCH/camera-KEY.json          the camera stage's result
    cache/SKETCH/pose-KEY.json            the pose stage's (and the refined camera)
    cache/SKETCH/deformation-KEY.npz      the key deformation, with its report

A key hashes vdanim's version, the character's fingerprint (:func:`character_fingerprint`:
geometry, skeleton, skin, surface points and lattice settings), the sketch's marks and options
for the stage, and the key of the stage before (:class:`StageKeys`).
"""

from __future__ import annotations

import hashlib
import io
import json
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from vdanim import __version__
from vdanim.atomic import atomic_write_bytes, remove_stale
from vdanim.character import Character
from vdanim.errors import InputError, VdanimError
from vdanim.io.jsonfile import parse_json, read_json
from vdanim.io.npzfile import read_npz
from vdanim.project.schema import SketchSpec, point_to_json
from vdanim.stages import refines_camera

__all__ = ["StageCache", "character_fingerprint", "dumps"]


def dumps(d: Any) -> bytes:
    """JSON bytes of a cache file (NaN refused)."""
    return (json.dumps(d, indent=1, allow_nan=False) + "\n").encode()


def character_fingerprint(ch: Character, lattice_settings: Mapping[str, Any]) -> str:
    """A hash of everything about the character a result depends on: its geometry, skeleton,
    skin, surface points, and the lattice settings."""
    h = hashlib.sha256()
    for arr in (ch.vertices, ch.faces, ch.skeleton.parents, ch.skeleton.rest_local,
                ch.surface_points.faces, ch.surface_points.barycentric):
        a = np.ascontiguousarray(arr)
        h.update(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
    if ch.skin_weights is not None:
        h.update(np.ascontiguousarray(ch.skin_weights).tobytes())
        h.update(np.ascontiguousarray(ch.skin_joints).tobytes())
    h.update(json.dumps([list(ch.skeleton.names), list(ch.surface_points.names),
                         dict(lattice_settings)], sort_keys=True).encode())
    return h.hexdigest()


class StageCache:
    """Stage results of one project, stored under ``folder`` (the project's ``cache/``) and
    keyed by their inputs; ``fingerprint`` is the character's
    (:func:`character_fingerprint`)."""

    def __init__(self, folder: Path, fingerprint: str) -> None:
        self.folder = Path(folder)
        self.fingerprint = fingerprint

    # -- keys ------------------------------------------------------------------------------
    def key(self, payload: Mapping[str, Any]) -> str:
        """The hash of ``payload`` with vdanim's version and the character's fingerprint."""
        text = json.dumps({"vdanim": __version__, "character": self.fingerprint, **payload},
                          sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    def lattice_key(self) -> str:
        return self.key({"stage": "lattice"})

    def camera_key(self, s: SketchSpec) -> str:
        extra: dict[str, Any] = {} if s.threshold is None else {"threshold": s.threshold}
        if s.view is not None:
            extra.update(view=s.view, view_tolerance_deg=s.view_tolerance_deg)
        if s.noise_px is not None:
            extra["noise_px"] = s.noise_px
        if s.camera_model == "auto" and s.sketch().fits_stretch:
            extra["candidates"] = "stretch"   # auto among the rotation models only
        return self.key({"stage": "camera", "size": list(s.size), "model": s.camera_model,
                         "scale": s.scale, "robust": s.robust,
                         "rigid": sorted((k, list(v)) for k, v in s.rigid_marks.items()),
                         "hand": s.camera, **extra})

    def pose_key(self, s: SketchSpec) -> str:
        sketch = s.sketch()
        refined = refines_camera(sketch, camera=s.camera, pose=s.pose)
        extra: dict[str, Any] = {"refine_camera": True} if refined else {}
        if refined and sketch.fits_stretch:
            extra["stretch"] = True
        return self.key({"stage": "pose", "camera": self.camera_key(s),
                         "joints": sorted((k, list(v)) for k, v in s.joint_marks.items()),
                         "chains": s.chains, "hand": s.pose, **extra})

    def deformation_key(self, s: SketchSpec, outline: str | None = None) -> str:
        """outline: a silhouette sketch's figure digest (its image and mask file,
        :func:`vdanim.project.pipeline.outline_digest`)."""
        extra: dict[str, Any] = {"silhouette": outline} if s.silhouette else {}
        return self.key({"stage": "deformation", "pose": self.pose_key(s),
                         "points": [[point_to_json(p), list(xy)] for p, xy in s.point_marks],
                         "decay": s.decay, **extra})

    # -- files -----------------------------------------------------------------------------
    def file(self, sketch: str, stage: str, key: str, ext: str) -> Path:
        return self.folder / sketch / f"{stage}-{key}.{ext}"

    def has(self, sketch: str, stage: str, key: str) -> bool:
        return any((self.folder / sketch).glob(f"{stage}-{key}.*"))

    def store(self, sketch: str, stage: str, key: str, ext: str, data: bytes) -> None:
        """Write a result atomically and remove the sketch's older results of the stage."""
        d = self.folder / sketch
        d.mkdir(parents=True, exist_ok=True)
        remove_stale(d)   # the temporaries of a killed write
        target = self.file(sketch, stage, key, ext)
        atomic_write_bytes(target, data)
        for old in d.glob(f"{stage}-*.{ext}"):
            if old != target:
                old.unlink(missing_ok=True)

    def read_json(self, sketch: str, stage: str, key: str) -> dict[str, Any] | None:
        """The stored JSON result, or None when there is none or it is unreadable."""
        path = self.file(sketch, stage, key, "json")
        if not path.is_file():
            return None
        try:
            d = read_json(path, error=InputError)
        except VdanimError:
            return None          # unreadable: the stage runs again
        return d if isinstance(d, dict) and d.get("key") == key else None

    def store_json(self, sketch: str, stage: str, key: str, data: Mapping[str, Any]) -> None:
        self.store(sketch, stage, key, "json", dumps({"key": key, **data}))

    def read_npz(self, sketch: str, stage: str, key: str
                 ) -> tuple[dict[str, Any], dict[str, np.ndarray]] | None:
        """(meta, arrays) of a stored ``.npz`` result, or None."""
        path = self.file(sketch, stage, key, "npz")
        if not path.is_file():
            return None
        try:
            arrays = read_npz(path, error=InputError)
            meta = parse_json(str(arrays.pop("meta")), where=str(path), error=InputError)
        except (VdanimError, KeyError):
            return None          # unreadable: the stage runs again
        return (meta, arrays) if isinstance(meta, dict) and meta.get("key") == key else None

    def store_npz(self, sketch: str, stage: str, key: str, meta: Mapping[str, Any],
                  arrays: Mapping[str, np.ndarray]) -> None:
        buf = io.BytesIO()
        np.savez_compressed(buf, meta=np.array(json.dumps({"key": key, **meta})), **arrays)
        self.store(sketch, stage, key, "npz", buf.getvalue())

    def lattice_file(self) -> Path:
        return self.folder / f"lattice-{self.lattice_key()}.npz"

    def clear(self) -> None:
        """Delete every cached result (they are rebuilt on demand)."""
        shutil.rmtree(self.folder, ignore_errors=True)
