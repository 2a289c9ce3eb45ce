"""Per-frame blending of key deformations: precompute once, then blend cheaply.

Two modes (paper §5 and its layered extension):

- **vertex** (paper Eq. 5): ``v = Σᵢ wᵢ vⁱ`` over the key deformed meshes (V, 3), plus the base
  mesh for the base weight. :func:`blend_vertices` does it in place, in cache-sized blocks,
  with ``np.multiply(out=)`` / ``np.add(out=)`` only (no temporaries the size of the mesh, no
  BLAS), so a frame moves about the bytes it must: the keys it reads and the mesh it writes.
- **layered**: the key poses blended as rotations (per joint,
  :func:`vdanim.rotations.quat_blend`) and the root linearly; the skeleton-relative lattice
  offsets (:class:`vdanim.deform.KeyDeformation`) blended linearly in their bone frames;
  then the lattice is skinned to the blended pose, the offsets carried by the blended bone
  rotations, and the mesh read off the lattice through the sparse
  binding ``B`` (paper §4.3.1). Limbs keep their length however different the key poses
  are, because every frame is a real pose of the skeleton.

:class:`LatticeRig` holds what the layered mode and the key meshes need about a character (its
lattice, binding matrix and skeleton), built once.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from vdanim.errors import InputError
from vdanim.pose import Pose
from vdanim.rotations import quat_blend, quat_to_expmap

__all__ = ["blend_vertices", "KeyMeshes", "LatticeRig", "KeyLayers", "BLOCK"]

#: elements per block of :func:`blend_vertices` (256 KiB of float32: stays in L2)
BLOCK = 65536


def blend_vertices(
    meshes: Sequence[np.ndarray],
    weights: Sequence[float],
    out: np.ndarray,
    *,
    block: int = BLOCK,
) -> np.ndarray:
    """``out = Σᵢ weights[i] · meshes[i]``, in place, block by block.

    meshes: sequence of n ≥ 1 C-contiguous arrays of out's shape and dtype (e.g. (V, 3)).
    weights: (n,) floats. out: the preallocated result (not one of ``meshes``). A weight of
    exactly 1 with the others 0 copies that mesh bit for bit.
    """
    n = len(meshes)
    if n == 0 or n != len(weights):
        raise InputError(f"blend_vertices needs one weight per mesh, got {n} and {len(weights)}")
    flat_out = out.reshape(-1)
    flats = [m.reshape(-1) for m in meshes]
    for f in flats:
        if f.shape != flat_out.shape or f.dtype != out.dtype:
            raise InputError(
                f"every mesh must have the output's shape {out.shape} and dtype {out.dtype}"
            )
    ws = [out.dtype.type(w) for w in weights]
    keep = [i for i in range(n) if ws[i] != 0]
    if len(keep) == 1 and ws[keep[0]] == 1:
        np.copyto(out, meshes[keep[0]])
        return out
    if not keep:
        out[...] = 0
        return out
    N = flat_out.shape[0]
    tmp = np.empty(min(block, N), dtype=out.dtype)
    first, rest = keep[0], keep[1:]
    for s in range(0, N, block):
        e = min(s + block, N)
        o = flat_out[s:e]
        t = tmp[: e - s]
        np.multiply(flats[first][s:e], ws[first], out=o)
        for i in rest:
            np.multiply(flats[i][s:e], ws[i], out=t)
            np.add(o, t, out=o)
    return out


def _out(out: np.ndarray | None, shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
    if out is None:
        return np.empty(shape, dtype=dtype)
    if out.shape != shape or out.dtype != dtype or not out.flags.c_contiguous:
        raise InputError(f"out must be a C-contiguous {dtype} array of shape {shape}, got "
                         f"{out.dtype} {out.shape}")
    return out


class KeyMeshes:
    """The "vertex" mode's precomputed data: key meshes (K, V, 3) and the base mesh (V, 3),
    stored contiguously in ``dtype``."""

    def __init__(self, meshes: np.ndarray, base: np.ndarray | None = None,
                 dtype: Any = np.float64) -> None:
        self.dtype = np.dtype(dtype)
        self.meshes = np.ascontiguousarray(meshes, dtype=self.dtype)
        if self.meshes.ndim != 3 or self.meshes.shape[2] != 3:
            raise InputError(f"key meshes must have shape (K, V, 3), got {self.meshes.shape}")
        self.base = None if base is None else np.ascontiguousarray(base, dtype=self.dtype)
        if self.base is not None and self.base.shape != self.meshes.shape[1:]:
            raise InputError(f"the base mesh must have shape {self.meshes.shape[1:]}")

    @property
    def shape(self) -> tuple[int, int]:
        return self.meshes.shape[1], 3

    def blend(self, idx: Sequence[int], w: Sequence[float], rest: float = 0.0,
              out: np.ndarray | None = None) -> np.ndarray:
        """Paper Eq. 5 for key indices idx (m,) and weights w (m,), the base getting ``rest``."""
        out = _out(out, self.shape, self.dtype)
        meshes = [self.meshes[int(i)] for i in idx]
        ws = [float(x) for x in w]
        if rest > 0:
            if self.base is None:
                raise InputError("this direction gives weight to the base mesh, which is unset")
            meshes.append(self.base)
            ws.append(rest)
        return blend_vertices(meshes, ws, out)


class LatticeRig:
    """A character's lattice machinery, precomputed: lattice, skeleton, the binding of its
    mesh as a sparse (V, L) matrix in ``dtype``, and the lattice blend ("linear" or
    "dual_quaternion").

    :meth:`mesh` gives ``B · (skin(L, pose) + R(pose) Σ wᵢ oᵢ)`` for key deformations
    without radial decay, plus ``Σ wᵢ dᵢ ∘ B · R(pose) oᵢ`` for those with decay weights dᵢ —
    the deformed mesh of :func:`vdanim.deform.deformed_vertices`, for a blend of keys.
    """

    def __init__(self, character: Any, *, blend: str = "linear", dtype: Any = np.float64,
                 binding: Any = None) -> None:
        from vdanim.lattice import character_lattice

        self.character = character
        self.skeleton = character.skeleton
        self.lattice = character_lattice(character)
        self.blend = blend
        self.dtype = np.dtype(dtype)
        self.binding = self.lattice.bind(character.vertices) if binding is None else binding
        self.B = self.binding.matrix.astype(self.dtype)
        self.n_vertices = int(self.binding.n_points)

    def lattice_positions(self, pose: Pose, keys: Sequence[tuple[float, Any]] = ()
                          ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """(L, 3) skinned lattice with the decay-free offsets added; the (L, 3, 3) blended
        bone rotations (None without keys); the bone transforms (J, 4, 4)."""
        from vdanim.lattice import lattice_rotations, skin_lattice

        M = self.skeleton.bone_transforms(pose)
        Lp = skin_lattice(self.lattice, M, self.blend)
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


class KeyLayers:
    """The "layered" mode's precomputed data: key poses as quaternions (K, J, 4) and roots
    (K, 3), the key deformations (or None), the base pose, and the rig."""

    def __init__(self, rig: LatticeRig, poses: Sequence[Pose], deformations: Sequence[Any],
                 base: Pose) -> None:
        if len(poses) != len(deformations):
            raise InputError("one deformation (or None) per key pose")
        self.rig = rig
        self.poses = [p.copy() for p in poses]
        for p in [*self.poses, base]:
            p.check_matches(rig.skeleton)
        self.deformations = list(deformations)
        self.base = base.copy()
        self.quats = np.stack([p.quaternions() for p in self.poses])
        self.roots = np.stack([p.root for p in self.poses])
        self._base_q = base.quaternions()

    def state(self, idx: Sequence[int], w: Sequence[float], rest: float = 0.0
              ) -> tuple[Pose, list[tuple[float, Any]]]:
        """The blended pose and the weighted key deformations for keys idx with weights w."""
        idx = [int(i) for i in idx]
        w = [float(x) for x in w]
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
        return Pose(root, quat_to_expmap(qb)), keys

    def mesh(self, idx: Sequence[int], w: Sequence[float], rest: float = 0.0,
             out: np.ndarray | None = None) -> np.ndarray:
        pose, keys = self.state(idx, w, rest)
        return self.rig.mesh(pose, keys, out=out)
