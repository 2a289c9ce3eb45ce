"""View-dependent posing (paper §4.3.1, Algorithm 1): pose a skeleton so that its joints,
seen through a recovered camera, land on the joints marked on a sketch.

Marks are ``{joint name: (x, y)}`` in pixels (x right, y down, origin top-left). For each
simple kinematic chain (see :mod:`vdanim.ik`), the end effector's mark is back-projected
through the camera into a ray (Eq. 3); the goal is the point of that ray nearest the effector's
current position (Eq. 4, ``camera.closest_on_ray``), and IK moves the chain toward it. Two
ways of repeating this are offered (``goal=``):

- ``"nearest"`` — the paper as written: take the goal once, run IK to it, and repeat
  back-project-and-reach until the effector projects onto its mark or stops improving
  (the effector reaches the goal, but the nearest point of the ray moves with it).
- ``"ray"`` (default) — Eq. 4 at every IK iteration: the IK error is the effector's offset
  to the nearest point of its ray, (I − d dᵀ)(o − p), so one solve lands on the ray. It is
  the limit of the rounds above and much faster where a bone lies nearly in the image plane,
  where the ray grazes the sphere the effector can reach and the rounds crawl.

The camera may be any of the four models: for the affine ones every ray is parallel to the
viewing direction, which changes nothing here.

Chain decomposition (``chains=None``, :func:`decompose_chains`): every marked joint except the
skeleton root becomes the end effector of one short chain (≤ ``max_segments`` bones, 3 by
default as the paper advises). Walking up from the effector, the chain takes in each parent as
a rotating joint until it has taken in a marked joint (the chain root: it turns but does not
move, so marks above it are never disturbed), or has ``max_segments`` bones, or the next joint
is the skeleton root while other marks hang from it (the root's rotation belongs to the
camera, recovered from the rigid marks), or an artificial joint. A marked joint that cannot
take in even its parent — a hip whose parent, the root, also carries the other hip and the
spine — is *fixed*: a rigid mark, placed by the camera. Chains are ordered from the root
outward (by the depth of their chain roots).

Chains that share rotating joints meet at a branch joint: e.g. the neck and both collars all
turn the marked chest joint (Spine3). Turning it for one of them would move the other two, so
such a group (:func:`chain_groups`) is solved together by one stacked solve ([BMW87]); every
other chain is posed alone, exactly as in the paper. Groups are posed from the root outward,
and a later group never moves an earlier group's effectors. With ``simultaneous=True`` all
chains then form one stacked solve, warm-started from that pose.

:func:`pose_chain` re-runs one chain, :func:`tweak_joint` drags one joint (to a 3D point or a
pixel) through IK by hand, and :func:`recover_camera_from_rigid_marks` recovers the camera
from the marks that have not moved from the rest pose (§4.2), the root among them.

:func:`fit_camera_and_pose` does §4.2 and Algorithm 1 in turn and then refines the camera and
the pose together (the paper's "refine a recovered view or pose", automatically): one
Levenberg–Marquardt solve over the camera's parameters and the chains' exp-maps on the
reprojection error of every mark, rigid and posed, and Algorithm 1 again through the refined
camera. A camera fitted to the rigid marks alone can leave limbs unable to reach their rays;
fitted with them, it cannot.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from vdanim.errors import DegenerateInputError, InputError, as_flag, as_int, as_number, as_points
from vdanim.ik import (
    ChainSet,
    IKResult,
    JointLimits,
    PositionJacobian,
    check_ik_options,
    skeleton_of,
    validate_chain,
)
from vdanim.kinematics import depths, descendants_mask
from vdanim.pose import Pose, check_pose
from vdanim.skeleton import Skeleton

__all__ = [
    "ChainPlan",
    "PoseResult",
    "RigidCameraResult",
    "decompose_chains",
    "chain_groups",
    "pose_to_sketch",
    "pose_chain",
    "tweak_joint",
    "recover_camera_from_rigid_marks",
    "CameraPoseResult",
    "fit_camera_and_pose",
]

_GOALS = ("nearest", "ray")
#: the IK options pose_to_sketch passes on (limits, goals and directions are its own)
_POSING_IK_OPTIONS = frozenset({"tol", "max_iter", "damping", "max_step", "clamp"})


# -- results -------------------------------------------------------------------------------

@dataclass(frozen=True)
class ChainPlan:
    """chains: the chains (joint names, chain root first) in the order they are posed.
    fixed: marked joints that no chain moves (set by their ancestors and the camera)."""

    chains: tuple[tuple[str, ...], ...]
    fixed: tuple[str, ...]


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


@dataclass(frozen=True, eq=False)
class RigidCameraResult:
    """camera: the recovered :class:`vdanim.camera.Camera`. used: the names of the marks it was
    fitted to (the root first); residuals: {name: pixels} reprojection distance of each used
    mark; rejected: used marks that a robust fit rejected as mis-clicks."""

    camera: Any
    used: tuple[str, ...]
    residuals: dict[str, float]
    rejected: tuple[str, ...] = ()

    @property
    def rms(self) -> float:
        r = np.array([v for k, v in self.residuals.items() if k not in self.rejected])
        return float(np.sqrt(np.mean(r * r))) if r.size else 0.0


# -- inputs --------------------------------------------------------------------------------

def _check_camera(camera: object) -> None:
    for attr in ("project", "closest_on_ray"):
        if not callable(getattr(camera, attr, None)):
            raise InputError(
                f"camera must be a vdanim.camera.Camera (it has no .{attr}); recover one with "
                "vdanim.camera.recover or recover_camera_from_rigid_marks"
            )


def _joint_marks(skel: Skeleton, marks: Mapping[str, Any]) -> dict[int, np.ndarray]:
    """{joint index: (2,) pixel} from ``marks``; names that are not joints are an error."""
    if not isinstance(marks, Mapping):
        raise InputError(f"marks must be a dict {{joint name: (x, y)}}, got {type(marks).__name__}")
    out: dict[int, np.ndarray] = {}
    names = set(skel.names)
    unknown = [k for k in marks if isinstance(k, str) and k not in names]
    if unknown:
        raise InputError(
            f"marks name joint(s) the skeleton does not have: {', '.join(map(repr, unknown))}; "
            "posing uses joint marks only (mesh-point marks belong to the DFFD layer)"
        )
    for name, xy in marks.items():
        i = skel.index(name)
        out[i] = as_points(f"marks[{skel.names[i]!r}]", xy, (2,))
    return out


# -- chain decomposition -------------------------------------------------------------------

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


# -- posing --------------------------------------------------------------------------------

def _residuals(skel: Skeleton, camera: Any, pose: Pose, marks: dict[int, np.ndarray]) -> dict:
    idx = np.array(sorted(marks), dtype=np.int64)
    X = skel.joint_positions(pose)[idx]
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
) -> tuple[Pose, np.ndarray, int, int]:
    """Algorithm 1, steps 3–4, for the chains of ``cs`` (one, or several stacked) whose
    effectors have marks ``m`` (G, 2) and current positions ``X0`` (G, 3).

    goal="nearest": the goal is the point of each back-projected ray nearest the current
    effector (Eq. 4); IK reaches for it; repeated while the pixel error decreases.
    goal="ray": Eq. 4 re-applied at every IK iteration — the IK error is the distance from
    the effector to its ray, so one solve lands on the ray.
    Returns the pose, the effectors' pixel errors (G,), rounds and IK iterations.
    """
    err = _pixel_error(camera, X0, m)
    X = X0
    rounds = iters = 0
    if goal == "ray" and err.max() > pixel_tol:
        origins, dirs = camera.ray(m)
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
    _check_camera(camera)
    if goal not in _GOALS:
        raise InputError(f"unknown goal {goal!r}; use 'ray' or 'nearest' (paper Eq. 4)")
    simultaneous = as_flag("simultaneous", simultaneous)
    pixel_tol = as_number("pixel_tol", pixel_tol, positive=True)
    max_rounds = as_int("max_rounds", max_rounds, minimum=1)
    max_passes = as_int("max_passes", max_passes, minimum=1)
    jm = _joint_marks(skel, marks)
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

    if chains is None:
        fixed = _rigid_joints(skel, rigid, jm)
        plan = decompose_chains(skel, [*jm, *fixed], max_segments=max_segments)
        if fixed:
            plan = replace(plan, chains=tuple(c for c in plan.chains
                                              if skel.index(c[-1]) in jm))
    else:
        plan = _explicit_plan(skel, chains, jm)
        if not plan.chains:
            raise InputError("chains=[] poses nothing; give at least one chain, or "
                             "chains=None to decompose the marked skeleton")
    idx_chains = [[skel.index(j) for j in c] for c in plan.chains]
    groups = chain_groups(skel, idx_chains) if idx_chains else []
    solvers = [ChainSet.build(skel, [idx_chains[i] for i in g]) for g in groups]
    marks_of = [np.array([jm[idx_chains[i][-1]] for i in g]) for g in groups]
    eff = np.array([c[-1] for c in idx_chains], dtype=np.int64)
    m_eff = np.array([jm[e] for e in eff]).reshape(-1, 2)
    rounds = iters = 0
    prev = np.inf
    now = np.zeros(0)
    for _ in range(max_passes if groups else 0):
        for cs, m in zip(solvers, marks_of, strict=True):
            X0 = skel.joint_positions(pose)[cs.effectors]
            pose, _, r, n_it = _solve_rounds(
                cs, camera, pose, m, X0, goal=goal, pixel_tol=pixel_tol,
                max_rounds=max_rounds, ik=ik)
            rounds, iters = rounds + r, iters + n_it
        # later groups never move earlier effectors with the decomposition; explicit chains
        # may, and then another pass helps
        now = _pixel_error(camera, skel.joint_positions(pose)[eff], m_eff)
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
    return PoseResult(
        pose=pose, residuals=_residuals(skel, camera, pose, jm), chains=plan.chains,
        fixed=plan.fixed, converged=bool(now.max(initial=0.0) <= pixel_tol), rounds=rounds,
        iterations=iters, unreachable=_unreachable(skel, camera, pose, idx_chains, jm),
    )


def _unreachable(skel: Skeleton, camera: Any, pose: Pose, chains: list[list[int]],
                 jm: dict[int, np.ndarray]) -> tuple[str, ...]:
    """Effectors whose back-projected ray passes beyond their chain's reach from its root."""
    if not chains:
        return ()
    X = skel.joint_positions(pose)
    seg = np.linalg.norm(skel.rest_local[:, :3, 3], axis=1)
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


