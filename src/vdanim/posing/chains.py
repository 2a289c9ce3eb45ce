"""Chain decomposition (paper §4.3.1): split the marked skeleton into the short simple chains
that Algorithm 1 poses one at a time, and group the chains that meet at a branch.

Every marked joint except the skeleton root becomes the end effector of one short chain
(≤ ``max_segments`` bones, 3 by default as the paper advises). Walking up from the effector,
the chain takes in each parent as a rotating joint until it has taken in a marked joint (the
chain root: it turns but does not move, so marks above it are never disturbed), or has
``max_segments`` bones, or the next joint is the skeleton root while other marks hang from it
(the root's rotation belongs to the camera, recovered from the rigid marks), or an artificial
joint. A marked joint that cannot take in even its parent — a hip whose parent, the root,
also carries the other hip and the spine — is *fixed*: a rigid mark, placed by the camera.
Chains are ordered from the root outward (by the depth of their chain roots).

Chains that share rotating joints meet at a branch joint: e.g. the neck and both collars all
turn the marked chest joint (Spine3). :func:`chain_groups` finds such groups, which
Algorithm 1 solves together by one stacked solve ([BMW87]).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vdanim.errors import InputError, as_int
from vdanim.ik import skeleton_of, validate_chain
from vdanim.kinematics import depths, descendants_mask
from vdanim.skeleton import Skeleton

__all__ = ["ChainPlan", "decompose_chains", "chain_groups", "explicit_plan"]


@dataclass(frozen=True)
class ChainPlan:
    """chains: the chains (joint names, chain root first) in the order they are posed.
    fixed: marked joints that no chain moves (set by their ancestors and the camera)."""

    chains: tuple[tuple[str, ...], ...]
    fixed: tuple[str, ...]


def decompose_chains(
    skeleton: Skeleton | Any,
    marked: Iterable[str | int],
    *,
    max_segments: int = 3,
) -> ChainPlan:
    """Split the marked skeleton into short simple chains, one per marked joint except the
    root, ordered from the root outward (by the depth of their chain roots).

    Walking up from each marked effector, its chain takes in the parent joint as a rotating
    joint until it has ``max_segments`` bones, it has taken in a marked joint (the chain root,
    which turns but does not move), or the next joint is the skeleton root while marks lie
    outside the effector's subtree (the root's rotation is fixed by the camera's rigid marks),
    or an artificial joint. A marked joint that cannot take in even its parent is *fixed*.

    marked: joint names/indices with marks. max_segments: bones per chain (≥ 1).
    """
    skel = skeleton_of(skeleton)
    max_segments = as_int("max_segments", max_segments, minimum=1)
    if isinstance(marked, str | bytes):
        raise InputError(f"marked must be a list of joint names, got the string {marked!r}")
    J = skel.n_joints
    is_marked = np.zeros(J, dtype=bool)
    for m in marked:
        is_marked[skel.index(m)] = True
    parents = skel.parents
    sub = descendants_mask(parents)                       # sub[a, j]: j in subtree(a)
    depth = depths(parents)
    found: list[list[int]] = []
    fixed: list[str] = []
    for e in np.flatnonzero(is_marked).tolist():
        if parents[e] < 0:
            continue  # the root is placed by the camera (and the pose's root position)
        path = [e]
        while len(path) - 1 < max_segments:
            p = int(parents[path[-1]])
            if p < 0 or skel.artificial[p]:
                break
            if parents[p] < 0 and (is_marked & ~sub[e]).sum() > int(is_marked[p]):
                break  # the root, while marks lie outside e's subtree
            path.append(p)
            if is_marked[p]:
                break
        if len(path) < 2:
            fixed.append(skel.names[e])
        else:
            found.append(path[::-1])
    found.sort(key=lambda c: (depth[c[0]], depth[c[-1]], c[-1]))
    return ChainPlan(tuple(tuple(skel.names[j] for j in c) for c in found), tuple(fixed))


def chain_groups(skeleton: Skeleton | Any, chains: Sequence[Sequence[str | int]]) -> (
        list[list[int]]):
    """Partition ``chains`` into groups that share rotating joints (connected components),
    each a list of positions into ``chains``, groups ordered by their first chain. A group
    of one chain is the paper's single-chain step; a larger one (chains meeting at a branch,
    e.g. the neck and both collars under the chest) is solved by one stacked solve."""
    skel = skeleton_of(skeleton)
    rot = [set(validate_chain(skel, c)[:-1].tolist()) for c in chains]
    label = list(range(len(chains)))

    def find(i: int) -> int:
        while label[i] != i:
            label[i] = label[label[i]]
            i = label[i]
        return i

    for i in range(len(chains)):
        for j in range(i):
            if rot[i] & rot[j]:
                label[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(len(chains)):
        groups.setdefault(find(i), []).append(i)
    return sorted(groups.values(), key=lambda g: g[0])


def explicit_plan(skeleton: Skeleton | Any, chains: Sequence[Sequence[str | int]],
                  marks: Mapping[int, Any]) -> ChainPlan:
    """The plan of chains given by hand (each a list of joint names/indices, chain root first,
    checked by :func:`vdanim.ik.validate_chain`), in the order given. ``marks``: {joint index:
    mark} of the marked joints; every chain must end at one. ``fixed``: the marked joints,
    but the root, that no chain ends at."""
    skel = skeleton_of(skeleton)
    if isinstance(chains, str | bytes) or not isinstance(chains, Sequence):
        raise InputError("chains must be a list of chains (each a list of joint names)")
    out = []
    for c in chains:
        idx = validate_chain(skel, c)
        if int(idx[-1]) not in marks:
            raise InputError(
                f"chain {[skel.names[i] for i in idx]} ends at {skel.names[idx[-1]]!r}, which "
                "has no mark; a chain's end effector must be a marked joint"
            )
        out.append(tuple(skel.names[i] for i in idx))
    moved = {c[-1] for c in out}
    fixed = tuple(skel.names[i] for i in sorted(marks) if skel.names[i] not in moved
                  and skel.parents[i] >= 0)
    return ChainPlan(tuple(out), fixed)
