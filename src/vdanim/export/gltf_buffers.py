"""Writing glTF 2.0 with pygltflib: one binary buffer of aligned views, accessors with exact
min/max, cameras from vdanim cameras, and atomic ``.glb`` / ``.gltf`` + ``.bin`` files.

glTF 2.0 (Khronos, 2.0.1) rules kept here:

- every buffer view starts at a multiple of 4 bytes (§3.6.2.4 "Data Alignment": an
  accessor's offset must be a multiple of its component size; 4 covers every type we write),
  vertex attributes in views with ``target`` ARRAY_BUFFER, indices ELEMENT_ARRAY_BUFFER;
- every accessor carries ``min``/``max`` computed from the stored values themselves (float32
  values as exact doubles), which the validator checks bit for bit (POSITION needs them);
- matrices are stored column-major (§3.6.2.3), quaternions (x, y, z, w) (§3.5.3);
- a camera looks down its node's −Z with +Y up (§3.10); vdanim's cameras look down +z with
  image y down, so the node's axes are (x, −y, −z) of the camera's rows.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pygltflib as gl

from vdanim import __version__
from vdanim.atomic import atomic_write_bytes, atomic_write_text
from vdanim.camera import Camera
from vdanim.errors import InputError
from vdanim.rotations import matrix_to_quat

__all__ = ["GltfBuilder", "GltfCamera", "gltf_camera", "quat_xyzw", "FORMATS"]

#: the file forms by suffix
FORMATS = (".glb", ".gltf")

_COMPONENT = {np.dtype(np.float32): gl.FLOAT, np.dtype(np.uint8): gl.UNSIGNED_BYTE,
              np.dtype(np.uint16): gl.UNSIGNED_SHORT, np.dtype(np.uint32): gl.UNSIGNED_INT}
_TYPE = {1: gl.SCALAR, 2: gl.VEC2, 3: gl.VEC3, 4: gl.VEC4, 16: gl.MAT4}


def quat_xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (w, x, y, z) → glTF's (x, y, z, w)."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


class GltfBuilder:
    """A glTF document being assembled: ``gltf`` (a :class:`pygltflib.GLTF2`) and one binary
    buffer. :meth:`accessor` appends an array as a view + accessor and returns its index;
    :meth:`write` saves ``.glb`` or ``.gltf`` (+ ``.bin`` beside it) atomically."""

    def __init__(self) -> None:
        self.gltf = gl.GLTF2(asset=gl.Asset(version="2.0", generator=f"vdanim {__version__}"))
        self.gltf.scene = 0
        self._blob = bytearray()

    # -- binary data -------------------------------------------------------------------------
    def _view(self, data: bytes, target: int | None) -> int:
        pad = (-len(self._blob)) % 4
        self._blob.extend(b"\0" * pad)
        view = gl.BufferView(buffer=0, byteOffset=len(self._blob), byteLength=len(data))
        if target is not None:
            view.target = target
        self._blob.extend(data)
        self.gltf.bufferViews.append(view)
        return len(self.gltf.bufferViews) - 1

    def accessor(self, array: np.ndarray, *, target: int | None = None,
                 normalized: bool = False) -> int:
        """Append ``array`` — (N,) scalars, (N, 2|3|4) vectors or (N, 4, 4) matrices
        (row-major in, column-major stored) of float32, uint8, uint16 or uint32 — as one
        buffer view and accessor with min/max; returns the accessor index. target:
        ``pygltflib.ARRAY_BUFFER`` for vertex attributes, ``ELEMENT_ARRAY_BUFFER`` for
        indices, None for animation and skin data."""
        a = np.asarray(array)
        if a.dtype not in _COMPONENT:
            raise InputError(f"glTF accessors hold float32 or unsigned ints, got {a.dtype}")
        if a.ndim == 3 and a.shape[1:] == (4, 4):
            flat = np.ascontiguousarray(np.swapaxes(a, 1, 2)).reshape(a.shape[0], 16)
        elif a.ndim == 1:
            flat = a.reshape(-1, 1)
        elif a.ndim == 2 and a.shape[1] in (2, 3, 4):
            flat = a
        else:
            raise InputError(f"cannot store an array of shape {a.shape} as a glTF accessor")
        if a.shape[0] == 0:
            raise InputError("a glTF accessor needs at least one element")
        if a.dtype.kind == "f" and not np.all(np.isfinite(flat)):
            raise InputError("glTF accessors must hold finite numbers")
        flat = np.ascontiguousarray(flat)
        view = self._view(flat.astype(flat.dtype.newbyteorder("<"), copy=False).tobytes(),
                          target)
        if a.dtype.kind == "f":
            lo, hi = [float(v) for v in flat.min(axis=0)], [float(v) for v in flat.max(axis=0)]
        else:
            lo, hi = [int(v) for v in flat.min(axis=0)], [int(v) for v in flat.max(axis=0)]
        acc = gl.Accessor(bufferView=view, componentType=_COMPONENT[a.dtype],
                          count=int(a.shape[0]), type=_TYPE[flat.shape[1]], min=lo, max=hi)
        if normalized:
            acc.normalized = True
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1

    def add(self, kind: str, item: Any) -> int:
        """Append ``item`` to the document's list ``kind`` ("nodes", "meshes", …); its index."""
        items = getattr(self.gltf, kind)
        items.append(item)
        return len(items) - 1

    # -- files -------------------------------------------------------------------------------
    def write(self, path: str | os.PathLike[str]) -> list[Path]:
        """Write the document: ``.glb`` (one file) or ``.gltf`` with its buffer in
        ``<stem>.bin`` beside it; each file atomically (:mod:`vdanim.atomic`). Returns the
        files written."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in FORMATS:
            raise InputError(f"cannot write {path}: a glTF file ends in .glb or .gltf")
        blob = bytes(self._blob) + b"\0" * ((-len(self._blob)) % 4)
        g = self.gltf
        if suffix == ".glb":
            g.buffers = [gl.Buffer(byteLength=len(blob))]
            g.set_binary_blob(blob)
            data = b"".join(g.save_to_bytes())
            return [atomic_write_bytes(path, data)]
        bin_path = path.with_suffix(".bin")
        g.buffers = [gl.Buffer(byteLength=len(blob), uri=bin_path.name)]
        text = json.dumps(json.loads(g.gltf_to_json()), indent=1) + "\n"
        return [atomic_write_bytes(bin_path, blob), atomic_write_text(path, text)]


@dataclass(frozen=True)
class GltfCamera:
    """A vdanim camera as a glTF camera node: ``translation`` (3,) the eye, ``rotation``
    (4,) (x, y, z, w) the node's orientation, and the glTF camera object (perspective with
    ``yfov`` radians and ``aspectRatio``, or orthographic with ``xmag``/``ymag`` metres)."""

    translation: np.ndarray
    rotation: np.ndarray
    camera: gl.Camera


def gltf_camera(camera: Camera, name: str, *, target: np.ndarray | None = None,
                znear: float = 0.01, zfar: float | None = 100.0) -> GltfCamera:
    """The glTF camera of a vdanim :class:`~vdanim.camera.Camera` (projective or affine).

    glTF's perspective camera is ideal — principal point at the image centre, square pixels,
    no skew — so those parts of ``K`` are dropped: ``yfov = 2·atan(h / 2 / K[1,1])``,
    ``aspectRatio = w / h`` (``image_size``, else twice the principal point). An affine
    camera becomes an orthographic one of ``xmag = w / 2 / K[0,0]``, ``ymag = h / 2 / K[1,1]``
    metres, placed 10 m from ``target`` (3,) (default the origin) along its viewpoint (it
    has no eye)."""
    K, R, _ = camera.decompose()
    if camera.image_size is not None:
        w, h = (float(v) for v in camera.image_size)
    else:
        w, h = 2.0 * float(K[0, 2]), 2.0 * float(K[1, 2])
    axes = np.column_stack([R[0], -R[1], -R[2]])          # node x, y, z in world
    rot = quat_xyzw(matrix_to_quat(axes))
    rot /= np.linalg.norm(rot)
    if camera.is_affine:
        at = np.zeros(3) if target is None else np.asarray(target, dtype=np.float64)
        eye = at + 10.0 * camera.viewpoint(at)
        cam = gl.Camera(name=name, type=gl.ORTHOGRAPHIC, orthographic=gl.Orthographic(
            xmag=w / 2.0 / float(K[0, 0]), ymag=h / 2.0 / float(K[1, 1]), znear=znear,
            zfar=float(zfar if zfar is not None else 100.0)))
    else:
        eye = camera.center()[:3]
        persp = gl.Perspective(yfov=float(2.0 * np.arctan(h / 2.0 / float(K[1, 1]))),
                               aspectRatio=w / h, znear=znear)
        if zfar is not None:
            persp.zfar = float(zfar)
        cam = gl.Camera(name=name, type=gl.PERSPECTIVE, perspective=persp)
    return GltfCamera(np.asarray(eye, dtype=np.float64), rot, cam)
