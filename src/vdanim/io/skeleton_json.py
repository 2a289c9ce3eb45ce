"""The skeleton JSON format — for a bare mesh (OBJ/PLY) and for saving edited skeletons.

::

    {
      "format": "vdanim.skeleton", "version": 1, "units": "metres",
      "joints": [
        {"name": "hips",  "parent": null,   "head": [0.0, 1.0, 0.0]},
        {"name": "spine", "parent": "hips", "head": [0.0, 1.2, 0.0]},
        {"name": "mark",  "parent": "spine", "head": [0.05, 1.25, 0.1], "artificial": true}
      ]
    }

Per joint: ``name`` (unique), ``parent`` (a joint name, ``null`` for the root, or an index into
``joints``) and either ``head`` — the joint's world rest position, metres, in vdanim's frame
(+Y up, facing +Z) — or ``rest_local`` — its 4×4 rigid rest transform relative to the parent
(row-major; the root's is relative to the world). A joint given by ``head`` gets its parent's
rest rotation. ``artificial`` (default false) flags an artificial joint. Joints may be listed in
any order (they are sorted parent-first, stably); a bare list of joints is accepted too, and
``format``/``version``/``units`` may be omitted in hand-written files.

:func:`save_skeleton` writes ``rest_local`` *and* ``head`` for every joint; reading prefers
``rest_local`` and checks that ``head`` agrees with it (so a hand-edited head is not ignored
silently: delete ``rest_local`` to place a joint by its head). Floats are written with
Python's shortest round-tripping repr, so save → load is lossless. Writes are atomic.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from vdanim.atomic import atomic_write_text
from vdanim.errors import AssetError, InputError
from vdanim.io.jsonfile import read_json
from vdanim.skeleton import Skeleton, rigid_inverse, topological_order

__all__ = ["FORMAT", "VERSION", "skeleton_to_dict", "skeleton_from_dict", "save_skeleton",
           "load_skeleton"]

FORMAT = "vdanim.skeleton"
VERSION = 1
_JOINT_KEYS = {"name", "parent", "head", "rest_local", "artificial"}
_TOP_KEYS = {"format", "version", "units", "joints", "name", "source"}


def skeleton_to_dict(skeleton: Skeleton) -> dict[str, Any]:
    """The JSON-ready dict of ``skeleton`` (lossless: ``rest_local`` and ``artificial``)."""
    heads = skeleton.rest_positions
    joints = []
    for i, n in enumerate(skeleton.names):
        p = int(skeleton.parents[i])
        joints.append({
            "name": n,
            "parent": None if p < 0 else skeleton.names[p],
            "head": [float(x) for x in heads[i]],
            "rest_local": [[float(x) for x in row] for row in skeleton.rest_local[i]],
            "artificial": bool(skeleton.artificial[i]),
        })
    return {"format": FORMAT, "version": VERSION, "units": "metres", "joints": joints}


def _vector(where: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise AssetError(f"{where} must be numbers of shape {shape}, got {value!r}") from None
    if arr.shape != shape:
        raise AssetError(f"{where} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise AssetError(f"{where} contains NaN or inf")
    return arr


def skeleton_from_dict(data: Any) -> Skeleton:
    """Parse the skeleton JSON structure (dict with ``joints``, or a bare list of joints).

    Raises :class:`AssetError` naming the joint for an unknown parent, a cycle, several roots,
    duplicate names, missing/invalid ``head``/``rest_local``, or unknown keys.
    """
    if isinstance(data, dict):
        unknown = set(data) - _TOP_KEYS
        if unknown:
            raise AssetError(f"unknown top-level key(s) {sorted(unknown)} in skeleton JSON "
                             f"(expected {sorted(_TOP_KEYS)})")
        fmt = data.get("format", FORMAT)
        if fmt != FORMAT:
            raise AssetError(f"format is {fmt!r}, expected {FORMAT!r}")
        version = data.get("version", VERSION)
        if not isinstance(version, int) or version > VERSION or version < 1:
            raise AssetError(f"skeleton JSON version {version!r} is not supported "
                             f"(this vdanim reads version {VERSION})")
        if data.get("units", "metres") not in ("metres", "meters", "m"):
            raise AssetError(f"units must be metres, got {data['units']!r}; scale the file")
        if "joints" not in data:
            raise AssetError("skeleton JSON has no 'joints' list")
        entries = data["joints"]
    else:
        entries = data
    if not isinstance(entries, list) or not entries:
        raise AssetError("'joints' must be a non-empty list of joint objects")

    names: list[str] = []
    for k, e in enumerate(entries):
        if not isinstance(e, dict) or not isinstance(e.get("name"), str) or not e["name"]:
            raise AssetError(f"joint {k} must be an object with a non-empty string 'name'")
        unknown = set(e) - _JOINT_KEYS
        if unknown:
            raise AssetError(f"joint {e['name']!r}: unknown key(s) {sorted(unknown)} "
                             f"(expected {sorted(_JOINT_KEYS)})")
        if e["name"] in names:
            raise AssetError(f"joint name {e['name']!r} appears twice; names must be unique")
        names.append(e["name"])
    index = {n: k for k, n in enumerate(names)}

    parents = np.full(len(entries), -1, dtype=np.int64)
    for k, e in enumerate(entries):
        p = e.get("parent")
        if p is None:
            continue
        if isinstance(p, bool) or not isinstance(p, str | int):
            raise AssetError(f"joint {names[k]!r}: parent must be a joint name, an index or "
                             f"null, got {p!r}")
        if isinstance(p, str):
            if p not in index:
                raise AssetError(f"joint {names[k]!r} has parent {p!r}, which is not a joint")
            parents[k] = index[p]
        else:
            if not 0 <= p < len(entries):
                raise AssetError(f"joint {names[k]!r} has parent index {p}, which is not a joint")
            parents[k] = p
        if parents[k] == k:
            raise AssetError(f"joint {names[k]!r} is its own parent (a cycle)")
    order = topological_order(names, parents)  # raises for cycles / several roots

    world = np.zeros((len(entries), 4, 4))
    rest_local = np.zeros((len(entries), 4, 4))
    for k in order:
        e, n, p = entries[k], names[k], int(parents[k])
        parent_world = np.eye(4) if p < 0 else world[p]
        head = None if e.get("head") is None else _vector(f"joint {n!r}: head", e["head"], (3,))
        if e.get("rest_local") is not None:
            local = _vector(f"joint {n!r}: rest_local", e["rest_local"], (4, 4))
            if not np.allclose(local[3], (0, 0, 0, 1), atol=1e-12):
                raise AssetError(f"joint {n!r}: the last row of rest_local must be (0, 0, 0, 1)")
            w = parent_world @ local
            if head is not None:
                scale = max(1.0, float(np.abs(w[:3, 3]).max()))
                if np.abs(w[:3, 3] - head).max() > 1e-9 * scale:
                    raise AssetError(
                        f"joint {n!r}: head {head.tolist()} disagrees with rest_local (which "
                        f"puts it at {w[:3, 3].tolist()}); delete one of them"
                    )
        elif head is not None:
            w = parent_world.copy()
            w[:3, 3] = head
            local = rigid_inverse(parent_world) @ w
            local[3] = (0.0, 0.0, 0.0, 1.0)
        else:
            raise AssetError(f"joint {n!r} needs a 'head' position or a 'rest_local' transform")
        world[k], rest_local[k] = w, local

    artificial = np.zeros(len(entries), dtype=bool)
    for k, e in enumerate(entries):
        a = e.get("artificial", False)
        if not isinstance(a, bool):
            raise AssetError(f"joint {names[k]!r}: artificial must be true or false, got {a!r}")
        artificial[k] = a
    for k in range(len(entries)):
        if parents[k] >= 0 and artificial[parents[k]]:
            raise AssetError(f"joint {names[k]!r} is a child of the artificial joint "
                             f"{names[parents[k]]!r}; artificial joints are leaves")

    order_to_new = np.empty_like(order)
    order_to_new[order] = np.arange(order.size)
    new_parents = np.where(parents[order] >= 0, order_to_new[np.maximum(parents[order], 0)], -1)
    return Skeleton([names[k] for k in order], new_parents, rest_local[order], artificial[order])


def save_skeleton(skeleton: Skeleton, path: str | os.PathLike[str]) -> Path:
    """Write ``skeleton`` as JSON to ``path`` atomically (temp file + ``os.replace``)."""
    data = skeleton_to_dict(skeleton)
    lines = ['{', f'  "format": "{FORMAT}",', f'  "version": {VERSION},',
             '  "units": "metres",', '  "joints": [']
    body = []
    for j in data["joints"]:
        body.append("    " + json.dumps(j, ensure_ascii=False, allow_nan=False))
    lines.append(",\n".join(body))
    lines += ["  ]", "}", ""]
    return atomic_write_text(path, "\n".join(lines))


def load_skeleton(path: str | os.PathLike[str]) -> Skeleton:
    """Read a skeleton JSON file; :class:`AssetError` messages start with the file name."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"no such skeleton file: {p}")
    data = read_json(p, error=AssetError, allow_nan=True)   # NaN: reported naming the joint
    try:
        return skeleton_from_dict(data)
    except AssetError as exc:
        raise AssetError(f"{p}: {exc}") from None