def _explicit_plan(skel: Skeleton, chains: Sequence[Sequence[str | int]],
                   jm: dict[int, np.ndarray]) -> ChainPlan:
    if isinstance(chains, str | bytes) or not isinstance(chains, Sequence):
        raise InputError("chains must be a list of chains (each a list of joint names)")
    out = []
    for c in chains:
        idx = validate_chain(skel, c)
        if int(idx[-1]) not in jm:
            raise InputError(
                f"chain {[skel.names[i] for i in idx]} ends at {skel.names[idx[-1]]!r}, which "
                "has no mark; a chain's end effector must be a marked joint"
            )
        out.append(tuple(skel.names[i] for i in idx))
    moved = {c[-1] for c in out}
    fixed = tuple(skel.names[i] for i in sorted(jm) if skel.names[i] not in moved
                  and skel.parents[i] >= 0)
    return ChainPlan(tuple(out), fixed)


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
        _check_camera(camera)
        origin, direction = camera.ray(as_points("target", t, (2,))[None])
        return cs.solve(pose, origin, directions=direction, **ik_options)
    t = as_points("target", t, (3,))
    return cs.solve(pose, t[None], **ik_options)


# -- camera from rigid marks ---------------------------------------------------------------

#: the options of :func:`vdanim.camera.recover` that may be passed through
_RECOVER_OPTIONS = frozenset({"refine", "robust", "scale", "threshold", "seed", "max_trials",
                              "max_iterations", "image_size"})

