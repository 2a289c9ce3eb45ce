"""vdanim's own character file: one ``.npz`` holding a :class:`~vdanim.character.Character`
losslessly (float64/int64 arrays, no pickles).

Arrays: ``vertices (V, 3)``, ``faces (F, 3)``, optional ``skin_joints (V, K)`` and
``skin_weights (V, K)``, ``surface_faces (M,)``, ``surface_barycentric (M, 3)``; and ``header``,
a JSON string: ``{"format": "vdanim.character", "version": 1, "name", "source", "meta",
"skeleton": <skeleton JSON dict>, "surface_names": [...]}``. Written atomically.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import numpy as np

from vdanim.atomic import atomic_write_bytes
from vdanim.character import Character, SurfacePoints
from vdanim.errors import AssetError
from vdanim.io.jsonfile import parse_json
from vdanim.io.npzfile import read_npz
from vdanim.io.skeleton_json import skeleton_from_dict, skeleton_to_dict

__all__ = ["save_character", "load_character_npz", "FORMAT", "VERSION"]

FORMAT = "vdanim.character"
VERSION = 1


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if obj is None or isinstance(obj, bool | int | float | str):
        return obj
    return str(obj)


def save_character(character: Character, path: str | os.PathLike[str]) -> Path:
    """Write ``character`` to ``path`` (``.npz``) atomically; returns the path."""
    ch = character
    header = {
        "format": FORMAT,
        "version": VERSION,
        "name": ch.name,
        "source": ch.source,
        "meta": _jsonable(ch.meta),
        "skeleton": skeleton_to_dict(ch.skeleton),
        "surface_names": list(ch.surface_points.names),
    }
    arrays = {
        "header": np.array(json.dumps(header, allow_nan=False)),
        "vertices": ch.vertices,
        "faces": ch.faces,
        "surface_faces": ch.surface_points.faces,
        "surface_barycentric": ch.surface_points.barycentric,
    }
    if ch.skin_joints is not None:
        arrays["skin_joints"] = ch.skin_joints
        arrays["skin_weights"] = ch.skin_weights
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


def load_character_npz(path: str | os.PathLike[str]) -> Character:
    """Read a character written by :func:`save_character`."""
    p = Path(path)
    arr = read_npz(p, error=AssetError)
    if "header" not in arr:
        raise AssetError(f"{p}: not a vdanim character file (no 'header' array)")
    head = arr.pop("header")
    if head.dtype.kind != "U" or head.ndim != 0:
        raise AssetError(f"{p}: the 'header' array must be one JSON string, got "
                         f"{head.dtype} {head.shape}")
    header = parse_json(str(head), where=f"{p}: header", error=AssetError)
    if not isinstance(header, dict):
        raise AssetError(f"{p}: the header must be a JSON object, got {type(header).__name__}")
    if header.get("format") != FORMAT:
        raise AssetError(f"{p}: format is {header.get('format')!r}, expected {FORMAT!r}")
    if not isinstance(header.get("version"), int) or header["version"] > VERSION:
        raise AssetError(f"{p}: character file version {header.get('version')!r} is newer than "
                         f"this vdanim ({VERSION}); update vdanim")
    for key in ("vertices", "faces", "surface_faces", "surface_barycentric"):
        if key not in arr:
            raise AssetError(f"{p}: the array {key!r} is missing")
    for key in ("skeleton", "surface_names"):
        if key not in header:
            raise AssetError(f"{p}: the header has no {key!r}")
    if not isinstance(header.get("meta") or {}, dict):
        raise AssetError(f"{p}: the header's meta must be a JSON object")
    names = header["surface_names"]
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise AssetError(f"{p}: the header's surface_names must be a list of strings")
    for key in ("name", "source"):
        if not isinstance(header.get(key), str | None):
            raise AssetError(f"{p}: the header's {key} must be a string")
    try:
        skeleton = skeleton_from_dict(header["skeleton"])
        return Character(
            vertices=arr["vertices"],
            faces=arr["faces"],
            skeleton=skeleton,
            skin_joints=arr.get("skin_joints"),
            skin_weights=arr.get("skin_weights"),
            surface_points=SurfacePoints(
                tuple(names), arr["surface_faces"],
                arr["surface_barycentric"],
            ),
            name=header.get("name") or p.stem,
            source=header.get("source"),
            meta=header.get("meta") or {},
        )
    except (AssetError, KeyError) as exc:
        raise AssetError(f"{p}: {exc}") from None
