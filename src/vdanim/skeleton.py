"""``Skeleton``: a rooted tree of joints in topological order with rest frames, and the
embedding-tool edits of the paper (§3, §4.1: "We embed a skeleton inside the mesh model using a
simple interactive tool").

names: list of J unique joint names. parents: (J,) int, ``parents[i] < i``, root −1.
rest_local: (J, 4, 4) rigid rest transforms relative to the parent (the root's is relative to
the world). ``rest_positions`` (J, 3) are the joints' world positions at rest, metres.
A *bone* is identified with the joint whose frame it moves with (joint i carries the bone from
joint i to its children), which is also how skin weights index bones.
artificial: (J,) bool. An *artificial joint* is a point fixed on a bone (a leaf child of the
bone's joint) used only as a correspondence mark (paper §4.2); it has no children and carries no
skin weight.

Editing
-------
A Skeleton is treated as immutable (``rest_world`` is cached): every edit returns a **new**
Skeleton. Edits that change joint numbers return ``(skeleton, old_to_new)`` where
``old_to_new (J_old,) int`` gives each old joint's new index (−1 if removed):

- :meth:`add_joint`, :meth:`add_artificial_joint` — append a joint (indices unchanged);
- :meth:`move_joint` — new rest position; ``children="keep"`` (default) keeps the children's
  world rest positions, ``children="follow"`` moves the whole subtree along;
- :meth:`rename_joint`;
- :meth:`reparent` → ``(skeleton, old_to_new)`` — the subtree keeps its world rest transforms,
  joints are reordered (stably) so that parents still precede children;
- :meth:`remove_joint` → ``(skeleton, old_to_new)`` — children move to the removed joint's
  parent, keeping their world rest transforms.

Every edit keeps the world rest transforms of the joints it does not move, and leaves the rest
rotations alone (a moved joint keeps its world rest rotation; a new joint gets its parent's).
Save/load: :meth:`to_dict` / :meth:`from_dict` and :meth:`save` / :meth:`load` (JSON, lossless,
atomic write; format in :mod:`vdanim.io.skeleton_json`).
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from vdanim.errors import AssetError, InputError, as_number, as_points
from vdanim.kinematics import StretchData, forward_kinematics, stretch_data, stretch_matrices
from vdanim.pose import Pose, check_pose
from vdanim.rotations import matrix_to_expmap
from vdanim.tolerances import tol

__all__ = ["Skeleton", "topological_order", "rigid_inverse", "orthonormalize", "validate_tree",
           "STRETCH_RIDGE"]

#: the ridge λ of a bone's stretch with several children (:meth:`Skeleton.bone_stretches`), as
#: a fraction of the children's mean squared offset: small enough that the children land
#: within about 1 % of their scaled offsets (the mannequin's pelvis, chest), large enough
#: that directions no child spans (a flat torso's depth) keep their size
STRETCH_RIDGE = 1e-2


@dataclass(eq=False)
class Skeleton:
    names: list[str]
    parents: np.ndarray
    rest_local: np.ndarray = field(repr=False)
    #: (J,) bool: True for *artificial joints* (points fixed on a bone, used as marks only)
    artificial: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.names, str) or not isinstance(self.names, Sequence | np.ndarray):
            raise AssetError(f"names must be a list of joint names, got {self.names!r}")
        for k, n in enumerate(self.names):
            if not isinstance(n, str) or not n.strip():
                raise AssetError(f"joint {k} has the name {n!r}; every joint needs a non-empty "
                                 "string name")
        self.names = [str(n) for n in self.names]
        try:
            parents = np.asarray(self.parents, dtype=np.float64).reshape(-1)
            rest_local = np.asarray(self.rest_local, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise AssetError(f"parents must be joint indices and rest_local (J, 4, 4) numbers "
                             f"({exc})") from None
        frac = np.flatnonzero(~np.isfinite(parents) | (parents != np.round(parents)))
        if frac.size:
            k = int(frac[0])
            raise AssetError(f"joint {self.names[k] if k < len(self.names) else k!r} has "
                             f"parent {parents[k]}, which is not a joint index")
        self.parents = parents.astype(np.int64)
        self.rest_local = rest_local
        J = len(self.names)
        if self.artificial is None:
            self.artificial = np.zeros(J, dtype=bool)
        self.artificial = np.asarray(self.artificial, dtype=bool).reshape(-1)
        validate_tree(self.names, self.parents, self.rest_local)
        if self.artificial.shape != (J,):
            raise AssetError(f"artificial flags must have one entry per joint ({J})")
        under = np.flatnonzero((self.parents >= 0) & self.artificial[np.maximum(self.parents, 0)])
        if under.size:
            c = int(under[0])
            raise AssetError(
                f"joint {self.names[c]!r} is a child of the artificial joint "
                f"{self.names[self.parents[c]]!r}; artificial joints are marks and have no children"
            )

    # -- derived -----------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return len(self.names)

    @cached_property
    def rest_world(self) -> np.ndarray:
        """(J, 4, 4) world transforms of the joints at rest."""
        return forward_kinematics(
            self.parents, self.rest_local, self.rest_local[0, :3, 3], np.zeros((self.n_joints, 3))
        )

    @cached_property
    def _rest_inverse(self) -> np.ndarray:
        return rigid_inverse(self.rest_world)

    @property
    def rest_positions(self) -> np.ndarray:
        """(J, 3) world positions of the joints at rest, metres."""
        return self.rest_world[:, :3, 3]

    @cached_property
    def _index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.names)}

    def index(self, name: str | int) -> int:
        """Joint number of ``name`` (an int passes through after a range check)."""
        if isinstance(name, bool | np.bool_) or not isinstance(name, str | int | np.integer):
            raise InputError(
                f"a joint is given by its name (str) or its number (int), got {name!r}"
            )
        if isinstance(name, int | np.integer):
            if not 0 <= int(name) < self.n_joints:
                raise InputError(f"joint index {name} out of range 0..{self.n_joints - 1}")
            return int(name)
        try:
            return self._index[name]
        except KeyError:
            close = [n for n in self.names if n.lower() == str(name).lower()]
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InputError(
                f"no joint named {name!r} in the skeleton{hint}; it has: "
                + ", ".join(self.names[:12]) + (" …" if self.n_joints > 12 else "")
            ) from None

    def indices(self, names: Sequence[str | int]) -> np.ndarray:
        return np.array([self.index(n) for n in names], dtype=np.int64)

    def children(self, joint: str | int) -> list[int]:
        i = self.index(joint)
        return [int(c) for c in np.flatnonzero(self.parents == i)]

    # -- kinematics --------------------------------------------------------------------
    def world_transforms(self, pose: Pose) -> np.ndarray:
        """(J, 4, 4) world transforms of the joints in ``pose`` (its bone scales included:
        the frames stay rigid, the joints move)."""
        check_pose(pose, self)
        return forward_kinematics(self.parents, self.rest_local, pose.root, pose.rotations,
                                  pose.scales)

    def joint_positions(self, pose: Pose) -> np.ndarray:
        """(J, 3) world positions of the joints in ``pose``, metres."""
        return self.world_transforms(pose)[:, :3, 3]

    def bone_transforms(self, pose: Pose, stretch: bool = True) -> np.ndarray:
        """(J, 4, 4) rest → posed world motions of the bones (what skinning uses):
        ``W(pose) @ W(rest)⁻¹ @ S_j``, with ``S_j`` the stretch of bone j by the pose's
        scales (:meth:`bone_stretches`; the identity for a pose without scales).

        stretch=False gives the rigid part ``W(pose) @ W(rest)⁻¹`` alone — what carries
        directions and offsets that rotate with their bones but are not scaled (a key
        deformation's lattice offsets, :func:`vdanim.lattice.lattice_rotations`)."""
        M = self.world_transforms(pose) @ self._rest_inverse
        if stretch and pose.is_stretched:
            M = M @ self.bone_stretches(pose.scales)
        return M

    def bone_stretches(self, scales: np.ndarray | None) -> np.ndarray:
        """(J, 4, 4) the affine stretch ``S_j`` of every bone at rest for bone ``scales``
        (J,) > 0 (None: identities): ``S_j x = p_j + A_j (x − p_j)`` about joint j's rest
        position p_j, world rest coordinates, so the cells of bone j scale with it.

        A_j (3, 3) takes the rest offsets d_c (world) of j's children c to s_c·d_c:

        - one child: ``I + (s_c − 1) u uᵀ``, u = d_c/‖d_c‖ — the bone stretched along itself,
          its thickness kept;
        - several children: the least-squares map with a small ridge toward I,
          ``A = I + (Σ (s_c − 1) d_c d_cᵀ)(Σ d_c d_cᵀ + λI)⁻¹``, λ = :data:`STRETCH_RIDGE` ×
          the children's mean ‖d_c‖² (= (Σ s_c d_c d_cᵀ + λI)(Σ d_c d_cᵀ + λI)⁻¹): the pelvis
          widens with its hips, the chest with its collars, and directions no child spans
          (the depth of a flat torso) keep their size;
        - no child (a leaf: a head, a foot, a wrist whose hand joint sits on it): ``s_j·I``,
          so the end of a limb grows with the bone that ends at it.

        Children that are artificial (marks on the bone) or at zero distance (the mannequin's
        hand joint on its wrist) do not count. All scales 1 give identities exactly.
        """
        J = self.n_joints
        if scales is None:
            return np.broadcast_to(np.eye(4), (J, 4, 4)).copy()
        sc = np.asarray(scales, dtype=np.float64)
        if sc.shape != (J,):
            raise InputError(f"scales must have one entry per joint ({J}), got {sc.shape}")
        return stretch_matrices(self._stretch_data, self.rest_positions, sc)

    @cached_property
    def _stretch_data(self) -> StretchData:
        """What :meth:`bone_stretches` needs and the scales do not change
        (:func:`vdanim.kinematics.stretch_data`)."""
        P = self.rest_positions
        eps = tol.merge * max(float(np.ptp(P, axis=0).max()), 1.0)
        return stretch_data(self.parents, P, self.artificial, eps, STRETCH_RIDGE)

    def pose_from_world_transforms(self, world: np.ndarray) -> Pose:
        """The :class:`Pose` whose joint world rotations are those of ``world`` (J, 4, 4).

        The inverse of :meth:`world_transforms`: for i > 0,
        ``Rot(v[i]) = R_rest_local[i]ᵀ · R_world[parent]ᵀ · R_world[i]``, the root position is
        ``world[0]``'s translation. Rotation parts may carry a (uniform) scale, e.g. glTF node
        matrices: they are orthonormalised (polar decomposition) first. Translations of non-root
        joints are not used — bones are rigid — so a ``world`` that stretches bones comes back
        with the stretch dropped. Rotation vectors have |v| ≤ π.
        """
        W = np.asarray(world, dtype=np.float64)
        if W.shape != (self.n_joints, 4, 4) or not np.all(np.isfinite(W)):
            raise InputError(
                f"world must be a finite ({self.n_joints}, 4, 4) array, got {W.shape}"
            )
        R = orthonormalize(W[:, :3, :3])
        parent_R = np.where((self.parents >= 0)[:, None, None], R[self.parents], np.eye(3))
        rest_R = self.rest_local[:, :3, :3]
        local = np.swapaxes(rest_R, 1, 2) @ np.swapaxes(parent_R, 1, 2) @ R
        return Pose(W[0, :3, 3].copy(), matrix_to_expmap(local))

    # -- structure -----------------------------------------------------------------------
    def subtree(self, joint: str | int) -> np.ndarray:
        """Indices (ascending) of ``joint`` and all its descendants."""
        i = self.index(joint)
        inside = np.zeros(self.n_joints, dtype=bool)
        inside[i] = True
        for k in range(i + 1, self.n_joints):  # topological order: one pass suffices
            inside[k] = inside[self.parents[k]] if self.parents[k] >= 0 else False
        return np.flatnonzero(inside)

    def bone_lengths(self) -> np.ndarray:
        """(J,) distance from each joint's parent to the joint at rest (0 for the root)."""
        p = self.rest_positions
        out = np.zeros(self.n_joints)
        out[1:] = np.linalg.norm(p[1:] - p[self.parents[1:]], axis=1)
        return out

    def zero_length_bones(self, eps: float | None = None) -> list[tuple[str, str]]:
        """(parent, child) name pairs of the bones shorter than ``eps`` (default: 1e-9 of the
        skeleton's size). Harmless for kinematics and skinning (e.g. the mannequin's wrist and
        hand joints coincide); they matter where a bone direction is needed."""
        if eps is None:
            eps = tol.merge * max(float(np.ptp(self.rest_positions, axis=0).max()), 1.0)
        short = np.flatnonzero(self.bone_lengths() < eps)
        return [(self.names[self.parents[c]], self.names[c]) for c in short if c > 0]

    # -- editing (each returns a new Skeleton) --------------------------------------------
    def add_joint(
        self,
        name: str,
        parent: str | int,
        position: Sequence[float],
        *,
        artificial: bool = False,
    ) -> Skeleton:
        """A new skeleton with joint ``name`` appended as a child of ``parent`` at world rest
        ``position`` (3,) metres. Its rest rotation is its parent's (local identity), so
        existing joint indices are unchanged and the new joint is number J."""
        name = self._new_name(name)
        p = self.index(parent)
        if self.artificial[p]:
            raise InputError(
                f"joint {self.names[p]!r} is artificial (a mark on a bone) and cannot have "
                "children; add the joint to a real joint"
            )
        pos = as_points("position", position, (3,))
        local = np.eye(4)
        local[:3, 3] = (rigid_inverse(self.rest_world[p]) @ np.append(pos, 1.0))[:3]
        return Skeleton(
            self.names + [name],
            np.append(self.parents, p),
            np.concatenate([self.rest_local, local[None]]),
            np.append(self.artificial, bool(artificial)),
        )

    def add_artificial_joint(
        self,
        name: str,
        bone: str | int,
        position: Sequence[float] | None = None,
        *,
        along: float | None = None,
        toward: str | int | None = None,
    ) -> Skeleton:
        """A new skeleton with an *artificial joint* ``name``: a mark fixed on ``bone`` (a
        leaf child of that joint, flagged artificial) that follows the bone in every pose.

        Give either ``position`` — its world rest position (3,), metres — or ``along`` = t:
        the point ``(1 − t)·head + t·tail`` of the bone from ``bone`` to its child ``toward``
        (needed only if the joint has several non-artificial children). A zero-length bone has
        no direction to place a point along: that raises :class:`AssetError`.
        """
        b = self.index(bone)
        if (position is None) == (along is None):
            raise InputError("give exactly one of position= or along=")
        if along is not None:
            t = as_number("along", along)
            if toward is None:
                kids = [c for c in self.children(b) if not self.artificial[c]]
                if len(kids) != 1:
                    raise InputError(
                        f"joint {self.names[b]!r} has {len(kids)} children "
                        f"({', '.join(self.names[c] for c in kids) or 'none'}); say which bone "
                        "with toward=<child>"
                    )
                c = kids[0]
            else:
                c = self.index(toward)
                if self.parents[c] != b:
                    raise InputError(f"{self.names[c]!r} is not a child of {self.names[b]!r}")
            head, tail = self.rest_positions[b], self.rest_positions[c]
            if np.linalg.norm(tail - head) < tol.merge:
                raise AssetError(
                    f"the bone from {self.names[b]!r} to {self.names[c]!r} has zero length; "
                    "place the artificial joint with position= instead"
                )
            position = (1.0 - t) * head + t * tail
        return self.add_joint(name, b, position, artificial=True)

    def move_joint(
        self, joint: str | int, position: Sequence[float], *, children: str = "keep"
    ) -> Skeleton:
        """A new skeleton with ``joint`` at world rest ``position`` (3,), metres; its world
        rest rotation is unchanged.

        children: ``"keep"`` (default) — every other joint keeps its world rest transform, so
        the children stay where they are (what dragging a joint inside the mesh needs);
        ``"follow"`` — the joint's whole subtree translates with it.
        """
        if children not in ("keep", "follow"):
            raise InputError(f"children must be 'keep' or 'follow', got {children!r}")
        i = self.index(joint)
        pos = as_points("position", position, (3,))
        W = self.rest_world.copy()
        if children == "follow":
            W[self.subtree(i), :3, 3] += pos - W[i, :3, 3]
            affected = [i]
        else:
            W[i, :3, 3] = pos
            affected = [i, *self.children(i)]
        rest_local = _relocalized(self, self.parents, W, affected)
        return Skeleton(list(self.names), self.parents.copy(), rest_local, self.artificial.copy())

    def rename_joint(self, joint: str | int, new_name: str) -> Skeleton:
        """A new skeleton with ``joint`` called ``new_name`` (which must be unused)."""
        i = self.index(joint)
        names = list(self.names)
        if new_name == names[i]:
            return self._copy()
        names[i] = self._new_name(new_name)
        return Skeleton(names, self.parents.copy(), self.rest_local.copy(), self.artificial.copy())

    def reparent(self, joint: str | int, new_parent: str | int) -> tuple[Skeleton, np.ndarray]:
        """``(skeleton, old_to_new)``: ``joint`` and its subtree hung under ``new_parent``.

        World rest transforms are kept (only ``joint``'s rest_local changes). Joints are then
        stably reordered so that parents precede children; ``old_to_new (J,)`` maps each old
        index to the new one (apply it to skin indices and anything else indexed by joint).
        """
        i = self.index(joint)
        p = self.index(new_parent)
        if i == 0:
            raise InputError(f"{self.names[0]!r} is the root; the root cannot be re-parented")
        if p in set(self.subtree(i).tolist()):
            raise InputError(
                f"cannot put {self.names[i]!r} under {self.names[p]!r}: "
                f"{self.names[p]!r} is {self.names[i]!r} or one of its descendants (a cycle)"
            )
        if self.artificial[p]:
            raise InputError(f"joint {self.names[p]!r} is artificial and cannot have children")
        parents = self.parents.copy()
        parents[i] = p
        order = topological_order(self.names, parents)
        old_to_new = np.empty(self.n_joints, dtype=np.int64)
        old_to_new[order] = np.arange(self.n_joints)
        rest_local = _relocalized(self, parents, self.rest_world, [i])
        return _permuted(self.names, parents, rest_local, self.artificial, order), old_to_new

    def remove_joint(self, joint: str | int) -> tuple[Skeleton, np.ndarray]:
        """``(skeleton, old_to_new)`` without ``joint``; ``old_to_new[joint] = −1``.

        Its children are re-attached to its parent and keep their world rest transforms. The
        root can be removed only if it has exactly one child, which becomes the root.
        """
        i = self.index(joint)
        kids = self.children(i)
        if self.n_joints == 1:
            raise InputError("cannot remove the only joint of a skeleton")
        if i == 0 and len(kids) != 1:
            raise InputError(
                f"cannot remove the root {self.names[0]!r}: it has {len(kids)} children and a "
                "skeleton needs exactly one root; re-parent them first"
            )
        parents = self.parents.copy()
        parents[kids] = parents[i]
        rest_local = _relocalized(self, parents, self.rest_world, kids)
        keep = np.arange(self.n_joints) != i
        old_to_new = np.where(keep, np.cumsum(keep) - 1, -1)
        new_parents = np.where(parents[keep] >= 0, old_to_new[np.maximum(parents[keep], 0)], -1)
        out = Skeleton(
            [n for n, k in zip(self.names, keep, strict=True) if k],
            new_parents,
            rest_local[keep],
            self.artificial[keep],
        )
        return out, old_to_new

    # -- helpers -------------------------------------------------------------------------
    def _new_name(self, name: str) -> str:
        if not isinstance(name, str) or not name.strip():
            raise InputError(f"a joint name must be a non-empty string, got {name!r}")
        if name in self._index:
            raise InputError(f"there is already a joint named {name!r}; joint names are unique")
        return name

    def _copy(self) -> Skeleton:
        return Skeleton(list(self.names), self.parents.copy(), self.rest_local.copy(),
                        self.artificial.copy())


def rigid_inverse(T: np.ndarray) -> np.ndarray:
    """Inverses (..., 4, 4) of rigid transforms ``T`` (..., 4, 4): ``[Rᵀ | −Rᵀ t]``."""
    T = np.asarray(T, dtype=np.float64)
    out = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def orthonormalize(M: np.ndarray) -> np.ndarray:
    """Nearest rotations (..., 3, 3) to ``M`` (polar decomposition ``U Vᵀ`` of its SVD).

    Removes (non-)uniform scale from a rotation-and-scale matrix. Raises :class:`InputError`
    for a singular or mirroring (det < 0) matrix.
    """
    M = np.asarray(M, dtype=np.float64)
    U, S, Vt = np.linalg.svd(M)
    det = np.linalg.det(M)
    if np.any(S[..., -1] <= tol.zero * np.maximum(S[..., 0], 1.0)) or np.any(det <= 0):
        raise InputError("cannot take the rotation of a singular or mirroring matrix")
    return U @ Vt


def topological_order(names: Sequence[str], parents: np.ndarray) -> np.ndarray:
    """A parent-first order (J,) of joints whose ``parents`` (J,) (−1 = root) may be in any
    order; stable: among joints whose parents are placed, the lowest index goes first.

    Raises :class:`AssetError` naming the joints for a cycle, several roots, no root, or a
    parent index out of range.
    """
    parents = np.asarray(parents, dtype=np.int64)
    J = len(names)
    if parents.shape != (J,):
        raise AssetError(f"parents must have one entry per joint ({J}), got {parents.shape}")
    bad = np.flatnonzero((parents < -1) | (parents >= J))
    if bad.size:
        raise AssetError(f"joint {names[bad[0]]!r} has parent index {int(parents[bad[0]])}, "
                         f"which is not a joint (0..{J - 1})")
    roots = np.flatnonzero(parents < 0)
    if roots.size > 1:
        raise AssetError(
            "the skeleton has several roots (" + ", ".join(repr(names[r]) for r in roots[:6])
            + "); a skeleton needs exactly one root: parent them under one joint"
        )
    kids: list[list[int]] = [[] for _ in range(J)]
    for c, p in enumerate(parents):
        if p >= 0:
            kids[p].append(c)
    order: list[int] = []
    heap = [int(r) for r in roots]
    while heap:
        k = heapq.heappop(heap)
        order.append(k)
        for c in kids[k]:
            heapq.heappush(heap, c)
    if len(order) < J:
        placed = set(order)
        stuck = [k for k in range(J) if k not in placed]
        cycle = _find_cycle(parents, stuck[0])
        what = (" → ".join(repr(names[k]) for k in cycle) if cycle else repr(names[stuck[0]]))
        raise AssetError(
            f"the joint hierarchy has a cycle ({what}) and no root"
            if not roots.size else f"the joint hierarchy has a cycle: {what}"
        )
    return np.asarray(order, dtype=np.int64)


def _find_cycle(parents: np.ndarray, start: int) -> list[int]:
    seen: dict[int, int] = {}
    path: list[int] = []
    k = start
    while k >= 0 and k not in seen:
        seen[k] = len(path)
        path.append(k)
        k = int(parents[k])
    return path[seen[k]:] + [k] if k >= 0 else []


def _relocalized(
    base: Skeleton, parents: np.ndarray, world: np.ndarray, affected: Sequence[int]
) -> np.ndarray:
    """``base.rest_local`` (J, 4, 4) with the ``affected`` joints' rest transforms recomputed
    from world rest transforms ``world`` (J, 4, 4) under new ``parents``; the other joints keep
    theirs bit for bit."""
    rest_local = base.rest_local.copy()
    for i in affected:
        p = int(parents[i])
        rest_local[i] = world[i] if p < 0 else rigid_inverse(world[p]) @ world[i]
        rest_local[i, 3] = (0.0, 0.0, 0.0, 1.0)
    return rest_local


def _permuted(
    names: Sequence[str], parents: np.ndarray, rest_local: np.ndarray, artificial: np.ndarray,
    order: np.ndarray,
) -> Skeleton:
    """The skeleton with joints in ``order`` (new index k holds old joint ``order[k]``)."""
    order = np.asarray(order, dtype=np.int64)
    old_to_new = np.empty_like(order)
    old_to_new[order] = np.arange(order.size)
    new_parents = parents[order]
    new_parents = np.where(new_parents >= 0, old_to_new[np.maximum(new_parents, 0)], -1)
    return Skeleton([names[k] for k in order], new_parents, rest_local[order], artificial[order])


def validate_tree(names: Sequence[str], parents: np.ndarray, rest_local: np.ndarray) -> None:
    """Raise :class:`AssetError` naming the joint when the tree or its rest frames are bad."""
    J = len(names)
    if J == 0:
        raise AssetError("a skeleton needs at least one joint")
    if parents.shape != (J,):
        raise AssetError(f"parents must have one entry per joint ({J}), got {parents.shape}")
    if rest_local.shape != (J, 4, 4):
        raise AssetError(f"rest_local must have shape ({J}, 4, 4), got {rest_local.shape}")
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise AssetError(f"joint name {n!r} appears twice; joint names must be unique")
        seen.add(n)
    bad = np.flatnonzero((parents < -1) | (parents >= J))
    if bad.size:
        raise AssetError(f"joint {names[bad[0]]!r} has parent index {int(parents[bad[0]])}, "
                         f"which is not a joint (0..{J - 1}, or −1 for the root)")
    if np.any(parents[1:] >= np.arange(1, J)) or parents[0] != -1:
        topological_order(names, parents)  # names a cycle or several roots, if there is one
    if parents[0] != -1:
        raise AssetError(f"joint 0 ({names[0]!r}) must be the root (parent −1); sort the "
                         "joints parent-first (skeleton.topological_order)")
    for i in range(1, J):
        p = int(parents[i])
        if p < 0:
            raise AssetError(
                f"joint {names[i]!r} has no parent but {names[0]!r} is already the root; "
                "a skeleton has exactly one root"
            )
        if p >= i:
            raise AssetError(
                f"joint {names[i]!r} comes before its parent {names[p]!r} (parents must "
                "precede children; sort them with skeleton.topological_order)"
            )
    if not np.all(np.isfinite(rest_local)):
        bad = int(np.argwhere(~np.isfinite(rest_local))[0, 0])
        raise AssetError(f"the rest transform of joint {names[bad]!r} contains NaN or inf")
    last = np.abs(rest_local[:, 3] - (0.0, 0.0, 0.0, 1.0)).max(axis=1)
    if np.any(last > 1e-12):
        bad = int(np.argmax(last > 1e-12))
        raise AssetError(
            f"the rest transform of joint {names[bad]!r} is not affine (last row "
            f"{rest_local[bad, 3].tolist()}, expected (0, 0, 0, 1))"
        )
    R = rest_local[:, :3, :3]
    err = np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max(axis=(1, 2))
    if np.any(err > 1e-5) or np.any(np.linalg.det(R) < 0):
        bad = int(np.argmax(err > 1e-5) if np.any(err > 1e-5) else np.argmax(np.linalg.det(R) < 0))
        raise AssetError(
            f"the rest rotation of joint {names[bad]!r} is not a proper rotation "
            "(scale or shear in the rest transform); bake scale into the mesh"
        )
