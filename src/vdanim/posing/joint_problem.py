"""The least-squares problem of the joint camera + pose fit
(:func:`vdanim.posing.fit_camera_and_pose`): Σ‖π(P Xᵢ) − xᵢ‖² over the camera's parameters
and the exp-maps of the chains' rotating joints together, every mark used — rigid marks at
their rest positions, posed joints where the pose puts them.

:class:`JointProblem` holds what stays fixed during a fit (the marks, which of them are
joints, the dofs, the limits, the chains); :meth:`JointProblem.least_squares` sets up the
Levenberg–Marquardt problem from a camera and a pose (:class:`JointLeastSquares`), and
:meth:`JointProblem.refine` solves it (:func:`vdanim.camera.lm.levenberg_marquardt`).

Solved in normalised coordinates (HZ §4.4.4: similarities T of the marks and U of the
starting points, fixed for the solve; the pixel cost is a constant times the normalised one,
so the minimiser is the same). The camera's parameters, per model: projective, the 12
entries of P̃ on the unit sphere (the scale is a gauge, as in the Gold Standard); affine, the
8 entries of its first two rows; weak perspective, s·R₂ and t (rotation step exp([ω]×)·R,
scale s·eʰ, t additive: 6); orthographic, the same with s fixed (5). The pose's: the dofs'
exp-maps, additive steps, reparametrised to |v| ≤ π and kept within the limits. Residual
Jacobian: ∂x̃/∂camera as in the resection solvers, and ∂x̃/∂v = ∂x̃/∂X̃ · s_U · ∂X/∂v with
∂X/∂v from :class:`vdanim.ik.PositionJacobian`.

Perspective (the pinhole with priors, ``camera_model="perspective"``): K [R | t] with square
pixels, no skew and the principal point kept where the first camera put it; R (rotation step
exp([ω]×)·R), t additive and f multiplicative — 7 parameters, 6 with ``focal_fixed``. Squash
and stretch adds the log bone scales of :mod:`vdanim.posing.stretch`'s groups (∂X/∂log s from
:meth:`vdanim.ik.PositionJacobian.evaluate_with_scales`), and :class:`~.stretch.Priors` adds
prior rows (pixels × the normalisation's scale, so they weigh as in pixels): bone scales
toward 1, left = right, least movement, and the viewpoint near a hint (its Jacobian by
central differences over the camera's steps: at most 12 columns of a 3-vector).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from vdanim.camera import Camera
from vdanim.camera.branches import rotation
from vdanim.camera.decompose import decompose_projective
from vdanim.camera.geometry import viewpoint as _viewpoint
from vdanim.camera.lm import levenberg_marquardt
from vdanim.camera.normalize import denormalize_camera, normalize_points

# the resection solvers' scaling of a projective P (det M > 0, ‖m₃‖ = 1); camera/ keeps it
# private and is not this module's to change
from vdanim.camera.projective import _canonical
from vdanim.errors import InputError
from vdanim.ik import JointLimits, PositionJacobian
from vdanim.pose import Pose
from vdanim.posing.stretch import Priors
from vdanim.rotations import reparametrize
from vdanim.skeleton import Skeleton

__all__ = ["JointProblem", "JointLeastSquares", "JOINT_FTOL"]

#: the refinement's stop: the cost change below this, relative
JOINT_FTOL = 1e-8

_PI_OVER_SQRT3 = np.pi / np.sqrt(3.0)

#: a camera state: projective (12,) and affine (8,) arrays; weak perspective and
#: orthographic (R (3, 3), s, t (2,))
CameraState = Any


@dataclass(frozen=True, eq=False)
class JointProblem:
    """What a joint camera + pose fit holds fixed. N marks, Nj of them joints.

    skeleton: the :class:`~vdanim.skeleton.Skeleton`.
    names: (N) the marks the fits use, in the order of the arrays below.
    x: (N, 2) float64 their marks, pixels.
    is_joint: (N,) bool — the marks that are joints (moved by the pose); the others are rigid
        points at their rest positions.
    joints: (Nj,) int64 the joint indices of the ``is_joint`` rows, in order.
    static: (N − Nj, 3) float64 the rest positions of the other rows, metres.
    dofs: (D,) int64 the joints whose exp-maps the refinement varies (the chains' rotating
        joints).
    limits: joint limits every step is kept within, or None.
    chains: the chains Algorithm 1 poses (joint names, chain root first).
    posed: the joint marks the chains move.
    rigid: the rigid marks (the root first); rejected: those a robust first camera rejected
        (not in ``names``); unused: joint marks left out of the fits.
    priors: the prior rows (bone scale groups, least movement, view hint), or None (the
        plain reprojection error). camera_model: "perspective" to refine a pinhole with
        priors (``focal_fixed``: keep its focal length), None for the camera's own model.
    """

    skeleton: Skeleton
    names: tuple[str, ...]
    x: np.ndarray
    is_joint: np.ndarray
    joints: np.ndarray
    static: np.ndarray
    dofs: np.ndarray
    limits: JointLimits | None = None
    chains: tuple[tuple[str, ...], ...] = ()
    posed: tuple[str, ...] = ()
    rigid: tuple[str, ...] = ()
    rejected: tuple[str, ...] = ()
    unused: tuple[str, ...] = ()
    priors: Priors | None = None
    camera_model: str | None = None
    focal_fixed: bool = False

    def __post_init__(self) -> None:
        n = len(self.names)
        nj = int(np.count_nonzero(self.is_joint))
        shapes = {"x": (self.x, (n, 2)), "is_joint": (self.is_joint, (n,)),
                  "joints": (self.joints, (nj,)), "static": (self.static, (n - nj, 3))}
        for name, (a, shape) in shapes.items():
            if np.shape(a) != shape:
                raise InputError(f"JointProblem.{name} must have shape {shape} for {n} marks "
                                 f"({nj} joints), got {np.shape(a)}")
        if np.asarray(self.is_joint).dtype != bool or np.ndim(self.dofs) != 1:
            raise InputError("JointProblem.is_joint must be bool (N,) and dofs (D,) indices")

    @cached_property
    def jacobian(self) -> PositionJacobian:
        """The joints' positions and their Jacobian with respect to the dofs' exp-maps."""
        groups = () if self.priors is None else self.priors.groups
        return PositionJacobian.build(self.skeleton, self.joints, self.dofs,
                                      scale_dofs=[j for g in groups for j in g])

    @property
    def n_scales(self) -> int:
        """G, the log bone scale parameters (0 without stretch)."""
        return 0 if self.priors is None else self.priors.n_scales

    def log_scales(self, pose: Pose) -> np.ndarray:
        """(G,) the group log-scales of ``pose`` (each group's head joint's scale)."""
        if not self.n_scales:
            return np.zeros(0)
        s = pose.scale_factors
        return np.log(np.array([s[g[0]] for g in self.priors.groups]))

    def prior_residuals(self, camera: Camera, pose: Pose) -> np.ndarray:
        """(k,) the prior rows at ``camera`` and ``pose``, pixels (none without priors)."""
        pr = self.priors
        if pr is None:
            return np.zeros(0)
        v = None
        if pr.view is not None:
            v = camera.viewpoint(pr.origin)
        vd = pose.rotations[self.dofs]
        return pr.rows(self.log_scales(pose), vd, v)[0]

    def objective(self, camera: Camera, pose: Pose) -> float:
        """√((Σ residuals² + Σ prior rows²) / N), pixels: the RMS with the prior counted
        (the plain RMS without priors)."""
        return self.scores(camera, pose)[1]

    def scores(self, camera: Camera, pose: Pose) -> tuple[np.ndarray, float]:
        """``(residuals (N,) px, objective)`` at ``camera`` and ``pose`` (:meth:`residuals`,
        :meth:`objective`), the residuals computed once for both."""
        r = self.residuals(camera, pose)
        q = self.prior_residuals(camera, pose)
        return r, float(np.sqrt((r @ r + q @ q) / max(len(r), 1)))

    def joint_marks(self) -> dict[str, np.ndarray]:
        """{joint name: (2,) pixel} of the joint marks the fits use."""
        return {n: self.x[k] for k, n in enumerate(self.names) if self.is_joint[k]}

    def points(self, pose: Pose) -> np.ndarray:
        """(N, 3) the marks' 3D points, metres: the joints at ``pose``, the others at rest."""
        X = np.zeros((len(self.names), 3))
        # the marked joints alone (their ancestors' forward kinematics, not the whole tree)
        X[self.is_joint] = self.jacobian.positions(pose.root, pose.rotations, pose.scales)
        X[~self.is_joint] = self.static
        return X

    def residuals(self, camera: Camera, pose: Pose) -> np.ndarray:
        """(N,) pixels between each mark and the projection of its point through ``camera``."""
        return np.linalg.norm(np.asarray(camera.project(self.points(pose))) - self.x, axis=1)

    def least_squares(self, camera: Camera, pose: Pose) -> JointLeastSquares:
        """The Levenberg–Marquardt problem from ``camera`` and ``pose``."""
        return JointLeastSquares(self, camera, pose)

    def refine(self, camera: Camera, pose: Pose, max_iterations: int,
               ftol: float = JOINT_FTOL, geodesic: bool = False
               ) -> tuple[Camera, Pose, int, bool]:
        """Levenberg–Marquardt from ``camera`` and ``pose``: the camera, the pose, the
        iterations and whether it met its tolerance ``ftol`` (relative cost change);
        ``geodesic``: with the geodesic acceleration (:func:`levenberg_marquardt`)."""
        lsq = self.least_squares(camera, pose)
        res = levenberg_marquardt(lsq.deferred, lsq.start, lsq.step,
                                  max_iterations=max_iterations, ftol=ftol, geodesic=geodesic)
        cam, p = lsq.finish(res.state)
        return cam, p, res.iterations, res.converged


