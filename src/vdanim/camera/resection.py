"""``recover``: a camera from marks ``points2d`` (N, 2) pixels (x right, y down) clicked on a
sketch and the world points ``points3d`` (N, 3) they mark (paper §4.2).

Checks the input at the boundary, dispatches to the model's solver
(:mod:`~vdanim.camera.projective`, :mod:`~vdanim.camera.affine`,
:mod:`~vdanim.camera.scaled_orthographic`), optionally through RANSAC
(:mod:`~vdanim.camera.robust`), and returns a :class:`~vdanim.camera.model.Camera` whose
``fit`` holds the residuals.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial

import numpy as np

from vdanim.camera.affine import resect_affine
from vdanim.camera.fit import CameraFit, SolverResult
from vdanim.camera.geometry import project
from vdanim.camera.model import DOF, MIN_POINTS, Camera, check_model
from vdanim.camera.projective import resect_projective
from vdanim.camera.robust import default_threshold, ransac
from vdanim.camera.scaled_orthographic import resect_scaled_orthographic
from vdanim.errors import DegenerateInputError, InputError, as_flag, as_int, as_points
from vdanim.tolerances import tol

__all__ = ["recover"]

_NEEDS = ", ".join(f"{m} {k}" for m, k in MIN_POINTS.items())
#: marks are pixels and points are metres: anything beyond this is a units mistake (and would
#: push the normalised solve toward the limits of float64)
_MAX_COORDINATE = 1e12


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
) -> Camera:
    """Recover the camera that projects ``points3d`` onto ``points2d``.

    Parameters
    ----------
    points2d : (N, 2) float, pixels, x right, y down, origin top-left.
    points3d : (N, 3) float, world units (metres), the points the marks are of.
    model : 'projective' (normalised DLT + Gold Standard, N ≥ 6, not coplanar), 'affine'
        (affine Gold Standard, N ≥ 4, not coplanar), 'weak_perspective' (N ≥ 3, not
        collinear) or 'orthographic' (N ≥ 3, not collinear, needs ``scale``).
    refine : run the maximum-likelihood refinement (Levenberg–Marquardt on reprojection
        error) after the linear start. The affine Gold Standard is already ML; it ignores this.
    robust : reject mis-clicked marks by RANSAC; ``cam.fit.rejected`` lists them.
    scale : orthographic only — pixels per world unit, known in advance (e.g. a model sheet
        drawn at a fixed scale, or a turnaround whose figure height in pixels is known).
    threshold : robust only — inlier threshold in pixels (default: 3 % of the diagonal of
        the marks' bounding box, at least 2 px).
    seed, max_trials : robust only — RANSAC's random seed (results are deterministic) and
        its cap on samples.
    max_iterations : cap on Levenberg–Marquardt iterations (≥ 1; ``refine=False`` skips the
        refinement).
    image_size : (width, height) of the sketch in pixels, stored on the camera.

    Returns
    -------
    Camera with ``fit``: per-mark residuals (pixels), their RMS, inliers, iterations.

    Raises
    ------
    InputError : wrong shapes, NaN/inf, complex numbers, mismatched lengths, unknown model,
        bad scale, and options of the wrong type (refine/robust not a bool, seed < 0,
        max_trials or max_iterations < 1).
    DegenerateInputError : too few marks, duplicated points, collinear points, coplanar
        points for 'projective'/'affine', or no consensus for ``robust``.
    """
    model = check_model(model)
    refine = as_flag("refine", refine)
    robust = as_flag("robust", robust)
    seed = as_int("seed", seed, minimum=0)
    max_trials = as_int("max_trials", max_trials, minimum=1)
    max_iterations = as_int("max_iterations", max_iterations, minimum=1)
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
    scale = _check_scale(model, scale)
    need = MIN_POINTS[model]
    if len(x) < need:
        raise DegenerateInputError(
            f"model {model!r} needs at least {need} marks, got {len(x)} "
            f"(marks needed per model: {_NEEDS})"
        )
    _check_duplicates(X)
    _check_spread(X, model)
    n = len(x)
    if robust:
        threshold = default_threshold(x) if threshold is None else _check_threshold(threshold)
        if n <= need:
            raise DegenerateInputError(
                f"robust=True needs more than {need} marks for model {model!r} to tell a "
                f"mis-click from the rest, got {n}"
            )
    elif threshold is not None:
        raise InputError("threshold= is the robust inlier threshold; pass robust=True with it")
    solve = partial(_solve, model=model, scale=scale, max_iterations=max_iterations)
    try:
        if robust:
            sol, inliers, trials = ransac(
                x, X, solve, need, threshold, seed=seed, max_trials=max_trials,
                refine_samples=model == "orthographic",
            )
        else:
            sol, inliers, trials = solve(x, X, refine), np.ones(n, dtype=bool), 0
    except np.linalg.LinAlgError as exc:  # a safety net: the checks above should prevent it
        raise DegenerateInputError(f"the marks are numerically degenerate ({exc})") from None
    residuals = np.linalg.norm(project(sol.P, X) - x, axis=1)
    initial = np.linalg.norm(project(sol.P_initial, X[inliers]) - x[inliers], axis=1)
    fit = CameraFit(
        residuals=residuals,
        rms=_rms(residuals[inliers]),
        inliers=inliers,
        iterations=sol.iterations,
        converged=sol.converged,
        dof=DOF[model],
        initial_rms=_rms(initial),
        ambiguous=sol.alternative is not None,
        alternative=sol.alternative,
        threshold=threshold,
        trials=trials,
    )
    return Camera(sol.P, model, image_size, fit)


def _solve(
    x: np.ndarray, X: np.ndarray, refine: bool, *, model: str, scale: float | None,
    max_iterations: int,
) -> SolverResult:
    if model == "projective":
        return resect_projective(x, X, refine, max_iterations)
    if model == "affine":
        return resect_affine(x, X)
    return resect_scaled_orthographic(x, X, scale, refine, max_iterations)


def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r * r))) if len(r) else float("nan")


def _check_scale(model: str, scale: object) -> float | None:
    if model != "orthographic":
        if scale is not None:
            raise InputError(
                f"scale= is only for model='orthographic' (a known pixels-per-unit scale); "
                f"model {model!r} estimates its own scale"
            )
        return None
    if scale is None:
        raise InputError(
            "model='orthographic' needs scale= (pixels per world unit, e.g. from a model "
            "sheet drawn at a known scale); use model='weak_perspective' to estimate it"
        )
    try:
        s = float(scale)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(
            f"scale must be a number of pixels per world unit, got {scale!r}"
        ) from None
    if not (np.isfinite(s) and s > 0):
        raise InputError(f"scale must be positive and finite (pixels per world unit), got {s}")
    return s


def _check_threshold(threshold: object) -> float:
    try:
        th = float(threshold)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        th = float("nan")
    if not (np.isfinite(th) and th > 0):
        raise InputError(f"threshold must be a positive number of pixels, got {threshold!r}")
    return th


def _check_duplicates(X: np.ndarray) -> None:
    """Raise if two 3D points coincide (to tol.merge relative to the scene's size)."""
    n = len(X)
    size = float(np.abs(X - X.mean(axis=0)).max())
    r = tol.merge * max(size, tol.zero)
    if n <= 256:
        d = X[:, None, :] - X[None, :, :]
        d2 = np.einsum("ijk,ijk->ij", d, d)
        d2.flat[:: n + 1] = np.inf  # a point is not its own duplicate
        pairs = np.argwhere(np.triu(d2 <= r * r)) if d2.min() <= r * r else ()
    else:
        from scipy.spatial import cKDTree

        pairs = cKDTree(X).query_pairs(r, output_type="ndarray")
    if len(pairs):
        i, j = sorted(pairs[0])
        raise DegenerateInputError(
            f"points3d rows {i} and {j} are the same point ({len(pairs)} duplicate pair(s)); "
            "each mark must be of a different 3D point — remove the repeated mark"
        )


def _check_spread(X: np.ndarray, model: str) -> None:
    """Raise for collinear points (any model) and coplanar points (projective, affine)."""
    sv = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    if sv[1] <= tol.rank * sv[0]:
        raise DegenerateInputError(
            "the 3D points are collinear: no camera model can be recovered from them; "
            "mark points off that line"
        )
    if model in ("projective", "affine") and (len(sv) < 3 or sv[2] <= tol.rank * sv[0]):
        raise DegenerateInputError(
            f"the 3D points are coplanar, and model {model!r} needs points off a plane "
            "(coplanar points fit a family of cameras); mark a point off that plane, or use "
            "model='weak_perspective' / 'orthographic', which accept coplanar points"
        )
