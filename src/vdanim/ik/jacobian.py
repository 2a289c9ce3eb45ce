"""Positions of any joints and their Jacobian with respect to any dofs' exponential maps
(the chains' formula, :mod:`vdanim.ik`): :class:`PositionJacobian` built once, evaluated per
pose; :func:`position_jacobian` in one call."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from vdanim.errors import InputError
from vdanim.ik.common import skeleton_of
from vdanim.kinematics import (
    chain_locals,
    depths,
    descendants_mask,
    local_transforms_of_matrices,
)
from vdanim.pose import Pose, check_pose
from vdanim.rotations import (
    SKEW_BASIS,
    expmap_and_left_jacobian_unchecked,
    expmap_to_matrix_unchecked,
)
from vdanim.skeleton import Skeleton

__all__ = ["position_jacobian", "PositionJacobian"]


def position_jacobian(
    skeleton: Skeleton | Any,
    pose: Pose,
    joints: Sequence[str | int],
    dofs: Sequence[str | int],
) -> tuple[np.ndarray, np.ndarray]:
    """World positions of ``joints`` and their Jacobian with respect to the exp-maps of
    ``dofs`` at ``pose``, for any joints (not only chain effectors): ``(p (n, 3) float64
    metres, J (3n, 3D) float64 metres per radian)``, rows joint-major (x, y, z per joint),
    columns dof-major (3 per dof).

    The formula is the chains' (module doc): block (j, i) is [oᵢ − pⱼ]× G J_l(vᵢ) when dof i
    is a proper ancestor of joint j, else 0 (a joint does not move when it turns itself).
    One call: :meth:`PositionJacobian.build` then :meth:`PositionJacobian.evaluate`; build
    once and evaluate many times in a loop. The pose's bone scales are used (the formula
    holds for any fixed offsets: oᵢ and pⱼ are the stretched joints' positions).
    """
    check_pose(pose, skeleton_of(skeleton))
    return PositionJacobian.build(skeleton, joints, dofs).evaluate(pose.root, pose.rotations,
                                                                   pose.scales)


@dataclass(frozen=True, eq=False)
class PositionJacobian:
    """The positions of a fixed set of joints and their Jacobian with respect to the exp-maps
    of a fixed set of dofs, precomputed once (:meth:`build`: indices and the dependency mask)
    and evaluated for any root and rotations (:meth:`evaluate`: one full forward kinematics,
    no checks) — for loops such as the joint camera-and-pose fit of
    :func:`vdanim.posing.fit_camera_and_pose`.

    skeleton: the :class:`~vdanim.skeleton.Skeleton`. joints: (n,) int64 joint indices.
    dofs: (D,) int64 indices of the joints whose exp-maps vary. mask: (n, D) bool, dof i
    moves joint j (i is a proper ancestor of j). scale_dofs: (S,) int64 indices of the
    joints whose bone scales vary (none by default); scale_mask: (n, S) bool, the scale of
    joint k moves joint j (k is j or an ancestor of j).

    The forward kinematics runs over the joints that matter only — ``joints``, ``dofs`` and
    ``scale_dofs`` and their ancestors (``sub``, breadth first: by depth, the root first;
    ``sub_parents`` the parents in that numbering): a hand's fingers cost nothing when no
    finger is marked.
    """

    skeleton: Skeleton
    joints: np.ndarray
    dofs: np.ndarray
    mask: np.ndarray
    scale_dofs: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    scale_mask: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))
    sub: np.ndarray | None = None
    sub_parents: np.ndarray | None = None
    #: ``joints``, ``dofs``, ``scale_dofs`` and the dofs' and the scale dofs' parents
    #: numbered in ``sub`` (set by :meth:`build`)
    sub_index: tuple[np.ndarray, ...] = ()

    @classmethod
    def build(cls, skeleton: Skeleton | Any, joints: Sequence[str | int],
              dofs: Sequence[str | int], scale_dofs: Sequence[str | int] = ()
              ) -> PositionJacobian:
        """For ``joints`` and ``dofs`` of ``skeleton`` (a Skeleton or a character), each a
        list (or (n,) int array) of joint names or indices; ``scale_dofs`` (joints, not the
        root) whose log bone scales get columns too (:meth:`evaluate_with_scales`)."""
        skel = skeleton_of(skeleton)
        for name, seq in (("joints", joints), ("dofs", dofs), ("scale_dofs", scale_dofs)):
            if isinstance(seq, str | bytes):
                raise InputError(f"{name} must be a list of joint names or indices, got the "
                                 f"string {seq!r}")
        jidx = np.array([skel.index(j) for j in joints], dtype=np.int64)
        didx = np.array([skel.index(d) for d in dofs], dtype=np.int64)
        sidx = np.array([skel.index(d) for d in scale_dofs], dtype=np.int64)
        if np.any(sidx == 0):
            raise InputError(f"the root {skel.names[0]!r} has no bone to scale; leave it out "
                             "of scale_dofs")
        desc = descendants_mask(skel.parents)
        mask = desc[didx][:, jidx].T & (didx[None, :] != jidx[:, None])
        # the ancestors-or-self of every joint the evaluation reads (the root among them)
        used = np.concatenate([jidx, didx, sidx, [0]])
        sub = np.flatnonzero(desc[:, used].any(axis=1))
        # numbered breadth first (by depth, then index): each level of the forward
        # kinematics is then a slice of the arrays (kinematics.chain_locals)
        sub = sub[np.lexsort((sub, depths(skel.parents)[sub]))]
        new = np.full(skel.n_joints, -1, dtype=np.int64)
        new[sub] = np.arange(len(sub))
        sub_parents = np.where(skel.parents[sub] >= 0, new[np.maximum(skel.parents[sub], 0)],
                               -1)
        return cls(skel, jidx, didx, mask, sidx, desc[sidx][:, jidx].T, sub, sub_parents,
                   (new[jidx], new[didx], new[sidx], sub_parents[new[didx]],
                    sub_parents[new[sidx]]))

    def evaluate(self, root: np.ndarray, rotations: np.ndarray,
                 scales: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(p (n, 3), J (3n, 3D))`` at the pose with root position ``root`` (3,) metres,
        exp-maps ``rotations`` (J, 3) radians and bone scales ``scales`` (J,) or None
        (float64; not checked: this is the inner loop), as :func:`position_jacobian` returns
        them."""
        return self._evaluate(root, rotations, scales)[:2]

    def positions(self, root: np.ndarray, rotations: np.ndarray,
                  scales: np.ndarray | None = None) -> np.ndarray:
        """``p (n, 3)`` alone, as :meth:`evaluate` gives it (no Jacobian; the same inputs)."""
        return self._forward(root, rotations, scales)[self._numbering()[0], :3, 3]

    def evaluate_with_scales(self, root: np.ndarray, rotations: np.ndarray,
                             scales: np.ndarray | None) -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray]:
        """``(p (n, 3), J (3n, 3D), Js (3n, S))``: :meth:`evaluate` and the Jacobian with
        respect to the log bone scales of ``scale_dofs``: scaling joint k's offset turns
        ``log s_k`` into a shift of k and its subtree by the bone k − parent(k) itself, so
        ``∂pⱼ/∂log s_k = p_k − p_parent(k)`` when k is j or an ancestor of j, else 0."""
        p, jacobians = self.deferred(root, rotations, scales)
        return (p, *jacobians())

    def deferred(self, root: np.ndarray, rotations: np.ndarray, scales: np.ndarray | None
                 ) -> tuple[np.ndarray, Callable[[], tuple[np.ndarray, np.ndarray]]]:
        """``(p (n, 3), jacobians)``: the positions of :meth:`evaluate_with_scales` now and
        a function giving its ``(J, Js)`` later from the same forward kinematics — for a
        solver that needs the Jacobian only of the steps it keeps."""
        p, W, rs = self._kinematics(root, rotations, scales)
        return p, lambda: (self._rotation_jacobian(p, W, self._dof_left_jacobians(rs)),
                           self._scale_jacobian(W))

    def _scale_jacobian(self, W: np.ndarray) -> np.ndarray:
        """(3n, S) ∂p/∂log s (:meth:`evaluate_with_scales`) from the world transforms W."""
        _, _, sidx, _, spar = self._numbering()
        bone = W[sidx, :3, 3] - W[spar, :3, 3]                              # (S, 3)
        Js = self.scale_mask[:, None, :] * bone.T[None, :, :]               # (n, 3, S)
        return Js.reshape(3 * len(self.joints), len(sidx))

    def _numbering(self) -> tuple[np.ndarray, ...]:
        """(joints, dofs, scale_dofs, the dofs' parents, the scale dofs' parents) numbered
        in ``sub`` (in the whole skeleton for an instance made without :meth:`build`)."""
        if self.sub_index:
            return self.sub_index
        par = self.skeleton.parents
        return self.joints, self.dofs, self.scale_dofs, par[self.dofs], par[self.scale_dofs]

    def _forward(self, root: np.ndarray, rotations: np.ndarray, scales: np.ndarray | None
                 ) -> np.ndarray:
        """World transforms (·, 4, 4) of ``sub`` (of every joint without it)."""
        return self._kinematics(root, rotations, scales)[1]

    @cached_property
    def _rest(self) -> tuple[np.ndarray, np.ndarray]:
        """(the rest transforms of ``sub`` (or of every joint), the dofs' rest rotations)."""
        # cached per instance (a frozen dataclass keeps a __dict__): the inner loop
        skel = self.skeleton
        rest = skel.rest_local if self.sub is None else skel.rest_local[self.sub]
        return rest, skel.rest_local[self.dofs, :3, :3]

    def _evaluate(self, root: np.ndarray, rotations: np.ndarray,
                  scales: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p, W, rs = self._kinematics(root, rotations, scales)
        return p, self._rotation_jacobian(p, W, self._dof_left_jacobians(rs)), W

    def _kinematics(self, root: np.ndarray, rotations: np.ndarray, scales: np.ndarray | None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p (n, 3), the world transforms W of ``sub``, ``sub``'s exp-maps): the forward
        kinematics alone (the left Jacobians of the dofs only when a Jacobian is asked for,
        :meth:`_dof_left_jacobians`: a solver's rejected steps and probes need positions)."""
        rest, _ = self._rest
        if self.sub is not None:
            rotations = rotations[self.sub]
            scales = None if scales is None else scales[self.sub]
        R = expmap_to_matrix_unchecked(rotations)
        parents = self.skeleton.parents if self.sub is None else self.sub_parents
        W = chain_locals(parents, local_transforms_of_matrices(rest, root, R, scales))
        return W[self._numbering()[0], :3, 3], W, rotations

    def _dof_left_jacobians(self, rotations: np.ndarray) -> np.ndarray:
        """(D, 3, 3) J_l of the dofs' exp-maps, from ``sub``'s exp-maps (:meth:`_kinematics`)."""
        return expmap_and_left_jacobian_unchecked(rotations[self._numbering()[1]])[1]

    def _rotation_jacobian(self, p: np.ndarray, W: np.ndarray, Jl: np.ndarray) -> np.ndarray:
        """(3n, 3D) ∂p/∂v (:meth:`evaluate`) from :meth:`_kinematics`' parts and the dofs'
        left Jacobians ``Jl`` (D, 3, 3)."""
        jidx, didx, _, par, _ = self._numbering()
        _, rest_dofs = self._rest
        Gp = np.where((par >= 0)[:, None, None], W[np.maximum(par, 0), :3, :3], np.eye(3))
        M = Gp @ rest_dofs @ Jl                                      # (D, 3, 3) G J_l(v)
        n, D = len(jidx), len(didx)
        Kr = ((W[didx, :3, 3][None] - p[:, None]).reshape(-1, 3) @ SKEW_BASIS).reshape(
            n, D, 3, 3)
        C = (Kr @ M[None]) * self.mask[:, :, None, None]             # (n, D, 3, 3)
        return C.transpose(0, 2, 1, 3).reshape(3 * n, 3 * D)
