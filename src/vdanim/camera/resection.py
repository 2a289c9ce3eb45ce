"""``recover``: a camera from marks ``points2d`` (N, 2) pixels (x right, y down) clicked on a
sketch and the world points ``points3d`` (N, 3) they mark (paper §4.2).

Checks the input at the boundary (:mod:`~vdanim.camera.checks`), dispatches to the model's
solver (:mod:`~vdanim.camera.projective`, :mod:`~vdanim.camera.perspective`,
:mod:`~vdanim.camera.affine`, :mod:`~vdanim.camera.scaled_orthographic`), optionally through
RANSAC (:mod:`~vdanim.camera.robust`), applies a view hint, ranks the alternative cameras
the marks cannot tell apart, writes the warnings, and for ``model='auto'`` chooses the model
(:mod:`~vdanim.camera.selection`). Returns a :class:`~vdanim.camera.model.Camera` whose
``fit`` holds the residuals and all of that.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import partial

import numpy as np

from vdanim.camera.affine import resect_affine
from vdanim.camera.branches import VIEW_SLACK_DEG, ViewTarget
from vdanim.camera.checks import (
    check_duplicates,
    check_focal,
    check_noise,
    check_principal_point,
    check_scale,
    check_spread,
    check_threshold,
    thinness,
)
from vdanim.camera.fit import CameraFit, SolverResult, ViewCheck
from vdanim.camera.geometry import in_front, project
from vdanim.camera.model import DOF, MIN_POINTS, Camera, check_image_size, check_recover_model
from vdanim.camera.perspective import resect_perspective
from vdanim.camera.projective import resect_projective
from vdanim.camera.robust import default_threshold, ransac
from vdanim.camera.scaled_orthographic import resect_scaled_orthographic
from vdanim.camera.selection import (
    CHECK_MARGIN,
    THIN,
    redundancy,
    redundancy_warning,
    select,
    thin_warning,
)
from vdanim.camera.views import (
    DEFAULT_VIEW_TOLERANCE_DEG,
    angle_deg,
    check_view_tolerance,
    describe_viewpoint,
    view_direction,
)
from vdanim.errors import (
    DegenerateInputError,
    InputError,
    VdanimError,
    as_flag,
    as_int,
    as_points,
)

__all__ = ["recover", "ALTERNATIVE_FACTOR", "ALTERNATIVE_FLOOR_PX", "MAX_ALTERNATIVES"]

_NEEDS = ", ".join(f"{m} {k}" for m, k in MIN_POINTS.items())
#: marks are pixels and points are metres: anything beyond this is a units mistake (and would
#: push the normalised solve toward the limits of float64)
_MAX_COORDINATE = 1e12
#: another camera is an alternative when its RMS is at most this factor times the best RMS
#: (or times ALTERNATIVE_FLOOR_PX, whichever is larger): the marks cannot tell it apart
ALTERNATIVE_FACTOR = 2.0
#: pixels: below this RMS a fit is at the noise of hand-placed marks, so the factor applies to
#: this instead (a noise-free best fit must not make every other camera "clearly worse")
ALTERNATIVE_FLOOR_PX = 1.0
#: at most this many alternatives are returned, best first
MAX_ALTERNATIVES = 3
#: the candidates of model='auto', tried in this order (orthographic too when scale= is given)
AUTO_CANDIDATES = ("perspective", "affine", "weak_perspective", "projective")


@dataclass(frozen=True)
class _Options:
    refine: bool
    robust: bool
    scale: float | None
    threshold: float | None
    seed: int
    max_trials: int
    max_iterations: int
    image_size: tuple[int, int] | None
    focal: float | None
    principal_point: np.ndarray | None
    upright: bool
    noise: float | None
    view: tuple[str, np.ndarray] | None
    tolerance: float
    origin: np.ndarray | None
    guessed_pp: bool = False  #: no image size or principal point: the marks' box centre
    candidates: tuple[str, ...] | None = None   #: auto's models (None: AUTO_CANDIDATES)


def recover(
    points2d: object,
    points3d: object,
    model: str = "projective",
    refine: bool = True,
    robust: bool = False,
    *,
    scale: float | None = None,
    threshold: float | None = None,
    seed: int = 0,
    max_trials: int = 1000,
    max_iterations: int = 100,
    image_size: Sequence[int] | None = None,
    focal_px: float | None = None,
    principal_point: Sequence[float] | None = None,
    upright: bool = False,
    noise_px: float | None = None,
    view: str | Sequence[float] | None = None,
    view_tolerance_deg: float | None = None,
    view_origin: Sequence[float] | None = None,
    candidates: Sequence[str] | None = None,
) -> Camera:
    """Recover the camera that projects ``points3d`` onto ``points2d``.

    Parameters
    ----------
    points2d : (N, 2) float, pixels, x right, y down, origin top-left.
    points3d : (N, 3) float, world units (metres), the points the marks are of.
    model : 'projective' (normalised DLT + Gold Standard, N ≥ 6, not coplanar),
        'perspective' (a pinhole with square pixels, no skew and a known principal point,
        N ≥ 4 — 3 with ``focal_px`` — coplanar allowed), 'affine' (affine Gold Standard,
        N ≥ 4, not coplanar), 'weak_perspective' (N ≥ 3, not collinear), 'orthographic'
        (N ≥ 3, not collinear, needs ``scale``) or 'auto' (fit the candidates and choose by
        GRIC: ``fit.selection`` says which and why).
    refine : run the maximum-likelihood refinement (Levenberg–Marquardt on reprojection
        error) after the linear start. The affine Gold Standard is already ML; it ignores this.
    robust : reject mis-clicked marks by RANSAC; ``cam.fit.rejected`` lists them.
    scale : orthographic only (and 'auto', where it makes orthographic a candidate) —
        pixels per world unit, known in advance (e.g. a model sheet drawn at a fixed scale).
    threshold : robust only — inlier threshold in pixels (default: 3 % of the diagonal of
        the marks' bounding box, at least 2 px).
    seed, max_trials : robust only — RANSAC's random seed (results are deterministic) and
        its cap on samples.
    max_iterations : cap on Levenberg–Marquardt iterations (≥ 1; ``refine=False`` skips the
        refinement).
    image_size : (width, height) of the sketch in pixels, stored on the camera; its centre is
        the perspective model's default principal point.
    focal_px : perspective / auto — the focal length in pixels, kept exactly (6 dof); None
        fits it (7 dof).
    principal_point : perspective / auto — (cx, cy) pixels, kept exactly; default the centre
        of ``image_size``; without either, the centre of the marks' bounding box (a guess:
        the fit then carries a warning).
    upright : perspective / auto — no roll about the viewing axis (the camera's x axis stays
        perpendicular to world +Y): one dof fewer.
    noise_px : auto only — the marks' noise σ, pixels per coordinate, for the criterion;
        default: estimated from the fits.
    view : a view hint — 'front', 'back', 'left', 'right', 'top', 'bottom' (the character
        faces +Z with +Y up; its left is +X) or a viewpoint (3,) from the character toward
        the camera. The camera is the best fit within ``view_tolerance_deg`` of it; if no
        solution is, the rotation models (perspective, weak perspective, orthographic) are
        fitted with a penalty that holds them there, and a warning gives the angle.
    view_tolerance_deg : degrees in (0, 180], default 30; only with ``view``.
    view_origin : (3,) metres — the point viewpoints are measured from (the skeleton root);
        default the centroid of ``points3d``.
    candidates : auto only — the models it chooses among (default :data:`AUTO_CANDIDATES`;
        orthographic joins them when ``scale`` is given). E.g. ``("perspective",
        "weak_perspective")`` when the figure's proportions are fitted elsewhere (the stretch
        fit): a general affine or projective camera can stretch the figure along any axis,
        so it would take a wide drawing for a camera.

    Returns
    -------
    Camera with ``fit``: per-mark residuals (pixels), their RMS, inliers, iterations, the
    fitted ``model`` and ``dof``, ``warnings``, ``alternatives`` (cameras the marks cannot
    tell apart, within :data:`ALTERNATIVE_FACTOR`), ``selection`` (auto) and ``view`` (a
    hint). A perspective fit is a ``'projective'`` Camera (P = K [R | t]).

    Raises
    ------
    InputError : wrong shapes, NaN/inf, complex numbers, mismatched lengths, unknown model,
        bad scale, and options of the wrong type or for another model (refine/robust/upright
        not a bool, seed < 0, max_trials or max_iterations < 1, focal_px ≤ 0, a principal
        point that is not 2 numbers, an unknown view, a zero view vector, a tolerance
        outside (0, 180]).
    DegenerateInputError : too few marks, duplicated points, collinear points, coplanar
        points for 'projective'/'affine', no consensus for ``robust``, or (projective,
        perspective) no camera that sees every inlier point in front of it (cheirality).
    """
    model = check_recover_model(model)
    o = _options(model, refine, robust, scale, threshold, seed, max_trials, max_iterations,
                 image_size, focal_px, principal_point, upright, noise_px, view,
                 view_tolerance_deg, view_origin)
    if candidates is not None:
        if model != "auto":
            raise InputError(f"candidates= are the models model='auto' chooses among; model "
                             f"{model!r} does not take them")
        cands = tuple(candidates) if not isinstance(candidates, str) else (candidates,)
        bad = [c for c in cands if c not in AUTO_CANDIDATES + ("orthographic",)]
        if not cands or bad:
            raise InputError(f"candidates must be a non-empty list of "
                             f"{', '.join(AUTO_CANDIDATES + ('orthographic',))}; got "
                             f"{list(cands) if not bad else bad}")
        o = replace(o, candidates=cands)
    x = as_points("points2d", points2d, (None, 2))
    X = as_points("points3d", points3d, (None, 3))
    if len(x) != len(X):
        raise InputError(
            f"points2d and points3d must have the same length (one mark per 3D point), got "
            f"{len(x)} and {len(X)}"
        )
    for name, arr in (("points2d", x), ("points3d", X)):
        if arr.size and np.abs(arr).max() > _MAX_COORDINATE:
            raise InputError(
                f"{name} has coordinates beyond {_MAX_COORDINATE:.0e}; marks are pixels and "
                "points are metres — check the units"
            )
    if model in ("perspective", "auto") and o.principal_point is None and len(x):
        o = replace(o, principal_point=0.5 * (x.min(axis=0) + x.max(axis=0)), guessed_pp=True)
    if model == "auto":
        return _auto(x, X, o)
    return _fit_model(x, X, model, o)


def _options(model: str, refine: object, robust: object, scale: object, threshold: object,
             seed: object, max_trials: object, max_iterations: object, image_size: object,
             focal_px: object, principal_point: object, upright: object, noise_px: object,
             view: object, view_tolerance_deg: object, view_origin: object) -> _Options:
    size = check_image_size(image_size)
    robust = as_flag("robust", robust)
    pinhole = model in ("perspective", "auto")
    for name, value, default in (("focal_px", focal_px, None),
                                 ("principal_point", principal_point, None),
                                 ("upright", upright, False)):
        if not pinhole and value is not default and value != default:
            raise InputError(f"{name}= is an option of model='perspective' (or 'auto'); model "
                             f"{model!r} does not take it")
    if noise_px is not None and model != "auto":
        raise InputError("noise_px= is the mark noise model='auto' scores the models with; "
                         f"model {model!r} does not use it")
    if threshold is not None and not robust:
        raise InputError("threshold= is the robust inlier threshold; pass robust=True with it")
    if view is None and view_tolerance_deg is not None:
        raise InputError("view_tolerance_deg= is how far the camera may be from a view hint; "
                         "pass view= with it")
    return _Options(
        refine=as_flag("refine", refine),
        robust=robust,
        scale=check_scale(model, scale),
        threshold=None if threshold is None else check_threshold(threshold),
        seed=as_int("seed", seed, minimum=0),
        max_trials=as_int("max_trials", max_trials, minimum=1),
        max_iterations=as_int("max_iterations", max_iterations, minimum=1),
        image_size=size,
        focal=check_focal(focal_px),
        principal_point=check_principal_point(principal_point, size),
        upright=as_flag("upright", upright),
        noise=check_noise(noise_px),
        view=None if view is None else view_direction(view),
        tolerance=(DEFAULT_VIEW_TOLERANCE_DEG if view_tolerance_deg is None
                   else check_view_tolerance(view_tolerance_deg)),
        origin=None if view_origin is None else as_points("view_origin", view_origin, (3,)),
    )


def _need(model: str, o: _Options) -> int:
    return 3 if model == "perspective" and o.focal is not None else MIN_POINTS[model]


def _fit_model(x: np.ndarray, X: np.ndarray, model: str, o: _Options) -> Camera:
    """One model's camera, its view hint, alternatives and warnings (model ≠ 'auto')."""
    need = _need(model, o)
    if len(x) < need:
        raise DegenerateInputError(
            f"model {model!r} needs at least {need} marks, got {len(x)} "
            f"(marks needed per model: {_NEEDS})"
        )
    check_duplicates(X)
    check_spread(X, model)
    n = len(x)
    threshold = o.threshold
    if o.robust:
        threshold = default_threshold(x) if threshold is None else threshold
        if n <= need:
            raise DegenerateInputError(
                f"robust=True needs more than {need} marks for model {model!r} to tell a "
                f"mis-click from the rest, got {n}"
            )
    origin = X.mean(axis=0) if o.origin is None else o.origin
    target = None if o.view is None else ViewTarget(o.view[1], o.tolerance)
    solve = partial(_solve, model=model, o=o, target=target, origin=origin)
    try:
        if o.robust:
            sol, inliers, trials = ransac(
                x, X, solve, need, threshold, seed=o.seed, max_trials=o.max_trials,
                refine_samples=model in ("orthographic", "perspective"),
            )
        else:
            sol, inliers, trials = solve(x, X, o.refine), np.ones(n, dtype=bool), 0
    except np.linalg.LinAlgError as exc:  # a safety net: the checks above should prevent it
        raise DegenerateInputError(f"the marks are numerically degenerate ({exc})") from None
    kind = "projective" if model == "perspective" else model
    dof = sol.dof if sol.dof is not None else DOF[model]
    found = [_Found(sol.P, x, X, inliers, origin, kind)]
    for P in sol.others:
        try:
            found.append(_Found(P, x, X, inliers, origin, kind))
        except VdanimError:  # a degenerate matrix among the other solutions: not a camera
            continue
    cheirality_note = None
    if kind == "projective":
        found, cheirality_note = _cheiral(found, x, X, inliers, model, o, origin)
    chosen, view_check, warnings = _apply_view(found, o, target, origin, sol.constrained)
    alternatives = _alternatives(found, chosen, model, dof, o)
    warnings = _fit_warnings(x, X, inliers, model, dof) + warnings
    if cheirality_note is not None:
        warnings.insert(0, cheirality_note)
    if model == "perspective" and o.guessed_pp:
        cx, cy = o.principal_point
        warnings.insert(0, f"no image_size or principal_point: the principal point was taken at "
                           f"the centre of the marks' bounding box ({cx:.0f}, {cy:.0f}); pass "
                           "image_size= (the image centre) or principal_point=")
    if alternatives and o.view is None:
        views = "; ".join(f"{describe_viewpoint(f.viewpoint)} ({f.rms:.2f} px)"
                          for f in (chosen, *(_Found.of(c, origin) for c in alternatives)))
        warnings.append(
            f"the marks fit {1 + len(alternatives)} mirror views about as well (within "
            f"×{ALTERNATIVE_FACTOR:g} of the best rms): {views}; pass view= to choose"
        )
    initial = np.linalg.norm(project(sol.P_initial, X[inliers]) - x[inliers], axis=1)
    fit = CameraFit(
        residuals=chosen.residuals,
        rms=chosen.rms,
        inliers=inliers,
        iterations=sol.iterations,
        converged=sol.converged,
        dof=dof,
        initial_rms=_rms(initial),
        ambiguous=bool(alternatives),
        alternative=alternatives[0].P.copy() if alternatives else None,
        threshold=threshold,
        trials=trials,
        model=model,
        warnings=tuple(warnings),
        alternatives=alternatives,
        view=view_check,
    )
    return Camera(chosen.P, kind, o.image_size, fit)


