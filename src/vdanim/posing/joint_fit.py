"""The camera and the pose of a sketch fitted together (:func:`fit_camera_and_pose`): §4.2
and Algorithm 1 in turn, then the paper's "refine a recovered view or pose" done
automatically — one Levenberg–Marquardt solve over the camera's parameters and the chains'
exp-maps on the reprojection error of every mark, rigid and posed
(:mod:`vdanim.posing.joint_problem`), and Algorithm 1 again through the refined camera. A
camera fitted to the rigid marks alone can leave limbs unable to reach their rays; fitted
with them, it cannot.

The steps: check the options; the first camera (:func:`_first_camera`); the marks, chains
and dofs of the fit (:func:`_build_problem`, a :class:`JointProblem`); the rounds of
Algorithm 1 and refinement (:func:`_fit_rounds`); the result (:func:`_result`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import numpy as np

from vdanim.camera import DOF, MODELS, Camera, CameraFit
from vdanim.camera.views import DEFAULT_VIEW_TOLERANCE_DEG, check_view_tolerance, view_direction
from vdanim.errors import InputError, as_flag, as_int
from vdanim.ik import JointLimits, skeleton_of
from vdanim.kinematics import descendants_mask
from vdanim.pose import Pose, check_pose
from vdanim.posing._inputs import check_camera, check_points, joint_marks, mark_pixel
from vdanim.posing.algorithm1 import pose_to_sketch, unreachable_effectors
from vdanim.posing.chains import decompose_chains, explicit_plan
from vdanim.posing.joint_problem import JOINT_FTOL, JointProblem
from vdanim.posing.result import CameraPoseResult
from vdanim.posing.rigid_camera import (
    RECOVER_OPTIONS,
    RigidCameraResult,
    recover_camera_from_rigid_marks,
    rest_points,
    rigid_mark_names,
)
from vdanim.posing.stretch import MARK_SIGMA, Priors, scale_groups

__all__ = ["CameraPoseResult", "fit_camera_and_pose"]

#: view options are fit_camera_and_pose's own (view=, view_tolerance_deg=), not camera_options
_VIEW_OPTIONS = frozenset({"view", "view_tolerance_deg", "view_origin"})
#: the joint refinement's iteration cap with stretch (more parameters, a slower valley)
STRETCH_ITERATIONS = 100
#: the stretch refinement's stop: the cost's change below this, relative (its valleys — a
#: bone's length against its depth — are long and flat). 1e-4 of the cost is 5e-5 of the RMS,
#: a thousandth of the 0.3 px mark noise of bench/bench_stretch.py; against 1e-6 it takes 15 %
#: fewer evaluations with the bench's figures unchanged within their sketch-to-sketch spread
#: (viewpoint and limb medians within 0.15°, docs/ik.md)
STRETCH_FTOL = 1e-4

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
    stretch: bool = False,
    view: str | Sequence[float] | None = None,
    view_tolerance_deg: float | None = None,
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

    stretch: also fit per-bone length scales (squash and stretch, issue 10). Round 0 and
        its joint refinement give the plain fit (no re-posing rounds); then
        Levenberg–Marquardt over the camera, the pose and the log scales of the bones the
        marks see (:func:`vdanim.posing.stretch.scale_groups`) with a prior
        (:mod:`vdanim.posing.stretch`: scales toward 1, left = right unless the marks
        insist, least movement from ``pose``), from the plain fit and again from ``pose``
        with the scales found; the lower objective (reprojection error and prior together)
        wins. The scales are kept only when they pay for themselves — the squared
        reprojection error falls by more than 2σ² per free scale (Akaike; σ the prior's
        mark noise) — else the plain fit is returned (scales 1, stage "rigid"/"joint"). The
        result's ``bone_scales`` and ``pose.scales`` hold them; ``vertices`` is the posed,
        stretched mesh.
    view: a view hint — "front", "back", "left", "right", "top", "bottom" or a viewpoint
        (x, y, z) from the character toward the camera — and view_tolerance_deg (default
        30): the first camera is the best fit within the tolerance of it
        (:func:`vdanim.camera.recover`'s ``view=``), and the joint refinements carry a
        prior holding the viewpoint near it (σ = the tolerance).

    A "perspective" first camera (``model="perspective"``, or "auto" choosing it) is refined
    as a pinhole with priors (square pixels, no skew, its principal point kept; the focal
    length kept too when camera_options gives ``focal_px``), not as an 11-dof projective
    camera.

    Returns a :class:`CameraPoseResult`. Raises :class:`InputError` for bad input and
    :class:`DegenerateInputError` when the rigid marks cannot fix a camera.
    """
    skel = skeleton_of(character)
    if not isinstance(marks, Mapping):
        raise InputError(f"marks must be a dict {{name: (x, y)}}, got {type(marks).__name__}")
    rounds = as_int("rounds", rounds, minimum=0)
    refine = as_flag("refine", refine)
    max_iterations = as_int("max_iterations", max_iterations, minimum=1)
    cam_kw = _options_dict("camera_options", camera_options, RECOVER_OPTIONS - _VIEW_OPTIONS,
                           "camera")
    stretch = as_flag("stretch", stretch)
    pose_kw = _options_dict("pose_options", pose_options, _POSE_OPTIONS, "posing")
    model = _fit_model(model, camera)
    pts = check_points(points)
    limits = pose_kw.get("limits")
    if isinstance(limits, Mapping):
        limits = pose_kw["limits"] = JointLimits.from_dict(skel, limits)
    start = Pose.rest(skel) if pose is None else check_pose(pose, skel).copy()
    view_label, view_dir, view_tol = None, None, DEFAULT_VIEW_TOLERANCE_DEG
    if view is not None:
        view_label, view_dir = view_direction(view)
        if view_tolerance_deg is not None:
            view_tol = check_view_tolerance(view_tolerance_deg)
        if camera is None:
            cam_kw.update(view=view, view_tolerance_deg=view_tol,
                          view_origin=start.root.copy())
    elif view_tolerance_deg is not None:
        raise InputError("view_tolerance_deg needs a view hint: pass view= too")

    rigid_camera, camera, used, rejected = _first_camera(character, marks, model, rigid, camera,
                                                         pts, cam_kw)
    fit_model = _camera_fit_model(camera)
    problem = _build_problem(character, marks, used, rejected, chains, pts,
                             max_segments=pose_kw.get("max_segments", 3), limits=limits)
    problem = replace(problem, camera_model="perspective" if fit_model == "perspective" else None,
                      focal_fixed=cam_kw.get("focal_px") is not None)
    if view_dir is not None:
        problem = replace(problem, priors=Priors(
            _mark_sigma(problem), view=view_dir, view_sigma=float(np.radians(view_tol)),
            origin=start.root.copy()))
    # with stretch, round 0 alone (the first camera, Algorithm 1 through it, the joint
    # refinement to the stretch fit's tolerance): the plain candidate; the stretch
    # refinement fits the camera itself, and re-posing rounds first would only cost time.
    # Returned as the result (the scales did not pay), it is refined on (_polish)
    search = _fit_rounds(problem, character, camera, start, pose_kw,
                         rounds=0 if stretch else rounds, refine=refine,
                         max_iterations=max_iterations,
                         ftol=STRETCH_FTOL if stretch else JOINT_FTOL)
    if stretch and refine and problem.chains:
        problem, search = _stretch(problem, search, start,
                                   max(max_iterations, STRETCH_ITERATIONS))
    res = _result(problem, search, character, marks, pts, rigid_camera, fit_model)
    return replace(res, character=character, view=view_label)