class JointLeastSquares:
    """The joint problem set up from a camera and a pose, in normalised coordinates (module
    doc). State: (camera state, (D, 3) exp-maps of the dofs, (G,) group log-scales);
    ``start`` the starting state; ``nc`` the camera's parameter count (12, 8, 7, 6 or 5).

    ``fun(state) -> (r (2N + k,), J (2N + k, nc + 3D + G))`` (k prior rows),
    ``step(state, h (nc + 3D + G,)) -> state``, ``finish(state) -> (Camera, Pose)``.
    """

    def __init__(self, problem: JointProblem, camera: Camera, pose: Pose) -> None:
        self.problem = problem
        self.model = problem.camera_model or camera.model
        self.image_size = camera.image_size
        self._root, self._v0 = pose.root, pose.rotations
        self._T, self._xn = normalize_points(problem.x, "marks")
        self._U, _ = normalize_points(problem.points(pose), "3D points")
        self._sU, self._tU = self._U[0, 0], self._U[:3, 3]
        self._Xs = problem.static * self._sU + self._tU
        U_inv = np.eye(4)
        U_inv[:3, :3] /= self._sU
        U_inv[:3, 3] = -self._tU / self._sU
        c0, self.nc = _camera_start(self.model, self._T @ camera.P @ U_inv,
                                    problem.focal_fixed)
        self.start: tuple[CameraState, np.ndarray, np.ndarray] = (
            c0, self._v0[problem.dofs].copy(), problem.log_scales(pose))
        self._rows_j = np.flatnonzero(problem.is_joint)
        G = problem.n_scales
        self._G = np.zeros((sum(len(g) for g in problem.priors.groups) if G else 0, G))
        if G:  # the group of each scale column of the position Jacobian
            k = 0
            for g, joints in enumerate(problem.priors.groups):
                self._G[k:k + len(joints), g] = 1.0
                k += len(joints)
        pr = problem.priors
        self._origin = (None if pr is None or pr.view is None
                        else pr.origin * self._sU + self._tU)
        self._k = float(self._T[0, 0])      # normalised = k × pixels

    def fun(self, state: tuple[CameraState, np.ndarray, np.ndarray]
            ) -> tuple[np.ndarray, np.ndarray]:
        """Residuals (2N + k,) in normalised pixels and their Jacobian (2N + k, nc + 3D + G)."""
        r, jacobian = self.deferred(state)
        return r, jacobian()

    def deferred(self, state: tuple[CameraState, np.ndarray, np.ndarray]
                 ) -> tuple[np.ndarray, Callable[[], np.ndarray]]:
        """:meth:`fun` with the Jacobian left for later: the residuals, and a function that
        gives the Jacobian from the same evaluation (the Levenberg–Marquardt solver asks for
        it only when it keeps the step)."""
        c, vd, ls = state
        pb, rows_j, sU = self.problem, self._rows_j, self._sU
        n, D, nc, G = len(pb.names), len(pb.dofs), self.nc, len(ls)
        m = nc + 3 * D + G
        k = self._n_prior_rows
        v = self._v0.copy()
        v[pb.dofs] = vd
        scales = pb.priors.scales(ls, pb.skeleton.n_joints) if G else None
        p, joint_jacobians = pb.jacobian.deferred(self._root, v, scales)
        X = np.empty((n, 3))
        X[rows_j] = p * sU + self._tU
        X[~pb.is_joint] = self._Xs
        Xh = np.empty((n, 4))      # this evaluation's own: its Jacobian may come later
        Xh[:, :3] = X
        Xh[:, 3] = 1.0
        P = _camera_matrix(self.model, c)
        h = Xh @ P.T
        if self._affine:                                   # w ≡ 1: P's last row is (0 0 0 1)
            u, w = h[:, :2], None
        else:
            w = h[:, 2]
            # a point at depth 0 (and, for a pinhole, behind it): an infinitely bad step
            if (w.min() <= 1e-12 * w.max() if self.model == "perspective"
                    else np.abs(w).min() <= 1e-12 * np.abs(w).max()):
                return np.full(2 * n + k, np.inf), lambda: np.zeros((2 * n + k, m))
            u = h[:, :2] / w[:, None]
        r = np.empty(2 * n + k)
        r[:2 * n] = (u - self._xn).ravel()
        if pb.priors is not None:
            r[2 * n:] = self._k * pb.priors.values(ls, vd, self._viewpoint_at(c))

        def jacobian() -> np.ndarray:
            out = np.zeros((2 * n + k, m))      # the marks' rows, then the priors'
            J = out[:2 * n].reshape(n, 2, m)
            du_dX = _camera_jacobian(self.model, c, P, X, Xh, u, w, J, self.nc)
            if du_dX.ndim == 3:
                du_dX = du_dX[rows_j]
            dp, dps = joint_jacobians() if G else (joint_jacobians()[0], None)
            # ∂ũ/∂X (·, 2, 3) @ ∂X/∂v (n, 3, 3D): one matrix for every mark when affine
            J[rows_j, :, nc:nc + 3 * D] = sU * (du_dX @ dp.reshape(-1, 3, 3 * D))
            if G:
                dls = (dps @ self._G).reshape(-1, 3, G)
                J[rows_j, :, nc + 3 * D:] = sU * (du_dX @ dls)
            if pb.priors is not None:
                out[2 * n:] = self._prior_jacobian_at(c)
            return out

        return r, jacobian

    @cached_property
    def _affine(self) -> bool:
        return self.model not in ("projective", "perspective")

    @cached_property
    def _n_prior_rows(self) -> int:
        return 0 if self.problem.priors is None else len(self._priors(self.start)[0])

    @cached_property
    def _prior_jacobian(self) -> tuple[np.ndarray, np.ndarray | None]:
        """(the prior rows' Jacobian (k, nc + 3D + G) normalised, with the viewpoint's
        columns zero; ∂q/∂v (k, 3) normalised, or None without a view term): constant."""
        pr, D = self.problem.priors, len(self.problem.dofs)
        q_ls, q_vd, q_v = pr.jacobians(D, self._origin is not None)
        Jq = np.zeros((len(q_ls), self.nc + 3 * D + q_ls.shape[1]))
        Jq[:, self.nc:self.nc + 3 * D] = q_vd
        Jq[:, self.nc + 3 * D:] = q_ls
        return self._k * Jq, (self._k * q_v if self._origin is not None else None)

    def _viewpoint(self, c: CameraState) -> np.ndarray:
        return _viewpoint(_camera_matrix(self.model, c), self._origin,
                          self.model not in ("projective", "perspective"))

    def _viewpoint_and_jacobian(self, c: CameraState) -> tuple[np.ndarray, np.ndarray]:
        """The viewpoint v (3,) of camera state ``c`` and ∂v/∂(camera step) (3, nc).

        Weak perspective and orthographic: v = −r₃ (the third row of R), and the step
        R ← exp([ω]×)·R moves r₃ by −ω_y r₁ + ω_x r₂. Perspective: v = (C − o)/‖C − o‖ with
        C = −Rᵀt; the rotation step moves C by −Rᵀ[t]×ω, the translation step by −Rᵀ δt.
        Projective and affine: central differences of the steps."""
        nc = self.nc
        if self.model in ("weak_perspective", "orthographic"):
            R = c[0]
            dv = np.zeros((3, nc))
            dv[:, 0], dv[:, 1] = -R[1], R[0]
            return -R[2], dv
        if self.model == "perspective":
            # −Rᵀ[t]× = [C]× Rᵀ (C = −Rᵀt): dv = (I − v vᵀ)/‖d‖ · ([C]× Rᵀ | −Rᵀ | 0)
            R, t = c[0], c[1]
            x, y, z = C = -(t @ R)
            d = C - self._origin
            dist = math.sqrt(float(d @ d))
            v = d / dist
            B = np.empty((3, 6))
            B[:, :3] = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]) @ R.T
            B[:, 3:] = -R.T @ np.array([[t[2], 0.0, t[0]], [0.0, t[2], t[1]],
                                        [0.0, 0.0, t[2]]])    # δt = (t_z δa, t_z δb, t δlog t_z)
            dv = np.zeros((3, nc))
            dv[:, :6] = (B - np.outer(v, v @ B)) / dist
            return v, dv
        eps = 1e-6
        dv = np.stack([(self._viewpoint(_camera_step(self.model, nc, c, e))
                        - self._viewpoint(_camera_step(self.model, nc, c, -e))) / (2 * eps)
                       for e in eps * np.eye(nc)], axis=1)
        return self._viewpoint(c), dv

    def _viewpoint_at(self, c: CameraState) -> np.ndarray | None:
        """The viewpoint of camera state ``c`` when the priors have a view term, else None
        (the residuals' path: the rotation models' v without its Jacobian)."""
        if self._origin is None:
            return None
        if self.model in ("weak_perspective", "orthographic"):
            return -c[0][2]
        if self.model == "perspective":
            R, t = c[0], c[1]
            d = -(t @ R) - self._origin               # C − o, C = −Rᵀt
            return d / math.sqrt(float(d @ d))
        return self._viewpoint(c)

    def _prior_jacobian_at(self, c: CameraState) -> np.ndarray:
        """The prior rows' Jacobian (k, nc + 3D + G) normalised at camera state ``c``."""
        Jq, q_v = self._prior_jacobian
        if q_v is not None:
            Jq = Jq.copy()
            Jq[:, :self.nc] = q_v @ self._viewpoint_and_jacobian(c)[1]
        return Jq

    def _priors(self, state: tuple[CameraState, np.ndarray, np.ndarray]
                ) -> tuple[np.ndarray, np.ndarray]:
        """The prior rows (k,) normalised and their Jacobian (k, nc + 3D + G)."""
        c, vd, ls = state
        return (self._k * self.problem.priors.values(ls, vd, self._viewpoint_at(c)),
                self._prior_jacobian_at(c))

    def step(self, state: tuple[CameraState, np.ndarray, np.ndarray], h: np.ndarray
             ) -> tuple[CameraState, np.ndarray, np.ndarray]:
        """The state moved by the local step ``h`` (nc + 3D + G,)."""
        c, vd, ls = state
        dofs, limits = self.problem.dofs, self.problem.limits
        nv = self.nc + 3 * len(dofs)
        c = _camera_step(self.model, self.nc, c, h[:self.nc])
        vd = vd + h[self.nc:nv].reshape(len(dofs), 3)
        # |v| ≤ √3 max|vᵢ|: the norms only when a component is over π/√3
        if len(vd) and float(np.abs(vd).max()) > _PI_OVER_SQRT3 and float(
                np.einsum("ij,ij->i", vd, vd).max()) > np.pi ** 2:
            vd = reparametrize(vd)
        if limits is not None:
            vd = limits.project(dofs, vd)
        return c, vd, ls + h[nv:]

    def finish(self, state: tuple[CameraState, np.ndarray, np.ndarray]) -> tuple[Camera, Pose]:
        """The camera (pixels, world) and the pose of ``state``."""
        c, vd, ls = state
        v = self._v0.copy()
        v[self.problem.dofs] = vd
        P = denormalize_camera(_camera_matrix(self.model, c), self._T, self._U)
        affine = self.model not in ("projective", "perspective")
        P = P / P[2, 3] if affine else _canonical(P)
        pb = self.problem
        scales = None if pb.priors is None else pb.priors.scales(ls, pb.skeleton.n_joints)
        return (Camera(P, "projective" if not affine else self.model, self.image_size),
                Pose(self._root.copy(), v, scales))