def _cheiral(found: list[_Found], x: np.ndarray, X: np.ndarray, inliers: np.ndarray,
             model: str, o: _Options, origin: np.ndarray) -> tuple[list[_Found], str | None]:
    """The cameras of ``found`` that see every inlier point in front of them (cheirality,
    HZ §21.1), the solver's first choice first, and a warning or None.

    A projective P can fit marks with some points behind it — π maps a point behind the
    camera to the pixel of its mirror image — so a small rms proves nothing; such a fit is
    never returned. When none of ``found`` sees every point, the best pinhole camera with
    every point in front (the perspective solver, which keeps the depths positive) is
    returned with a warning; when there is none either, a :class:`DegenerateInputError`
    names the points the best fit put behind the camera."""
    keep = [f for f in found if in_front(f.P, X[inliers], False).all()]
    if keep:
        return keep, None
    idx = np.flatnonzero(inliers)
    behind = idx[~in_front(found[0].P, X[inliers], False)]
    shown = ", ".join(map(str, behind[:8])) + (f" and {len(behind) - 8} more"
                                               if len(behind) > 8 else "")
    what = (f"the best {model} fit (rms {found[0].rms:.2g} px) puts {len(behind)} of "
            f"{len(idx)} points behind the camera (marks {shown})")
    if model == "projective" and len(idx) >= MIN_POINTS["perspective"]:
        if o.image_size is not None:
            pp = 0.5 * np.asarray(o.image_size, dtype=np.float64)
        else:
            pp = 0.5 * (x[idx].min(axis=0) + x[idx].max(axis=0))
        try:
            sol = resect_perspective(x[idx], X[idx], pp, None, False, o.refine,
                                     o.max_iterations, None, origin)
            pinhole = _Found(sol.P, x, X, inliers, origin, "projective")
        except VdanimError:
            pinhole = None
        if pinhole is not None and in_front(pinhole.P, X[inliers], False).all():
            return [pinhole], (
                f"{what}, which no drawing can show; this is the best pinhole camera with "
                f"every point in front (rms {pinhole.rms:.2f} px) — check the marks")
    raise DegenerateInputError(
        f"no {model} camera sees all the marked points in front of it: {what}; marks of a "
        "drawing show points in front of its camera — check that each mark is on its point"
    )