def _camera_fit_model(camera: Camera) -> str:
    """What the first camera was fitted as: its fit's model (e.g. "perspective", a
    "projective" Camera; what "auto" chose), else its own model."""
    fit = getattr(camera, "fit", None)
    m = getattr(fit, "model", None)
    return m if m in DOF else camera.model


def _mark_sigma(problem: JointProblem) -> float:
    """The mark noise σ the prior weighs against, pixels: :data:`MARK_SIGMA` × the marks'
    mean distance from their centroid."""
    x = problem.x
    return MARK_SIGMA * float(np.linalg.norm(x - x.mean(axis=0), axis=1).mean())


def _stretch(problem: JointProblem, search: _Search, start: Pose, max_iterations: int
             ) -> tuple[JointProblem, _Search]:
    """The stretch refinement from the best step of the rounds (``stretch=True``): the
    problem with the bone scale groups and the full prior, and the search with its best
    step (stage "stretch") — unless the scales do not pay for themselves
    (:func:`_stretch_pays`), when the plain problem and search are returned as they were."""
    skel = problem.skeleton
    marked = [int(j) for j in problem.joints]
    _, groups, pairs = scale_groups(skel, marked)
    old = problem.priors
    priors = Priors(_mark_sigma(problem), tuple(groups), tuple(pairs),
                    pose_start=start.rotations[problem.dofs].copy(),
                    view=None if old is None else old.view,
                    view_sigma=1.0 if old is None else old.view_sigma,
                    origin=start.root.copy())
    sp = replace(problem, priors=priors)
    best = search.best
    history = list(search.history)
    iterations = search.iterations
    # the residuals do not depend on the priors: the plain problem's are the same
    r_plain, base = sp.scores(best.camera, best.pose)
    top = _Step(base, best.camera, best.pose, best.stage, best.iterations, best.converged)
    r_top = r_plain
    # two starts: the plain fit (its camera and pose), then the starting pose with the scales
    # and camera found from there (no bone pointed into depth to begin with: Algorithm 1
    # reached for each ray with the character's own bone lengths). A third — Algorithm 1
    # again with the stretched bones — found lower objectives but no better truth on the
    # bench, at 25 ms more.
    for k in range(2):
        cam, p = ((best.camera, best.pose) if k == 0
                  else (top.camera, start.with_scales(top.pose.scales)))
        cam_s, p_s, it, conv = sp.refine(cam, p, max_iterations, ftol=STRETCH_FTOL,
                                         geodesic=True)
        iterations += it
        r_s, obj = sp.scores(cam_s, p_s)
        history.append(_rms(r_s))
        if obj < top.rms:
            top, r_top = _Step(obj, cam_s, p_s, "stretch", it, conv), r_s
    if top.stage != "stretch" or not _stretch_pays(
            problem, base, top, r_plain, r_top, len(groups) - len(pairs)):
        # the plain fit it is: refined to the plain route's tolerance (round 0 stopped at
        # the stretch fit's, enough to compare against)
        return problem, _polish(problem, search, iterations, max_iterations)
    return sp, _Search(top, tuple(history), search.round0, iterations, search.rounds)