# -- the camera's parameters, per model ----------------------------------------------------

def _camera_start(model: str, Pn: np.ndarray, focal_fixed: bool = False
                  ) -> tuple[CameraState, int]:
    """The state of the normalised camera ``Pn`` (3, 4) and its parameter count."""
    if model == "perspective":  # (R, t, f, principal point): K [R | t] with f² = fx·fy
        K, R, t = decompose_projective(Pn)
        return (R, t, float(np.sqrt(K[0, 0] * K[1, 1])), K[:2, 2].copy()), 6 if focal_fixed else 7
    if model == "projective":
        return Pn.ravel() / np.linalg.norm(Pn), 12
    if model == "affine":
        return (Pn / Pn[2, 3])[:2].ravel(), 8
    Pa = Pn / Pn[2, 3]
    Uq, S, Vt = np.linalg.svd(Pa[:2, :3], full_matrices=False)
    R2 = Uq @ Vt
    c0 = (np.stack([R2[0], R2[1], np.cross(R2[0], R2[1])]), float(S.mean()), Pa[:2, 3].copy())
    return c0, 6 if model == "weak_perspective" else 5


def _camera_matrix(model: str, c: CameraState) -> np.ndarray:
    """(3, 4) the normalised camera of state ``c``."""
    if model == "projective":
        return c.reshape(3, 4)
    if model == "perspective":   # K [R | t], K = [[f, 0, cx], [0, f, cy], [0, 0, 1]]
        R, t, f, pp = c
        P = np.empty((3, 4))
        P[:, :3] = R
        P[:, 3] = t
        P[:2] = f * P[:2] + pp[:, None] * P[2]
        return P
    P = np.zeros((3, 4))
    P[2, 3] = 1.0
    if model == "affine":
        P[:2] = c.reshape(2, 4)
    else:
        R, s, t = c
        P[:2, :3] = s * R[:2]
        P[:2, 3] = t
    return P


