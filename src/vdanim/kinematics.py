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

__all__ = ["forward_kinematics", "local_transforms", "ancestors", "depths", "descendants_mask"]


def local_transforms(rest_local: np.ndarray, root: np.ndarray, rotations: np.ndarray,
                     scales: np.ndarray | None = None) -> np.ndarray:
    """Posed local transforms (J, 4, 4): ``rest_local[i] @ Rot(rotations[i])`` with the
    translation scaled by ``scales[i]`` (J,) (None: 1), root at ``root``."""
    J = rest_local.shape[0]
    rot = np.zeros((J, 4, 4))
    rot[:, :3, :3] = expmap_to_matrix(rotations)
    rot[:, 3, 3] = 1.0
    local = rest_local @ rot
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
    local = local_transforms(rest_local, root, rotations, scales)
    world = local.copy()
    for idx in _levels(tuple(int(p) for p in parents))[1:]:
        world[idx] = world[parents[idx]] @ local[idx]
    return world


_LEVEL_CACHE: dict[tuple[int, ...], list[np.ndarray]] = {}


def _levels(parents: tuple[int, ...]) -> list[np.ndarray]:
    """Joint indices grouped by depth in the tree (cached per parents tuple)."""
    levels = _LEVEL_CACHE.get(parents)
    if levels is None:
        depth = np.zeros(len(parents), dtype=int)
        for i, p in enumerate(parents):
            depth[i] = 0 if p < 0 else depth[p] + 1
        levels = [np.flatnonzero(depth == d) for d in range(int(depth.max()) + 1)]
        if len(_LEVEL_CACHE) > 64:
            _LEVEL_CACHE.clear()
        _LEVEL_CACHE[parents] = levels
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