class _Found:
    """A camera the solver found: P, residuals (N,) over every mark, inlier RMS, viewpoint."""

    def __init__(self, P: np.ndarray, x: np.ndarray, X: np.ndarray, inliers: np.ndarray,
                 origin: np.ndarray, kind: str) -> None:
        self.camera = Camera(P, kind)  # validates the structure
        self.P = self.camera.P
        self.residuals = np.linalg.norm(project(self.P, X) - x, axis=1)
        self.rms = _rms(self.residuals[inliers])
        self.inliers = inliers
        self.viewpoint = self.camera.viewpoint(origin)

    @classmethod
    def of(cls, cam: Camera, origin: np.ndarray) -> _Found:
        out = cls.__new__(cls)
        out.camera, out.P = cam, cam.P
        assert cam.fit is not None
        out.residuals, out.rms, out.inliers = cam.fit.residuals, cam.fit.rms, cam.fit.inliers
        out.viewpoint = cam.viewpoint(origin)
        return out


def _solve(x: np.ndarray, X: np.ndarray, refine: bool, *, model: str, o: _Options,
           target: ViewTarget | None, origin: np.ndarray) -> SolverResult:
    if model == "projective":
        return resect_projective(x, X, refine, o.max_iterations)
    if model == "affine":
        return resect_affine(x, X)
    if model == "perspective":
        assert o.principal_point is not None  # recover() sets it
        return resect_perspective(x, X, o.principal_point, o.focal, o.upright, refine,
                                  o.max_iterations, target, origin)
    scale = o.scale if model == "orthographic" else None  # auto passes scale= for ortho only
    return resect_scaled_orthographic(x, X, scale, refine, o.max_iterations, target)


