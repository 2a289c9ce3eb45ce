"""Forward kinematics over arrays: a skeleton as ``parents (J,)`` and ``rest_local (J, 4, 4)``,
a pose as ``root (3,)``, exponential-map joint rotations ``rotations (J, 3)`` and optional
bone length scales ``scales (J,)``.

World transform of joint i (column vectors)::

    W[i] = W[parents[i]] @ Trans(sᵢ tᵢ) @ Rot_rest[i] @ Rot(rotations[i])      (i > 0)
    W[0] = Trans(root) @ Rot_rest[0] @ Rot(rotations[0])          (root: its position is `root`)

with ``rest_local[i] = Trans(tᵢ) @ Rot_rest[i]`` and sᵢ = ``scales[i]`` (1 without scales),
so ``rotations[i]`` turns joint i about its own rest frame, relative to the rest pose, and
``scales[i]`` stretches the bone from its parent to it. The world frames stay rigid (a scale
moves a joint, it does not scale its frame).

Also small pure helpers over the tree ``parents (J,)``: ancestors, depths and descendant
masks, used by the IK layer to validate and decompose chains.
"""

from __future__ import annotations

import numpy as np

from vdanim.rotations import expmap_to_matrix
from vdanim.tolerances import tol

__all__ = ["forward_kinematics", "local_transforms", "local_transforms_of_matrices",
           "chain_locals", "ancestors", "depths", "descendants_mask",
           "StretchData", "stretch_data", "stretch_matrices"]


def local_transforms(rest_local: np.ndarray, root: np.ndarray, rotations: np.ndarray,
                     scales: np.ndarray | None = None) -> np.ndarray:
    """Posed local transforms (J, 4, 4): ``rest_local[i] @ Rot(rotations[i])`` with the
    translation scaled by ``scales[i]`` (J,) (None: 1), root at ``root``."""
    return local_transforms_of_matrices(rest_local, root, expmap_to_matrix(rotations), scales)


def local_transforms_of_matrices(rest_local: np.ndarray, root: np.ndarray,
                                 matrices: np.ndarray, scales: np.ndarray | None = None
                                 ) -> np.ndarray:
    """:func:`local_transforms` with the joint rotations given as matrices (J, 3, 3) (for a
    caller that has them already, e.g. with their exp-maps' Jacobians): the rest rotation
    times the joint's, the rest offset (scaled) kept."""
    local = rest_local.copy()
    local[:, :3, :3] = rest_local[:, :3, :3] @ matrices
    if scales is not None:
        local[:, :3, 3] *= np.asarray(scales, dtype=np.float64)[:, None]
    local[0, :3, 3] = root
    return local


def forward_kinematics(
    parents: np.ndarray, rest_local: np.ndarray, root: np.ndarray, rotations: np.ndarray,
    scales: np.ndarray | None = None,
) -> np.ndarray:
    """World transforms (J, 4, 4) of every joint.

    parents: (J,) int, topological (``parents[i] < i``), root −1.
    rest_local: (J, 4, 4) rest transforms relative to the parent (root: relative to world).
    root: (3,) world position of the root joint, metres.
    rotations: (J, 3) exponential maps, radians, relative to the rest frames.
    scales: (J,) bone length scales > 0 (``scales[i]`` multiplies joint i's rest offset
        from its parent; the root's moves nothing), or None for all 1. Not checked here
        (:class:`vdanim.pose.Pose` checks them).

    The per-joint products are batched by depth: one matrix product per tree level, so the
    cost is O(depth) numpy calls, not O(J).
    """
    return chain_locals(parents, local_transforms(rest_local, root, rotations, scales))


def chain_locals(parents: np.ndarray, local: np.ndarray) -> np.ndarray:
    """World transforms (J, 4, 4) from local ones (J, 4, 4) over the tree ``parents``:
    each joint's parent's world transform times its local one, a tree level at a time."""
    world = local.copy()
    for idx, par in _levels(parents):
        world[idx] = world[par] @ local[idx]
    return world


_LEVEL_CACHE: dict[bytes, list[tuple[slice | np.ndarray, np.ndarray]]] = {}


def _levels(parents: np.ndarray) -> list[tuple[slice | np.ndarray, np.ndarray]]:
    """The tree's levels below the root, in depth order: (the level's joints — a slice when
    they are numbered consecutively, as in a breadth-first numbering, else their indices —,
    their parents' indices). Cached per parents array (its bytes)."""
    parents = np.asarray(parents, dtype=np.int64)
    key = parents.tobytes()
    levels = _LEVEL_CACHE.get(key)
    if levels is None:
        depth = depths(parents)
        levels = []
        for d in range(1, int(depth.max(initial=0)) + 1):
            idx = np.flatnonzero(depth == d)
            run = idx[-1] - idx[0] + 1 == len(idx)
            levels.append((slice(int(idx[0]), int(idx[-1]) + 1) if run else idx, parents[idx]))
        if len(_LEVEL_CACHE) > 64:
            _LEVEL_CACHE.clear()
        _LEVEL_CACHE[key] = levels
    return levels


