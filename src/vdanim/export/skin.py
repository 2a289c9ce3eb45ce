"""The lattice's bones blending as a glTF skin: per-vertex joint weights, and what they cost.

vdanim carries the mesh by the lattice (paper §4.3.1): ``mesh = B · skin(L, pose)``, the
lattice vertices skinned with their own bone weights ``W (L, J)`` and each mesh vertex the
barycentric combination (``B (V, L)``, four corners) of its cell's corners. Linear blend
skinning is linear in the bone transforms, so the mesh's own weights are the barycentric sum
of its corners' weights, ``Wv = B · W`` (V, J), rows summing to 1, up to 4 × 4 = 16 bones a
vertex. glTF skins a vertex as ``Σ_k ω_k M_k x`` (:func:`vdanim.skinning.linear_blend`, glTF
§3.7.3) while the lattice gives ``Σ_c b_c Σ_k W_ck M_k L_c``; with ``y_k = Σ_c b_c W_ck L_c``
the difference is ``Σ_k R_k (y_k − ω_k x)`` — zero where the corners share their weights or
the bones turn together, a few millimetres across joints that bend. glTF viewers then keep 4
influences (``JOINTS_0``/``WEIGHTS_0``) or 8 (with ``JOINTS_1``/``WEIGHTS_1``): the largest,
renormalised. :func:`skin_error` measures both approximations against vdanim's lattice-posed
mesh, in millimetres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from vdanim.errors import InputError
from vdanim.pose import Pose
from vdanim.rig import Rig
from vdanim.skinning import linear_blend

__all__ = ["VertexSkin", "vertex_skin", "skin_error", "SkinError", "INFLUENCES"]

#: the influence counts a glTF skin can carry here: JOINTS_0 alone, or JOINTS_0 + JOINTS_1
INFLUENCES = (4, 8)


@dataclass(frozen=True)
class VertexSkin:
    """Per-vertex skin weights. joints: (V, K) int64 joint numbers; weights: (V, K) float64,
    largest first, rows summing to 1, padded with weight 0 on joint 0. dropped: (V,) the
    weight each vertex lost to pruning (before renormalising). influences: (V,) how many
    bones the vertex had before pruning."""

    joints: np.ndarray
    weights: np.ndarray
    dropped: np.ndarray
    influences: np.ndarray

    @property
    def max_influences(self) -> int:
        return int(self.joints.shape[1])

    def float32_weights(self) -> np.ndarray:
        """(V, K) float32 weights whose float32 rows sum to 1 to rounding: the remainder
        ``1 − Σ_{k>0} w_k`` goes to the largest weight (glTF validators check the sums)."""
        w = self.weights.astype(np.float32)
        w[:, 0] = np.float32(1.0) - w[:, 1:].sum(axis=1, dtype=np.float32)
        return w


def vertex_weights(rig: Rig) -> sp.csr_matrix:
    """(V, J) sparse: every mesh vertex's bone weights ``B · W``, rows summing to 1."""
    lat = rig.lattice
    joints, weights = lat.influences                       # (L, k) each
    L, k = joints.shape
    rows = np.repeat(np.arange(L), k)
    keep = weights.reshape(-1) > 0
    W = sp.csr_matrix((weights.reshape(-1)[keep], (rows[keep], joints.reshape(-1)[keep])),
                      shape=(L, lat.n_bones))
    Wv = (rig.binding.matrix.tocsr() @ W).tocsr()
    Wv.eliminate_zeros()
    Wv.sort_indices()
    return Wv