def _apply_view(found: list[_Found], o: _Options, target: ViewTarget | None,
                origin: np.ndarray, constrained: bool) -> tuple[_Found, ViewCheck | None,
                                                                list[str]]:
    """The chosen camera, the view check and its warnings. The rotation models' solvers
    already chose (``found[0]``); for the others, the best of ``found`` within the tolerance."""
    if target is None or o.view is None:
        return found[0], None, []
    label, d = o.view
    free = min(found, key=lambda f: f.rms)
    chosen = found[0]
    inside = [f for f in found if angle_deg(f.viewpoint, d) <= target.tolerance_deg]
    if not constrained and inside:
        chosen = min(inside, key=lambda f: f.rms)
    angle = angle_deg(chosen.viewpoint, d)
    slack = VIEW_SLACK_DEG if constrained else 0.0
    met = angle <= target.tolerance_deg + slack
    free_angle = angle_deg(free.viewpoint, d)
    hint = f"view={label!r}" if label in ("front", "back", "left", "right", "top",
                                          "bottom") else f"view={label}"
    warnings = []
    if not met:
        warnings.append(
            f"the marks disagree with {hint}: the closest camera of this model is {angle:.0f}° "
            f"from it (tolerance {target.tolerance_deg:g}°); the hint could not be applied — "
            "use 'perspective' or 'weak_perspective', which can be held to a view"
        )
    elif constrained:
        warnings.append(
            f"the marks disagree with {hint}: their best fit is {free_angle:.0f}° from it "
            f"({describe_viewpoint(free.viewpoint)}, rms {free.rms:.2f} px); held within "
            f"{target.tolerance_deg:g}°, the rms is {chosen.rms:.2f} px"
        )
    elif chosen.rms > ALTERNATIVE_FACTOR * max(free.rms, ALTERNATIVE_FLOOR_PX):
        warnings.append(
            f"{hint} chose a camera with rms {chosen.rms:.2f} px; the marks prefer a view "
            f"{free_angle:.0f}° from the hint ({describe_viewpoint(free.viewpoint)}, rms "
            f"{free.rms:.2f} px)"
        )
    check = ViewCheck(label, d.copy(), float(target.tolerance_deg), origin.copy(), angle,
                      bool(met), bool(constrained), free_angle, free.rms)
    return chosen, check, warnings


