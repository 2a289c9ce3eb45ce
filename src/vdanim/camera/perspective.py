"""Perspective resection: a pinhole camera with the priors a drawing usually satisfies —
square pixels, zero skew, a known principal point (cx, cy) — from marks ``x`` (N, 2) pixels
and world points ``X`` (N, 3), N ≥ 4 (3 with the focal length given), not collinear.

    P = K [R | t],   K = [[f, 0, cx], [0, f, cy], [0, 0, 1]]

7 parameters (R, t, f), 6 with f given, one fewer again with ``upright`` (no roll about the
viewing axis: the camera's x axis stays horizontal, perpendicular to world +Y). Unlike the
11-dof DLT this needs no points off a plane: the priors replace the constraints coplanar
points cannot give, so six torso marks of a drawing over-determine it.

Solved in normalised coordinates — image: (x − c)·k with k = √2 / (mean distance of the marks
from their centroid), so the principal point stays at 0; world: HZ §4.4.4 — both similarities,
so the pixel cost is k² times the normalised one and the minimiser the same camera.

Starting guesses, each refined by Levenberg–Marquardt (rotation exp([ω]×)·R, translation
additive, focal f·eʰ):

1. the rotations of the scaled orthographic fits — the nearest scaled orthographic camera to
   the affine fit when the points are not coplanar, and both mirror-image planar solutions
   (:mod:`vdanim.camera.scaled_orthographic`) — each with
   a. f and t by linear least squares for that rotation: ũ·(r₃·X̃ + t_z) = f·(r₁·X̃ + t_x)
      and likewise for ṽ are linear in (f, f·t_x, f·t_y, t_z)
      (:meth:`PerspectiveProblem.linear_start`), and
   b. the centroid at :data:`DEPTHS` × the points' radius, f = s·depth matching the scale s
      (with f given: the one depth f/s);
2. the normalised DLT (N ≥ 6, points at least 10 % thick) decomposed (HZ §6.2.4) and
   projected onto the priors: its rotation and centre, f = √(fx·fy).

Every start gets a few iterations; the cheapest with distinct viewpoints go on (the best to
convergence, the others — candidates for ``alternatives`` — for a few more), see
:func:`vdanim.camera.branches.solve_starts`. The other distinct local minima are returned as
``others``: for nearly planar marks and far cameras they include the Necker twin.

Upright: a start's rotation is projected (x axis made horizontal), and each LM step turns
the camera about its own x axis and about world +Y only — R ← Rx(a)·R·Ry(b)ᵀ — which keeps
the x axis exactly horizontal.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vdanim.camera.branches import (
    ViewTarget,
    distinct,
    look_rotation,
    meet_view,
    rotation,
    solve_starts,
)
from vdanim.camera.decompose import decompose_projective
from vdanim.camera.fit import SolverResult
from vdanim.camera.normalize import normalize_points
from vdanim.camera.projective import dlt
from vdanim.camera.scaled_orthographic import affine_start, planar_starts, rotation_from_rows
from vdanim.errors import DegenerateInputError
from vdanim.rotations import cross3
from vdanim.tolerances import tol

__all__ = ["resect_perspective", "PerspectiveProblem", "DEPTHS", "MAX_DEPTH", "perspective_dof"]

#: starting depths of the points' centroid, in units of the points' radius (their largest
#: distance from the centroid): from a close-up to nearly affine
DEPTHS = (2.0, 8.0)
#: LM iterations every start gets before only the best distinct ones are refined further
_SCREEN = 5
#: the DLT start is tried only for points at least this thick (σ₃/σ₁): thinner, its depth
#: column is guessed from the thickness (vdanim.camera.selection.THIN)
_DLT_THICKNESS = 0.1
_UP = np.array([0.0, 1.0, 0.0])
_MIN_DEPTH = 1e-6  #: a point nearer the camera plane than this (× the scene) is behind it
#: the farthest a perspective camera goes, in radii of the points (their largest distance
#: from the centroid): beyond it the image differs from weak perspective by < 0.1 %
MAX_DEPTH = 1000.0

State = tuple[np.ndarray, np.ndarray, float]  #: (R (3, 3), t (3,), f), normalised


def perspective_dof(focal_given: bool, upright: bool) -> int:
    """Parameters of a perspective fit: 7 (R, t, f), 6 with f given, one fewer upright."""
    return 7 - int(focal_given) - int(upright)


def _upright(R: np.ndarray) -> np.ndarray:
    """The nearest rotation (3, 3) whose first row (camera x) is perpendicular to world +Y."""
    r1 = R[0] - (R[0] @ _UP) * _UP
    if np.linalg.norm(r1) <= 1e-9:  # x axis straight up or down: use the forward direction
        r1 = cross3(R[2], _UP)
    r1 /= np.linalg.norm(r1)
    r3 = R[2] - (R[2] @ r1) * r1
    r3 /= np.linalg.norm(r3)
    return np.stack([r1, cross3(r3, r1), r3])


class PerspectiveProblem:
    """Residuals f·(Xc_x, Xc_y)/Xc_z − ũᵢ with Xc = R X̃ᵢ + t, for marks ``u`` (N, 2) relative
    to the principal point and points ``Xn`` (N, 3), both normalised; ``focal`` fixes f
    (normalised), ``upright`` removes the roll; ``origin`` (3,) normalised, is the point
    viewpoints are measured from."""

    def __init__(self, u: np.ndarray, Xn: np.ndarray, focal: float | None, upright: bool,
                 origin: np.ndarray) -> None:
        self.u, self.Xn, self.focal, self.upright, self.origin = u, Xn, focal, upright, origin
        self.depth_floor = _MIN_DEPTH * max(1.0, float(np.abs(Xn).max()))
        self.max_depth = MAX_DEPTH * float(np.linalg.norm(Xn, axis=1).max())
        self._jw = np.empty((2 * len(Xn), 3))  # scratch for the rotation columns

    @property
    def n_params(self) -> int:
        return (2 if self.upright else 3) + 3 + (0 if self.focal is not None else 1)

    def fun(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        R, t, f = state
        n = len(self.Xn)
        Y = self.Xn @ R.T
        Xc = Y + t
        z = Xc[:, 2]
        if z.min() <= self.depth_floor:  # a point on or behind the camera plane
            return np.full(2 * n, np.inf), np.zeros((2 * n, self.n_params))
        iz = 1.0 / z
        pu, pv = f * Xc[:, 0] * iz, f * Xc[:, 1] * iz
        r = np.concatenate([pu - self.u[:, 0], pv - self.u[:, 1]])
        fz, uz, vz = f * iz, pu * iz, pv * iz
        # ∂u/∂Xc = (f/z, 0, −u/z), ∂v/∂Xc = (0, f/z, −v/z); ∂Xc/∂ω = −[Y]× (left-multiplied
        # rotation step); ∂Xc/∂(a, b, log t_z) = (t_z e₁, t_z e₂, t) (:meth:`step`);
        # ∂(u, v)/∂log f = (u, v)
        J = np.zeros((2 * n, self.n_params))
        Jw = self._jw
        Jw[:n, 0] = -uz * Y[:, 1]
        Jw[:n, 1] = fz * Y[:, 2] + uz * Y[:, 0]
        Jw[:n, 2] = -fz * Y[:, 1]
        Jw[n:, 0] = -fz * Y[:, 2] - vz * Y[:, 1]
        Jw[n:, 1] = vz * Y[:, 0]
        Jw[n:, 2] = fz * Y[:, 0]
        if self.upright:  # ω = a·e₁ (about the camera's x) − b·R·Ŷ (about world +Y)
            J[:, 0] = Jw[:, 0]
            J[:, 1] = -(Jw @ R[:, 1])
            k = 2
        else:
            J[:, :3] = Jw
            k = 3
        tx, ty, tz = t
        J[:n, k] = fz * tz
        J[:n, k + 2] = fz * tx - uz * tz
        J[n:, k + 1] = fz * tz
        J[n:, k + 2] = fz * ty - vz * tz
        if self.focal is None:
            J[:n, k + 3] = pu
            J[n:, k + 3] = pv
        return r, J

    def step(self, state: State, h: np.ndarray) -> State:
        """Rotation exp([ω]×)·R (upright: Rx(a)·R·Ry(b)ᵀ); translation t = t_z·(a, b, 1) with
        a, b additive and t_z multiplicative, f multiplicative. In (log t_z, log f) the far
        limit — both growing at a fixed ratio, the camera tending to weak perspective — is
        a straight line that LM follows in a few steps instead of creeping along a curve;
        the depth stops at :data:`MAX_DEPTH` radii (perspective effects below 0.1 %)."""
        R, t, f = state
        if self.upright:
            R = rotation(np.array([h[0], 0.0, 0.0])) @ R @ rotation(-h[1] * _UP)
            k = 2
        else:
            R = rotation(h[:3]) @ R
            k = 3
        tz = t[2] * float(np.exp(h[k + 2]))
        ratio = 1.0
        if tz > self.max_depth:
            ratio, tz = self.max_depth / tz, self.max_depth
        t = tz * np.array([t[0] / t[2] + h[k], t[1] / t[2] + h[k + 1], 1.0])
        if self.focal is None:
            f = f * float(np.exp(h[k + 3])) * ratio  # at the depth limit, keep f/t_z
        return R, t, f

    def center(self, state: State) -> np.ndarray:
        R, t, _ = state
        return -R.T @ t

    def viewpoint(self, state: State) -> np.ndarray:
        d = self.center(state) - self.origin
        return d / max(float(np.linalg.norm(d)), tol.zero)

    def viewpoint_jacobian(self, state: State) -> np.ndarray:
        """∂v/∂h (3, k), v = (C − o)/‖C − o‖, C = −Rᵀt: the rotation step moves C by
        −Rᵀ[t]×ω, the translation step by −Rᵀ δt with δt = (t_z δa, t_z δb, t δlog t_z);
        the focal length does not move it."""
        R, t, _ = state
        d = self.center(state) - self.origin
        dist = max(float(np.linalg.norm(d)), tol.zero)
        v = d / dist
        proj = (np.eye(3) - np.outer(v, v)) / dist
        tx = np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])
        dC_dw = -R.T @ tx
        if self.upright:  # ω = a·e₁ − b·R·Ŷ
            dC_dw = np.column_stack([dC_dw[:, 0], -dC_dw @ R[:, 1]])
        M = np.array([[t[2], 0.0, t[0]], [0.0, t[2], t[1]], [0.0, 0.0, t[2]]])
        cols = [dC_dw, -R.T @ M]
        if self.focal is None:
            cols.append(np.zeros((3, 1)))
        return proj @ np.hstack(cols)

    def seen_from(self, direction: np.ndarray, like: State) -> State:
        R0, _, f = like
        distance = float(np.linalg.norm(self.center(like) - self.origin))
        R = look_rotation(-direction, -R0[1])
        if self.upright:
            R = _upright(R)
        C = self.origin + distance * direction
        return R, -R @ C, f

    def linear_start(self, R: np.ndarray) -> State | None:
        """f and t for a given rotation ``R``, by linear least squares: with Xc = R X̃ + t,
        ũ·(r₃·X̃ + t_z) = f·(r₁·X̃) + f·t_x and likewise for ṽ — linear in (f, f·t_x, f·t_y,
        t_z) (with f given, in (t_x, t_y, t_z) after dividing by f). None if it puts the
        camera's focal length or the points' depth below zero."""
        Y = self.Xn @ R.T
        u, v, n = self.u[:, 0], self.u[:, 1], len(Y)
        A = np.zeros((2 * n, 4))
        A[:n, 0], A[n:, 0] = Y[:, 0], Y[:, 1]
        A[:n, 1], A[n:, 2] = 1.0, 1.0
        A[:n, 3], A[n:, 3] = -u, -v
        b = np.concatenate([u * Y[:, 2], v * Y[:, 2]])
        if self.focal is not None:  # known f: unknowns (t_x, t_y, t_z), columns scaled by f
            A = np.column_stack([A[:, 1] * self.focal, A[:, 2] * self.focal, A[:, 3]])
            b = b - np.concatenate([Y[:, 0], Y[:, 1]]) * self.focal
            sol = np.linalg.lstsq(A, b, rcond=None)[0]
            f, t = self.focal, sol
        else:
            sol = np.linalg.lstsq(A, b, rcond=None)[0]
            f = float(sol[0])
            if not f > 0:
                return None
            t = np.array([sol[1] / f, sol[2] / f, sol[3]])
        if not np.all(np.isfinite(t)) or (Y[:, 2] + t[2]).min() <= self.depth_floor:
            return None
        return R, t, f

    def starts(self, rotations: list[tuple[np.ndarray, float]],
               dlt_start: State | None) -> list[State]:
        """States from scaled orthographic rotations (R, s): the linear f, t of each, and the
        rotation at :data:`DEPTHS` × the points' radius, f = s·depth (module doc)."""
        radius = float(np.linalg.norm(self.Xn, axis=1).max())
        offset = self.u.mean(axis=0)  # the marks' centroid relative to the principal point
        out = []
        for R, s in rotations:
            if self.upright:
                R = _upright(R)
            lin = self.linear_start(R)
            if lin is not None:
                out.append(lin)
            depths = ([self.focal / s] if self.focal is not None
                      else [d * radius for d in DEPTHS])
            for Z in depths:
                f = self.focal if self.focal is not None else s * Z
                if Z <= radius * 1.05:  # a given focal that puts the points behind the camera
                    Z = 1.6 * radius
                out.append((R, np.array([offset[0] * Z / f, offset[1] * Z / f, Z]), f))
        if dlt_start is not None:
            out.append(dlt_start)
        return out


