"""Squash and stretch in the rigged form: vdanim's bone stretches as glTF nodes.

vdanim stretches a pose's bones (``Pose.scales`` s (J,), times a key deformation's
``bone_scales``) two ways (:mod:`vdanim.rig`, :meth:`vdanim.skeleton.Skeleton.bone_stretches`):
joint j's offset from its parent becomes s_j times its rest offset (forward kinematics), and
each bone's cells are stretched about its joint, ``S_j x = p_j + A_j (x − p_j)``, before the
bones move them. The lattice (and so the mesh) is then ``Σ_k ω_k M_k x`` with
``M_k = W_k(pose) · W_k(rest)⁻¹ · S_k`` — still linear in the bone matrices, so the skin's
weights (:mod:`vdanim.export.skin`) carry a stretched pose as they carry a rigid one, to the
same pruning error.

In glTF: the joint nodes carry the rigid part (rotation ``q_rest ⊗ q_pose``, translation
``s_j · t_rest_j``), and two nodes under each joint carry its stretch. Since S_j fixes joint
j's rest position, ``W_j(rest)⁻¹ · S_j · W_j(rest)`` is the linear map ``A'_j = R_jᵀ A_j R_j``
(R_j the joint's rest world rotation) with no translation, so a node whose world transform is
``W_j(pose) · A'_j``, with the inverse bind matrix ``W_j(rest)⁻¹``, skins as vdanim's
``M_j``. A'_j is a general linear map (det > 0; not symmetric where a joint has several
children), which one TRS node cannot hold (``T·R·S``); its singular value decomposition
``U Σ Vᵀ`` can: the node ``<joint>:stretch`` (rotation U, scale Σ) and its child
``<joint>:skin`` (rotation Vᵀ), the skin's joint.

A'_j is affine in the scales — ``A'_j = I + Σ_c (s_c − 1) K_jc`` over j's children c (or j
itself for a leaf), whichever of ``bone_stretches``' rules applies — so the file carries the
K's (:func:`stretch_terms`) and a runtime needs no skeleton geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdanim.rotations import matrix_to_quat
from vdanim.skeleton import Skeleton

__all__ = ["StretchTerms", "stretch_terms", "stretch_trs"]

#: a term whose matrix is smaller than this (Frobenius) is dropped: it stretches nothing
_TINY = 1e-14


@dataclass(frozen=True)
class StretchTerms:
    """``A'_j(s) = I + Σ_t (s[scale_t] − 1) · matrix_t`` for the terms t with ``joint_t = j``.

    joint, scale: (T,) int; matrix: (T, 3, 3) in the joint's rest frame; n_joints: J."""

    joint: np.ndarray
    scale: np.ndarray
    matrix: np.ndarray
    n_joints: int

    def linear(self, scales: np.ndarray | None) -> np.ndarray:
        """(J, 3, 3) every joint's A'_j for bone ``scales`` (J,) (None: identities)."""
        A = np.broadcast_to(np.eye(3), (self.n_joints, 3, 3)).copy()
        if scales is None:
            return A
        s = np.asarray(scales, dtype=np.float64)
        np.add.at(A, self.joint, (s[self.scale] - 1.0)[:, None, None] * self.matrix)
        return A

    def to_list(self) -> list[dict[str, object]]:
        """The terms as the extension stores them: ``{joint, scale, matrix (9, row-major)}``."""
        return [{"joint": int(j), "scale": int(c), "matrix": [float(x) for x in m.reshape(-1)]}
                for j, c, m in zip(self.joint, self.scale, self.matrix, strict=True)]


def stretch_terms(skeleton: Skeleton) -> StretchTerms:
    """The terms of ``skeleton``'s bone stretches in the joints' rest frames, read off
    :meth:`Skeleton.bone_stretches` itself: it is affine in the scales, so scale c's term of
    joint j is ``A_j(1 + e_c) − I`` (a unit step in that scale alone), turned into j's frame."""
    J = skeleton.n_joints
    R = skeleton.rest_world[:, :3, :3]
    joint, scale, matrix = [], [], []
    for c in range(J):
        s = np.ones(J)
        s[c] = 2.0
        K = skeleton.bone_stretches(s)[:, :3, :3] - np.eye(3)
        K = np.einsum("jik,jil,jlm->jkm", R, K, R)            # R_jᵀ · K · R_j
        for j in np.flatnonzero(np.linalg.norm(K, axis=(1, 2)) > _TINY):
            joint.append(int(j))
            scale.append(c)
            matrix.append(K[j])
    return StretchTerms(np.array(joint, dtype=np.int64), np.array(scale, dtype=np.int64),
                        np.array(matrix).reshape(-1, 3, 3), J)


def stretch_trs(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two nodes' TRS of linear maps ``A`` (J, 3, 3) with det > 0: ``A = U · diag(σ) · Vᵀ``
    as (the ``:stretch`` node's rotation U (J, 4) (w, x, y, z), its scale σ (J, 3), the
    ``:skin`` node's rotation Vᵀ (J, 4)). Identities give identities exactly."""
    J = A.shape[0]
    qu = np.tile([1.0, 0.0, 0.0, 0.0], (J, 1))
    qv = qu.copy()
    sig = np.ones((J, 3))
    moved = np.flatnonzero(np.abs(A - np.eye(3)).max(axis=(1, 2)) > 0)
    if moved.size:
        U, S, Vt = np.linalg.svd(A[moved])
        flip = np.linalg.det(U) < 0                # det A > 0: U and V flip together
        U[flip, :, 2] *= -1.0
        Vt[flip, 2, :] *= -1.0
        qu[moved] = matrix_to_quat(U)
        qv[moved] = matrix_to_quat(Vt)
        sig[moved] = S
    qu /= np.linalg.norm(qu, axis=1, keepdims=True)
    qv /= np.linalg.norm(qv, axis=1, keepdims=True)
    return qu, sig, qv