def _alternatives(found: list[_Found], chosen: _Found, model: str, dof: int,
                  o: _Options) -> tuple[Camera, ...]:
    """The other cameras within ALTERNATIVE_FACTOR of the best RMS, best first, as Cameras
    with their own fits (no alternatives of their own)."""
    best = min(f.rms for f in found)
    limit = ALTERNATIVE_FACTOR * max(best, ALTERNATIVE_FLOOR_PX)
    cos_same = np.cos(np.radians(2.0))
    out: list[_Found] = []
    for f in sorted(found, key=lambda f: f.rms):
        if f is chosen or f.rms > limit or float(f.viewpoint @ chosen.viewpoint) > cos_same:
            continue
        if any(float(f.viewpoint @ g.viewpoint) > cos_same for g in out):
            continue
        out.append(f)
    cams = []
    for f in out[:MAX_ALTERNATIVES]:
        fit = CameraFit(residuals=f.residuals, rms=f.rms, inliers=f.inliers, iterations=0,
                        converged=True, dof=dof, initial_rms=f.rms, model=model)
        cams.append(Camera(f.P, f.camera.model, o.image_size, fit))
    return tuple(cams)


def _fit_warnings(x: np.ndarray, X: np.ndarray, inliers: np.ndarray, model: str,
                  dof: int) -> list[str]:
    out = [redundancy_warning(int(inliers.sum()), dof, model),
           thin_warning(thinness(X[inliers]), model)]
    return [w for w in out if w is not None]


