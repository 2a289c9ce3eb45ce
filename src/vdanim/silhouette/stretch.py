"""Bone scales applied to a posed lattice: a stretched skeleton, with the lattice cells carried
by their bones (the rig cannot scale bones itself, so the stretch becomes lattice offsets).

Array forms: ``bone_scales (J,)`` float > 0, one stretch factor per joint (1 = unchanged); the
lattice ``(L, 3)`` metres; joint positions ``(J, 3)`` metres.

**The stretched skeleton** (ALGORITHMS.md, "Proportions"): joint j's rest offset from its
parent, ``o_j = rest_local[j][:3, 3]``, becomes ``s_j o_j``; rotations are unchanged, so at a
pose the stretched joints are ``P′_j = P′_parent + R_parent(pose) s_j o_j``. ``s_0`` (the root
has no parent) must be 1.

**Carrying the cells.** A bone is a joint (docs/architecture.md): joint b carries the segment
from b to each of its children c. At the pose, a point x of bone b moves by

    g_b(x) = (P′_b − P_b) + (s_c − 1) · clip((x − P_b)·u, 0, ℓ) · u,

with u and ℓ the direction and length of the posed segment b → c: the bone's start moves with
its joint, its points stretch along the segment, and beyond its end they move as the child
joint does (P′_c − P_c = P′_b − P_b + (s_c − 1)(P_c − P_b)), so neighbouring bones agree at
their joint. Thickness across the bone is kept. A bone with several children (the pelvis:
spine and both hips) blends their segments by a soft minimum of the distance to each, with
length scale a quarter of a lattice cell; a leaf bone just translates. Each lattice vertex
moves by the blend of its bones' motions with its lattice weights, ``Σ_k w_k g_{j_k}(x)``, as
bones blending carries it (paper §4.3.1).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vdanim.errors import InputError, as_points
from vdanim.kinematics import forward_kinematics
from vdanim.pose import Pose
from vdanim.rig import Rig
from vdanim.skeleton import Skeleton

__all__ = ["check_bone_scales", "stretched_joint_positions", "bone_scale_offsets"]


def check_bone_scales(skeleton: Skeleton, bone_scales: Any) -> np.ndarray | None:
    """``bone_scales`` as a (J,) float array > 0 with a root scale of 1, or None if it is
    None or all ones."""
    if bone_scales is None:
        return None
    s = as_points("bone_scales", bone_scales, (skeleton.n_joints,))
    bad = np.flatnonzero(s <= 0)
    if bad.size:
        raise InputError(f"bone_scales must be > 0 (stretch factors, 1 = unchanged); joint "
                         f"{skeleton.names[int(bad[0])]!r} has {s[bad[0]]}")
    if abs(s[0] - 1.0) > 1e-12:
        raise InputError(f"bone_scales[0] is the root {skeleton.names[0]!r}, which has no bone "
                         f"to its parent; it must be 1, got {s[0]}")
    if np.all(np.abs(s - 1.0) <= 1e-12):
        return None
    return s


def stretched_joint_positions(skeleton: Skeleton, pose: Pose, bone_scales: np.ndarray
                              ) -> np.ndarray:
    """(J, 3) joint positions at ``pose`` of the skeleton whose rest offsets are scaled by
    ``bone_scales`` (J,)."""
    rest = np.array(skeleton.rest_local, dtype=np.float64)
    rest[1:, :3, 3] *= np.asarray(bone_scales, dtype=np.float64)[1:, None]
    return forward_kinematics(skeleton.parents, rest, pose.root, pose.rotations)[:, :3, 3]


def bone_scale_offsets(rig: Rig, pose: Pose, bone_scales: Any,
                       posed_lattice: np.ndarray | None = None) -> np.ndarray:
    """(L, 3) world offsets of the lattice vertices at ``pose`` that stretch the bones by
    ``bone_scales`` (J,) (see the module docstring); zeros when every scale is 1.

    posed_lattice: (L, 3) the rig's lattice at ``pose`` (:meth:`vdanim.rig.Rig.posed_lattice`),
    if already computed.
    """
    sk = rig.skeleton
    s = check_bone_scales(sk, bone_scales)
    lat = rig.lattice
    if s is None:
        return np.zeros((lat.n_vertices, 3))
    X = rig.posed_lattice(pose) if posed_lattice is None else \
        as_points("posed_lattice", posed_lattice, (lat.n_vertices, 3))
    P = sk.joint_positions(pose)
    Ps = stretched_joint_positions(sk, pose, s)
    shift = Ps - P                                                   # (J, 3)
    # segments b → c of real children
    par = sk.parents
    real = ~sk.artificial
    child = np.flatnonzero((par >= 0) & real & real[np.maximum(par, 0)])
    bone_of_seg = par[child]
    seg_u = P[child] - P[bone_of_seg]
    seg_len = np.linalg.norm(seg_u, axis=1)
    seg_u = np.where(seg_len[:, None] > 1e-12, seg_u / np.where(seg_len > 1e-12, seg_len,
                                                                1.0)[:, None], 0.0)
    tau = 0.25 * lat.cell_size
    joints, weights = lat.influences                                  # (L, K)
    out = np.zeros((lat.n_vertices, 3))
    for k in range(joints.shape[1]):
        b = joints[:, k]
        w = weights[:, k]
        active = w > 0
        if not active.any():
            continue
        idx = np.flatnonzero(active)
        out[idx] += w[idx, None] * _bone_motion(X[idx], b[idx], P, shift, s, bone_of_seg,
                                                child, seg_u, seg_len, tau)
    return out


def _bone_motion(x: np.ndarray, bone: np.ndarray, P: np.ndarray, shift: np.ndarray,
                 s: np.ndarray, bone_of_seg: np.ndarray, child: np.ndarray,
                 seg_u: np.ndarray, seg_len: np.ndarray, tau: float) -> np.ndarray:
    """(N, 3) g_b(x) for points x (N, 3) of bones ``bone`` (N,)."""
    out = shift[bone].copy()
    order = np.argsort(bone_of_seg, kind="stable")
    segs_sorted = bone_of_seg[order]
    for b in np.unique(bone):
        lo, hi = np.searchsorted(segs_sorted, [b, b + 1])
        if hi == lo:
            continue                                                   # a leaf: translation
        segs = order[lo:hi]
        pts = np.flatnonzero(bone == b)
        rel = x[pts] - P[b]                                            # (n, 3)
        t = rel @ seg_u[segs].T                                        # (n, m) along each
        tc = np.clip(t, 0.0, seg_len[segs][None, :])
        foot = tc[..., None] * seg_u[segs][None]                       # (n, m, 3)
        dist = np.linalg.norm(rel[:, None, :] - foot, axis=2)          # (n, m)
        wgt = np.exp(-(dist - dist.min(axis=1, keepdims=True)) / tau)
        wgt /= wgt.sum(axis=1, keepdims=True)
        stretch = (s[child[segs]] - 1.0)[None, :, None] * foot          # (n, m, 3)
        out[pts] += np.einsum("nm,nmi->ni", wgt, stretch)
    return out
