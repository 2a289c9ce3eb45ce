"""The priors of the joint fit (:mod:`vdanim.posing.joint_problem`) for squash and stretch and
view hints (issue 10): which bone scales a sketch's marks can see, the mirror pairs that keep
left and right alike, and the prior rows' weights.

Bone scale groups (:func:`scale_groups`): every marked joint m but the root gets one log-scale
parameter, shared by the bones on the path from m up to its nearest marked ancestor (the
marks see the length of that path, not how it is split: a spine marked at the pelvis and the
neck stretches evenly). Bones beyond the last marked joint of a limb keep their length.

The prior (Gaussian; rows of the least-squares problem in units of the mark noise σ, taken as
:data:`MARK_SIGMA` of the marks' spread — the mean distance of the marks from their centroid,
pixels):

=====================  ==========================================================  ==========
term                   row                                                         σ
=====================  ==========================================================  ==========
bone scale             log s_g                                                     1.0
left = right           log s_a − log s_b (mirror groups a, b)                      0.02
least movement         v_i − v_i(start) (each dof's exp-map, radians)              1.0 rad
view hint              v − v_hint (the viewpoint, unit vectors)                    tolerance
=====================  ==========================================================  ==========

A bone e ≈ 2.7 times longer (log s = 1) thus costs as much as a mark 1 σ off (35 % longer:
0.3 σ); the left and right bones
of a pair may differ only when the marks insist (2 % costs the same); a joint turned by 1 rad
from where it started costs a mark 1 σ off, so a bone pointed into depth to look short is
chosen over a shorter bone only when the drawing needs it; and a camera the tolerance away
from the hinted view costs one σ. Near a hinted view, widths change as cos θ — to second
order — so a wide drawing seen near the front stays near the front with wider bones.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from vdanim.skeleton import Skeleton

__all__ = ["MARK_SIGMA", "SCALE_SIGMA", "SYMMETRY_SIGMA", "POSE_SIGMA", "mirror_name",
           "scale_groups", "Priors"]

#: the mark noise the prior is weighed against, as a fraction of the marks' spread
MARK_SIGMA = 0.01
#: σ of a bone's log scale (toward 1)
SCALE_SIGMA = 1.0
#: σ of the difference of the log scales of mirror bones (left = right)
SYMMETRY_SIGMA = 0.02
#: σ of a dof's exp-map from the starting pose, radians
POSE_SIGMA = 1.0

# (pattern, left form, right form): prefixes and suffixes that name a side
_SIDES = [
    (r"^(L|R)(_|\.|-)", "L", "R"), (r"^(l|r)(_|\.|-)", "l", "r"),
    (r"(_|\.|-)(L|R)$", "L", "R"), (r"(_|\.|-)(l|r)$", "l", "r"),
    (r"(Left|Right)", "Left", "Right"), (r"(left|right)", "left", "right"),
    (r"(LEFT|RIGHT)", "LEFT", "RIGHT"),
]


def mirror_name(name: str, names: Sequence[str]) -> str | None:
    """The name of ``name``'s mirror joint among ``names`` (left ↔ right by a prefix or a
    suffix: ``L_``/``R_``, ``l_``/``r_``, ``.L``/``.R``, ``_l``/``_r``, ``Left``/``Right``,
    ``left``/``right``), or None when it names no side or its mirror is not there.

    >>> mirror_name("L_Knee", ["L_Knee", "R_Knee"])
    'R_Knee'
    """
    have = set(names)
    for pattern, left, right in _SIDES:
        m = re.search(pattern, name)
        if m is None:
            continue
        side = next(g for g in m.groups() if g in (left, right))
        other = right if side == left else left
        start, end = m.span()
        cand = name[:start] + m.group(0).replace(side, other, 1) + name[end:]
        if cand in have and cand != name:
            return cand
    return None


def scale_groups(skeleton: Skeleton, marked: Sequence[int]
                 ) -> tuple[tuple[int, ...], list[tuple[int, ...]], list[tuple[int, int]]]:
    """The bone scale parameters the marked joints ``marked`` (joint indices) can see.

    Returns ``(heads, groups, pairs)``: heads — the marked joint ending each group (not the
    root); groups — the joints whose scales each parameter sets (the path from the head up
    to, not including, its nearest marked ancestor); pairs — (a, b) indices into the groups
    of mirror heads (:func:`mirror_name`), each pair once.
    """
    par = skeleton.parents
    mk = {int(j) for j in marked} | {0}
    heads = tuple(sorted(j for j in mk if j != 0))
    groups = []
    for h in heads:
        path = [h]
        j = int(par[h])
        while j not in mk:
            path.append(j)
            j = int(par[j])
        groups.append(tuple(path))
    pos = {h: k for k, h in enumerate(heads)}
    names = skeleton.names
    pairs = []
    for k, h in enumerate(heads):
        m = mirror_name(names[h], names)
        if m is not None and skeleton.index(m) in pos and pos[skeleton.index(m)] > k:
            pairs.append((k, pos[skeleton.index(m)]))
    return heads, groups, pairs


@dataclass(frozen=True, eq=False)
class Priors:
    """What the prior rows of a joint fit need (module doc). sigma_px: the mark noise σ,
    pixels. groups/pairs: the scale groups and mirror pairs (:func:`scale_groups`; empty
    without stretch). pose_start: (D, 3) the dofs' starting exp-maps, or None (no
    least-movement term). view: (3,) unit hinted viewpoint, or None; view_sigma: its σ
    (radians); origin: (3,) world point viewpoints are measured from (the root at rest)."""

    sigma_px: float
    groups: tuple[tuple[int, ...], ...] = ()
    pairs: tuple[tuple[int, int], ...] = ()
    pose_start: np.ndarray | None = None
    view: np.ndarray | None = None
    view_sigma: float = 1.0
    origin: np.ndarray | None = None

    @property
    def n_scales(self) -> int:
        return len(self.groups)

    @cached_property
    def _members(self) -> tuple[np.ndarray, np.ndarray]:
        """(the joints of every group, concatenated; the group of each)."""
        # cached per instance (a frozen dataclass keeps a __dict__): the inner loop
        joints = np.array([j for g in self.groups for j in g], dtype=np.int64)
        group = np.array([k for k, g in enumerate(self.groups) for _ in g], dtype=np.int64)
        return joints, group

    def scales(self, ls: np.ndarray, n_joints: int) -> np.ndarray | None:
        """(J,) bone scales of the group log-scales ``ls`` (G,), or None without groups."""
        if not self.groups:
            return None
        joints, group = self._members
        s = np.ones(n_joints)
        s[joints] = np.exp(np.asarray(ls, dtype=np.float64)[group])
        return s

    @cached_property
    def _jacobians(self) -> dict[str, np.ndarray]:
        """The prior rows' constant Jacobian blocks (every row is linear in its variables):
        scale rows (G, G), mirror rows (P, G) with the pair indices a and b, least-movement
        rows (3D, 3D)."""
        G, w = len(self.groups), self.sigma_px
        out = {"scale": w / SCALE_SIGMA * np.eye(G)}
        if self.pairs:
            a, b = np.array(self.pairs).T
            Js = np.zeros((len(a), G))
            Js[np.arange(len(a)), a] = 1.0
            Js[np.arange(len(a)), b] = -1.0
            out.update(pair=w / SYMMETRY_SIGMA * Js, a=a, b=b)
        if self.pose_start is not None:
            out["pose"] = w / POSE_SIGMA * np.eye(3 * len(self.pose_start))
        return out

    def rows(self, ls: np.ndarray, vd: np.ndarray, v: np.ndarray | None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The prior rows, pixels: ``(q (k,), ∂q/∂ls (k, G), ∂q/∂vd (k, 3D), ∂q/∂v (k, 3))``
        at group log-scales ``ls`` (G,), dof exp-maps ``vd`` (D, 3) and viewpoint ``v`` (3,)
        (None when there is no view term). Every row is linear in its variables: the
        Jacobians are :meth:`jacobians`' constants."""
        return (self.values(ls, vd, v), *self.jacobians(len(vd), v is not None))

    def values(self, ls: np.ndarray, vd: np.ndarray, v: np.ndarray | None) -> np.ndarray:
        """``q (k,)`` of :meth:`rows` alone (the inner loop's: the Jacobians are constant)."""
        w, G, P = self.sigma_px, len(self.groups), len(self.pairs)
        D3 = 3 * len(vd) if self.pose_start is not None else 0
        view = self.view is not None and v is not None
        q = np.empty(G + P + D3 + (3 if view else 0))
        if G:
            q[:G] = w * ls / SCALE_SIGMA
            if P:
                a, b = self._jacobians["a"], self._jacobians["b"]
                q[G:G + P] = w * (ls[a] - ls[b]) / SYMMETRY_SIGMA
        if D3:
            q[G + P:G + P + D3] = w * (vd - self.pose_start).ravel() / POSE_SIGMA
        if view:
            q[G + P + D3:] = w * (v - self.view) / self.view_sigma
        return q

    def jacobians(self, n_dofs: int, view: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(∂q/∂ls (k, G), ∂q/∂vd (k, 3D), ∂q/∂v (k, 3))`` of :meth:`rows` for ``n_dofs``
        dofs, with the view rows when ``view`` (and a hint): constant, built once each."""
        key = (n_dofs, bool(view))
        out = self._by_size.get(key)
        if out is None:
            out = self._by_size[key] = self._build_jacobians(n_dofs, view)
        return out

    @cached_property
    def _by_size(self) -> dict[tuple[int, bool], tuple[np.ndarray, np.ndarray, np.ndarray]]:
        return {}

    def _build_jacobians(self, D: int, view: bool
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        G = len(self.groups)
        blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        w = self.sigma_px
        if G:
            jac = self._jacobians
            blocks.append((jac["scale"], np.zeros((G, 3 * D)), np.zeros((G, 3))))
            if self.pairs:
                blocks.append((jac["pair"], np.zeros((len(jac["a"]), 3 * D)),
                               np.zeros((len(jac["a"]), 3))))
        if self.pose_start is not None and D:
            blocks.append((np.zeros((3 * D, G)), self._jacobians["pose"], np.zeros((3 * D, 3))))
        if self.view is not None and view:
            blocks.append((np.zeros((3, G)), np.zeros((3, 3 * D)),
                           w / self.view_sigma * np.eye(3)))
        if not blocks:
            return np.zeros((0, G)), np.zeros((0, 3 * D)), np.zeros((0, 3))
        return tuple(np.concatenate(parts) for parts in zip(*blocks, strict=True))  # type: ignore[return-value]