def vertex_skin(rig: Rig, max_influences: int = 4) -> VertexSkin:
    """The mesh's joint weights from the lattice (module docstring), the ``max_influences``
    (4 or 8) largest per vertex kept and renormalised. Ties keep the lower joint number."""
    if not isinstance(rig, Rig):
        raise InputError(f"vertex_skin needs a Rig, got {type(rig).__name__}")
    if max_influences not in INFLUENCES:
        raise InputError(f"max_influences must be 4 or 8 (JOINTS_0, or JOINTS_0 and JOINTS_1), "
                         f"got {max_influences!r}")
    Wv = vertex_weights(rig)
    V = Wv.shape[0]
    counts = np.diff(Wv.indptr)
    width = max(int(counts.max(initial=0)), max_influences)
    # pad each row into (V, width): column position of every stored entry within its row
    pos = np.arange(Wv.nnz) - np.repeat(Wv.indptr[:-1], counts)
    rowid = np.repeat(np.arange(V), counts)
    J = np.zeros((V, width), dtype=np.int64)
    W = np.zeros((V, width))
    J[rowid, pos] = Wv.indices
    W[rowid, pos] = Wv.data
    # largest first; stable on the (ascending) joint order, so ties keep the lower joint
    order = np.argsort(-W, axis=1, kind="stable")
    J = np.take_along_axis(J, order, axis=1)
    W = np.take_along_axis(W, order, axis=1)
    total = W.sum(axis=1)
    if np.any(total <= 0):
        bad = int(np.argmax(total <= 0))
        raise InputError(f"mesh vertex {bad} has no bone weight in the lattice; rebuild the "
                         "rig")
    kept_w, kept_j = W[:, :max_influences], J[:, :max_influences]
    kept = kept_w.sum(axis=1)
    kept_w = kept_w / kept[:, None]
    kept_j = np.where(kept_w > 0, kept_j, 0)
    return VertexSkin(kept_j, kept_w, 1.0 - kept / total, counts.astype(np.int64))


@dataclass(frozen=True)
class SkinError:
    """How far glTF skinning with ``max_influences`` weights (``pruned``) and with every
    weight (``full``: the barycentric sum alone) lands from vdanim's lattice-posed mesh, over
    the poses measured: the largest and root-mean-square vertex distance, millimetres, per
    pose (``max_mm`` (P,), ``rms_mm`` (P,), and ``full_max_mm`` (P,))."""

    max_influences: int
    max_mm: np.ndarray
    rms_mm: np.ndarray
    full_max_mm: np.ndarray

    def to_dict(self) -> dict[str, float | int]:
        return {"max_influences": self.max_influences,
                "max_mm": float(self.max_mm.max(initial=0.0)),
                "rms_mm": float(np.sqrt(np.mean(self.rms_mm ** 2))) if self.rms_mm.size else 0.0,
                "unpruned_max_mm": float(self.full_max_mm.max(initial=0.0)),
                "poses": int(self.max_mm.size)}


def skin_error(rig: Rig, skin: VertexSkin, poses: Sequence[Pose]) -> SkinError:
    """Measure ``skin`` against ``rig.posed_vertices(pose)`` (the lattice, linear blend) at
    each pose: vertex distances in millimetres (see :class:`SkinError`)."""
    Wv = vertex_weights(rig).tocoo()
    full_j = Wv.col.reshape(-1, 1)
    mx, rms, full = [], [], []
    for pose in poses:
        M = rig.bone_transforms(pose)
        exact = rig.posed_vertices(pose)
        gltf = linear_blend(rig.vertices, skin.joints, skin.float32_weights().astype(np.float64),
                            M)
        d = np.linalg.norm(gltf - exact, axis=1) * 1000.0
        mx.append(float(d.max(initial=0.0)))
        rms.append(float(np.sqrt(np.mean(d ** 2))) if d.size else 0.0)
        # every weight: Σ over the sparse entries of ω · M x, without pruning
        x = rig.vertices[Wv.row]
        each = linear_blend(x, full_j, Wv.data.reshape(-1, 1), M)
        unpruned = np.stack([np.bincount(Wv.row, each[:, c], minlength=exact.shape[0])
                             for c in range(3)], axis=1)
        full.append(float(np.linalg.norm(unpruned - exact, axis=1).max(initial=0.0) * 1000.0))
    return SkinError(skin.max_influences, np.array(mx), np.array(rms), np.array(full))
