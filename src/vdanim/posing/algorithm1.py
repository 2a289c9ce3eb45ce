"""Algorithm 1 (paper §4.3.1): pose a skeleton so that its joints, seen through a recovered
camera, land on the joints marked on a sketch.

Marks are ``{joint name: (x, y)}`` in pixels (x right, y down, origin top-left). For each
simple kinematic chain (see :mod:`vdanim.ik`; the chains of :mod:`vdanim.posing.chains`), the
end effector's mark is back-projected through the camera into a ray (Eq. 3); the goal is the
point of that ray nearest the effector's current position (Eq. 4, ``camera.closest_on_ray``),
and IK moves the chain toward it. Two ways of repeating this are offered (``goal=``):

- ``"nearest"`` — the paper as written: take the goal once, run IK to it, and repeat
  back-project-and-reach until the effector projects onto its mark or stops improving
  (the effector reaches the goal, but the nearest point of the ray moves with it).
- ``"ray"`` (default) — Eq. 4 at every IK iteration: the IK error is the effector's offset
  to the nearest point of its ray, (I − d dᵀ)(o − p), so one solve lands on the ray. It is
  the limit of the rounds above and much faster where a bone lies nearly in the image plane,
  where the ray grazes the sphere the effector can reach and the rounds crawl.

The camera may be any of the four models: for the affine ones every ray is parallel to the
viewing direction, which changes nothing here.

Chains that share rotating joints (:func:`~vdanim.posing.chains.chain_groups`) are solved
together by one stacked solve ([BMW87]); every other chain is posed alone, exactly as in the
paper. Groups are posed from the root outward, and a later group never moves an earlier
group's effectors. With ``simultaneous=True`` all chains then form one stacked solve,
warm-started from that pose.

:func:`pose_chain` re-runs one chain, :func:`tweak_joint` drags one joint (to a 3D point or a
pixel) through IK by hand.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from vdanim.errors import InputError, as_flag, as_int, as_number, as_points
from vdanim.ik import (
    ChainSet,
    IKResult,
    JointLimits,
    check_ik_options,
    point_bone,
    skeleton_of,
    validate_chain,
)
from vdanim.kinematics import ancestors, forward_kinematics
from vdanim.pose import Pose, check_pose
from vdanim.posing._inputs import check_camera, joint_marks
from vdanim.posing.chains import ChainPlan, chain_groups, decompose_chains, explicit_plan
from vdanim.rotations import expmap_one, matrix_to_expmap_one
from vdanim.skeleton import Skeleton

__all__ = ["PoseResult", "pose_to_sketch", "pose_chain", "tweak_joint", "unreachable_effectors"]

_GOALS = ("nearest", "ray")
_EYE4 = np.eye(4)
#: the IK options pose_to_sketch passes on (limits, goals and directions are its own)
_POSING_IK_OPTIONS = frozenset({"tol", "max_iter", "damping", "max_step", "clamp"})


@dataclass(frozen=True, eq=False)
class PoseResult:
    """What view-dependent posing returns.

    pose: the :class:`~vdanim.pose.Pose`.
    residuals: {joint name: pixels} — distance between each marked joint's mark and its
        projection through the camera, every marked joint (fixed ones included).
    chains: the chains posed, in order; fixed: the marked joints no chain moved.
    converged: every chain's effector projects within ``pixel_tol`` of its mark.
    rounds: back-project-and-reach rounds, summed over chains (Algorithm 1's repeat loop).
    iterations: IK iterations, summed.
    unreachable: effectors whose back-projected ray passes beyond their chain's reach (the
        chain then points at the ray as nearly as it can; the residual says by how much).
    """

    pose: Pose
    residuals: dict[str, float]
    chains: tuple[tuple[str, ...], ...]
    fixed: tuple[str, ...]
    converged: bool
    rounds: int
    iterations: int
    unreachable: tuple[str, ...] = ()

    @property
    def max_residual(self) -> float:
        """Largest residual, pixels."""
        return max(self.residuals.values(), default=0.0)

    @property
    def rms(self) -> float:
        """RMS of the residuals, pixels."""
        r = np.array(list(self.residuals.values()))
        return float(np.sqrt(np.mean(r * r))) if r.size else 0.0


def _residuals(skel: Skeleton, camera: Any, positions: np.ndarray,
               marks: dict[int, np.ndarray]) -> dict:
    """{joint name: pixels} of every marked joint, the joints at ``positions`` (J, 3)."""
    idx = np.array(sorted(marks), dtype=np.int64)
    X = positions[idx]
    x = np.asarray(camera.project(X)).reshape(-1, 2)
    m = np.array([marks[i] for i in idx])
    d = np.linalg.norm(x - m, axis=1)
    return {skel.names[i]: float(r) for i, r in zip(idx, d, strict=True)}


def _pixel_error(camera: Any, X: np.ndarray, m: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.asarray(camera.project(X)).reshape(-1, 2) - m, axis=1)


def _solve_rounds(
    cs: ChainSet,
    camera: Any,
    pose: Pose,
    m: np.ndarray,
    X0: np.ndarray,
    *,
    goal: str,
    pixel_tol: float,
    max_rounds: int,
    ik: dict[str, Any],
    rays: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[Pose, np.ndarray, int, int]:
    """Algorithm 1, steps 3–4, for the chains of ``cs`` (one, or several stacked) whose
    effectors have marks ``m`` (G, 2) and current positions ``X0`` (G, 3).

    goal="nearest": the goal is the point of each back-projected ray nearest the current
    effector (Eq. 4); IK reaches for it; repeated while the pixel error decreases.
    goal="ray": Eq. 4 re-applied at every IK iteration — the IK error is the distance from
    the effector to its ray, so one solve lands on the ray.
    rays: the marks' back-projected rays (origins, directions) when the caller has them.
    Returns the pose, the effectors' pixel errors (G,), rounds and IK iterations.
    """
    err = _pixel_error(camera, X0, m)
    X = X0
    rounds = iters = 0
    if goal == "ray" and err.max() > pixel_tol:
        origins, dirs = camera.ray(m) if rays is None else rays
        res: IKResult = cs.solve(pose, origins, directions=dirs, **ik)
        new_err = _pixel_error(camera, res.positions, m)
        if new_err.max() <= err.max():
            pose, err = res.pose, new_err
        return pose, err, 1, res.iterations
    while rounds < max_rounds and err.max() > pixel_tol:
        rounds += 1
        target = np.asarray(camera.closest_on_ray(m, X)).reshape(-1, 3)
        res = cs.solve(pose, target, **ik)
        iters += res.iterations
        new_err = _pixel_error(camera, res.positions, m)
        if new_err.max() > err.max() * (1.0 - 1e-3):
            if new_err.max() <= err.max():
                pose, err = res.pose, new_err
            break  # stopped improving
        pose, X, err = res.pose, res.positions, new_err
    return pose, err, rounds, iters


#: the chain groups and their solvers of recent calls, by skeleton and chains (pose_to_sketch
#: runs again and again for one sketch: the joint fit's rounds, a mark dragged in the editor);
#: a ChainSet is immutable, so threads may share one (the editor builds a shot in the
#: background while a request poses); the lock guards the dict
_SOLVERS: dict[tuple[int, tuple[tuple[int, ...], ...]],
               tuple[Skeleton, bytes, list[list[int]], list[ChainSet], bool]] = {}
_SOLVERS_LOCK = threading.Lock()


def _solvers(skel: Skeleton, idx_chains: list[list[int]]
             ) -> tuple[list[list[int]], list[ChainSet], bool]:
    """The groups of ``idx_chains`` solved together (:func:`chain_groups`), a ChainSet for
    each, and whether every chain is one bone none of which turns an earlier one's effector
    (:func:`_pose_bones`), built once per skeleton and chains (kept for the last 32). A
    skeleton edited in place (the editor's joint tools) misses: the key holds its bones."""
    key = (id(skel), tuple(tuple(c) for c in idx_chains))
    bones = np.asarray(skel.parents).tobytes() + np.asarray(skel.rest_local).tobytes()
    with _SOLVERS_LOCK:
        hit = _SOLVERS.get(key)
    # the entry holds skel, so its id is not reused while it is there
    if hit is not None and hit[0] is skel and hit[1] == bones:
        return hit[2], hit[3], hit[4]
    groups = [list(g) for g in chain_groups(skel, idx_chains)] if idx_chains else []
    solvers = [ChainSet.build(skel, [idx_chains[i] for i in g]) for g in groups]
    one_bone = _independent_bones(skel, [idx_chains[g[0]] for g in groups]) if all(
        len(g) == 1 for g in groups) and groups else False
    with _SOLVERS_LOCK:
        if len(_SOLVERS) >= 32:
            _SOLVERS.pop(next(iter(_SOLVERS)))
        _SOLVERS[key] = (skel, bones, groups, solvers, one_bone)
    return groups, solvers, one_bone


def _independent_bones(skel: Skeleton, chains: list[list[int]]) -> bool:
    """Whether every chain (in solving order) is one bone — its joint and, as the joint's
    child, the effector — and none turns an effector of a chain before it."""
    par = skel.parents
    if any(len(c) != 2 or int(par[c[1]]) != c[0] for c in chains):
        return False
    above: set[int] = set()   # the joints that move an earlier effector (its ancestors)
    for j, e in chains:
        if j in above:
            return False
        above.update(ancestors(par, e))
    return True


def _pose_bones(skel: Skeleton, camera: Any, pose: Pose, chains: list[list[int]],
                marks: list[np.ndarray], rays: list[tuple[np.ndarray, np.ndarray]],
                pixel_tol: float) -> tuple[Pose, int]:
    """Algorithm 1's pass when every chain is one bone (:func:`_independent_bones`): each,
    in order, turned to its ray in closed form (:func:`vdanim.ik.point_bone`, what
    :meth:`ChainSet.solve` does for one) and kept unless its pixel error grows, as
    :func:`_solve_rounds` does — with the world frames kept up to date between chains
    instead of one forward kinematics per chain. Returns the pose and the chains solved."""
    par, rest = skel.parents, skel.rest_local
    sc = pose.scales
    W = forward_kinematics(par, rest, pose.root, pose.rotations, sc)
    v = pose.rotations.copy()
    turned: set[int] = set()
    fresh: dict[int, np.ndarray] = {}

    def local(k: int, R: np.ndarray | None = None) -> np.ndarray:
        L = rest[k].copy()
        L[:3, :3] = rest[k, :3, :3] if R is None else rest[k, :3, :3] @ R
        if sc is not None:
            L[:3, 3] *= sc[k]
        if par[k] < 0:
            L[:3, 3] = pose.root
        return L

    def world(k: int) -> np.ndarray:
        if k < 0:
            return _EYE4
        if k in fresh:
            return fresh[k]
        a = k
        while a >= 0 and a not in turned:
            a = int(par[a])
        if a < 0:                       # nothing above k turned: the pass's start
            return W[k]
        fresh[k] = world(int(par[k])) @ local(k, expmap_one(v[k]))
        return fresh[k]

    solved = 0
    for (j, e), m, (ro, rd) in zip(chains, marks, rays, strict=True):
        F = world(int(par[j])) @ local(j)    # the joint's frame before its own rotation
        o, G = F[:3, 3], F[:3, :3]
        Rv = expmap_one(v[j])
        off = rest[e, :3, 3] * (1.0 if sc is None else sc[e])
        X0 = o + G @ (Rv @ off)
        err0 = float(np.linalg.norm(camera.project(X0) - m[0]))
        if not err0 > pixel_tol:
            continue
        R1, X1 = point_bone(o, G, Rv, off, ro[0], rd[0])
        solved += 1
        if float(np.linalg.norm(camera.project(X1) - m[0])) <= err0:
            v[j] = matrix_to_expmap_one(R1)
            turned.add(j)
            fresh.clear()
    return Pose._trusted(pose.root.copy(), v, None if sc is None else sc.copy()), solved


def _plan(skel: Skeleton, jm: dict[int, np.ndarray], chains: Sequence[Sequence[str | int]] | None,
          rigid: Iterable[str] | None, max_segments: int) -> ChainPlan:
    """The chains pose_to_sketch poses: the decomposition of the marked joints, the rigid
    joints counted as marked (their chains dropped), or the explicit ``chains``."""
    if chains is None:
        fixed = _rigid_joints(skel, rigid, jm)
        plan = decompose_chains(skel, [*jm, *fixed], max_segments=max_segments)
        if fixed:
            plan = replace(plan, chains=tuple(c for c in plan.chains
                                              if skel.index(c[-1]) in jm))
        return plan
    plan = explicit_plan(skel, chains, jm)
    if not plan.chains:
        raise InputError("chains=[] poses nothing; give at least one chain, or "
                         "chains=None to decompose the marked skeleton")
    return plan


def _rigid_joints(skel: Skeleton, rigid: Iterable[str] | None, jm: Mapping[int, Any]
                  ) -> list[int]:
    """Joint indices of the ``rigid`` mark names that are joints and not also joint marks."""
    if rigid is None:
        return []
    if isinstance(rigid, str | bytes):
        raise InputError(f"rigid must be a list of mark names, got the string {rigid!r}")
    names = set(skel.names)
    return [skel.index(n) for n in rigid if n in names and skel.index(n) not in jm]


def pose_to_sketch(
    character: Any,
    camera: Any,
    marks: Mapping[str, Any],
    pose: Pose | None = None,
    chains: Sequence[Sequence[str | int]] | None = None,
    *,
    rigid: Iterable[str] | None = None,
    simultaneous: bool = False,
    max_segments: int = 3,
    goal: str = "ray",
    limits: JointLimits | Mapping[str, Mapping[str, Any]] | None = None,
    pixel_tol: float = 0.01,
    max_rounds: int = 50,
    max_passes: int = 3,
    ik_options: Mapping[str, Any] | None = None,
) -> PoseResult:
    """Pose ``character`` (anything with ``.skeleton``, or a Skeleton) to the joint ``marks``
    of a sketch seen through ``camera`` (paper Algorithm 1).

    marks: {joint name: (x, y)} pixels. pose: the starting pose (default the rest pose; the
        root position is kept — the camera was recovered for it).
    chains: list of chains (joint names, chain root first, marked effector last), posed in
        the order given; None decomposes the marked skeleton (:func:`decompose_chains`).
        Chains that share rotating joints (they meet at a branch) are solved together, by one
        stacked solve; the others one at a time, as in the paper.
    rigid: names of the sketch's rigid marks (those the camera was recovered from, which have
        not moved from the rest pose, §4.2). With ``chains=None`` the decomposition treats
        the rigid joints as marked, so chains stop at them and never move them: without it, a
        chain from a hand may climb through an unmarked collar and turn the spine, pulling
        the torso off its rigid marks. Names that are not joints (mesh points) are ignored.
    simultaneous: after the chains are posed as above, solve every chain at once by one
        stacked solve ([BMW87]), warm-started from that pose, toward the points of the rays
        nearest the effectors (Eq. 4): it spreads the misfit of effectors whose rays are out
        of reach over the chains above them (from rest, a stacked solve lands some effectors
        on the far depth branch).
    max_segments: bones per chain for the decomposition (the paper advises ≤ 3).
    goal: "ray" (default) — Eq. 4 applied at every IK iteration: the goal is always the point
        of the back-projected ray nearest the effector, so IK minimises the distance to the
        ray and one solve per chain lands on it; "nearest" — Eq. 4 once per IK solve, as the
        paper describes it, re-chosen each round until the effector stops improving (slower;
        the same poses to within the tolerance where it converges).
    limits: optional :class:`~vdanim.ik.JointLimits` or a dict for
        :meth:`JointLimits.from_dict`.
    pixel_tol: pixels; a chain is done when its effector projects this close to its mark.
    max_rounds: "nearest" rounds per chain; max_passes: passes over all the chains (more than
        one only helps when explicit chains disturb one another).
    ik_options: passed to :meth:`vdanim.ik.ChainSet.solve`: tol, max_iter, damping,
        max_step, clamp (another key is an :class:`InputError`).

    Returns a :class:`PoseResult` (pose, per-mark pixel residuals, chains, …).
    """
    skel = skeleton_of(character)
    check_camera(camera)
    if goal not in _GOALS:
        raise InputError(f"unknown goal {goal!r}; use 'ray' or 'nearest' (paper Eq. 4)")
    simultaneous = as_flag("simultaneous", simultaneous)
    pixel_tol = as_number("pixel_tol", pixel_tol, positive=True)
    max_rounds = as_int("max_rounds", max_rounds, minimum=1)
    max_passes = as_int("max_passes", max_passes, minimum=1)
    jm = joint_marks(skel, marks)
    if not jm:
        raise InputError("no marks given; mark the joints to pose on the sketch")
    pose = Pose.rest(skel) if pose is None else check_pose(pose, skel).copy()
    if isinstance(limits, Mapping):
        limits = JointLimits.from_dict(skel, limits)
    elif limits is not None and not isinstance(limits, JointLimits):
        raise InputError(f"limits must be a JointLimits, a dict for JointLimits.from_dict or "
                         f"None, got {type(limits).__name__}")
    if ik_options is not None and not isinstance(ik_options, Mapping):
        raise InputError(f"ik_options must be a dict, got {type(ik_options).__name__}")
    check_ik_options(ik_options or {}, _POSING_IK_OPTIONS)
    ik = {"tol": 1e-7 * _scale(skel), "limits": limits, **dict(ik_options or {})}

    plan = _plan(skel, jm, chains, rigid, max_segments)
    idx_chains = [[skel.index(j) for j in c] for c in plan.chains]
    groups, solvers, one_bone = _solvers(skel, idx_chains)
    marks_of = [np.array([jm[idx_chains[i][-1]] for i in g]) for g in groups]
    eff = np.array([c[-1] for c in idx_chains], dtype=np.int64)
    m_eff = np.array([jm[e] for e in eff]).reshape(-1, 2)
    rounds = iters = 0
    prev = np.inf
    now = np.zeros(0)
    # the camera is fixed here: every group's rays (Eq. 3) back-projected at once
    rays_of = None
    if goal == "ray" and groups:
        o, d = camera.ray(np.concatenate(marks_of))
        cut = np.cumsum([len(m) for m in marks_of])[:-1]
        rays_of = list(zip(np.split(o, cut), np.split(d, cut), strict=True))
    X = None   # the joints at `pose` once a pass has taken them, until the pose changes
    if goal == "ray" and limits is None and one_bone:
        # every chain one bone, none turning an earlier one's effector: one pass of the
        # closed form (a second would change nothing)
        pose, n = _pose_bones(skel, camera, pose, [idx_chains[g[0]] for g in groups],
                              marks_of, rays_of, pixel_tol)
        rounds, iters = n, n
        X = skel.joint_positions(pose)
        now = _pixel_error(camera, X[eff], m_eff)
    for _ in range(max_passes if groups and X is None else 0):
        for k, (cs, m) in enumerate(zip(solvers, marks_of, strict=True)):
            X0 = cs.effector_positions(pose)
            pose, _, r, n_it = _solve_rounds(
                cs, camera, pose, m, X0, goal=goal, pixel_tol=pixel_tol,
                max_rounds=max_rounds, ik=ik, rays=None if rays_of is None else rays_of[k])
            rounds, iters = rounds + r, iters + n_it
        # later groups never move earlier effectors with the decomposition; explicit chains
        # may, and then another pass helps
        X = skel.joint_positions(pose)
        now = _pixel_error(camera, X[eff], m_eff)
        if now.max() <= pixel_tol or now.max() > prev * (1 - 1e-2):
            break
        prev = float(now.max())
    if simultaneous and len(groups) > 1:
        # one stacked solve of every chain ([BMW87]), warm-started from the sequential pose,
        # toward point goals: the points of the rays nearest the effectors (Eq. 4, taken
        # once). It spreads the misfit of effectors whose rays are out of reach over the
        # chains above them. From rest, a stacked solve moves every chain at once, ancestors
        # pulled by their descendants' goals, and lands some effectors on the far depth
        # branch; toward line goals, it slides effectors whose depth no mark fixes (Spine3,
        # turned by a 2-bone chain) along their rays to buy the chains below them a fraction
        # of a pixel. Kept when the largest effector error does not grow.
        cs = ChainSet.build(skel, idx_chains)
        pose, now, r, n_it = _solve_rounds(
            cs, camera, pose, m_eff, skel.joint_positions(pose)[eff], goal="nearest",
            pixel_tol=pixel_tol, max_rounds=1, ik=ik)
        rounds, iters = rounds + r, iters + n_it
        X = None
    if X is None:
        X = skel.joint_positions(pose)
    return PoseResult(
        pose=pose, residuals=_residuals(skel, camera, X, jm), chains=plan.chains,
        fixed=plan.fixed, converged=bool(now.max(initial=0.0) <= pixel_tol), rounds=rounds,
        iterations=iters, unreachable=unreachable_effectors(skel, camera, pose, idx_chains,
                                                            jm, positions=X),
    )


def unreachable_effectors(skel: Skeleton, camera: Any, pose: Pose,
                          chains: Sequence[Sequence[int]], jm: Mapping[int, np.ndarray],
                          positions: np.ndarray | None = None) -> tuple[str, ...]:
    """The names of the effectors whose back-projected ray passes beyond their chain's reach
    from its root (at ``pose``: the distance from the chain root to the ray against the sum of
    the chain's bone lengths, stretched by the pose's scales). chains: chains of joint
    indices, chain root first; jm: {joint index: (2,) pixel mark}, every effector's among
    them; positions: (J, 3) the joints at ``pose`` when the caller has them."""
    if not chains:
        return ()
    X = skel.joint_positions(pose) if positions is None else positions
    seg = np.linalg.norm(skel.rest_local[:, :3, 3], axis=1) * pose.scale_factors
    eff = [c[-1] for c in chains]
    o, d = camera.ray(np.array([jm[e] for e in eff]))
    roots = X[[c[0] for c in chains]]
    w = roots - o
    dist = np.linalg.norm(w - np.sum(w * d, axis=1, keepdims=True) * d, axis=1)
    reach = np.array([seg[c[1:]].sum() for c in chains])
    bad = dist > reach * (1 + 1e-9) + 1e-9
    return tuple(skel.names[e] for e, b in zip(eff, bad, strict=True) if b)


def _scale(skel: Skeleton) -> float:
    """A length scale of the skeleton (its rest bounding-box diagonal), metres."""
    X = skel.rest_positions
    return float(max(np.linalg.norm(X.max(axis=0) - X.min(axis=0)), 1e-6))


def pose_chain(
    character: Any,
    camera: Any,
    marks: Mapping[str, Any],
    chain: Sequence[str | int],
    pose: Pose | None = None,
    **options: Any,
) -> PoseResult:
    """Re-run Algorithm 1 on one ``chain`` (joint names, chain root first): back-project its
    effector's mark and reach for it, from ``pose``. Options as for :func:`pose_to_sketch`;
    the residuals cover every mark in ``marks``."""
    return pose_to_sketch(character, camera, marks, pose, [chain], **options)


def tweak_joint(
    character: Any,
    pose: Pose,
    joint: str | int,
    target: Any,
    *,
    camera: Any = None,
    chain: Sequence[str | int] | None = None,
    max_segments: int = 3,
    **ik_options: Any,
) -> IKResult:
    """Drag one joint by hand through the IK layer (the paper's interactive correction).

    target: (3,) world point, metres — or (2,) pixel with ``camera``: the goal is then its
        back-projected ray (Eq. 3), the joint moving to the ray's nearest reachable point
        (Eq. 4 at every IK iteration, as ``goal="ray"`` in :func:`pose_to_sketch`).
    chain: the chain to move (ending at ``joint``); default: up to ``max_segments`` bones
        above it, stopping below the skeleton root.
    Returns the :class:`~vdanim.ik.IKResult` (its ``pose`` is the tweaked pose).
    """
    skel = skeleton_of(character)
    check_pose(pose, skel)
    j = skel.index(joint)
    if chain is None:
        plan = decompose_chains(skel, [0, j], max_segments=max_segments)
        if not plan.chains:
            raise InputError(
                f"joint {skel.names[j]!r} cannot be moved by a chain (it is the root or fixed "
                "to it); give chain= explicitly"
            )
        chain = plan.chains[0]
    idx = validate_chain(skel, chain)
    if int(idx[-1]) != j:
        raise InputError(f"chain {list(chain)!r} must end at the tweaked joint "
                         f"{skel.names[j]!r}")
    check_ik_options(ik_options, _POSING_IK_OPTIONS | {"limits"})
    try:
        t = np.asarray(target, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"target must be a 3D point (3,) or a pixel (2,), got {target!r}") \
            from None
    ik_options.setdefault("tol", 1e-7 * _scale(skel))
    cs = ChainSet.build(skel, [idx])
    if t.shape == (2,):
        if camera is None:
            raise InputError("a pixel target (x, y) needs camera=; or give a 3D point (3,)")
        check_camera(camera)
        origin, direction = camera.ray(as_points("target", t, (2,))[None])
        return cs.solve(pose, origin, directions=direction, **ik_options)
    t = as_points("target", t, (3,))
    return cs.solve(pose, t[None], **ik_options)
