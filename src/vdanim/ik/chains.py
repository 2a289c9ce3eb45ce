"""Damped least squares IK on simple kinematic chains, several at once (the module doc of
:mod:`vdanim.ik` has the formulas): :class:`ChainSet` precomputed once for a set of chains and
solved for any pose and goals, :class:`IKResult`, :func:`validate_chain`, and the one-call
:func:`solve_chain` / :func:`solve_chains`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from vdanim.errors import InputError, as_int, as_number, as_points
from vdanim.ik.bone import point_bone
from vdanim.ik.common import SOLVE_OPTIONS, ChainSpec, IKResult, check_ik_options, skeleton_of
from vdanim.ik.dls import dls_step
from vdanim.ik.jacobian import PositionJacobian
from vdanim.ik.limits import JointLimits
from vdanim.kinematics import ancestors
from vdanim.pose import Pose, check_pose
from vdanim.rotations import (
    SKEW_BASIS,
    expmap_and_left_jacobian_unchecked,
    expmap_one,
    expmap_to_matrix_unchecked,
    matrix_to_expmap_one,
    reparametrize,
)
from vdanim.skeleton import Skeleton
from vdanim.tolerances import tol as _tol

__all__ = ["IKResult", "ChainSet", "validate_chain", "solve_chain", "solve_chains"]

_EYE4 = np.eye(4)


# -- chains --------------------------------------------------------------------------------

def validate_chain(skeleton: Skeleton, chain: ChainSpec) -> np.ndarray:
    """Joint indices (k+1,) of ``chain`` (names or indices, chain root first, effector last),
    or :class:`InputError` naming the joints when it is not a parent→child run of ≥ 2 joints.
    """
    if isinstance(chain, str | bytes) or not isinstance(chain, Sequence | np.ndarray):
        raise InputError(
            f"a chain must be a list of joint names from chain root to end effector, got "
            f"{chain!r}"
        )
    idx = [skeleton.index(j) for j in chain]
    if len(idx) < 2:
        raise InputError(
            f"chain {list(chain)!r} has {len(idx)} joint(s); it needs a chain root and an end "
            "effector (at least 2 joints, each the parent of the next)"
        )
    names = skeleton.names
    for a, b in zip(idx[:-1], idx[1:], strict=True):
        p = int(skeleton.parents[b])
        if p != a:
            parent = "it is the root" if p < 0 else f"its parent is {names[p]!r}"
            raise InputError(
                f"chain {[names[i] for i in idx]}: {names[a]!r} is not the parent of "
                f"{names[b]!r} ({parent}); a chain must be a run of joints, each the parent "
                "of the next, from chain root to end effector"
            )
    return np.asarray(idx, dtype=np.int64)


@dataclass(eq=False)
class ChainSet:
    """Precomputed data for solving a fixed set of chains (build once, solve many times).

    Build with :meth:`build`. ``chains`` (list of (kᵢ+1,) int arrays), ``effectors`` (G,),
    ``dofs`` (D,) the union of rotating joints in topological order, ``dep`` (G, D) bool
    whether dof d moves effector g, ``reach`` (G,) and ``r_min`` (G,) the chains' shells.
    """

    skeleton: Skeleton
    chains: list[np.ndarray]
    effectors: np.ndarray
    dofs: np.ndarray
    dep: np.ndarray
    reach: np.ndarray
    r_min: np.ndarray
    _nodes: np.ndarray = field(repr=False)
    _node_parent: list[int] = field(repr=False)
    _node_dof: list[int] = field(repr=False)
    _eff_node: np.ndarray = field(repr=False)
    _dof_node: np.ndarray = field(repr=False)
    _anc: np.ndarray = field(repr=False)
    _anc_parent: list[int] = field(repr=False)
    _top_base: list[int] = field(repr=False)
    _nondof: np.ndarray = field(repr=False)
    _fixed: np.ndarray = field(repr=False)
    _chain_root: np.ndarray = field(repr=False)
    _all_dep: bool = field(repr=False)

    @classmethod
    def build(cls, skeleton: Skeleton, chains: Sequence[ChainSpec]) -> ChainSet:
        """Validate ``chains`` (lists of joint names/indices) and precompute their solve."""
        skel = skeleton.skeleton if hasattr(skeleton, "skeleton") else skeleton
        if not isinstance(skel, Skeleton):
            raise InputError(f"expected a Skeleton or a character with .skeleton, got "
                             f"{type(skeleton).__name__}")
        if isinstance(chains, str | bytes) or not isinstance(chains, Sequence | np.ndarray):
            raise InputError(f"chains must be a list of chains (each a list of joint names "
                             f"from chain root to end effector), got {chains!r}")
        chain_list = list(chains)
        if not chain_list:
            raise InputError("no chains given; pass at least one chain of joint names")
        idx = [validate_chain(skel, c) for c in chain_list]
        parents = skel.parents
        effectors = np.array([c[-1] for c in idx], dtype=np.int64)
        if len(set(effectors.tolist())) != len(effectors):
            dup = [skel.names[e] for e in effectors if (effectors == e).sum() > 1]
            raise InputError(f"two chains end at the same effector {dup[0]!r}; give each "
                             "effector one chain (one goal)")
        dofs = np.array(sorted({int(j) for c in idx for j in c[:-1]}), dtype=np.int64)
        anc_sets = [set(ancestors(parents, int(e))) for e in effectors]
        dep = np.array([[int(d) in a for d in dofs] for a in anc_sets], dtype=bool)
        # nodes: every joint on a path from a dof down to an effector it moves
        nodes: set[int] = set()
        for e, a in zip(effectors, anc_sets, strict=True):
            nodes.add(int(e))
            moving = [d for d in dofs if int(d) in a]
            if moving:
                top = min(moving)
                j = int(e)
                while j != top:
                    j = int(parents[j])
                    nodes.add(j)
        nodes_arr = np.array(sorted(nodes), dtype=np.int64)
        pos = {int(n): k for k, n in enumerate(nodes_arr)}
        node_parent = [pos.get(int(parents[n]), -1) for n in nodes_arr]
        dof_pos = {int(d): k for k, d in enumerate(dofs)}
        node_dof = [dof_pos.get(int(n), -1) for n in nodes_arr]
        # fixed ancestors of the top nodes: their world transforms are computed once per solve
        tops = [int(n) for n, p in zip(nodes_arr, node_parent, strict=True) if p < 0]
        anc: set[int] = set()
        for t in tops:
            anc.update(ancestors(parents, t))
        anc_arr = np.array(sorted(anc), dtype=np.int64)
        apos = {int(a): k for k, a in enumerate(anc_arr)}
        anc_parent = [apos.get(int(parents[a]), -1) for a in anc_arr]
        # per node: index of its fixed parent in anc, −1 for the skeleton root, −2 when the
        # parent is itself a node
        top_base = [-2 if p >= 0 else (apos[int(parents[n])] if parents[n] >= 0 else -1)
                    for n, p in zip(nodes_arr, node_parent, strict=True)]
        nondof = np.array([k for k, d in enumerate(node_dof) if d < 0], dtype=np.int64)
        fixed = np.concatenate([anc_arr, nodes_arr[nondof]]).astype(np.int64)
        seg = np.linalg.norm(skel.rest_local[:, :3, 3], axis=1)
        reach = np.array([seg[c[1:]].sum() for c in idx])
        r_min = np.array([max(0.0, 2 * seg[c[1:]].max() - seg[c[1:]].sum()) for c in idx])
        for a in (*idx, effectors, dofs, dep, reach, r_min):
            a.setflags(write=False)
        return cls(
            skel, idx, effectors, dofs, dep, reach, r_min,
            nodes_arr, node_parent, node_dof,
            np.array([pos[int(e)] for e in effectors], dtype=np.int64),
            np.array([pos[int(d)] for d in dofs], dtype=np.int64),
            anc_arr, anc_parent, top_base, nondof, fixed,
            np.array([c[0] for c in idx], dtype=np.int64),
            bool(dep.all()),
        )

    @property
    def n_goals(self) -> int:
        return int(self.effectors.shape[0])

    def reach_at(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """(reach (G,), r_min (G,)) metres, the chains' shells with the bone lengths of
        ``pose`` (its bone scales; ``reach`` and ``r_min`` themselves without scales)."""
        if pose.scales is None:
            return self.reach, self.r_min
        seg = np.linalg.norm(self.skeleton.rest_local[:, :3, 3], axis=1) * pose.scales
        reach = np.array([seg[c[1:]].sum() for c in self.chains])
        r_min = np.array([max(0.0, 2 * seg[c[1:]].max() - seg[c[1:]].sum())
                          for c in self.chains])
        return reach, r_min

    # -- per-solve set-up ------------------------------------------------------------------
    def _prepare(self, pose: Pose) -> tuple[list, np.ndarray, np.ndarray]:
        """For one solve: the fixed parent transform (4, 4) of each top node (None for the
        others), the nodes' local transforms (N, 4, 4) with the non-dof rotations applied,
        and the dofs' rest rotations (D, 3, 3) that their exp-maps multiply."""
        RL = self.skeleton.rest_local
        if pose.scales is not None:  # the bones' offsets stretched by the pose's scales
            RL = RL.copy()
            RL[:, :3, 3] *= pose.scales[:, None]
        v = pose.rotations
        na = len(self._anc)
        Rf = expmap_to_matrix_unchecked(v[self._fixed])   # a checked Pose's
        # world transforms of the fixed ancestors, root first
        A = RL[self._anc]
        A[:, :3, :3] = A[:, :3, :3] @ Rf[:na]
        anc: list[np.ndarray] = []
        for k, p in enumerate(self._anc_parent):
            if p < 0:  # the skeleton root: W₀ = Trans(root) · Rot_rest₀ · Rot(v₀)
                A[k, :3, 3] = pose.root
                anc.append(A[k])
            else:
                anc.append(anc[p] @ A[k])
        L = RL[self._nodes]
        if len(self._nondof):
            L[self._nondof, :3, :3] = L[self._nondof, :3, :3] @ Rf[na:]
        if self._nodes[0] == 0:
            L[0, :3, 3] = pose.root
        base = [None if b == -2 else (_EYE4 if b < 0 else anc[b]) for b in self._top_base]
        return base, L, RL[self.dofs, :3, :3]

    def _evaluator(self, pose: Pose, t: np.ndarray, proj: np.ndarray | None,
                   sw: np.ndarray | None):
        """The per-iteration function of one solve: exp-maps of the dofs (D, 3) → effectors,
        residuals, errors, cost, Jacobian, dof origins and G·J_l (see ``evaluate``)."""
        G, D = self.n_goals, len(self.dofs)
        base, L4, rest_R = self._prepare(pose)
        # rest rotations of the dofs that are the identity (the mannequin's) cost nothing
        if self._identity_rest:
            rest_R = None
        node_parent = self._node_parent
        N = len(self._nodes)
        eff_node, dof_node = self._eff_node, self._dof_node
        dof_parent = [node_parent[k] for k in dof_node.tolist()]
        dof_base = [base[k] for k in dof_node.tolist()]
        dep4 = None if self._all_dep else self.dep[:, :, None, None]

        def evaluate(vd: np.ndarray) -> tuple:
            """FK of the chain nodes only; the effectors (G, 3), their residuals (G, 3) and
            errors (G,), the cost, the stacked Jacobian (3G, 3D), the dofs' world origins
            (D, 3) and G·J_l (D, 3, 3)."""
            Rd, Jl = expmap_and_left_jacobian_unchecked(vd)
            L4[dof_node, :3, :3] = Rd if rest_R is None else rest_R @ Rd
            W: list = [None] * N
            for k in range(N):  # W[k] = W[parent] @ L[k], one 4×4 product per joint
                pk = node_parent[k]
                W[k] = (base[k] if pk < 0 else W[pk]) @ L4[k]
            Ws = np.array(W)                                       # (N, 4, 4)
            P = Ws[eff_node, :3, 3]                                # (G, 3)
            O = Ws[dof_node, :3, 3]                                # (D, 3)
            # the frame each dof's rotation is expressed in: G = W[parent] · R_rest
            Wp = np.array([dof_base[i] if pk < 0 else W[pk] for i, pk in
                           enumerate(dof_parent)])[:, :3, :3]
            M = Wp @ (Jl if rest_R is None else rest_R @ Jl)       # (D, 3, 3) G J_l(v)
            # ∂p/∂vᵢ = −[p − oᵢ]× G J_l(vᵢ) = [oᵢ − p]× M
            Kr = ((O[None, :, :] - P[:, None, :]).reshape(-1, 3) @ SKEW_BASIS).reshape(
                G, D, 3, 3)
            C = Kr @ M
            if dep4 is not None:
                C = C * dep4
            Jac = C.transpose(0, 2, 1, 3).reshape(3 * G, 3 * D)
            e = t - P
            if proj is not None:
                e = np.einsum("gij,gj->gi", proj, e)
                Jac = np.einsum("gij,gjk->gik", proj, Jac.reshape(G, 3, 3 * D)).reshape(
                    3 * G, 3 * D)
            e2 = np.einsum("ij,ij->i", e, e)
            cost = float(e2.sum() if sw is None else np.dot(sw * sw, (e * e).ravel()))
            return P, e, np.sqrt(e2), cost, Jac, O, M

        return evaluate

    def jacobian(self, pose: Pose) -> np.ndarray:
        """The stacked analytic Jacobian (3G, 3D) of the effector positions with respect to
        the dofs' exp-maps at ``pose``: rows goal-major (x, y, z per goal), columns dof-major
        in the order of ``dofs``. Block (g, i) is −[p_g − oᵢ]× G J_l(vᵢ), zero when dof i
        does not move effector g."""
        check_pose(pose, self.skeleton)
        ev = self._evaluator(pose, np.zeros((self.n_goals, 3)), None, None)
        return ev(pose.rotations[self.dofs].copy())[4]

    def effector_positions(self, pose: Pose) -> np.ndarray:
        """(G, 3) world positions of the effectors at ``pose`` (the forward kinematics of
        the effectors' ancestors only)."""
        check_pose(pose, self.skeleton)
        return self._effector_fk.positions(pose.root, pose.rotations, pose.scales)

    @cached_property
    def _identity_rest(self) -> bool:
        """Whether every dof's rest rotation is the identity (bone scales leave them be)."""
        R = self.skeleton.rest_local[self.dofs, :3, :3]
        return bool(np.array_equal(R, np.broadcast_to(np.eye(3), R.shape)))

    @cached_property
    def _effector_fk(self) -> PositionJacobian:
        return PositionJacobian.build(self.skeleton, self.effectors, [])

    # -- the solve -------------------------------------------------------------------------
    def solve(
        self,
        pose: Pose,
        targets: np.ndarray,
        *,
        directions: np.ndarray | None = None,
        weights: np.ndarray | None = None,
        limits: JointLimits | None = None,
        tol: float = 1e-6,
        max_iter: int = 100,
        damping: float = 0.1,
        max_step: float = 0.5,
        clamp: float = 0.5,
    ) -> IKResult:
        """Move the chains' effectors to ``targets`` (G, 3), world metres, from ``pose``.

        directions: optional (G, 3) — goal g is then the line through targets[g] along
            directions[g] (normalised here); a zero row keeps goal g a point.
        weights: optional (G,) positive importance of each goal in the stacked solve.
        limits: optional :class:`JointLimits` for the rotating joints (or a dict for
            :meth:`JointLimits.from_dict`).
        tol: metres (> 0); a goal is met when its error is below it.
        max_iter: iteration limit (≥ 1).
        damping: λ_max and the filtering threshold ε as a fraction of the largest reach
            (metres per radian, like the singular values of J).
        max_step: radians, the largest change of any joint's exp-map in one step.
        clamp: the largest error per goal in one step, as a fraction of the chain's reach.

        The solver stops when every goal is met, when steps no longer decrease the error
        (an unreachable goal, or a limit), or at ``max_iter``.
        """
        skel = self.skeleton
        check_pose(pose, skel)
        tol = as_number("tol", tol, positive=True)
        max_iter = as_int("max_iter", max_iter, minimum=1)
        damping = as_number("damping", damping, nonnegative=True)
        max_step = as_number("max_step", max_step, positive=True)
        clamp = as_number("clamp", clamp, positive=True)
        if isinstance(limits, Mapping):
            limits = JointLimits.from_dict(skel, limits)
        elif limits is not None and not isinstance(limits, JointLimits):
            raise InputError(f"limits must be a JointLimits, a dict for JointLimits.from_dict "
                             f"or None, got {type(limits).__name__}")
        G, D = self.n_goals, len(self.dofs)
        t = as_points("targets", targets, (G, 3)).copy()
        proj = None
        if directions is not None:
            d = as_points("directions", directions, (G, 3))
            n = np.linalg.norm(d, axis=1, keepdims=True)
            d = np.where(n > _tol.zero, d / np.where(n > _tol.zero, n, 1.0), 0.0)
            proj = np.eye(3) - d[:, :, None] * d[:, None, :]  # (G, 3, 3) I − d dᵀ
        sw = None
        if weights is not None:
            w = as_points("weights", weights, (G,))
            if np.any(w <= 0):
                raise InputError("IK goal weights must be positive")
            sw = np.repeat(np.sqrt(w), 3)
        if limits is not None and limits.n_joints != skel.n_joints:
            raise InputError(f"limits are for {limits.n_joints} joints, the skeleton has "
                             f"{skel.n_joints}")
        reach, r_min = self.reach_at(pose)
        if limits is None and self._one_bone:
            return self._point_bone(pose, t, None if proj is None else d[0], proj, tol, reach,
                                    r_min)
        scale = float(max(reach.max(initial=0.0), _tol.zero))
        lam_max = damping * scale
        clamp_len = np.maximum(clamp * reach, 10 * tol)
        clamp_min = float(clamp_len.min())

        evaluate = self._evaluator(pose, t, proj, sw)

        vd = pose.rotations[self.dofs].copy()
        if limits is not None:
            vd = limits.project(self.dofs, vd)
        P, e, errs, cost, Jac, O, M = evaluate(vd)
        mu2, nu = 0.0, 2.0  # Levenberg–Marquardt term λ_LM² (m²) and its growth factor
        kicked = D < 2
        it = 0
        stall = 0
        best = None
        rng = None   # the escapes' random nudges (seeded), made when first needed
        for escape in range(3):
            while it < max_iter:
                if errs.max() <= tol:
                    break
                it += 1
                # a straight chain whose goal is nearer than its reach has no descent
                # direction along itself (J's stretch singular value is 0): bend it, once
                if not kicked:
                    kicked = True
                    vd_k = self._kick(vd, P, O, M, t, errs, tol, proj, reach)
                    if vd_k is not None:
                        if limits is not None:
                            vd_k = limits.project(self.dofs, vd_k)
                        vd = vd_k
                        P, e, errs, cost, Jac, O, M = evaluate(vd)
                # clamped, weighted task-space error (Buss 2004, §7)
                b = e
                if errs.max() > clamp_min:
                    b = e * np.minimum(1.0, clamp_len / np.maximum(errs, 1e-300))[:, None]
                b = b.ravel()
                A = Jac
                if sw is not None:
                    A = A * sw[:, None]
                    b = b * sw
                # the filter's damping fades with the error (cf. Sugihara 2011, λ² ∝ ‖e‖²), so
                # that the last steps toward a reachable goal are Gauss–Newton (quadratic)
                lam_f = lam_max * min(1.0, np.sqrt(cost) / lam_max) if lam_max > 0 else 0.0
                step = dls_step(A, b, lam_f, mu2, vd, self.dofs, limits)
                big = float(np.einsum("ij,ij->i", step, step).max())
                if big > max_step * max_step:
                    step *= max_step / np.sqrt(big)
                cand = vd + step
                if float(np.einsum("ij,ij->i", cand, cand).max()) > np.pi ** 2:
                    cand = reparametrize(cand)
                if limits is not None:
                    cand = limits.project(self.dofs, cand)
                res = evaluate(cand)
                if res[3] < cost:
                    # gain ratio ρ = actual / predicted decrease of ‖e‖² (Nielsen 1999's update
                    # of the Levenberg–Marquardt term: shrink it when the model predicts well)
                    Ad = A @ step.ravel()
                    ew = e.ravel() if sw is None else e.ravel() * sw
                    pred = float(2.0 * ew @ Ad - Ad @ Ad)
                    rho = (cost - res[3]) / pred if pred > 0 else 1.0
                    mu2 *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                    nu = 2.0
                    # stalled: the error no longer decreases measurably (unreachable goal, limit)
                    stall = stall + 1 if np.sqrt(cost) - np.sqrt(res[3]) < 1e-2 * tol else 0
                    vd = cand
                    P, e, errs, cost, Jac, O, M = res
                    if stall >= 2:
                        break
                else:
                    mu2 = max(nu * mu2, lam_max ** 2 if lam_max > 0 else _tol.zero)
                    nu *= 2.0
                    if mu2 > (1e4 * scale) ** 2:
                        break  # no step decreases the error: a (local) minimum
            if best is None or cost < best[0]:
                best = (cost, vd, P, O, errs)
            if errs.max() <= tol or it >= max_iter or escape == 2 or G > 1:
                break
            # one chain stuck short of a goal within its reach: a saddle (e.g. the effector at
            # the point of its sphere farthest along a goal line, where J e = 0) or a local
            # minimum. Nudge its joints by 0.1 rad in a fixed pseudo-random direction and go
            # on (twice at most, keeping the best). Stacked solves are not nudged: there a
            # stationary point is usually the compromise between goals that the user asked for.
            bad = (errs > tol) & self._reachable(O, t, tol, proj, reach, r_min)
            if not bad.any():
                break
            nudge = np.zeros(D, dtype=bool)
            for g in np.flatnonzero(bad):
                nudge |= np.isin(self.dofs, self.chains[g][:-1])
            if rng is None:
                rng = np.random.default_rng(0)
            vd = vd + 0.1 * nudge[:, None] * rng.normal(size=(D, 3))
            if limits is not None:
                vd = limits.project(self.dofs, vd)
            P, e, errs, cost, Jac, O, M = evaluate(vd)
            mu2, nu, stall = 0.0, 2.0, 0
        cost, vd, P, O, errs = best
        v = pose.rotations.copy()
        v[self.dofs] = vd
        scales = None if pose.scales is None else pose.scales.copy()
        return self._result(Pose._trusted(pose.root.copy(), v, scales), P, O, t, errs, it, tol,
                            proj, reach, r_min)

    @cached_property
    def _one_bone(self) -> bool:
        """One chain of one bone: its rotating joint and, as its child, the effector."""
        return (self.n_goals == 1 and len(self.dofs) == 1 and len(self._nodes) == 2
                and self._node_parent[int(self._eff_node[0])] == int(self._dof_node[0]))

    def _point_bone(self, pose: Pose, t: np.ndarray, d: np.ndarray | None,
                    proj: np.ndarray | None, tol: float, reach: np.ndarray,
                    r_min: np.ndarray) -> IKResult:
        """:meth:`solve` for one bone without limits, in closed form (:func:`point_bone`):
        where the damped least squares iterations converge; ``d`` (3,) the line goal's unit
        direction (zeros or None: a point goal), ``proj`` its I − d dᵀ (a line beyond the
        bone's length: the error is the line's distance from the sphere)."""
        base, L4, _ = self._prepare(pose)
        dn, en = int(self._dof_node[0]), int(self._eff_node[0])
        j = int(self.dofs[0])
        F = base[dn] @ L4[dn]                   # the joint's frame before its own rotation
        o, G = F[:3, 3], F[:3, :3]
        off = L4[en, :3, 3]                     # the effector's offset in the joint's frame
        Rv, P = point_bone(o, G, expmap_one(pose.rotations[j]), off, t[0], d)
        v = pose.rotations.copy()
        v[j] = matrix_to_expmap_one(Rv)
        P = P[None]
        e = t - P
        if proj is not None:
            e = np.einsum("gij,gj->gi", proj, e)
        errs = np.sqrt(np.einsum("ij,ij->i", e, e))
        scales = None if pose.scales is None else pose.scales.copy()
        return self._result(Pose._trusted(pose.root.copy(), v, scales), P, o[None], t, errs, 1,
                            tol, proj, reach, r_min)

    def _kick(self, vd: np.ndarray, P: np.ndarray, O: np.ndarray, M: np.ndarray,
              t: np.ndarray, errs: np.ndarray, tol: float,
              proj: np.ndarray | None, reach: np.ndarray) -> np.ndarray | None:
        """Bend straight chains whose goal lies inside their reach, or None if there is none.

        At full extension J has no column that shortens the chain (its stretch singular
        value is 0), so J e = 0 for a goal along the arm and no DLS step can start bending
        it. Each inner rotating joint is turned by 0.2 rad about the axis perpendicular to
        the arm and to the goal's offset (any perpendicular when the goal is on the arm).
        """
        out = None
        dpos = {int(d): k for k, d in enumerate(self.dofs)}
        for g, c in enumerate(self.chains):
            if len(c) < 3 or errs[g] <= tol:
                continue
            o = O[dpos[int(c[0])]]
            arm = P[g] - o
            length = float(np.linalg.norm(arm))
            if length < reach[g] * (1 - 1e-9) or length <= _tol.zero:
                continue  # not straight
            a = arm / length
            off = t[g] - o
            if proj is not None:  # nearest point of the goal line to the effector
                off = P[g] + proj[g] @ (t[g] - P[g]) - o
            if float(np.linalg.norm(off)) >= reach[g] - tol:
                continue  # goal beyond reach: straight is right
            perp = np.cross(a, off - (off @ a) * a)
            if np.linalg.norm(perp) < 1e-6 * max(length, 1.0):
                perp = np.cross(a, [1.0, 0.0, 0.0])
                if np.linalg.norm(perp) < 0.1:
                    perp = np.cross(a, [0.0, 0.0, 1.0])
            perp = perp / np.linalg.norm(perp)
            if out is None:
                out = vd.copy()
            for j in c[1:-1]:
                k = dpos[int(j)]
                # world angular velocity ω = G J_l(v) dv  ⇒  dv = (G J_l)⁻¹ ω
                out[k] = out[k] + 0.2 * np.linalg.solve(M[k], perp)
        return out

    def _reachable(self, O: np.ndarray, t: np.ndarray, tol: float,
                   proj: np.ndarray | None, reach: np.ndarray, r_min: np.ndarray
                   ) -> np.ndarray:
        """(G,) bool: each goal within its chain's spherical shell of reach from the chain
        root's current origin (a line goal: the line passes within reach)."""
        origins = O[np.searchsorted(self.dofs, self._chain_root)]
        if proj is None:
            dist = np.linalg.norm(t - origins, axis=1)
            return (dist <= reach + tol) & (dist >= r_min - tol)
        dperp = np.linalg.norm(np.einsum("gij,gj->gi", proj, t - origins), axis=1)
        return dperp <= reach + tol

    def _result(self, pose, P, O, t, errs, it, tol, proj, reach, r_min) -> IKResult:
        reachable = self._reachable(O, t, tol, proj, reach, r_min)
        for a in (errs, P, t, reachable):
            a.setflags(write=False)
        return IKResult(
            pose=pose, errors=errs, effectors=self.effectors, positions=P,
            targets=t, iterations=int(it), converged=bool(errs.max() <= tol),
            reachable=reachable, reach=reach,
        )