def recover_camera_from_rigid_marks(
    character: Any,
    marks: Mapping[str, Any],
    model: str = "projective",
    rigid: Sequence[str] | str | None = None,
    *,
    points: Mapping[str, Any] | None = None,
    **kw: Any,
) -> RigidCameraResult:
    """Recover the camera of a sketch from its *rigid* marks (paper §4.2): joints, artificial
    joints or mesh points that have not moved from the rest pose, the root among them.

    marks: {name: (x, y)} pixels; a name is a joint, a key of ``points``, or a named surface
        point of the character (``character.surface_points``).
    model: "projective", "affine", "weak_perspective" or "orthographic".
    rigid: the names of the marks to use; None — the root, the marked joints that no chain
        could move (:func:`decompose_chains`'s fixed joints, rigid with the root by
        construction) and every mesh/3D point mark; "all" — every mark.
    points: {name: (3,)} rest-pose world positions of extra marked points, metres.
    kw: passed to :func:`vdanim.camera.recover` (refine, robust, scale, threshold, …).

    The skeleton's root must be marked and used: it anchors the sketch to the skeleton
    (the paper requires it to be the first mark). Raises :class:`DegenerateInputError` when
    the rigid marks are too few for the model, naming them.
    """
    from vdanim.camera import MIN_POINTS, recover

    skel = skeleton_of(character)
    if not isinstance(marks, Mapping):
        raise InputError(f"marks must be a dict {{name: (x, y)}}, got {type(marks).__name__}")
    root = skel.names[0]
    if root not in marks:
        raise InputError(
            f"the root joint {root!r} is not marked; mark it first — it anchors the sketch to "
            "the skeleton (paper §4.2)"
        )
    unknown = sorted(set(kw) - _RECOVER_OPTIONS)
    if unknown:
        raise InputError(f"unknown camera option(s) {unknown} for vdanim.camera.recover; the "
                         "options are " + ", ".join(sorted(_RECOVER_OPTIONS)))
    pts = _check_points(points)
    used = _rigid_names(skel, marks, rigid)
    need = MIN_POINTS.get(model)
    if need is not None and len(used) < need:
        raise DegenerateInputError(
            f"only {len(used)} rigid mark(s) ({', '.join(used)}) but a {model} camera needs at "
            f"least {need}; pass rigid=[…] naming the marks that have not moved from the rest "
            "pose (artificial joints or mesh points count too)"
        )
    x = np.array([as_points(f"marks[{n!r}]", marks[n], (2,)) for n in used])
    X = _rest_positions(character, skel, used, pts)
    cam = recover(x, X, model=model, **kw)
    res = np.linalg.norm(np.asarray(cam.project(X)) - x, axis=1)
    rejected: tuple[str, ...] = ()
    fit = getattr(cam, "fit", None)
    if fit is not None and getattr(fit, "inliers", None) is not None:
        rejected = tuple(n for n, ok in zip(used, fit.inliers, strict=True) if not ok)
    return RigidCameraResult(cam, tuple(used), {n: float(r) for n, r in zip(used, res,
                                                                           strict=True)},
                             rejected)


def _check_points(points: Mapping[str, Any] | None) -> dict[str, np.ndarray]:
    if points is not None and not isinstance(points, Mapping):
        raise InputError(f"points must be a dict {{name: (x, y, z)}}, got "
                         f"{type(points).__name__}")
    return {str(k): as_points(f"points[{k!r}]", v, (3,)) for k, v in (points or {}).items()}