def _polish(problem: JointProblem, search: _Search, iterations: int, max_iterations: int
            ) -> _Search:
    """``search`` with its best joint step refined on to :data:`JOINT_FTOL`."""
    best = search.best
    if best.stage != "joint":
        return replace(search, iterations=iterations)
    cam, p, it, conv = problem.refine(best.camera, best.pose, max_iterations)
    _, score = _score(problem, cam, p)
    if score <= best.rms * (1 + 1e-9):
        best = _Step(score, cam, p, "joint", best.iterations + it, conv)
    return replace(search, best=best, iterations=iterations + it)


def _stretch_pays(problem: JointProblem, plain_objective: float, st: _Step,
                  r_plain: np.ndarray, r_st: np.ndarray, n_free: int) -> bool:
    """Whether the stretch fit ``st`` (residuals ``r_st``, px) is worth its scales against
    the plain fit (residuals ``r_plain``, its objective with the stretch priors
    ``plain_objective``): Akaike's rule with the mark noise σ of the prior
    (:data:`MARK_SIGMA` of the marks' spread) — the squared reprojection error must fall by
    more than 2σ² per free scale (mirror pairs count once), and the stretch fit's objective
    must be the lower. Sketches in the character's proportions thus keep every scale at 1
    (the plain fit), and a drawing whose proportions differ — residuals of several σ no pose
    removes — gets them."""
    sigma = _mark_sigma(problem)
    return (float(r_plain @ r_plain - r_st @ r_st) > 2.0 * max(n_free, 1) * sigma ** 2
            and st.rms < plain_objective)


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


