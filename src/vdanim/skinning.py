"""Skinning: moving mesh vertices ``(V, 3)`` with the bones of a skeleton.

Weights are stored sparsely, K influences per vertex: ``joints (V, K) int`` indexes the bone
(= the joint whose frame it moves with, see :mod:`vdanim.skeleton`), ``weights (V, K) float``
are the matching weights, each row summing to 1. Bone transforms are ``(J, 4, 4)`` matrices
acting on homogeneous column vectors.

Linear blend skinning, written once, in glTF's terms (glTF 2.0 spec §3.7.3 "Skins"; three.js
``SkinnedMesh.applyBoneTransform``)::

    x′ = Σₖ weights[v, k] · bone_transforms[joints[v, k]] · x

For a :class:`~vdanim.character.Character` the bone transforms are the rest → posed motions
``W_b(pose) · W_b(rest)⁻¹`` (:meth:`vdanim.skeleton.Skeleton.bone_transforms`), and the vertices
are the rest positions. For a glTF skin they are ``jointWorld_b · inverseBind_b`` and the
vertices are the bind positions — the same formula. Every other skinning path (lattice
skinning, export, the JS runtime) must agree with this one.
"""

from __future__ import annotations

import numpy as np

from vdanim.errors import InputError, as_points
from vdanim.rotations import matrix_to_quat

__all__ = ["linear_blend", "dual_quaternion_blend"]


def _skin_arrays(
    vertices: object, joints: object, weights: object, bone_transforms: object
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The checked (vertices, joints, weights, bone_transforms) both blends take."""
    x = as_points("vertices", vertices, (None, 3))
    T = as_points("bone_transforms", bone_transforms, (None, 4, 4))
    w = as_points("weights", weights, (x.shape[0], None))
    j = np.asarray(joints)
    if j.shape != w.shape or j.dtype.kind not in "iu":
        raise InputError(
            f"joints must be an int array of the same shape as weights {w.shape}, "
            f"got {j.dtype} {j.shape}"
        )
    if j.size and (j.min() < 0 or j.max() >= T.shape[0]):
        raise InputError(
            f"joints index bones 0..{T.shape[0] - 1} but contain {int(j.min())}..{int(j.max())}"
        )
    return x, j, w, T


def linear_blend(
    vertices: np.ndarray,
    joints: np.ndarray,
    weights: np.ndarray,
    bone_transforms: np.ndarray,
) -> np.ndarray:
    """Linear blend skinning: ``x′ᵥ = Σₖ weights[v,k] · bone_transforms[joints[v,k]] · xᵥ``.

    vertices: (V, 3) float, positions the transforms apply to (metres).
    joints: (V, K) int, bone indices into ``bone_transforms``.
    weights: (V, K) float, bone weights; rows are expected to sum to 1 (not renormalised
        here: a row summing to s scales the result by s, as in glTF).
    bone_transforms: (J, 4, 4) float, homogeneous transforms (need not be rigid).

    Returns (V, 3) float64 skinned positions. The blend is done on the 3×4 matrices, one
    influence column at a time, so the temporary memory is O(V), not O(V·K·16).
    """
    x, j, w, T = _skin_arrays(vertices, joints, weights, bone_transforms)
    A = T[:, :3, :]  # (J, 3, 4)
    blended = np.zeros((x.shape[0], 3, 4))
    for k in range(w.shape[1]):
        wk = w[:, k]
        if not np.any(wk):
            continue
        blended += wk[:, None, None] * A[j[:, k]]
    return np.einsum("vij,vj->vi", blended[:, :, :3], x) + blended[:, :, 3]


def dual_quaternion_blend(
    vertices: np.ndarray,
    joints: np.ndarray,
    weights: np.ndarray,
    bone_transforms: np.ndarray,
) -> np.ndarray:
    """Dual-quaternion skinning (Kavan, Collins, Žára & O'Sullivan, *Geometric skinning with
    approximate dual quaternion blending*, ACM TOG 2008, Alg. 1).

    Same arguments and result as :func:`linear_blend`, but ``bone_transforms`` (J, 4, 4) must
    be rigid (RᵀR = I to 1e-6, det R > 0, last row (0, 0, 0, 1); else :class:`InputError`).
    Each transform [R | t] becomes the unit dual quaternion q₀ + ε q_ε with q₀ = quat(R)
    (w, x, y, z) and q_ε = ½ (0, t) ⊗ q₀. Per vertex the dual quaternions are
    flipped into the hemisphere of its first influence's q₀ (shortest path), summed with the
    weights, divided by the norm of the real part, and applied:
    x′ = x + 2 r × (r × x + w x) + 2 (w e − e_w r + r × e) for c₀ = (w, r), c_ε = (e_w, e).
    A rigid motion stays rigid (no candy-wrapper collapse), and when every influence has the
    same transform the result is that transform, exactly.
    """
    x, j, w, T = _skin_arrays(vertices, joints, weights, bone_transforms)
    Rm = T[:, :3, :3]
    off = (np.abs(np.einsum("jki,jkl->jil", Rm, Rm) - np.eye(3)).max(axis=(1, 2)) > 1e-6) | \
        (np.linalg.det(Rm) <= 0) | (np.abs(T[:, 3] - [0.0, 0.0, 0.0, 1.0]).max(axis=1) > 1e-9)
    if np.any(off):
        bad = np.flatnonzero(off)
        raise InputError(f"dual-quaternion blending needs rigid bone transforms (a rotation "
                         f"and a translation); bones {bad[:8].tolist()} are not rigid: use "
                         "blend='linear' for scaled or sheared bones")
    q0 = matrix_to_quat(Rm)                                        # (J, 4) real parts
    t = T[:, :3, 3]
    qe = 0.5 * np.concatenate(                                     # ½ (0, t) ⊗ q₀
        [-np.einsum("ji,ji->j", t, q0[:, 1:])[:, None],
         q0[:, :1] * t + np.cross(t, q0[:, 1:])], axis=1)
    pivot = q0[j[:, 0]]
    b0 = np.zeros((x.shape[0], 4))
    be = np.zeros((x.shape[0], 4))
    for k in range(w.shape[1]):                                    # O(V) temporaries
        wk = w[:, k]
        if not np.any(wk):
            continue
        r = q0[j[:, k]]
        s = np.where(np.einsum("vi,vi->v", r, pivot) < 0, -wk, wk)
        b0 += s[:, None] * r
        be += s[:, None] * qe[j[:, k]]
    n = np.linalg.norm(b0, axis=1, keepdims=True)
    if np.any(n <= 0):
        bad = np.flatnonzero(n[:, 0] <= 0)
        raise InputError(f"vertices {bad[:8].tolist()} have zero total weight or opposing "
                         "rotations that cancel; dual-quaternion blending is undefined there")
    b0, be = b0 / n, be / n
    wr, r = b0[:, :1], b0[:, 1:]
    ew, e = be[:, :1], be[:, 1:]
    return x + 2.0 * np.cross(r, np.cross(r, x) + wr * x) + 2.0 * (wr * e - ew * r + np.cross(r, e))