def _rest_positions(character: Any, skel: Skeleton, names: Sequence[str],
                    pts: Mapping[str, np.ndarray]) -> np.ndarray:
    """(N, 3) rest-pose world positions of marks: keys of ``pts``, joints, or surface points
    of the character."""
    joint_names = set(skel.names)
    surf = getattr(character, "surface_points", None)
    out = np.zeros((len(names), 3))
    for k, name in enumerate(names):
        if name in pts:
            out[k] = pts[name]
        elif name in joint_names:
            out[k] = skel.rest_positions[skel.index(name)]
        elif surf is not None and name in getattr(surf, "names", ()):
            i = surf.index(name)
            tri = np.asarray(character.vertices)[np.asarray(character.faces)[surf.faces[i]]]
            out[k] = surf.barycentric[i] @ tri
        else:
            raise InputError(
                f"mark {name!r} is neither a joint, a key of points=, nor a surface point of "
                "the character; give its rest position in points={name: (x, y, z)}"
            )
    return out


def _rigid_names(skel: Skeleton, marks: Mapping[str, Any], rigid: Sequence[str] | str | None,
                 *, require_root: bool = True) -> list[str]:
    """The rigid marks, the root first (see :func:`recover_camera_from_rigid_marks`)."""
    joint_names = set(skel.names)
    root = skel.names[0]
    if rigid is None:
        joint_marks = [n for n in marks if n in joint_names]
        plan = decompose_chains(skel, joint_marks)
        used = [root] + [n for n in plan.fixed if n != root]
        return used + [n for n in marks if n not in joint_names and n not in used]
    if isinstance(rigid, str):
        if rigid != "all":
            raise InputError(f"rigid must be a list of mark names, 'all' or None, got {rigid!r}")
        return [root] + [n for n in marks if n != root]
    if not isinstance(rigid, Sequence):
        raise InputError(f"rigid must be a list of mark names, 'all' or None, got {rigid!r}")
    dup = sorted({n for n in rigid if list(rigid).count(n) > 1})
    if dup:
        raise InputError(f"rigid names {dup} more than once; name each mark once")
    missing = [n for n in rigid if n not in marks]
    if missing:
        raise InputError(f"rigid names marks that are not given: {missing}")
    if root not in rigid:
        if not require_root:
            return [str(n) for n in rigid]
        raise InputError(
            f"the rigid marks must include the root {root!r} (paper §4.2: the first mark "
            "is the root)"
        )
    return [root] + [str(n) for n in rigid if n != root]


# -- the camera and the pose together ------------------------------------------------------

@dataclass(frozen=True, eq=False)
class CameraPoseResult:
    """What :func:`fit_camera_and_pose` returns.

    camera: the refined :class:`vdanim.camera.Camera`; its ``fit`` holds the residuals of
        ``camera_marks`` (``fit.initial_rms``: theirs after round 0, through the first
        camera); when ``stage`` is "rigid", the first camera itself.
    pose: the :class:`~vdanim.pose.Pose`.
    residuals: {name: pixels} — every mark (rigid, posed, rejected and unused), between the
        mark and the projection of its point through ``camera``: joints at ``pose``, other
        points at their rest positions.
    rigid: the rigid marks (the root first): the first camera was fitted to these, and they
        are not posed. posed: the joint marks the chains move (every other joint mark, but
        for marked joints no chain can move, which are rigid with the root). rejected: rigid
        marks a robust first fit rejected as mis-clicks (not used after it). unused: joint
        marks that are not rigid but that explicit ``chains`` leave out, left out of the
        fits (they would pull the camera toward their starting positions); their residuals
        are reported all the same.
    camera_marks: the marks the returned camera was fitted to — every mark used, or the
        rigid ones alone when it is the first camera (none for a given ``camera=``).
    chains: the chains posed; unreachable: effectors whose ray passes beyond their
        chain's reach through the final camera.
    history: the total reprojection RMS (pixels, over every mark used: rigid and posed)
        after each step run, in order: Algorithm 1 through the first camera, the joint
        refinement, then per re-posing round Algorithm 1 and the refinement again.
    rounds: re-posing rounds run (after round 0).
    iterations: Levenberg–Marquardt iterations of the joint refinement, summed over rounds.
    stage: "rigid" — the first camera and Algorithm 1 through it (the refinement found
        nothing better, or was not run) — or "joint" (the refined camera and pose).
    rigid_camera: the first camera (a :class:`RigidCameraResult`), or None when a
        starting ``camera=`` was given.
    """

    camera: Any
    pose: Pose
    residuals: dict[str, float]
    rigid: tuple[str, ...]
    posed: tuple[str, ...]
    camera_marks: tuple[str, ...]
    chains: tuple[tuple[str, ...], ...]
    history: tuple[float, ...]
    rounds: int
    iterations: int
    stage: str
    rigid_camera: RigidCameraResult | None = None
    rejected: tuple[str, ...] = ()
    unused: tuple[str, ...] = ()
    unreachable: tuple[str, ...] = ()

    @property
    def rms(self) -> float:
        """RMS of the residuals of the marks used (all but ``rejected`` and ``unused``),
        pixels."""
        out = set(self.rejected) | set(self.unused)
        r = np.array([v for k, v in self.residuals.items() if k not in out])
        return float(np.sqrt(np.mean(r * r))) if r.size else 0.0

    @property
    def max_residual(self) -> float:
        """Largest residual of the marks used (all but ``rejected`` and ``unused``), pixels."""
        out = set(self.rejected) | set(self.unused)
        return max((v for k, v in self.residuals.items() if k not in out), default=0.0)