def _fit_model(model: str | None, camera: Any) -> str:
    """The camera model of the fit: ``model``, or the starting camera's (they must agree),
    or "projective"."""
    if camera is not None:
        check_camera(camera)
        if model is not None and model != camera.model:
            raise InputError(f"model={model!r} but the starting camera is {camera.model!r}; "
                             "give one of them")
        model = camera.model
    model = "projective" if model is None else model
    if model not in MODELS:
        raise InputError(f"unknown camera model {model!r}; choose one of "
                         + ", ".join(map(repr, MODELS)))
    return model


def _first_camera(character: Any, marks: Mapping[str, Any], model: str,
                  rigid: Sequence[str] | str | None, camera: Any,
                  pts: Mapping[str, np.ndarray], cam_kw: Mapping[str, Any]
                  ) -> tuple[RigidCameraResult | None, Camera, tuple[str, ...], tuple[str, ...]]:
    """Round 0's camera: (the rigid-marks result or None, the camera, the rigid marks used,
    those a robust fit rejected). A starting ``camera`` is used as given; the root need not be
    marked then."""
    if camera is None:
        rc = recover_camera_from_rigid_marks(character, marks, model, rigid, points=pts, **cam_kw)
        return rc, rc.camera, rc.used, rc.rejected
    skel = skeleton_of(character)
    used = tuple(n for n in rigid_mark_names(skel, marks, rigid, require_root=False)
                 if n in marks)
    return None, camera, used, ()


def _build_problem(character: Any, marks: Mapping[str, Any], used: tuple[str, ...],
                   rejected: tuple[str, ...], chains: Sequence[Sequence[str | int]] | None,
                   pts: Mapping[str, np.ndarray], *, max_segments: int,
                   limits: JointLimits | None) -> JointProblem:
    """The marks of the fit: the rigid ones (fixed) and the joint marks the chains move
    (posed); the chains (None: the decomposition's, those ending at a posed mark) and their
    rotating joints (the dofs)."""
    skel = skeleton_of(character)
    joint_set = set(skel.names)
    jm_all = joint_marks(skel, {n: xy for n, xy in marks.items() if n in joint_set})
    good = [n for n in used if n not in rejected]
    to_pose = [skel.names[j] for j in sorted(jm_all) if skel.names[j] not in used]
    if chains is None:
        plan = decompose_chains(skel, [skel.names[j] for j in jm_all
                                       if skel.names[j] not in rejected],
                                max_segments=max_segments)
        chain_list = tuple(c for c in plan.chains if c[-1] in to_pose)
    else:
        chain_list = explicit_plan(skel, chains, jm_all).chains
    # the joint marks the chains move are posed; a mark neither rigid nor moved by a chain
    # (explicit chains that leave it out) would pull the camera toward its rest position
    dofs = np.array(sorted({skel.index(j) for c in chain_list for j in c[:-1]}), dtype=np.int64)
    moves = descendants_mask(skel.parents)[dofs].copy()
    moves[np.arange(len(dofs)), dofs] = False            # a joint does not move itself
    moved = moves.any(axis=0)
    posed = tuple(n for n in to_pose if moved[skel.index(n)])
    # the others: with the decomposition, joints no chain can move (rigid with the root by
    # construction), fitted where the pose puts them; with explicit chains, marks the chains
    # leave out, unused
    still = [n for n in to_pose if n not in posed]
    unused = tuple(still) if chains is not None else ()
    names = tuple(good + list(posed) + ([] if unused else still))  # every mark the fits use
    return JointProblem(
        skeleton=skel, names=names,
        x=np.array([mark_pixel(f"marks[{n!r}]", marks[n]) for n in names]).reshape(-1, 2),
        is_joint=np.array([n in joint_set for n in names], dtype=bool),
        joints=np.array([skel.index(n) for n in names if n in joint_set], dtype=np.int64),
        static=rest_points(character, [n for n in names if n not in joint_set], pts),
        dofs=dofs, limits=limits, chains=chain_list, posed=posed, rigid=used,
        rejected=rejected, unused=unused)


