"""Robust resection: reject mis-clicked marks by RANSAC (Fischler & Bolles 1981; Hartley &
Zisserman §4.7.1) over minimal sets of marks ``x`` (N, 2) / points ``X`` (N, 3), scored by
MSAC's truncated quadratic (Torr & Zisserman 2000), then refit on the consensus set until it
stops changing.

Deterministic: samples come from ``numpy.random.default_rng(seed)``. The number of samples
adapts to the best inlier fraction w found so far, log(1 − confidence) / log(1 − wᵐ)
(HZ eq. 4.18), capped at ``max_trials``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from vdanim.camera.fit import SolverResult
from vdanim.camera.geometry import project
from vdanim.errors import DegenerateInputError

__all__ = ["default_threshold", "ransac"]

Solver = Callable[[np.ndarray, np.ndarray, bool], SolverResult]


def default_threshold(x: np.ndarray) -> float:
    """Default inlier threshold, pixels: 3 % of the diagonal of the marks' bounding box, and
    at least 2 px. Hand-clicked marks are off by a few pixels and a mannequin sketch's joints
    by a few percent of the figure; a mis-click (a wrong joint) is off by far more."""
    diag = float(np.linalg.norm(x.max(axis=0) - x.min(axis=0)))
    return max(2.0, 0.03 * diag)


def _squared_errors(P: np.ndarray, x: np.ndarray, X: np.ndarray) -> np.ndarray:
    d = project(P, X) - x
    e = (d * d).sum(axis=1)
    return np.where(np.isfinite(e), e, np.inf)


def _trials_needed(n_inliers: int, n: int, m: int, confidence: float) -> float:
    w = n_inliers / n
    if w >= 1.0:
        return 0.0
    p_good = w**m
    if p_good <= 0.0:
        return np.inf
    return np.log(1.0 - confidence) / np.log1p(-p_good)


def ransac(
    x: np.ndarray,
    X: np.ndarray,
    solve: Solver,
    sample_size: int,
    threshold: float,
    *,
    seed: int = 0,
    max_trials: int = 1000,
    confidence: float = 0.999,
    refine_samples: bool = False,
) -> tuple[SolverResult, np.ndarray, int]:
    """Fit a camera to marks ``x`` (N, 2) and points ``X`` (N, 3) with mis-clicks among them.

    ``solve(x, X, refine)`` fits a camera to a subset (raising DegenerateInputError for a
    degenerate one); minimal samples of ``sample_size`` marks are fitted with
    ``refine=refine_samples``, both a solution and its ``alternative`` are scored, and the
    consensus set (residual ≤ ``threshold`` pixels) is refitted with ``refine=True``.

    Returns ``(solution, inliers (N,) bool, trials)``. Raises DegenerateInputError when no
    camera agrees with more than ``sample_size`` marks.
    """
    n = len(x)
    th2 = threshold * threshold
    rng = np.random.default_rng(seed)
    best_score, best_inliers = np.inf, None
    needed, trials = float(max_trials), 0
    while trials < min(needed, max_trials):
        trials += 1
        idx = rng.choice(n, sample_size, replace=False)
        try:
            sol = solve(x[idx], X[idx], refine_samples)
        except DegenerateInputError:
            continue
        for P in (sol.P, sol.alternative):
            if P is None:
                continue
            e2 = _squared_errors(P, x, X)
            score = float(np.minimum(e2, th2).sum())
            if score < best_score:
                best_score, best_inliers = score, e2 <= th2
                needed = _trials_needed(int(best_inliers.sum()), n, sample_size, confidence)
    if best_inliers is None or best_inliers.sum() <= sample_size:
        raise DegenerateInputError(
            f"no camera agrees with more than {sample_size} of the {n} marks within "
            f"{threshold:.3g} px; check the marks, raise threshold=, or add marks"
        )
    inliers = best_inliers
    sol = solve(x[inliers], X[inliers], True)
    for _ in range(4):  # refit until the consensus set is stable
        new = _squared_errors(sol.P, x, X) <= th2
        if new.sum() <= sample_size or np.array_equal(new, inliers):
            break
        try:
            new_sol = solve(x[new], X[new], True)
        except DegenerateInputError:
            break
        sol, inliers = new_sol, new
    return sol, inliers, trials
