"""Per-frame blending of key deformations: precompute once, then blend cheaply.

Two modes (paper §5 and its layered extension):

- **vertex** (paper Eq. 5): ``v = Σᵢ wᵢ vⁱ`` over the key deformed meshes (V, 3), plus the base
  mesh for the base weight. :func:`blend_vertices` does it in place, in cache-sized blocks:
  per block one ``np.multiply(out=)`` for the first key, then BLAS ``axpy``
  (``y ← y + a x``, :mod:`scipy.linalg.blas`) for each further key in single-threaded chunks,
  so the block of the output stays in cache, no temporary is made, and a frame moves about
  the bytes it must: the keys it reads and the mesh it writes. A single weight of 1 is a
  plain copy.
- **layered**: the key poses blended as rotations (per joint,
  :func:`vdanim.rotations.quat_blend`) and the root linearly; the skeleton-relative lattice
  offsets (:class:`vdanim.deform.KeyDeformation`) blended linearly in their bone frames;
  then the lattice is skinned to the blended pose, the offsets carried by the blended bone
  rotations, and the mesh read off the lattice through the sparse
  binding ``B`` (paper §4.3.1). Limbs keep their length however different the key poses
  are, because every frame is a real pose of the skeleton.

:class:`MeshBlender` holds what the layered mode and the key meshes need about a character (its
lattice, binding matrix and skeleton), built once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.linalg import blas

from vdanim.character import Character
from vdanim.errors import InputError, as_points
from vdanim.lattice import BLENDS, lattice_rotations
from vdanim.pose import Pose
from vdanim.rig import KeyDeformation, Rig, posed_lattice
from vdanim.rotations import quat_blend, quat_to_expmap

__all__ = ["blend_vertices", "KeyMeshes", "MeshBlender", "KeyLayers", "BLOCK", "AXPY_CHUNK"]

#: elements per block of :func:`blend_vertices` (312 KiB of float32, 624 KiB of float64: the
#: output block stays in L2 while each key streams through it once)
BLOCK = 79872
#: elements per BLAS ``axpy`` call: under OpenBLAS's threading threshold for ``?axpy``
#: (10 000 elements), so a frame runs on one core and never waits for a BLAS worker thread
#: (on a loaded 2-core machine, threaded 64 K calls made frames up to 20× slower)
AXPY_CHUNK = 9984

_AXPY = {np.dtype(np.float32): blas.saxpy, np.dtype(np.float64): blas.daxpy}


def blend_vertices(
    meshes: Sequence[np.ndarray],
    weights: Sequence[float],
    out: np.ndarray,
    *,
    block: int = BLOCK,
) -> np.ndarray:
    """``out = Σᵢ weights[i] · meshes[i]``, in place, block by block.

    meshes: sequence of n ≥ 1 C-contiguous float32 or float64 arrays of out's shape and dtype
    (e.g. (V, 3)). weights: (n,) finite floats. out: the preallocated C-contiguous result; it
    must not overlap any of ``meshes``. A weight of exactly 1 with the others 0 copies that mesh
    bit for bit; zero weights are skipped. block: elements per block (> 0).
    """
    if not isinstance(out, np.ndarray) or out.dtype not in _AXPY or not out.flags.c_contiguous:
        raise InputError("out must be a C-contiguous float32 or float64 numpy array")
    meshes = list(meshes)
    n = len(meshes)
    ws = _floats("weights", weights)
    if n == 0 or n != len(ws):
        raise InputError(f"blend_vertices needs one weight per mesh, got {n} and {len(ws)}")
    if isinstance(block, bool) or not isinstance(block, int | np.integer) or block <= 0:
        raise InputError(f"block must be a positive number of elements, got {block!r}")
    for m in meshes:
        if (not isinstance(m, np.ndarray) or m.shape != out.shape or m.dtype != out.dtype
                or not m.flags.c_contiguous):
            raise InputError(
                f"every mesh must be a C-contiguous array of the output's shape {out.shape} "
                f"and dtype {out.dtype}"
            )
        if np.may_share_memory(m, out):
            raise InputError("out overlaps one of the meshes; blend into a separate array")
    keep = [i for i in range(n) if ws[i] != 0]
    if len(keep) == 1 and ws[keep[0]] == 1:
        np.copyto(out, meshes[keep[0]])
        return out
    if not keep:
        out[...] = 0
        return out
    flat_out = out.reshape(-1)
    flats = [meshes[i].reshape(-1) for i in keep]
    wk = [out.dtype.type(ws[i]) for i in keep]
    axpy = _AXPY[out.dtype]
    N = flat_out.shape[0]
    chunk = min(block, AXPY_CHUNK)
    rest = list(zip(flats[1:], wk[1:], strict=True))
    for s in range(0, N, block):
        e = min(s + block, N)
        np.multiply(flats[0][s:e], wk[0], out=flat_out[s:e])
        for c in range(s, e, chunk):
            d = min(c + chunk, e)
            o = flat_out[c:d]
            for f, w in rest:
                axpy(f[c:d], o, a=w)  # o ← o + w·f in place (o: a contiguous view of out)
    return out


def _out(out: np.ndarray | None, shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
    if out is None:
        return np.empty(shape, dtype=dtype)
    if (not isinstance(out, np.ndarray) or out.shape != shape or out.dtype != dtype
            or not out.flags.c_contiguous):
        got = (f"{out.dtype} {out.shape}" if isinstance(out, np.ndarray)
               else type(out).__name__)
        raise InputError(f"out must be a C-contiguous {dtype} array of shape {shape}, got {got}")
    return out


class KeyMeshes:
    """The "vertex" mode's precomputed data: key meshes (K, V, 3) and the base mesh (V, 3),
    stored contiguously in ``dtype``."""

    def __init__(self, meshes: np.ndarray, base: np.ndarray | None = None,
                 dtype: Any = np.float64) -> None:
        self.dtype = _check_dtype(dtype)
        m = as_points("key meshes", meshes, (None, None, 3))
        if m.shape[0] == 0:
            raise InputError("KeyMeshes needs at least one key mesh")
        self.meshes = np.ascontiguousarray(m, dtype=self.dtype)
        self.base = None
        if base is not None:
            b = as_points("base mesh", base, self.meshes.shape[1:])
            self.base = np.ascontiguousarray(b, dtype=self.dtype)

    @property
    def shape(self) -> tuple[int, int]:
        return self.meshes.shape[1], 3

    def blend(self, idx: Sequence[int], w: Sequence[float], rest: float = 0.0,
              out: np.ndarray | None = None) -> np.ndarray:
        """Paper Eq. 5 for key indices idx (m,) and weights w (m,), the base getting ``rest``:
        w ≥ 0, rest ≥ 0, Σw + rest = 1 (a convex combination, as the view sphere gives)."""
        out = _out(out, self.shape, self.dtype)
        ii, ws, rest = _check_key_weights(idx, w, rest, self.meshes.shape[0])
        meshes = [self.meshes[i] for i in ii]
        ws = list(ws)
        if rest > 0:
            if self.base is None:
                raise InputError("this direction gives weight to the base mesh, which is unset")
            meshes.append(self.base)
            ws.append(rest)
        return blend_vertices(meshes, ws, out)


def _check_dtype(dtype: Any) -> np.dtype:
    try:
        dt = np.dtype(dtype)
    except TypeError:
        raise InputError(f"dtype must be float32 or float64, got {dtype!r}") from None
    if dt not in (np.float32, np.float64):
        raise InputError(f"dtype must be float32 or float64, got {dt}")
    return dt


def _check_key_weights(idx: Sequence[int], w: Sequence[float], rest: float, n_keys: int
                       ) -> tuple[list[int], list[float], float]:
    """Key indices (in range), their weights and the base's, checked to be a convex
    combination (to 1e-9)."""
    try:
        ii = [int(i) for i in idx]
    except (TypeError, ValueError):
        raise InputError(f"key indices must be integers, got {idx!r}") from None
    ws = _floats("weights", w)
    (r,) = _floats("rest", [rest])
    if len(ws) != len(ii):
        raise InputError(f"one weight per key index, got {len(ii)} indices and {len(ws)} "
                         "weights")
    bad = [i for i in ii if not 0 <= i < n_keys]
    if bad:
        raise InputError(f"key index {bad[0]} out of range: there are {n_keys} keys")
    if min(ws, default=0.0) < 0 or r < 0:
        raise InputError(f"weights must be ≥ 0, got {ws} and rest {r}")
    if abs(sum(ws) + r - 1.0) > 1e-9:
        raise InputError(f"weights and rest must sum to 1, got {sum(ws) + r}")
    return ii, ws, r


def _floats(name: str, values: Any) -> list[float]:
    """A short sequence of finite numbers as Python floats (cheap: no array is made)."""
    try:
        out = [float(v) for v in values]
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a sequence of numbers, got {values!r}") from None
    if not all(math.isfinite(v) for v in out):
        raise InputError(f"{name} must be finite, got {out}")
    return out


class MeshBlender:
    """A :class:`~vdanim.rig.Rig` precomputed for blending key deformations: its binding as a
    sparse (V, L) matrix in ``dtype``, and the lattice blend ("linear" or "dual_quaternion").

    :meth:`mesh` gives ``B · (skin(L, pose) + R(pose) Σ wᵢ oᵢ)`` for key deformations
    without radial decay, plus ``Σ wᵢ dᵢ ∘ B · R(pose) oᵢ`` for those with decay weights dᵢ —
    the deformed mesh of :func:`vdanim.deform.deformed_vertices`, for a blend of keys.
    """

    def __init__(self, rig: Rig | Character, *, blend: str = "linear",
                 dtype: Any = np.float64) -> None:
        if not isinstance(rig, Rig | Character):
            raise InputError(f"a MeshBlender needs a Rig (or a Character: its default rig), "
                             f"got {type(rig).__name__}")
        if blend not in BLENDS:
            raise InputError(f"unknown lattice blend {blend!r}; choose one of "
                             + ", ".join(BLENDS))
        self.rig = Rig.of(rig)
        self.character = self.rig.character
        self.skeleton = self.rig.skeleton
        self.lattice = self.rig.lattice
        self.blend = blend
        self.dtype = _check_dtype(dtype)
        self.binding = self.rig.binding
        self.B = self.binding.matrix.astype(self.dtype)
        self.n_vertices = int(self.binding.n_points)

    def check_key(self, key: Any, name: str = "key deformation") -> None:
        """Raise :class:`InputError` unless ``key`` is a KeyDeformation for this lattice and
        mesh."""
        if not isinstance(key, KeyDeformation):
            raise InputError(f"{name} must be a KeyDeformation, got {type(key).__name__}")
        if key.offsets.shape != (self.lattice.n_vertices, 3):
            raise InputError(f"{name} has offsets for {key.offsets.shape[0]} lattice vertices "
                             f"but the lattice has {self.lattice.n_vertices}")
        if key.bone_scales is not None and key.bone_scales.shape != (self.skeleton.n_joints,):
            raise InputError(f"{name} has {key.bone_scales.shape[0]} bone scales but the "
                             f"skeleton has {self.skeleton.n_joints} joints")
        if key.vertex_weights is not None and key.vertex_weights.shape[0] != self.n_vertices:
            raise InputError(f"{name} has decay weights for {key.vertex_weights.shape[0]} mesh "
                             f"vertices but the mesh has {self.n_vertices}")

    def lattice_positions(self, pose: Pose, keys: Sequence[tuple[float, Any]] = ()
                          ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """(L, 3) skinned lattice (stretched by the pose's bone scales) with the decay-free
        offsets added; the (L, 3, 3) blended bone rotations (None without keys); the rigid
        bone transforms (J, 4, 4)."""
        M = self.skeleton.bone_transforms(pose, stretch=False)
        Lp = posed_lattice(self.lattice, self.skeleton, _key_stretched(pose, keys), self.blend)
        R = None
        if keys:
            R = lattice_rotations(self.lattice, M)
            off = None
            for w, k in keys:
                if k.vertex_weights is None and w != 0:
                    off = w * k.offsets if off is None else off + w * k.offsets
            if off is not None:
                Lp = Lp + np.einsum("lij,lj->li", R, off)
        return Lp, R, M

    def mesh(self, pose: Pose, keys: Sequence[tuple[float, Any]] = (),
             out: np.ndarray | None = None) -> np.ndarray:
        """(V, 3) the mesh at ``pose`` deformed by the weighted key deformations ``keys``
        [(weight, KeyDeformation), …] (weights need not sum to 1: the rest is no offset)."""
        out = _out(out, (self.n_vertices, 3), self.dtype)
        Lp, R, _ = self.lattice_positions(pose, keys)
        out[...] = self.B @ Lp.astype(self.dtype, copy=False)
        for w, k in keys:
            if k.vertex_weights is not None and w != 0:
                assert R is not None
                d = self.B @ np.einsum("lij,lj->li", R, k.offsets).astype(self.dtype)
                d *= (w * k.vertex_weights).astype(self.dtype)[:, None]
                out += d
        return out


def _key_stretched(pose: Pose, keys: Sequence[tuple[float, Any]]) -> Pose:
    """``pose`` with the keys' bone scales blended in: its scales times exp(Σ wᵢ log sᵢ) over
    the keys with ``bone_scales`` (the weight left over, and keys without scales, count as
    no stretch — as the offsets blend toward none); ``pose`` itself when no key has any."""
    logs = None
    for w, k in keys:
        if k.bone_scales is not None and w != 0:
            lg = w * np.log(k.bone_scales)
            logs = lg if logs is None else logs + lg
    if logs is None:
        return pose
    return pose.with_scales(pose.scale_factors * np.exp(logs))


class KeyLayers:
    """The "layered" mode's precomputed data: key poses as quaternions (K, J, 4) and roots
    (K, 3), the key deformations (or None), the base pose, and the rig."""

    def __init__(self, rig: MeshBlender, poses: Sequence[Pose], deformations: Sequence[Any],
                 base: Pose) -> None:
        poses, deformations = list(poses), list(deformations)
        if len(poses) != len(deformations) or not poses:
            raise InputError("one deformation (or None) per key pose, and ≥ 1 key")
        for k, p in enumerate([*poses, base]):
            if not isinstance(p, Pose):
                raise InputError(f"key pose {k} must be a Pose, got {type(p).__name__}")
            p.check_matches(rig.skeleton)
        for k, d in enumerate(deformations):
            if d is not None:
                rig.check_key(d, f"key deformation {k}")
        self.rig = rig
        self.poses = [p.copy() for p in poses]
        self.deformations = deformations
        self.base = base.copy()
        self.quats = np.stack([p.quaternions() for p in self.poses])
        self.roots = np.stack([p.root for p in self.poses])
        self._base_q = base.quaternions()
        # log bone scales (K, J) and the base's (J,), or None when no pose has scales
        stretched = any(p.scales is not None for p in [*self.poses, base])
        self._logs = (np.stack([np.log(p.scale_factors) for p in self.poses])
                      if stretched else None)
        self._base_log = np.log(base.scale_factors) if stretched else None

    def state(self, idx: Sequence[int], w: Sequence[float], rest: float = 0.0
              ) -> tuple[Pose, list[tuple[float, Any]]]:
        """The blended pose and the weighted key deformations for keys idx with weights w
        (w ≥ 0, rest ≥ 0, Σw + rest = 1), the base pose getting ``rest``. Bone scales are
        blended in log space with the same weights (a pose without scales: ones)."""
        idx, w, rest = _check_key_weights(idx, w, rest, len(self.poses))
        keys = [(wi, self.deformations[i]) for i, wi in zip(idx, w, strict=True)
                if self.deformations[i] is not None and wi != 0]
        nz = [(i, wi) for i, wi in zip(idx, w, strict=True) if wi != 0]
        if rest == 0 and len(nz) == 1:  # exactly on a key: its own pose, bit for bit
            return self.poses[nz[0][0]], keys
        q = [self.quats[i] for i, _ in nz]
        roots = [self.roots[i] for i, _ in nz]
        ws = [wi for _, wi in nz]
        if rest > 0:
            q.append(self._base_q)
            roots.append(self.base.root)
            ws.append(rest)
        wa = np.asarray(ws)
        wa = wa / wa.sum()
        qs = np.stack(q)  # (m, J, 4); weights given per joint, (m, J, 1), for quat_blend
        qb = quat_blend(qs, np.broadcast_to(wa[:, None, None], qs.shape[:2] + (1,)))
        root = np.einsum("k,ki->i", wa, np.stack(roots))
        scales = None
        if self._logs is not None:  # bone scales blended in log space, with the same weights
            logs = [self._logs[i] for i, _ in nz] + ([self._base_log] if rest > 0 else [])
            scales = np.exp(np.einsum("k,kj->j", wa, np.stack(logs)))
        return Pose(root, quat_to_expmap(qb), scales), keys

    def mesh(self, idx: Sequence[int], w: Sequence[float], rest: float = 0.0,
             out: np.ndarray | None = None) -> np.ndarray:
        pose, keys = self.state(idx, w, rest)
        return self.rig.mesh(pose, keys, out=out)