def _camera_step(model: str, nc: int, c: CameraState, hc: np.ndarray) -> CameraState:
    """State ``c`` moved by the camera's part ``hc`` (nc,) of a step."""
    if model == "projective":
        q = c + hc
        return q / np.sqrt(q @ q)
    if model == "affine":
        return c + hc
    if model == "perspective":
        # t = t_z (a, b, 1): a, b additive, t_z and f multiplicative — the far limit (both
        # growing at a fixed ratio, the camera tending to weak perspective) a straight line
        # in (log t_z, log f), as in vdanim.camera.perspective's step
        R, t, f, pp = c
        tz = t[2] * math.exp(float(hc[5]))
        return (rotation(hc[:3]) @ R,
                tz * np.array([t[0] / t[2] + hc[3], t[1] / t[2] + hc[4], 1.0]),
                f * math.exp(float(hc[6])) if nc == 7 else f, pp)
    R, s, t = c
    return (rotation(hc[:3]) @ R, s * float(np.exp(hc[5])) if nc == 6 else s,
            t + hc[3:5])


def _camera_jacobian(model: str, c: CameraState, P: np.ndarray, X: np.ndarray,
                     Xh: np.ndarray, u: np.ndarray, w: np.ndarray, J: np.ndarray,
                     nc: int = 0) -> np.ndarray:
    """Fill the camera's columns of ``J`` (N, 2, nc + 3D) — ∂ũ/∂camera at the normalised
    points ``X`` (N, 3) (``Xh`` homogeneous), projections ``u`` (N, 2), depths ``w`` (N,;
    None for the affine models) — and return ∂ũ/∂X (N, 2, 3), or (2, 3) for the affine
    models, where it is the same for every point."""
    n = len(X)
    if model == "projective":
        Y = Xh / w[:, None]
        J[:, 0, 0:4] = Y
        J[:, 0, 8:12] = -u[:, 0:1] * Y
        J[:, 1, 4:8] = Y
        J[:, 1, 8:12] = -u[:, 1:2] * Y
        # ∂(h₁/w)/∂X = (m₁ − u m₃)/w, likewise for the second row
        return (P[None, :2, :3] - u[:, :, None] * P[None, 2:3, :3]) / w[:, None, None]
    if model == "affine":
        J[:, 0, 0:4] = Xh
        J[:, 1, 4:8] = Xh
        return P[:2, :3]
    if model == "perspective":
        R, t, f, pp = c
        Y = X @ R.T
        du = u - pp                                   # f·Xc_xy / z
        # ∂u/∂Xc = [[f/z, 0, −du/z], [0, f/z, −dv/z]]; ∂Xc/∂ω = −[Y]× (step exp([ω]×)·R),
        # ∂Xc/∂(a, b, log t_z) below (the step's t = t_z (a, b, 1)), ∂u/∂log f = du
        dXc = np.zeros((n, 2, 3))
        dXc[:, 0, 0] = dXc[:, 1, 1] = f / w
        dXc[:, :, 2] = -du / w[:, None]
        skew = np.zeros((n, 3, 3))
        skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = Y[:, 2], -Y[:, 1], Y[:, 0]
        skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = -Y[:, 2], Y[:, 1], -Y[:, 0]
        J[:, :, 0:3] = np.einsum("nik,nkj->nij", dXc, skew)      # −[Y]× = [[0, Yz, −Yy], …]
        tx, ty, tz = t                    # ∂Xc/∂(a, b, log t_z) = (t_z e₁, t_z e₂, t)
        J[:, :, 3:6] = dXc @ np.array([[tz, 0.0, tx], [0.0, tz, ty], [0.0, 0.0, tz]])
        if nc == 7:
            J[:, :, 6] = du
        return np.einsum("nik,kj->nij", dXc, R)
    R, s, _ = c
    Yr = X @ R.T                  # ∂(R X)/∂ω = −[R X]× for R ← exp([ω]×) R
    J[:, 0, 1] = s * Yr[:, 2]
    J[:, 0, 2] = -s * Yr[:, 1]
    J[:, 1, 0] = -s * Yr[:, 2]
    J[:, 1, 2] = s * Yr[:, 0]
    J[:, 0, 3] = 1.0
    J[:, 1, 4] = 1.0
    if model == "weak_perspective":
        J[:, 0, 5] = s * Yr[:, 0]
        J[:, 1, 5] = s * Yr[:, 1]
    return P[:2, :3]
