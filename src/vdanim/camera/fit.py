"""Fit quality of a recovered camera: per-mark residuals ``(N,)`` in pixels and their RMS.

Hartley & Zisserman (2nd ed.) Result 5.2: a maximum-likelihood fit of a model with ``d``
parameters to ``n`` marks with isotropic Gaussian noise σ (per coordinate) leaves an RMS
residual *per coordinate* of σ·√(1 − d/2n). :attr:`CameraFit.rms` is the RMS *per mark*
(pixel distance), which is √2 times that; :attr:`CameraFit.rms_per_coordinate` is HZ's.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from vdanim.errors import InputError, as_points

__all__ = ["CameraFit", "SolverResult", "ml_residual"]


def ml_residual(sigma: float, n: int, dof: int) -> float:
    """Expected RMS residual per coordinate, σ·√(1 − d/2n), of an ML fit (HZ Result 5.2)."""
    return float(sigma * np.sqrt(max(0.0, 1.0 - dof / (2.0 * n))))


@dataclass(frozen=True)
class SolverResult:
    """What a resection solver returns: the camera before fit statistics are computed.

    ``P`` (3, 4) in pixels/world units; ``P_initial`` (3, 4) the linear (DLT / affine) start;
    ``alternative`` (3, 4) a different camera that fits the marks equally well, or None.
    """

    P: np.ndarray
    P_initial: np.ndarray
    iterations: int
    converged: bool
    alternative: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class CameraFit:
    """How well a recovered camera fits its marks.

    Attributes
    ----------
    residuals : (N,) float, pixels — reprojection distance ‖x̂ᵢ − xᵢ‖ of every mark, the
        rejected ones included.
    rms : float, pixels — RMS of ``residuals`` over the inliers, √(mean ‖x̂ᵢ − xᵢ‖²): how far
        a mark typically is from where the camera puts it.
    inliers : (N,) bool — marks the camera was fitted to (all True unless ``robust=True``).
    iterations : Levenberg–Marquardt iterations (0 for the linear affine Gold Standard;
        summed over the starting guesses for weak perspective and orthographic).
    converged : whether the refinement met its tolerance (True for closed-form fits).
    dof : d, the number of camera parameters fitted (11, 8, 6 or 5).
    initial_rms : float, pixels — the inlier RMS of the linear start, before refinement.
    ambiguous : True when another camera, ``alternative`` (3, 4), fits the marks exactly as
        well (weak perspective / orthographic from 3 marks or coplanar marks: the Necker
        reversal, mirrored in depth).
    threshold : the robust inlier threshold in pixels, or None when not robust.
    trials : number of RANSAC samples drawn (0 when not robust).
    """

    residuals: np.ndarray
    rms: float
    inliers: np.ndarray
    iterations: int
    converged: bool
    dof: int
    initial_rms: float
    ambiguous: bool = False
    alternative: np.ndarray | None = None
    threshold: float | None = None
    trials: int = 0

    @property
    def rejected(self) -> np.ndarray:
        """(K,) int — indices of the marks rejected as mis-clicks (robust fits only)."""
        return np.flatnonzero(~self.inliers)

    @property
    def n_inliers(self) -> int:
        return int(self.inliers.sum())

    @property
    def rms_per_coordinate(self) -> float:
        """HZ's residual error ε_res = √(Σ‖x̂ᵢ − xᵢ‖² / 2n) over the inliers, pixels."""
        return self.rms / np.sqrt(2.0)

    def expected_rms_per_coordinate(self, sigma: float) -> float:
        """σ·√(1 − d/2n): what an ML fit leaves with noise σ pixels per coordinate."""
        return ml_residual(sigma, self.n_inliers, self.dof)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (lists, floats, ints, bools)."""
        return {
            "residuals": self.residuals.tolist(),
            "rms": float(self.rms),
            "inliers": self.inliers.tolist(),
            "iterations": int(self.iterations),
            "converged": bool(self.converged),
            "dof": int(self.dof),
            "initial_rms": float(self.initial_rms),
            "ambiguous": bool(self.ambiguous),
            "alternative": None if self.alternative is None else self.alternative.tolist(),
            "threshold": None if self.threshold is None else float(self.threshold),
            "trials": int(self.trials),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CameraFit:
        if not isinstance(data, Mapping):
            raise InputError(f"camera.fit must be a JSON object, got {type(data).__name__}")
        try:
            residuals = as_points("camera.fit.residuals", data["residuals"], (None,))
            inliers = np.asarray(data["inliers"], dtype=bool)
            alt = data.get("alternative")
            fit = cls(
                residuals=residuals,
                rms=float(data["rms"]),
                inliers=inliers,
                iterations=int(data["iterations"]),
                converged=bool(data["converged"]),
                dof=int(data["dof"]),
                initial_rms=float(data["initial_rms"]),
                ambiguous=bool(data.get("ambiguous", False)),
                alternative=None if alt is None else as_points("camera.fit.alternative", alt,
                                                               (3, 4)),
                threshold=None if data.get("threshold") is None else float(data["threshold"]),
                trials=int(data.get("trials", 0)),
            )
        except KeyError as exc:
            raise InputError(f"camera.fit.{exc.args[0]} is missing") from None
        except (TypeError, ValueError) as exc:
            if isinstance(exc, InputError):
                raise
            raise InputError(f"camera.fit has a malformed field: {exc}") from None
        if inliers.shape != residuals.shape:
            raise InputError(
                f"camera.fit.inliers must have shape {residuals.shape}, got {inliers.shape}"
            )
        return fit