#: pose_to_sketch options fit_camera_and_pose passes on (the rest are its own)
_POSE_OPTIONS = frozenset({"simultaneous", "max_segments", "goal", "limits", "pixel_tol",
                           "max_rounds", "max_passes", "ik_options"})


def fit_camera_and_pose(
    character: Any,
    marks: Mapping[str, Any],
    model: str | None = None,
    rigid: Sequence[str] | str | None = None,
    *,
    points: Mapping[str, Any] | None = None,
    camera: Any = None,
    pose: Pose | None = None,
    chains: Sequence[Sequence[str | int]] | None = None,
    rounds: int = 1,
    refine: bool = True,
    max_iterations: int = 50,
    camera_options: Mapping[str, Any] | None = None,
    pose_options: Mapping[str, Any] | None = None,
) -> CameraPoseResult:
    """Recover the camera and the pose of a sketch together: §4.2 and Algorithm 1, then the
    paper's "refine a recovered view or pose" done automatically.

    1. Round 0: the camera from the rigid marks (:func:`recover_camera_from_rigid_marks`,
       or ``camera=`` as given), and the pose through it by Algorithm 1
       (:func:`pose_to_sketch`, from ``pose``) for the joint marks that are not rigid.
    2. Joint refinement (``refine``): Levenberg–Marquardt on the total reprojection error of
       every mark — rigid and posed — over the camera's parameters (11, 8, 6 or 5: the
       orthographic scale stays fixed) and the exp-maps of the chains' rotating joints
       together. It is monotone: the error never grows.
    3. Re-posing rounds (``rounds`` at most, while the camera still changes): Algorithm 1
       again from the starting ``pose`` through the refined camera, then the joint
       refinement again. Algorithm 1 chose each bone's depth branch through the first
       camera; through a better one it may choose another, and it chooses as it would
       have with the right camera from the start. A round is kept when it lowers the total
       RMS by more than 0.1 %; within 0.1 % (a tie: a bone flipped in depth projects
       alike) the pose nearer the starting pose wins (the least-movement rule of Eq. 4);
       otherwise the rounds stop.

    An 11-dof projective camera fitted to rigid marks of little depth (a torso) trades focal
    length against distance, and limbs posed through it may be unable to reach their rays;
    the joint refinement fits the camera to every mark at once, so that limbs whose rays are
    out of reach pull it until they are not. (Where every posed joint reaches its ray,
    round 0 is already the least-squares optimum — the posed marks fitted exactly, the
    rigid ones by the camera — and the refinement changes nothing. The focal length stays
    as ill-determined as the rigid marks leave it: a limb that reaches its ray says nothing
    about the camera.)

    marks: {name: (x, y)} pixels — joints, keys of ``points``, or surface points of the
        character. Non-joint marks must be rigid (they are taken at their rest positions).
    model: the camera model ("projective" by default, or the starting camera's); for
        "orthographic" give camera_options={"scale": pixels per metre}.
    rigid: the marks that have not moved from the rest pose, as for
        :func:`recover_camera_from_rigid_marks` (None: the root, the joints no chain can move,
        and every non-joint mark; "all"; or a list, the root among them). Rigid joints are
        not posed; every other joint mark is (with explicit ``chains``, those they move).
    points: {name: (3,)} rest-pose world positions of non-joint marks, metres.
    camera: a starting camera instead of the rigid-marks one (its model is the model; the
        root need not be marked then).
    pose: the starting pose (default rest); chains: as for :func:`pose_to_sketch` (None: the
        decomposition of the marked joints, keeping the chains that end at a posed mark).
    rounds: re-posing rounds at most (≥ 0). refine: run the joint refinement (False: round
        0 alone, the camera of the rigid marks and Algorithm 1 through it).
    max_iterations: the refinement's Levenberg–Marquardt iteration cap (≥ 1).
    camera_options: for :func:`vdanim.camera.recover`, the first camera (refine, robust,
        scale, threshold, seed, max_trials, max_iterations, image_size). pose_options: for
        :func:`pose_to_sketch` (simultaneous, max_segments, goal, limits, pixel_tol,
        max_rounds, max_passes, ik_options); joint limits hold in the refinement too.

    Returns a :class:`CameraPoseResult`. Raises :class:`InputError` for bad input and
    :class:`DegenerateInputError` when the rigid marks cannot fix a camera.
    """
    from vdanim.camera import DOF, MODELS, Camera, CameraFit

    skel = skeleton_of(character)
    if not isinstance(marks, Mapping):
        raise InputError(f"marks must be a dict {{name: (x, y)}}, got {type(marks).__name__}")
    rounds = as_int("rounds", rounds, minimum=0)
    refine = as_flag("refine", refine)
    max_iterations = as_int("max_iterations", max_iterations, minimum=1)
    cam_kw = _options_dict("camera_options", camera_options, _RECOVER_OPTIONS, "camera")
    pose_kw = _options_dict("pose_options", pose_options, _POSE_OPTIONS, "posing")
    if camera is not None:
        _check_camera(camera)
        if model is not None and model != camera.model:
            raise InputError(f"model={model!r} but the starting camera is {camera.model!r}; "
                             "give one of them")
        model = camera.model
    model = "projective" if model is None else model
    if model not in MODELS:
        raise InputError(f"unknown camera model {model!r}; choose one of "
                         + ", ".join(map(repr, MODELS)))
    pts = _check_points(points)
    limits = pose_kw.get("limits")
    if isinstance(limits, Mapping):
        limits = pose_kw["limits"] = JointLimits.from_dict(skel, limits)
    start = Pose.rest(skel) if pose is None else check_pose(pose, skel).copy()

    # the first camera
    rigid_camera = None
    if camera is None:
        rigid_camera = recover_camera_from_rigid_marks(character, marks, model, rigid,
                                                       points=pts, **cam_kw)
        camera, used, rejected = rigid_camera.camera, rigid_camera.used, rigid_camera.rejected
    else:  # a starting camera: the root need not be marked
        used = tuple(n for n in _rigid_names(skel, marks, rigid, require_root=False)
                     if n in marks)
        rejected = ()

    # the marks: rigid ones (fixed), and the joint marks that are posed
    joint_set = set(skel.names)
    jm_all = _joint_marks(skel, {n: xy for n, xy in marks.items() if n in joint_set})
    good = [n for n in used if n not in rejected]
    to_pose = [skel.names[j] for j in sorted(jm_all) if skel.names[j] not in used]
    if chains is None:
        plan = decompose_chains(skel, [skel.names[j] for j in jm_all
                                       if skel.names[j] not in rejected],
                                max_segments=pose_kw.get("max_segments", 3))
        chain_list: list[tuple[str, ...]] = [c for c in plan.chains if c[-1] in to_pose]
    else:
        chain_list = list(_explicit_plan(skel, chains, jm_all).chains)
    # the joint marks the chains move are posed; a mark neither rigid nor moved by a chain
    # (explicit chains that leave it out) would pull the camera toward its rest position
    turned = sorted({skel.index(j) for c in chain_list for j in c[:-1]})
    moves = descendants_mask(skel.parents)[turned].copy()
    moves[np.arange(len(turned)), turned] = False        # a joint does not move itself
    moved = moves.any(axis=0)
    posed = tuple(n for n in to_pose if moved[skel.index(n)])
    # the others: with the decomposition, joints no chain can move (rigid with the root by
    # construction), fitted where the pose puts them; with explicit chains, marks the chains
    # leave out, unused
    still = [n for n in to_pose if n not in posed]
    unused = tuple(still) if chains is not None else ()
    fit_names = good + list(posed) + ([] if unused else still)   # every mark the fits use
    jm = {n: marks[n] for n in fit_names if n in joint_set}
    x_fit = np.array([as_points(f"marks[{n!r}]", marks[n], (2,)) for n in fit_names])
    is_joint = np.array([n in joint_set for n in fit_names])
    j_fit = np.array([skel.index(n) for n in fit_names if n in joint_set], dtype=np.int64)
    X_static = _rest_positions(character, skel, [n for n in fit_names if n not in joint_set],
                               pts)
    posed_idx = skel.indices(list(posed)) if posed else np.zeros(0, dtype=np.int64)
    X_start = skel.joint_positions(start)[posed_idx]
    dofs = np.array(sorted({skel.index(j) for c in chain_list for j in c[:-1]}),
                    dtype=np.int64)

    def points_at(p: Pose) -> np.ndarray:
        X = np.zeros((len(fit_names), 3))
        X[is_joint] = skel.joint_positions(p)[j_fit]
        X[~is_joint] = X_static
        return X

    def total(cam: Any, p: Pose) -> np.ndarray:
        return np.linalg.norm(np.asarray(cam.project(points_at(p))) - x_fit, axis=1)

    def change(p: Pose) -> float:  # Σ‖Xⱼ − Xⱼ(start)‖² over the posed joints (Eq. 4's rule)
        d = skel.joint_positions(p)[posed_idx] - X_start
        return float(np.einsum("ij,ij->", d, d))

    history: list[float] = []
    best: tuple[float, Any, Pose, str, int, bool] | None = None
    r0 = np.zeros(len(fit_names))
    iterations, n_rounds = 0, 0
    cam = camera
    for k in range(rounds + 1 if refine and chain_list else 1):
        p = (pose_to_sketch(character, cam, jm, start, chain_list, **pose_kw).pose
             if chain_list else start)
        r = total(cam, p)
        if k == 0:
            r0 = r
        history.append(_rms(r))
        cand = (history[-1], cam, p, "rigid" if k == 0 else "joint", 0, True)
        if refine and chain_list:
            cam_j, p_j, it, conv = _joint_refine(skel, cam, p, dofs, x_fit, is_joint, j_fit,
                                                 X_static, limits, max_iterations)
            iterations += it
            history.append(_rms(total(cam_j, p_j)))
            if history[-1] < cand[0]:
                cand = (history[-1], cam_j, p_j, "joint", it, conv)
        n_rounds = k
        if best is not None:
            tie = cand[0] <= best[0] * (1 + 1e-3) + 1e-12
            if not (cand[0] < best[0] * (1 - 1e-3) or (tie and change(cand[2]) <
                                                         change(best[2]))):
                break
        best = cand
        # another round only if the camera moved the marks' points by ≥ 0.01 px
        X = points_at(best[2])
        if np.abs(np.asarray(best[1].project(X)) - np.asarray(cam.project(X))).max() < 1e-2:
            break
        cam = best[1]
    assert best is not None
    _, camera, pose, stage, last_it, converged = best
    if stage == "rigid":  # the first camera: the rigid marks' (none for a given camera)
        camera_marks = tuple(good) if rigid_camera is not None else ()
    else:
        camera_marks = tuple(fit_names)
    r = total(camera, pose)
    if stage != "rigid":
        fit = CameraFit(residuals=r, rms=_rms(r), inliers=np.ones(len(r), dtype=bool),
                        iterations=last_it, converged=converged, dof=DOF[model],
                        initial_rms=_rms(r0))
        camera = Camera(camera.P, model, camera.image_size, fit)
    residuals = {n: float(v) for n, v in zip(fit_names, r, strict=True)}
    left_out = (*rejected, *unused)
    if left_out:
        X_out = np.array([skel.joint_positions(pose)[skel.index(n)] if n in joint_set else
                          _rest_positions(character, skel, [n], pts)[0] for n in left_out])
        x_out = np.array([marks[n] for n in left_out], dtype=np.float64)
        for n, v in zip(left_out, np.linalg.norm(camera.project(X_out) - x_out, axis=1),
                        strict=True):
            residuals[n] = float(v)
    idx_chains = [[skel.index(j) for j in c] for c in chain_list]
    return CameraPoseResult(
        camera=camera, pose=pose, residuals=residuals, rigid=tuple(used), posed=posed,
        camera_marks=camera_marks, chains=tuple(chain_list), history=tuple(history),
        rounds=n_rounds, iterations=iterations, stage=stage, rigid_camera=rigid_camera,
        rejected=tuple(rejected), unused=unused,
        unreachable=_unreachable(skel, camera, pose, idx_chains, jm_all),
    )


