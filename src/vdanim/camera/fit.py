"""Fit quality of a recovered camera: per-mark residuals ``(N,)`` in pixels and their RMS.

Hartley & Zisserman (2nd ed.) Result 5.2: a maximum-likelihood fit of a model with ``d``
parameters to ``n`` marks with isotropic Gaussian noise σ (per coordinate) leaves an RMS
residual *per coordinate* of σ·√(1 − d/2n). :attr:`CameraFit.rms` is the RMS *per mark*
(pixel distance), which is √2 times that; :attr:`CameraFit.rms_per_coordinate` is HZ's.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vdanim.errors import InputError, as_points

__all__ = ["CameraFit", "Candidate", "ModelSelection", "ViewCheck", "SolverResult", "ml_residual"]


def ml_residual(sigma: float, n: int, dof: int) -> float:
    """Expected RMS residual per coordinate, σ·√(1 − d/2n), of an ML fit (HZ Result 5.2)."""
    return float(sigma * np.sqrt(max(0.0, 1.0 - dof / (2.0 * n))))


@dataclass(frozen=True)
class SolverResult:
    """What a resection solver returns: the camera before fit statistics are computed.

    ``P`` (3, 4) in pixels/world units; ``P_initial`` (3, 4) the linear (DLT / affine) start;
    ``alternative`` (3, 4) a different camera that fits the marks equally well, or None;
    ``others`` the other distinct cameras the solver found (local minima of the rotation
    models, the depth-mirrored affine camera), best first, as (3, 4) arrays; ``dof`` the
    parameters fitted when they differ from the model's table (perspective with a given
    focal length or upright); ``constrained``: a view hint had to be enforced by a penalty
    (no solution of the free fit met it).
    """

    P: np.ndarray
    P_initial: np.ndarray
    iterations: int
    converged: bool
    alternative: np.ndarray | None = None
    others: tuple[np.ndarray, ...] = ()
    dof: int | None = None
    constrained: bool = False


@dataclass(frozen=True)
class Candidate:
    """One model tried by ``recover(model='auto')``: its ``rms`` (pixels per mark), ``dof``
    d, ``score`` (the criterion; lower is better) and its warnings."""

    model: str
    rms: float
    dof: int
    score: float
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, "rms": float(self.rms), "dof": int(self.dof),
                "score": float(self.score), "warnings": list(self.warnings)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Candidate:
        return cls(str(data["model"]), float(data["rms"]), int(data["dof"]),
                   float(data["score"]), tuple(str(w) for w in data.get("warnings", ())))


@dataclass(frozen=True)
class ModelSelection:
    """Why ``recover(model='auto')`` chose its model.

    Attributes
    ----------
    criterion : the score, ``"GRIC"`` (see :mod:`vdanim.camera.selection`).
    sigma : float, pixels per coordinate — the mark noise σ the scores used.
    sigma_source : where σ came from (given as ``noise_px``, or estimated, and from which fit).
    candidates : the models scored, best (lowest score) first.
    winner : the chosen model (a name of :data:`vdanim.camera.model.FIT_MODELS`).
    reason : one sentence: why the winner.
    skipped : (model, why) for the models not scored.
    """

    criterion: str
    sigma: float
    sigma_source: str
    candidates: tuple[Candidate, ...]
    winner: str
    reason: str
    skipped: tuple[tuple[str, str], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "criterion": self.criterion, "sigma": float(self.sigma),
            "sigma_source": self.sigma_source,
            "candidates": [c.to_dict() for c in self.candidates],
            "winner": self.winner, "reason": self.reason,
            "skipped": [list(s) for s in self.skipped],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ModelSelection:
        return cls(
            str(data["criterion"]), float(data["sigma"]), str(data["sigma_source"]),
            tuple(Candidate.from_dict(c) for c in data["candidates"]), str(data["winner"]),
            str(data["reason"]), tuple((str(m), str(w)) for m, w in data.get("skipped", ())),
        )


@dataclass(frozen=True, eq=False)
class ViewCheck:
    """How a camera meets a view hint (``recover(view=...)``).

    Attributes
    ----------
    hint : the hint as given, e.g. ``"front"`` or ``"(0.000, 0.000, 1.000)"``.
    direction : (3,) float, unit — the hinted viewpoint (from ``origin`` toward the camera).
    tolerance_deg : float, degrees.
    origin : (3,) float, metres — the point viewpoints are measured from.
    angle_deg : float, degrees — between the camera's viewpoint and ``direction``.
    met : ``angle_deg`` ≤ ``tolerance_deg`` (to 0.5° for a constrained fit).
    constrained : True when no solution of the free fit was within the tolerance and the
        camera was fitted with a penalty that holds it there.
    free_angle_deg, free_rms : the angle (degrees) and RMS (pixels) of the best fit without
        the hint.
    """

    hint: str
    direction: np.ndarray
    tolerance_deg: float
    origin: np.ndarray
    angle_deg: float
    met: bool
    constrained: bool
    free_angle_deg: float
    free_rms: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "hint": self.hint, "direction": self.direction.tolist(),
            "tolerance_deg": float(self.tolerance_deg), "origin": self.origin.tolist(),
            "angle_deg": float(self.angle_deg), "met": bool(self.met),
            "constrained": bool(self.constrained),
            "free_angle_deg": float(self.free_angle_deg), "free_rms": float(self.free_rms),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ViewCheck:
        return cls(
            str(data["hint"]), as_points("camera.fit.view.direction", data["direction"], (3,)),
            float(data["tolerance_deg"]),
            as_points("camera.fit.view.origin", data["origin"], (3,)),
            float(data["angle_deg"]), bool(data["met"]), bool(data["constrained"]),
            float(data["free_angle_deg"]), float(data["free_rms"]),
        )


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
    dof : d, the number of camera parameters fitted (11, 8, 7, 6 or 5; perspective with a
        given focal length 6, upright one fewer).
    initial_rms : float, pixels — the inlier RMS of the linear start, before refinement.
    ambiguous : True when another camera fits the marks (almost) as well: ``alternatives``
        is not empty. Exactly as well for weak perspective / orthographic from 3 marks or
        coplanar marks (the Necker reversal, mirrored in depth); within the factor of
        :data:`vdanim.camera.resection.ALTERNATIVE_FACTOR` for nearly planar marks.
    alternative : (3, 4) — the P of the first alternative (kept for older callers), or None.
    threshold : the robust inlier threshold in pixels, or None when not robust.
    trials : number of RANSAC samples drawn (0 when not robust).
    model : the model fitted, one of :data:`vdanim.camera.model.FIT_MODELS` — e.g.
        ``"perspective"`` for a camera whose ``Camera.model`` is ``"projective"``; None when
        the fit was built by hand (then it is the camera's model).
    warnings : why this camera may be wrong, in words (too few marks to check it, mirror
        views, a view hint the marks disagree with, nearly coplanar points); empty if none.
    alternatives : other cameras (:class:`~vdanim.camera.model.Camera`, same model, each with
        its own ``fit``) that fit the marks almost as well, best first.
    selection : for ``model='auto'``, the :class:`ModelSelection`; else None.
    view : for a view hint, the :class:`ViewCheck`; else None.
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
    model: str | None = None
    warnings: tuple[str, ...] = ()
    alternatives: tuple[Any, ...] = field(default=())
    selection: ModelSelection | None = None
    view: ViewCheck | None = None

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
            "model": self.model,
            "warnings": list(self.warnings),
            "alternatives": [cam.to_dict() for cam in self.alternatives],
            "selection": None if self.selection is None else self.selection.to_dict(),
            "view": None if self.view is None else self.view.to_dict(),
        }

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], camera_from_dict: Callable[[Any], Any] | None = None
    ) -> CameraFit:
        """Rebuild a fit from :meth:`to_dict`. ``camera_from_dict`` rebuilds the
        ``alternatives`` (``Camera.from_dict`` passes itself); without it a fit that has
        alternatives cannot be read."""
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
                model=None if data.get("model") is None else str(data["model"]),
                warnings=tuple(str(w) for w in data.get("warnings", ())),
                alternatives=_cameras(data.get("alternatives", ()), camera_from_dict),
                selection=(None if data.get("selection") is None
                           else ModelSelection.from_dict(data["selection"])),
                view=None if data.get("view") is None else ViewCheck.from_dict(data["view"]),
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


def _cameras(items: Any, camera_from_dict: Callable[[Any], Any] | None) -> tuple[Any, ...]:
    if not items:
        return ()
    if camera_from_dict is None:
        raise InputError("camera.fit.alternatives are cameras: read the fit with "
                         "Camera.from_dict, which rebuilds them")
    return tuple(camera_from_dict(item) for item in items)