def _dlt_start(u: np.ndarray, Xn: np.ndarray, focal: float | None,
               upright: bool) -> State | None:
    """The DLT's rotation, centre and mean focal length, or None when it is not defined."""
    try:
        P = dlt(u, Xn)
        det = np.linalg.det(P[:, :3])
        if not np.isfinite(det) or abs(det) <= tol.rank * np.prod(np.linalg.norm(P[:, :3],
                                                                                axis=1)):
            return None  # centre at infinity: no pinhole to start from
        K, R, _ = decompose_projective(P)
    except (DegenerateInputError, np.linalg.LinAlgError):
        return None
    C = np.linalg.solve(P[:, :3], -P[:, 3])
    f = focal if focal is not None else float(np.sqrt(K[0, 0] * K[1, 1]))
    if upright:
        R = _upright(R)
    t = -R @ C
    if not (np.isfinite(f) and f > 0 and np.all(np.isfinite(t))):
        return None
    return R, t, f


def resect_perspective(
    x: np.ndarray,
    X: np.ndarray,
    principal_point: np.ndarray,
    focal_px: float | None = None,
    upright: bool = False,
    refine: bool = True,
    max_iterations: int = 100,
    view: ViewTarget | None = None,
    view_origin: np.ndarray | None = None,
) -> SolverResult:
    """Perspective camera P = K [R | t] (3, 4), K = [[f, 0, cx], [0, f, cy], [0, 0, 1]] in
    pixels, from marks ``x`` (N, 2) pixels and points ``X`` (N, 3) world units.

    ``principal_point`` (2,) pixels; ``focal_px`` f in pixels (None: fitted); ``upright``:
    no roll. ``view``/``view_origin`` (3,) world: a hint the camera meets if it can (see
    :func:`vdanim.camera.branches.meet_view`); viewpoints are measured from ``view_origin``
    (default: the points' centroid). ``others``: the other distinct local minima, best first.
    """
    T, xn = normalize_points(x, "marks")
    k = float(T[0, 0])  # xn = k (x − centroid); u: the same scale about the principal point
    u = (x - principal_point) * k
    U, Xn = normalize_points(X, "3D points")
    sU, m = U[0, 0], -U[:3, 3] / U[0, 0]  # X̃ = sU (X − m)
    _, sv, Vt = np.linalg.svd(Xn, full_matrices=False)
    if sv[1] <= tol.rank * sv[0]:
        raise DegenerateInputError(
            "the 3D points are collinear, so the rotation about their line is undetermined; "
            "add a mark off that line"
        )
    coplanar = len(Xn) < 4 or sv[2] <= tol.rank * sv[0]
    rotations = [] if coplanar else [affine_start(xn, Xn)]
    rotations += planar_starts(xn, Xn, rotation_from_rows(Vt[0], Vt[1]))
    focal = None if focal_px is None else float(focal_px) * k
    origin = np.zeros(3) if view_origin is None else sU * (view_origin - m)
    problem = PerspectiveProblem(u, Xn, focal, upright, origin)
    thin = len(Xn) < 4 or sv[2] < _DLT_THICKNESS * sv[0]
    dlt_start = None if thin or len(x) < 6 else _dlt_start(u, Xn, focal, upright)
    starts = problem.starts(rotations, dlt_start)
    branches = solve_starts(problem, starts, refine, max_iterations, screen=_SCREEN)
    if not branches:
        raise DegenerateInputError(
            "no perspective camera puts every point in front of it; check the marks"
        )

    def camera(state: Any) -> np.ndarray:
        R, t, f = state
        K = np.array([[f / k, 0.0, principal_point[0]], [0.0, f / k, principal_point[1]],
                      [0.0, 0.0, 1.0]])
        return K @ np.column_stack([R, t / sU - R @ m])

    found = distinct(branches)
    best = branches[0]
    iterations = sum(b.iterations for b in branches)
    constrained = False
    if view is not None:
        best, constrained = meet_view(problem, found, view, refine, max_iterations)
    others = tuple(camera(b.state) for b in distinct([best, *found])[1:])
    return SolverResult(
        camera(best.state),
        camera(best.start),
        iterations,
        bool(best.converged),
        None,
        others,
        perspective_dof(focal_px is not None, upright),
        constrained,
    )