class _Step(NamedTuple):
    """A camera and pose a round reached: total RMS (px), how ("rigid": the first camera and
    Algorithm 1 through it; "joint"), and the refinement's iterations and convergence."""

    rms: float
    camera: Camera
    pose: Pose
    stage: str
    iterations: int = 0
    converged: bool = True


@dataclass(frozen=True)
class _Search:
    """The rounds' outcome: the best step, the RMS after each step run, round 0's residuals
    (N,) px after Algorithm 1, the LM iterations summed, the re-posing rounds run."""

    best: _Step
    history: tuple[float, ...]
    round0: np.ndarray
    iterations: int
    rounds: int


def _score(problem: JointProblem, camera: Camera, pose: Pose) -> tuple[np.ndarray, float]:
    """(residuals (N,) px, the score steps compare by): the RMS, or with a prior (a view
    hint) the objective."""
    r, objective = problem.scores(camera, pose)
    return r, (_rms(r) if problem.priors is None else objective)


def _one_round(problem: JointProblem, character: Any, camera: Camera, start: Pose,
               pose_kw: Mapping[str, Any], *, first: bool, refine: bool, max_iterations: int,
               ftol: float = JOINT_FTOL) -> tuple[list[float], _Step, np.ndarray, int]:
    """Algorithm 1 from ``start`` through ``camera``, then (``refine``) the joint refinement
    from there. Returns the RMS after each step, the better step, the residuals (N,) after
    Algorithm 1 and the refinement's iterations (counted even when its step is not kept)."""
    p = (pose_to_sketch(character, camera, problem.joint_marks(), start, list(problem.chains),
                        **pose_kw).pose if problem.chains else start)
    r, score = _score(problem, camera, p)
    history = [_rms(r)]
    step = _Step(score, camera, p, "rigid" if first else "joint")
    it = 0
    if refine and problem.chains:
        cam_j, p_j, it, conv = problem.refine(camera, p, max_iterations, ftol=ftol)
        r_j, score = _score(problem, cam_j, p_j)
        history.append(_rms(r_j))
        # kept unless worse: a tie (Algorithm 1 already at the optimum, as when every
        # chain is one bone on its ray and the camera fits the rigid marks) is the joint fit
        if score <= step.rms * (1 + 1e-9):
            step = _Step(score, cam_j, p_j, "joint", it, conv)
    return history, step, r, it