def _auto(x: np.ndarray, X: np.ndarray, o: _Options) -> Camera:
    """``model='auto'``: fit the candidates, score them by GRIC, return the winner."""
    n = len(x)
    base = AUTO_CANDIDATES if o.candidates is None else tuple(
        c for c in o.candidates if c != "orthographic")
    candidates = list(base) + (["orthographic"] if o.scale is not None and (
        o.candidates is None or "orthographic" in o.candidates) else [])
    if not candidates:
        raise InputError("candidates=('orthographic',) needs scale= (pixels per metre)")
    fitted: dict[str, Camera] = {}
    skipped: list[tuple[str, str]] = []
    unchecked: dict[str, Camera] = {}
    errors: list[VdanimError] = []
    for m in candidates:
        if n < _need(m, o):
            skipped.append((m, f"needs {_need(m, o)} marks, got {n}"))
            continue
        if m in ("projective", "affine") and (t := thinness(X)) < THIN:
            skipped.append((m, f"the points are nearly coplanar (thickness {100 * t:.0f} %), "
                               "which leaves its depth axis unchecked"))
            continue
        try:
            cam = _fit_model(x, X, m, o)
        except VdanimError as exc:
            skipped.append((m, str(exc)))
            errors.append(exc)
            continue
        assert cam.fit is not None
        if redundancy(cam.fit.n_inliers, cam.fit.dof) < CHECK_MARGIN:
            unchecked[m] = cam
            continue
        fitted[m] = cam
    pool = fitted or unchecked
    if not pool:
        if errors:
            raise type(errors[0])(f"model='auto': no candidate could be fitted — {errors[0]}")
        raise DegenerateInputError(f"model='auto' needs at least {MIN_POINTS['auto']} marks "
                                   f"(got {n}) or more varied points")
    if fitted:
        skipped += [(m, f"{n} marks leave {redundancy(c.fit.n_inliers, c.fit.dof)} numbers to "
                        f"check its {c.fit.dof} dof (fewer than {CHECK_MARGIN})")
                    for m, c in unchecked.items() if c.fit is not None]
    if o.view is not None:  # the hint first: models that meet it compete, if any do
        meet = {m: c for m, c in pool.items() if c.fit is not None and c.fit.view is not None
                and c.fit.view.met}
        if meet and len(meet) < len(pool):
            skipped += [(m, f"misses the view hint ({c.fit.view.angle_deg:.0f}° from it)")
                        for m, c in pool.items()
                        if m not in meet and c.fit is not None and c.fit.view is not None]
            pool = meet
    sel = select([(m, c.fit.residuals, c.fit.inliers, c.fit.dof, c.fit.warnings)
                  for m, c in pool.items() if c.fit is not None], o.noise, skipped)
    win = pool[sel.winner]
    assert win.fit is not None
    return Camera(win.P, win.model, win.image_size, replace(win.fit, selection=sel))


def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r * r))) if len(r) else float("nan")
