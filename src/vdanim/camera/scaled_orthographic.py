"""Scaled orthographic resection — the weak perspective camera ``[s·R₂ | t; 0 0 0 1]`` (s, a
rotation and t: 6 dof) and the orthographic camera, the same with s given (5 dof) — from marks
``x`` (N, 2) pixels and world points ``X`` (N, 3), N ≥ 3, not collinear.

In normalised coordinates (similarities, which keep the camera scaled orthographic) both
centroids are at the origin, and for any s and R the least-squares t maps centroid onto
centroid, so t̃ = 0 exactly: only s and R are optimised, on residuals s·R₂X̃ᵢ − x̃ᵢ.

Starting guesses, each refined by Levenberg–Marquardt (rotation updated as exp([ω]×)·R,
scale as s·eʰ), the lowest cost winning:

1. N ≥ 4, not coplanar: the affine Gold Standard M̃ = UΣVᵀ projected to the nearest scaled
   orthographic camera s·U·Vᵀ, s = (σ₁ + σ₂)/2 (ALGORITHMS.md).
2. Always (this is what makes N = 3 and coplanar marks work): fit the points' best plane,
   with in-plane coordinates aᵢ (2,), and solve x̃ᵢ = A aᵢ for A (2, 2) by least squares.
   A = s·C where C is the upper-left block of a rotation expressed in the plane's frame:
   s = σ₁(A), C = A/s = U diag(1, ρ) Vᵀ, and the missing column q with C Cᵀ + q qᵀ = I is
   q = ±√(1 − ρ²)·u₂ — two mirror-image solutions (the Necker reversal; Huttenlocher &
   Ullman 1990 for the 3-point case).

For coplanar points (and so for exactly 3 marks) both signs project every point identically:
the camera is genuinely two-fold ambiguous. The solver then returns the better one (the
first, on a tie) and reports the other as ``alternative``. For nearly planar points the two
are distinct local minima of nearly equal cost; every distinct one is in ``others``. A view
hint chooses among them (:func:`vdanim.camera.branches.meet_view`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vdanim.camera.affine import affine_rows
from vdanim.camera.branches import (
    ViewTarget,
    distinct,
    look_rotation,
    meet_view,
    rotation,
    solve_starts,
)
from vdanim.camera.fit import SolverResult
from vdanim.camera.normalize import denormalize_camera, normalize_points
from vdanim.errors import DegenerateInputError
from vdanim.rotations import cross3
from vdanim.tolerances import tol

__all__ = ["resect_scaled_orthographic", "affine_start", "planar_starts", "rotation_from_rows"]

_TIE = 1e-6  #: relative cost difference below which two mirror solutions count as tied

State = tuple[np.ndarray, float]  #: (R (3, 3) world→camera, s) in normalised coordinates


def rotation_from_rows(r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """The rotation (3, 3) with rows ``r1``, ``r2`` (3,) (orthonormal) and r1 × r2."""
    return np.stack([r1, r2, cross3(r1, r2)])


def affine_start(xn: np.ndarray, Xn: np.ndarray) -> State:
    """Nearest scaled orthographic camera (R (3, 3), s) to the affine Gold Standard of
    centred normalised marks ``xn`` (N, 2) and points ``Xn`` (N, 3), N ≥ 4, not coplanar."""
    U2, S2, V2t = np.linalg.svd(affine_rows(xn, Xn), full_matrices=False)
    R2 = U2 @ V2t
    return rotation_from_rows(R2[0], R2[1]), float(S2.mean())


def planar_starts(xn: np.ndarray, Xn: np.ndarray, basis: np.ndarray) -> list[State]:
    """The two mirror-image cameras (R, s) that fit the points' best plane (module doc, 2),
    for centred normalised marks ``xn`` (N, 2) and points ``Xn`` (N, 3).
    ``basis`` (3, 3): rows = two in-plane axes and the normal, right-handed."""
    a = Xn @ basis[:2].T  # (N, 2) in-plane coordinates
    A = np.linalg.lstsq(a, xn, rcond=None)[0].T  # x̃ ≈ A a
    Ua, Sa, Vat = np.linalg.svd(A)
    if not Sa[0] > tol.zero:
        raise DegenerateInputError("the marks do not move with the 3D points (all at one pixel)")
    C = A / Sa[0]
    q = np.sqrt(max(0.0, 1.0 - (Sa[1] / Sa[0]) ** 2)) * Ua[:, 1]
    starts = []
    for sign in (1.0, -1.0):
        W = np.column_stack([C, sign * q])  # (2, 3), orthonormal rows, plane frame
        R2 = W @ basis
        starts.append((rotation_from_rows(R2[0], R2[1]), float(Sa[0])))
    return starts


class ScaledOrthographicProblem:
    """Residuals s·(R X̃ᵢ)[:2] − x̃ᵢ of centred normalised marks ``xn`` (N, 2) and points
    ``Xn`` (N, 3); the scale is fitted unless ``fixed_scale``."""

    def __init__(self, xn: np.ndarray, Xn: np.ndarray, fixed_scale: bool) -> None:
        self.xn, self.Xn, self.fixed = xn, Xn, fixed_scale

    def fun(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """Residuals (2N,) and the Jacobian (2N, 3 or 4) w.r.t. the rotation step ω
        (∂(RX)/∂ω = −[RX]×) and, unless the scale is fixed, log s."""
        R, s = state
        xn, n = self.xn, len(self.Xn)
        Y = self.Xn @ R.T
        r = np.concatenate([s * Y[:, 0] - xn[:, 0], s * Y[:, 1] - xn[:, 1]])
        J = np.zeros((2 * n, 3 if self.fixed else 4))
        J[:n, 1] = s * Y[:, 2]
        J[:n, 2] = -s * Y[:, 1]
        J[n:, 0] = -s * Y[:, 2]
        J[n:, 2] = s * Y[:, 0]
        if not self.fixed:
            J[:n, 3] = s * Y[:, 0]
            J[n:, 3] = s * Y[:, 1]
        return r, J

    def step(self, state: State, h: np.ndarray) -> State:
        R, s = state
        return rotation(h[:3]) @ R, (s * float(np.exp(h[3])) if len(h) > 3 else s)

    def viewpoint(self, state: State) -> np.ndarray:
        """−(camera forward) = −r₃: the same from every point (the centre is at infinity)."""
        return -state[0][2]

    def seen_from(self, direction: np.ndarray, like: State) -> State:
        return look_rotation(-direction, -like[0][1]), like[1]

    def viewpoint_jacobian(self, state: State) -> np.ndarray:
        """∂(−r₃)/∂h (3, 3 or 4): the step exp([ω]×)·R moves r₃ by ω₁ r₂ − ω₂ r₁."""
        R = state[0]
        J = np.zeros((3, 3 if self.fixed else 4))
        J[:, 0] = -R[1]
        J[:, 1] = R[0]
        return J


def resect_scaled_orthographic(
    x: np.ndarray,
    X: np.ndarray,
    scale: float | None = None,
    refine: bool = True,
    max_iterations: int = 100,
    view: ViewTarget | None = None,
) -> SolverResult:
    """Weak perspective camera (``scale`` None) or orthographic camera with ``scale`` pixels
    per world unit, from ``x`` (N, 2) pixels and ``X`` (N, 3), N ≥ 3 not collinear.

    ``view``: a hint (unit viewpoint, tolerance) the returned camera meets if it can; the
    result's ``view`` is then None and :func:`vdanim.camera.resection.recover` measures it.
    ``others`` holds the other distinct solutions, best first.
    """
    T, xn = normalize_points(x, "marks")
    U, Xn = normalize_points(X, "3D points")
    _, sv, Vt = np.linalg.svd(Xn, full_matrices=False)
    if sv[1] <= tol.rank * sv[0]:
        raise DegenerateInputError(
            "the 3D points are collinear, so the rotation about their line is undetermined; "
            "add a mark off that line"
        )
    coplanar = len(Xn) < 4 or sv[2] <= tol.rank * sv[0]
    basis = rotation_from_rows(Vt[0], Vt[1])
    starts = [] if coplanar else [affine_start(xn, Xn)]
    starts += planar_starts(xn, Xn, basis)
    fixed = scale is not None
    if fixed:
        s_fixed = float(scale) * T[0, 0] / U[0, 0]  # pixels per world unit, normalised
        starts = [(R, s_fixed) for R, _ in starts]
    problem = ScaledOrthographicProblem(xn, Xn, fixed)
    branches = solve_starts(problem, starts, refine, max_iterations)
    if not branches:
        raise DegenerateInputError("no scaled orthographic camera fits these marks")

    def camera(state: Any) -> np.ndarray:
        R, s = state
        Pn = np.zeros((3, 4))
        Pn[:2, :3] = s * R[:2]
        Pn[2, 3] = 1.0
        return denormalize_camera(Pn, T, U)

    best = branches[0]
    iterations = sum(b.iterations for b in branches)
    constrained = False
    if view is not None:
        chosen, constrained = meet_view(problem, distinct(branches), view, refine,
                                        max_iterations)
        iterations += 0 if any(chosen is b for b in branches) else chosen.iterations
        best = chosen
    alternative = None
    for other in branches:
        if other is best:
            continue
        tied = other.cost - best.cost <= _TIE * max(best.cost, other.cost) + tol.zero**2 * len(xn)
        apart = np.abs(other.state[0][2] - best.state[0][2]).max() > np.sqrt(tol.rank)
        if tied and apart:
            alternative = camera(other.state)
            break
    others = tuple(camera(b.state) for b in distinct([best] + branches)[1:])
    return SolverResult(
        camera(best.state),
        camera(starts[0]),
        iterations,
        bool(best.converged),
        alternative,
        others,
        constrained=constrained,
    )