def solve_chain(
    skeleton: Skeleton | Any,
    pose: Pose | None,
    chain: ChainSpec,
    target: np.ndarray,
    **options: Any,
) -> IKResult:
    """Move the end effector of one ``chain`` (joint names/indices, chain root first) to
    ``target`` (3,), world metres, starting from ``pose`` (rest pose if None).

    Options as in :meth:`ChainSet.solve` (``limits``, ``tol``, ``max_iter``, ``damping``,
    ``max_step``, ``clamp``, ``directions``).
    """
    skel = skeleton_of(skeleton)
    pose = Pose.rest(skel) if pose is None else pose
    check_ik_options(options, SOLVE_OPTIONS | {"direction"})
    cs = ChainSet.build(skel, [chain])
    d = options.pop("direction", None)
    if d is not None:
        options["directions"] = as_points("direction", d, (3,))[None]
    return cs.solve(pose, as_points("target", target, (3,))[None], **options)


def solve_chains(
    skeleton: Skeleton | Any,
    pose: Pose | None,
    chains: Sequence[ChainSpec],
    targets: np.ndarray,
    **options: Any,
) -> IKResult:
    """Several chains reaching several goals at once, by one stacked solve ([BMW87]).

    chains: list of G chains (each a list of joint names/indices); targets: (G, 3) metres.
    The chains may share joints or hang below one another; each joint's columns are filled
    for every goal it moves. Options as in :meth:`ChainSet.solve` (``weights`` too).
    """
    skel = skeleton_of(skeleton)
    pose = Pose.rest(skel) if pose is None else pose
    check_ik_options(options, SOLVE_OPTIONS)
    return ChainSet.build(skel, chains).solve(pose, targets, **options)