def _fit_rounds(problem: JointProblem, character: Any, camera: Camera, start: Pose,
                pose_kw: Mapping[str, Any], *, rounds: int, refine: bool, max_iterations: int,
                ftol: float = JOINT_FTOL) -> _Search:
    """Round 0 and up to ``rounds`` re-posing rounds (none without chains or ``refine``),
    each from ``start`` through the best camera so far; a round is kept when it lowers the
    total RMS by > 0.1 %, or ties within 0.1 % with a pose nearer ``start``, and the rounds
    stop otherwise or when the camera moved no mark's point by 0.01 px."""
    skel = problem.skeleton
    posed_idx = (skel.indices(list(problem.posed)) if problem.posed
                 else np.zeros(0, dtype=np.int64))
    X_start = skel.joint_positions(start)[posed_idx]

    def change(p: Pose) -> float:  # Σ‖Xⱼ − Xⱼ(start)‖² over the posed joints (Eq. 4's rule)
        d = skel.joint_positions(p)[posed_idx] - X_start
        return float(np.einsum("ij,ij->", d, d))

    history: list[float] = []
    best: _Step | None = None
    round0 = np.zeros(len(problem.names))
    iterations, n_rounds = 0, 0
    cam = camera
    for k in range(rounds + 1 if refine and problem.chains else 1):
        steps, cand, r, it = _one_round(problem, character, cam, start, pose_kw, first=k == 0,
                                        refine=refine, max_iterations=max_iterations,
                                        ftol=ftol)
        if k == 0:
            round0 = r
        history += steps
        iterations += it
        n_rounds = k
        if best is not None:
            # within 0.1 %, or both exact: below 1e-9 px two fits differ by rounding alone
            tie = cand.rms <= best.rms * (1 + 1e-3) + 1e-9
            if not (cand.rms < best.rms * (1 - 1e-3) or (tie and change(cand.pose) <
                                                          change(best.pose))):
                break
        best = cand
        # another round only if the camera moved the marks' points by ≥ 0.01 px
        X = problem.points(best.pose)
        if np.abs(np.asarray(best.camera.project(X)) - np.asarray(cam.project(X))).max() < 1e-2:
            break
        cam = best.camera
    assert best is not None
    return _Search(best, tuple(history), round0, iterations, n_rounds)


def _result(problem: JointProblem, search: _Search, character: Any, marks: Mapping[str, Any],
            pts: Mapping[str, np.ndarray], rigid_camera: RigidCameraResult | None, model: str
            ) -> CameraPoseResult:
    """The result of the best step: its camera (with the fit of every mark used, unless it
    is the first camera), the pose, and every mark's residual (left-out marks too)."""
    skel = problem.skeleton
    best = search.best
    camera, pose = best.camera, best.pose
    good = tuple(n for n in problem.rigid if n not in problem.rejected)
    if best.stage == "rigid":  # the first camera: the rigid marks' (none for a given camera)
        camera_marks = good if rigid_camera is not None else ()
    else:
        camera_marks = problem.names
    r = problem.residuals(camera, pose)
    if best.stage != "rigid":
        dof = DOF[model] - int(model == "perspective" and problem.focal_fixed)
        fit = CameraFit(residuals=r, rms=_rms(r), inliers=np.ones(len(r), dtype=bool),
                        iterations=best.iterations, converged=best.converged, dof=dof,
                        initial_rms=_rms(search.round0), model=model)
        camera = Camera(camera.P, camera.model, camera.image_size, fit)
    residuals = {n: float(v) for n, v in zip(problem.names, r, strict=True)}
    left_out = (*problem.rejected, *problem.unused)
    if left_out:
        joints = skel.joint_positions(pose)
        X_out = np.array([joints[skel.index(n)] if n in skel.names else
                          rest_points(character, [n], pts)[0] for n in left_out])
        x_out = np.array([marks[n] for n in left_out], dtype=np.float64)
        for n, v in zip(left_out, np.linalg.norm(camera.project(X_out) - x_out, axis=1),
                        strict=True):
            residuals[n] = float(v)
    joint_set = set(skel.names)
    jm_all = joint_marks(skel, {n: xy for n, xy in marks.items() if n in joint_set})
    idx_chains = [[skel.index(j) for j in c] for c in problem.chains]
    return CameraPoseResult(
        camera=camera, pose=pose, residuals=residuals, rigid=problem.rigid,
        posed=problem.posed, camera_marks=camera_marks, chains=problem.chains,
        history=search.history, rounds=search.rounds, iterations=search.iterations,
        stage=best.stage, rigid_camera=rigid_camera, rejected=problem.rejected,
        unused=problem.unused,
        unreachable=unreachable_effectors(skel, camera, pose, idx_chains, jm_all),
        objective=best.rms if problem.priors is not None else None,
    )


def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r * r))) if r.size else 0.0
