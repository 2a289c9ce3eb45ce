"""The lattice posed by the skeleton — bones blending of its vertices [KZ03] and their
blended rotations — (paper §4.3.1); a character's posed mesh model is the rig's
(:meth:`vdanim.rig.Rig.posed_vertices`).

Array forms: ``bone_transforms (J, 4, 4)`` float64 rest → posed world motions
(``Skeleton.bone_transforms``); posed lattice vertices ``(L, 3)`` metres; rotations
``(L, 3, 3)``; the character's mesh ``(V, 3)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vdanim.errors import InputError, as_points
from vdanim.lattice.model import Lattice
from vdanim.rotations import matrix_to_quat, quat_to_matrix
from vdanim.skinning import dual_quaternion_blend, linear_blend

__all__ = [
    "BLENDS",
    "skin_lattice",
    "lattice_rotations",
]

#: the blends that pose lattice vertices
BLENDS = ("linear", "dual_quaternion")


def skin_lattice(lattice: Lattice, bone_transforms: np.ndarray,
                 blend: str = "linear", stretches: np.ndarray | None = None) -> np.ndarray:
    """(L, 3) posed lattice vertices: bones blending of their rest positions.

    bone_transforms: (J, 4, 4) rest → posed world motions (``Skeleton.bone_transforms``).
    blend: ``"linear"`` — x′ = Σ_k w_k M_{j_k} x, the bones blending of [KZ03] in its linear
    form, through :func:`vdanim.skinning.linear_blend` (the one skinning formula);
    ``"dual_quaternion"`` — Kavan et al. 2008, through
    :func:`vdanim.skinning.dual_quaternion_blend`. Both keep a rigid motion of the whole
    skeleton rigid, exactly.
    stretches: optional (J, 4, 4) affine stretches of the bones at rest
    (``Skeleton.bone_stretches``, squash and stretch), applied before ``bone_transforms``
    (then the rigid part, ``Skeleton.bone_transforms(pose, stretch=False)``): linear —
    x′ = Σ_k w_k M_{j_k} S_{j_k} x; dual quaternion, which blends rigid motions only — the
    rest vertices stretched first by the linear blend x_s = Σ_k w_k S_{j_k} x, then
    x′ = DQB(M)(x_s). A vertex of one bone gets M_j S_j x either way.
    """
    M = _check_transforms(bone_transforms, lattice.n_bones)
    joints, weights = lattice.influences
    X = lattice.vertices
    if stretches is not None:
        S = _check_transforms(stretches, lattice.n_bones)
        if blend == "linear":
            M = M @ S
        else:
            X = linear_blend(X, joints, weights, S)
    if blend == "linear":
        return linear_blend(X, joints, weights, M)
    if blend == "dual_quaternion":
        return dual_quaternion_blend(X, joints, weights, M)
    raise InputError(f"unknown blend {blend!r}; choose one of {', '.join(BLENDS)}")


def lattice_rotations(lattice: Lattice, bone_transforms: np.ndarray) -> np.ndarray:
    """(L, 3, 3) the blended bone rotation of each lattice vertex.

    The unit quaternions of the bones' rotations, flipped into the hemisphere of the vertex's
    dominant bone, summed with the vertex's weights and normalised (ALGORITHMS.md, "Blending
    rotations"; this is also the rotation part of the dual-quaternion blend). It is what
    carries a key deformation's offsets with the skeleton (:mod:`vdanim.deform`). Pass the
    rigid bone transforms (``Skeleton.bone_transforms(pose, stretch=False)``): a stretch is
    not a rotation.
    """
    M = _check_transforms(bone_transforms, lattice.n_bones)
    joints, weights = lattice.influences
    q = matrix_to_quat(M[:, :3, :3])[joints]                     # (L, K, 4)
    sign = np.sign(np.einsum("lki,li->lk", q, q[:, 0]))
    sign[sign == 0] = 1.0
    b = np.einsum("lk,lki->li", weights * sign, q)
    return quat_to_matrix(b)


def _check_transforms(M: Any, J: int) -> np.ndarray:
    return as_points("bone_transforms", M, (J, 4, 4))