def ancestors(parents: np.ndarray, joint: int) -> list[int]:
    """Strict ancestors of ``joint``, nearest first (parent, grandparent, …, root)."""
    out = []
    j = int(parents[joint])
    while j >= 0:
        out.append(j)
        j = int(parents[j])
    return out


def depths(parents: np.ndarray) -> np.ndarray:
    """(J,) int, the number of bones between each joint and the root (root 0)."""
    depth = np.zeros(len(parents), dtype=np.int64)
    for i, p in enumerate(parents):
        depth[i] = 0 if p < 0 else depth[p] + 1
    return depth


def descendants_mask(parents: np.ndarray) -> np.ndarray:
    """(J, J) bool, ``mask[a, j]`` true when j is in the subtree of a (a itself included).

    One pass in reverse topological order (children after parents, ``parents[i] < i``).
    """
    J = len(parents)
    mask = np.eye(J, dtype=bool)
    for i in range(J - 1, 0, -1):
        mask[parents[i]] |= mask[i]
    return mask


#: what :func:`stretch_matrices` needs and bone scales do not change: the counted children
#: (C,) and their parents (C,), their rest offsets' outer products d dᵀ (C, 3, 3), counted
#: children per joint (J,), (Σ d dᵀ + λI)⁻¹ per joint (J, 3, 3), unit offsets u (C, 3)
StretchData = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def stretch_data(parents: np.ndarray, rest_positions: np.ndarray, skip: np.ndarray,
                 eps: float, ridge: float) -> StretchData:
    """The :data:`StretchData` of a tree ``parents`` (J,) with world rest positions (J, 3):
    children flagged in ``skip`` (J,) bool (artificial joints) or nearer their parent than
    ``eps`` do not count; ``ridge`` × the children's mean ‖d‖² is each joint's λ."""
    J = len(parents)
    P = rest_positions
    child = np.arange(1, J)
    parent = np.asarray(parents)[1:]
    d = P[child] - P[parent]
    length = np.linalg.norm(d, axis=1)
    keep = ~np.asarray(skip)[child] & (length > eps)
    child, parent, d, length = child[keep], parent[keep], d[keep], length[keep]
    dd = d[:, :, None] * d[:, None, :]
    n_kids = np.bincount(parent, minlength=J)
    M = np.zeros((J, 3, 3))
    np.add.at(M, parent, dd)
    lam = ridge * np.bincount(parent, weights=length ** 2, minlength=J) / np.maximum(n_kids, 1)
    Minv = np.linalg.inv(M + np.maximum(lam, tol.zero)[:, None, None] * np.eye(3))
    u = d / np.maximum(length, tol.zero)[:, None]
    return child, parent, dd, n_kids, Minv, u


def stretch_matrices(data: StretchData, rest_positions: np.ndarray, scales: np.ndarray
                     ) -> np.ndarray:
    """(J, 4, 4) the bones' affine stretches at rest for bone ``scales`` (J,) (the formulas
    are :meth:`vdanim.skeleton.Skeleton.bone_stretches`'s): x ↦ p_j + A_j (x − p_j)."""
    child, parent, dd, n_kids, Minv, u = data
    sc = scales
    J = len(n_kids)
    S = np.broadcast_to(np.eye(4), (J, 4, 4)).copy()
    A = np.broadcast_to(np.eye(3), (J, 3, 3)).copy()
    leaf = n_kids == 0
    A[leaf] *= sc[leaf][:, None, None]
    one = np.flatnonzero(n_kids == 1)
    if one.size:
        sel = np.isin(parent, one)
        cj, pj = child[sel], parent[sel]
        A[pj] += (sc[cj] - 1.0)[:, None, None] * u[sel][:, :, None] * u[sel][:, None, :]
    many = n_kids >= 2
    if many.any():
        N = np.zeros((J, 3, 3))
        sel = many[parent]
        np.add.at(N, parent[sel], (sc[child[sel]] - 1.0)[:, None, None] * dd[sel])
        A[many] += N[many] @ Minv[many]
    p = rest_positions
    S[:, :3, :3] = A
    S[:, :3, 3] = p - np.einsum("jik,jk->ji", A, p)
    return S