def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r * r))) if r.size else 0.0


def _options_dict(name: str, options: Mapping[str, Any] | None, allowed: frozenset[str],
                  what: str) -> dict[str, Any]:
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise InputError(f"{name} must be a dict, got {type(options).__name__}")
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise InputError(f"unknown {what} option(s) {unknown} in {name}; the options are "
                         + ", ".join(sorted(allowed)))
    return dict(options)


def _joint_refine(
    skel: Skeleton,
    camera: Any,
    pose: Pose,
    dofs: np.ndarray,
    x: np.ndarray,
    is_joint: np.ndarray,
    j_idx: np.ndarray,
    X_static: np.ndarray,
    limits: JointLimits | None,
    max_iterations: int,
) -> tuple[Any, Pose, int, bool]:
    """Levenberg–Marquardt (:func:`vdanim.camera.lm.levenberg_marquardt`) on the problem of
    :func:`_joint_problem`. Returns the camera, the pose, the iterations and whether it met
    its tolerance."""
    from vdanim.camera.lm import levenberg_marquardt

    fun, step, state, finish = _joint_problem(skel, camera, pose, dofs, x, is_joint, j_idx,
                                              X_static, limits)
    res = levenberg_marquardt(fun, state, step, max_iterations=max_iterations,
                              ftol=_JOINT_FTOL)
    cam, p = finish(res.state)
    return cam, p, res.iterations, res.converged


