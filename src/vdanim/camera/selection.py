"""Choosing a camera model from the marks, and saying when the marks cannot check a camera.

**Criterion: GRIC** (Torr, "Bayesian model estimation and selection for epipolar geometry
and generic manifold fitting", IJCV 50(1), 2002; Torr 1998 for the first form)::

    GRIC = Σᵢ min(eᵢ²/σ², λ₃ (r − d)) + λ₁ d n + λ₂ k

with eᵢ the reprojection distance of mark i (pixels), σ the mark noise per coordinate, n the
marks, k the model's parameters (its dof), r the dimension of a datum and d that of the
model's manifold, λ₁ = ln r, λ₂ = ln(r n), λ₃ = 2. In resection the 3D points are known
exactly and only the marks are noisy: a datum is a mark (r = 2) and the camera predicts it
exactly (d = 0), so the structure term λ₁ d n vanishes and

    GRIC = Σᵢ min(eᵢ²/σ², 4) + k · ln(2n)

— the Bayesian information criterion (Schwarz 1978) of the 2n image coordinates, with the
robust truncation that keeps a single mis-click from deciding. Lower is better: a model
with more dof must lower the residual by ln(2n) σ² per extra parameter (≈ 2.5 σ² for 6
marks) to win, which is what makes six marks choose an over-determined 7-dof perspective
camera over an exact 11-dof projective one.

**σ**: given (``noise_px``), or estimated from the fits as the smallest unbiased estimate
σ̂² = Σeᵢ² / (2n − k) over the candidates with 2n − k ≥ 1 (a wrong model's is inflated, so the
smallest is the best model's), and no lower than :data:`SIGMA_FLOOR_PX`.

**Checked fits**: a camera of k dof fitted to n marks is checked by 2n − k numbers. Fewer
than :data:`CHECK_MARGIN` (two marks' worth) and the residual says little: the fit carries a
warning, and ``auto`` does not consider the model unless nothing else can be fitted.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vdanim.camera.fit import Candidate, ModelSelection

__all__ = [
    "CRITERION", "CHECK_MARGIN", "SIGMA_FLOOR_PX", "THIN", "gric", "estimate_sigma",
    "redundancy", "redundancy_warning", "thin_warning", "select",
]

CRITERION = "GRIC"
#: 2n − k below this: the fit is not checked by its marks (a warning; auto skips the model)
CHECK_MARGIN = 4
#: the least σ (pixels per coordinate) the scores assume: marks are not placed better than
#: this, and noise-free synthetic marks would otherwise make every residual infinitely costly
SIGMA_FLOOR_PX = 0.1
#: σ assumed when no candidate has a residual degree of freedom to estimate it from
SIGMA_DEFAULT_PX = 1.0
#: points whose thickness (σ₃/σ₁, :func:`vdanim.camera.checks.thinness`) is below this are
#: nearly coplanar: a projective or affine camera's depth column is then guessed from them
THIN = 0.1
_LAMBDA3 = 2.0  #: Torr's λ₃ (the truncation, in units of r − d)


def redundancy(n: int, dof: int) -> int:
    """2n − dof: how many numbers of n marks are left to check a camera of ``dof``."""
    return 2 * n - dof


def redundancy_warning(n: int, dof: int, model: str) -> str | None:
    """The warning for a fit that its marks do not check (2n − dof < CHECK_MARGIN), or None."""
    left = redundancy(n, dof)
    if left >= CHECK_MARGIN:
        return None
    if left <= 1:
        return (f"{n} marks fix the {dof} dof of a {model} camera exactly: nothing checks "
                f"this camera; add marks or use a model with fewer dof (e.g. 'perspective')")
    return (f"{n} marks leave only {left} numbers to check the {dof} dof of a {model} camera: "
            f"its residual says little; add marks or use a model with fewer dof")


def thin_warning(thinness: float, model: str) -> str | None:
    """The warning for a projective or affine camera from nearly coplanar points, or None."""
    if model not in ("projective", "affine") or thinness >= THIN:
        return None
    article = "an" if model[0] in "aeiou" else "a"
    return (f"the 3D points are nearly coplanar (thickness {100 * thinness:.0f} % of their "
            f"size): {article} {model} camera takes its depth axis from that thickness and is "
            f"ill-posed; use 'perspective' or 'weak_perspective'")


def gric(residuals: np.ndarray, sigma: float, dof: int) -> float:
    """GRIC (module doc) of per-mark reprojection distances ``residuals`` (n,) pixels, noise
    ``sigma`` pixels per coordinate and a model of ``dof`` parameters."""
    n = len(residuals)
    e2 = np.square(np.asarray(residuals, dtype=np.float64)) / sigma**2
    return float(np.minimum(e2, 2.0 * _LAMBDA3).sum() + dof * np.log(2.0 * n))


def estimate_sigma(fits: Sequence[tuple[str, np.ndarray, int]]) -> tuple[float, str]:
    """σ (pixels per coordinate) and where it came from, from ``fits`` (model, residuals
    (n,) pixels of the marks it was fitted to, dof): the smallest Σe²/(2n − k) (module doc)."""
    best: tuple[float, str] | None = None
    for model, r, dof in fits:
        left = redundancy(len(r), dof)
        if left < 1:
            continue
        s = float(np.sqrt(np.sum(np.square(r)) / left))
        if best is None or s < best[0]:
            best = (s, model)
    if best is None:
        return SIGMA_DEFAULT_PX, (f"assumed {SIGMA_DEFAULT_PX:g} px: no fit has residual "
                                  "degrees of freedom to estimate it from (pass noise_px=)")
    s, model = best
    if s < SIGMA_FLOOR_PX:
        return SIGMA_FLOOR_PX, (f"estimated from the {model} fit ({s:.2g} px), raised to the "
                                f"floor of {SIGMA_FLOOR_PX:g} px")
    return s, f"estimated from the {model} fit, √(Σe²/(2n − k))"


def select(
    fits: Sequence[tuple[str, np.ndarray, np.ndarray, int, tuple[str, ...]]],
    sigma: float | None,
    skipped: Sequence[tuple[str, str]] = (),
) -> ModelSelection:
    """Score ``fits`` (model, residuals of every mark (N,) pixels, inliers (N,) bool, dof,
    warnings) by GRIC and choose the lowest. ``sigma``: the mark noise (pixels per
    coordinate), or None to estimate it (module doc). ``skipped``: (model, why) pairs to
    record. The fits must be non-empty."""
    if sigma is None:
        sigma, source = estimate_sigma([(m, r[ok], k) for m, r, ok, k, _ in fits])
    else:
        source = "given (noise_px)"
    cands = []
    for model, r, ok, k, warnings in fits:
        rms = float(np.sqrt(np.mean(np.square(r[ok]))))
        cands.append(Candidate(model, rms, k, gric(r, sigma, k), tuple(warnings)))
    cands.sort(key=lambda c: c.score)
    win = cands[0]
    reason = (f"{win.model} has the lowest {CRITERION} ({win.score:.1f}"
              + (f"; next {cands[1].model} {cands[1].score:.1f}" if len(cands) > 1 else "")
              + f"): {win.rms:.2f} px with {win.dof} dof against σ = {sigma:.2g} px")
    closer = min(cands, key=lambda c: c.rms)
    if closer is not win and closer.dof > win.dof:
        reason += (f", while {closer.model}'s {closer.rms:.2f} px does not pay for its "
                   f"{closer.dof - win.dof} extra dof")
    return ModelSelection(CRITERION, float(sigma), source, tuple(cands), win.model,
                          reason, tuple(skipped))