_JOINT_FTOL = 1e-8


def _joint_problem(
    skel: Skeleton,
    camera: Any,
    pose: Pose,
    dofs: np.ndarray,
    x: np.ndarray,
    is_joint: np.ndarray,
    j_idx: np.ndarray,
    X_static: np.ndarray,
    limits: JointLimits | None,
) -> tuple[Any, Any, Any, Any]:
    """The joint problem: Σ‖π(P Xᵢ) − xᵢ‖² over the camera and the exp-maps of ``dofs``
    together, from ``camera`` and ``pose``. Marks ``x`` (N, 2); ``is_joint`` (N,) says which
    are the joints ``j_idx`` (moved by the pose), the others are ``X_static`` (rest).

    Solved in normalised coordinates (HZ §4.4.4: similarities T of the marks and U of the
    starting points, fixed for the solve; the pixel cost is a constant times the normalised
    one, so the minimiser is the same). The camera's parameters, per model: projective, the
    12 entries of P̃ on the unit sphere (the scale is a gauge, as in the Gold Standard);
    affine, the 8 entries of its first two rows; weak perspective, s·R₂ and t (rotation step
    exp([ω]×)·R, scale s·eʰ, t additive: 6); orthographic, the same with s fixed (5). The
    pose's: the dofs' exp-maps, additive steps, reparametrised to |v| ≤ π and kept within
    ``limits``. Residual Jacobian: ∂x̃/∂camera as in the resection solvers, and
    ∂x̃/∂v = ∂x̃/∂X̃ · s_U · ∂X/∂v with ∂X/∂v from :func:`vdanim.ik.position_jacobian`.
    Returns ``(fun, step, state, finish)``: ``fun(state) -> (r (2N,), J (2N, k))``,
    ``step(state, h) -> state``, the starting state, and ``finish(state) -> (Camera, Pose)``.
    """
    from vdanim.camera import Camera
    from vdanim.camera.normalize import denormalize_camera, normalize_points
    from vdanim.camera.projective import _canonical
    from vdanim.rotations import expmap_to_matrix, reparametrize

    model = camera.model
    n, D = len(x), len(dofs)
    X0 = np.zeros((n, 3))
    X0[is_joint] = skel.joint_positions(pose)[j_idx]
    X0[~is_joint] = X_static
    T, xn = normalize_points(x, "marks")
    U, _ = normalize_points(X0, "3D points")
    sU, tU = U[0, 0], U[:3, 3]
    Xs = X_static * sU + tU
    U_inv = np.eye(4)
    U_inv[:3, :3] /= sU
    U_inv[:3, 3] = -tU / sU
    Pn = T @ camera.P @ U_inv
    jac = PositionJacobian.build(skel, j_idx, dofs)
    root, v0 = pose.root, pose.rotations
    rows_j = np.flatnonzero(is_joint)
    Xh = np.ones((n, 4))
    if model == "projective":
        c0: Any = Pn.ravel() / np.linalg.norm(Pn)
        nc = 12
    elif model == "affine":
        c0 = (Pn / Pn[2, 3])[:2].ravel()
        nc = 8
    else:
        Pa = Pn / Pn[2, 3]
        Uq, S, Vt = np.linalg.svd(Pa[:2, :3], full_matrices=False)
        R2 = Uq @ Vt
        c0 = (np.stack([R2[0], R2[1], np.cross(R2[0], R2[1])]), float(S.mean()),
              Pa[:2, 3].copy())
        nc = 6 if model == "weak_perspective" else 5

    def matrix(c: Any) -> np.ndarray:
        if model == "projective":
            return c.reshape(3, 4)
        P = np.zeros((3, 4))
        P[2, 3] = 1.0
        if model == "affine":
            P[:2] = c.reshape(2, 4)
        else:
            R, s, t = c
            P[:2, :3] = s * R[:2]
            P[:2, 3] = t
        return P

    def fun(state: tuple[Any, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        c, vd = state
        v = v0.copy()
        v[dofs] = vd
        p, dp = jac.evaluate(root, v)
        X = np.empty((n, 3))
        X[rows_j] = p * sU + tU
        X[~is_joint] = Xs
        Xh[:, :3] = X
        P = matrix(c)
        h = Xh @ P.T
        w = h[:, 2]
        if np.abs(w).min() <= 1e-12 * np.abs(w).max():
            return np.full(2 * n, np.inf), np.zeros((2 * n, nc + 3 * D))
        u = h[:, :2] / w[:, None]
        J = np.zeros((n, 2, nc + 3 * D))
        if model == "projective":
            Y = Xh / w[:, None]
            J[:, 0, 0:4] = Y
            J[:, 0, 8:12] = -u[:, 0:1] * Y
            J[:, 1, 4:8] = Y
            J[:, 1, 8:12] = -u[:, 1:2] * Y
            # ∂(h₁/w)/∂X = (m₁ − u m₃)/w, likewise for the second row
            du_dX = ((P[None, :2, :3] - u[:, :, None] * P[None, 2:3, :3])
                     / w[:, None, None])[rows_j]
        elif model == "affine":
            J[:, 0, 0:4] = Xh
            J[:, 1, 4:8] = Xh
            du_dX = np.broadcast_to(P[:2, :3], (len(rows_j), 2, 3))
        else:
            R, s, _ = c
            Yr = X @ R.T                  # ∂(R X)/∂ω = −[R X]× for R ← exp([ω]×) R
            J[:, 0, 1] = s * Yr[:, 2]
            J[:, 0, 2] = -s * Yr[:, 1]
            J[:, 1, 0] = -s * Yr[:, 2]
            J[:, 1, 2] = s * Yr[:, 0]
            J[:, 0, 3] = 1.0
            J[:, 1, 4] = 1.0
            if nc == 6:
                J[:, 0, 5] = s * Yr[:, 0]
                J[:, 1, 5] = s * Yr[:, 1]
            du_dX = np.broadcast_to(P[:2, :3], (len(rows_j), 2, 3))
        J[rows_j, :, nc:] = sU * np.einsum("nik,nkd->nid", du_dX, dp.reshape(-1, 3, 3 * D))
        return (u - xn).ravel(), J.reshape(2 * n, nc + 3 * D)

    def step(state: tuple[Any, np.ndarray], h: np.ndarray) -> tuple[Any, np.ndarray]:
        c, vd = state
        hc = h[:nc]
        if model == "projective":
            q = c + hc
            c = q / np.sqrt(q @ q)
        elif model == "affine":
            c = c + hc
        else:
            R, s, t = c
            c = (expmap_to_matrix(hc[:3]) @ R, s * float(np.exp(hc[5])) if nc == 6 else s,
                 t + hc[3:5])
        vd = vd + h[nc:].reshape(D, 3)
        if float(np.einsum("ij,ij->i", vd, vd).max()) > np.pi ** 2:
            vd = reparametrize(vd)
        if limits is not None:
            vd = limits.project(dofs, vd)
        return c, vd

    def finish(state: tuple[Any, np.ndarray]) -> tuple[Any, Pose]:
        c, vd = state
        v = v0.copy()
        v[dofs] = vd
        P = denormalize_camera(matrix(c), T, U)
        P = _canonical(P) if model == "projective" else P / P[2, 3]
        return Camera(P, model, camera.image_size), Pose(root.copy(), v)

    return fun, step, (c0, v0[dofs].copy()), finish
