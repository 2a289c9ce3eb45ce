"""The solutions of the rotation-based camera models (weak perspective, orthographic,
perspective): several starting guesses refined by Levenberg–Marquardt, the distinct local
minima among them, and a view hint applied to them.

A *problem* (:class:`Problem`) is one model's least-squares problem in normalised coordinates
(HZ §4.4.4: similarities, so directions — and viewpoints — are the world's): residuals and
Jacobian of a state, a step on the state's manifold, the viewpoint of a state, and a state
seen from a given direction. Working on states rather than matrices keeps the view penalty
generic: it is one more residual, differentiated through the problem's viewpoint Jacobian.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from vdanim.camera.lm import levenberg_marquardt
from vdanim.rotations import cross3, expmap_one
from vdanim.tolerances import tol

__all__ = [
    "Problem", "Branch", "ViewTarget", "solve_starts", "distinct", "meet_view", "rotation",
    "look_rotation", "DISTINCT_DEG",
]

#: LM's relative cost-decrease stop for these problems: near a fronto-parallel view the
#: focal length and the distance trade off along a flat valley that LM would otherwise creep
#: down for its whole iteration budget, for a change in the viewpoint far below a degree
FTOL = 1e-8
#: two solutions whose viewpoints are closer than this (degrees) are the same solution
DISTINCT_DEG = 2.0
#: weight of the view penalty: normalised pixels (mean mark distance √2) per radian off the
#: tolerance cone — a tenth of a degree costs about as much as a mark off by the figure's size
VIEW_WEIGHT = 1000.0
#: a constrained fit counts as meeting the hint when it is this close (degrees) to the cone
VIEW_SLACK_DEG = 0.5


class Problem(Protocol):
    """One model's resection problem in normalised coordinates."""

    def fun(self, state: Any) -> tuple[np.ndarray, np.ndarray]:
        """Residuals r (2N,) and Jacobian J (2N, k) with respect to a local step."""

    def step(self, state: Any, h: np.ndarray) -> Any:
        """The state after a local step ``h`` (k,)."""

    def viewpoint(self, state: Any) -> np.ndarray:
        """Unit viewpoint (3,), from the view origin toward the camera."""

    def seen_from(self, direction: np.ndarray, like: Any) -> Any:
        """A state looking from ``direction`` (3,) at the view origin, otherwise like ``like``
        (its scale, image up, distance)."""

    def viewpoint_jacobian(self, state: Any) -> np.ndarray:
        """∂viewpoint/∂h (3, k) at ``state``, for the same local step as :meth:`fun`."""


@dataclass(frozen=True, eq=False)
class Branch:
    """One refined start: ``state``, ``cost`` ‖r‖² (normalised units, without any view
    penalty), LM ``iterations``, ``converged``, its unit ``viewpoint`` (3,), and the
    ``start`` it was refined from."""

    state: Any
    cost: float
    iterations: int
    converged: bool
    viewpoint: np.ndarray
    start: Any


@dataclass(frozen=True)
class ViewTarget:
    """A view hint in the problem's frame: unit ``direction`` (3,) and ``tolerance_deg``."""

    direction: np.ndarray
    tolerance_deg: float

    def angle_deg(self, v: np.ndarray) -> float:
        return float(np.degrees(np.arccos(np.clip(float(v @ self.direction), -1.0, 1.0))))


#: exp([w]×) of one rotation vector, in scalars (:func:`vdanim.rotations.expmap_one`)
rotation = expmap_one


def look_rotation(forward: np.ndarray, up: np.ndarray) -> np.ndarray:
    """World→camera rotation (3, 3), rows = camera right, down, forward (along ``forward``
    (3,)), image up as near ``up`` (3,) as possible; when ``up`` is parallel to ``forward``,
    the world axis least parallel to it is used."""
    f = forward / np.linalg.norm(forward)
    right = cross3(f, up)
    if np.linalg.norm(right) <= 1e-6 * max(np.linalg.norm(up), tol.zero):
        right = cross3(f, np.eye(3)[int(np.argmin(np.abs(f)))])
    right /= np.linalg.norm(right)
    return np.stack([right, cross3(f, right), f])


def _refine(problem: Problem, start: Any, refine: bool, max_iterations: int,
            fun: Any = None) -> tuple[Any, int, bool]:
    if not refine:
        return start, 0, True
    res = levenberg_marquardt(fun or problem.fun, start, problem.step,
                              max_iterations=max_iterations, ftol=FTOL)
    return res.state, res.iterations, res.converged


def _branch(problem: Problem, start: Any, state: Any, iterations: int,
            converged: bool) -> Branch:
    r, _ = problem.fun(state)
    return Branch(state, float(r @ r), iterations, converged, problem.viewpoint(state), start)


def solve_starts(problem: Problem, starts: list[Any], refine: bool = True,
                 max_iterations: int = 100, screen: int | None = None,
                 keep: int = 3, others_iterations: int = 25) -> list[Branch]:
    """Refine every start (``refine=False``: keep it); the branches sorted by cost.

    ``screen``: with more than ``keep`` starts, first run every start for at most ``screen``
    iterations, then keep the cheapest ``keep`` with distinct viewpoints (:func:`distinct`):
    refine the cheapest to convergence (``max_iterations``) and the others — candidates
    for alternatives, which often creep toward the affine limit without converging — for at
    most ``others_iterations``. Most starts of a multi-start search are only there to find
    the right basin."""
    if refine and screen is not None and len(starts) > keep:
        screened = solve_starts(problem, starts, True, min(screen, max_iterations))
        out = []
        for i, b in enumerate(distinct(screened)[:keep]):
            cap = max_iterations if i == 0 else min(others_iterations, max_iterations)
            state, it, conv = _refine(problem, b.state, True, cap)
            nb = _branch(problem, b.start, state, it + b.iterations, conv)
            if np.isfinite(nb.cost):
                out.append(nb)
        out.sort(key=lambda b: b.cost)
        if out and out[0].start is not screened[0].start and not out[0].converged:
            # a capped branch overtook the fully refined one: finish it
            b = out[0]
            state, it, conv = _refine(problem, b.state, True, max_iterations)
            out[0] = _branch(problem, b.start, state, it + b.iterations, conv)
            out.sort(key=lambda b: b.cost)
        return out
    out = []
    for start in starts:
        state, it, conv = _refine(problem, start, refine, max_iterations)
        b = _branch(problem, start, state, it, conv)
        if np.isfinite(b.cost):
            out.append(b)
    out.sort(key=lambda b: b.cost)
    return out


def distinct(branches: list[Branch], min_angle_deg: float = DISTINCT_DEG) -> list[Branch]:
    """The branches (sorted by cost) whose viewpoints differ from every cheaper one's by
    more than ``min_angle_deg`` degrees."""
    cos_min = np.cos(np.radians(min_angle_deg))
    kept: list[Branch] = []
    for b in branches:
        if all(float(b.viewpoint @ k.viewpoint) < cos_min for k in kept):
            kept.append(b)
    return kept


def _penalised(problem: Problem, target: ViewTarget) -> Any:
    """``fun`` with one more residual, VIEW_WEIGHT·(θ − tolerance) (θ in radians, the angle
    between the state's viewpoint v and the hint d), Jacobian row −VIEW_WEIGHT·dᵀ(∂v/∂h)/sin θ.

    An equality, not a one-sided penalty: it is used only when no free solution is inside
    the tolerance cone, and then the constrained optimum is on the cone (a hinge, zero inside,
    makes LM crawl along the edge as the residual switches on and off)."""
    limit = np.radians(target.tolerance_deg)
    d = target.direction

    def fun(state: Any) -> tuple[np.ndarray, np.ndarray]:
        r, J = problem.fun(state)
        c = float(np.clip(problem.viewpoint(state) @ d, -1.0, 1.0))
        sin = max(np.sqrt(max(0.0, 1.0 - c * c)), 1e-9)
        row = -VIEW_WEIGHT * (d @ problem.viewpoint_jacobian(state)) / sin
        return np.append(r, VIEW_WEIGHT * (np.arccos(c) - limit)), np.vstack([J, row])

    return fun


def meet_view(problem: Problem, branches: list[Branch], target: ViewTarget, refine: bool,
              max_iterations: int) -> tuple[Branch, bool]:
    """The branch that meets a view hint, and whether the fit had to be constrained.

    1. The cheapest of ``branches`` within the tolerance, if any.
    2. Else a search: the free fit refined from a start seen from the hinted direction
       (it finds the local minimum nearest the hint, e.g. the mirror view).
    3. Else a constrained fit: LM with the view penalty (:func:`_penalised`) from where
       that search ended (the free minimum nearest the hint, just outside the cone: a third
       of the iterations from its start, the same cameras on bench_camera) and from the
       best branch; the cheaper result (by the penalised cost). It sits on the tolerance
       cone, to within :data:`VIEW_SLACK_DEG`.
    """
    inside = [b for b in branches if target.angle_deg(b.viewpoint) <= target.tolerance_deg]
    if inside:
        return inside[0], False
    best = branches[0]
    start = problem.seen_from(target.direction, best.state)
    state, it, conv = _refine(problem, start, refine, max_iterations)
    searched = _branch(problem, start, state, it, conv)
    if np.isfinite(searched.cost) and (target.angle_deg(searched.viewpoint)
                                       <= target.tolerance_deg):
        return searched, False
    fun = _penalised(problem, target)
    tried = []
    for s in (searched.state if np.isfinite(searched.cost) else start, best.state):
        state, it, conv = _refine(problem, s, True, max_iterations, fun)
        r, _ = fun(state)
        tried.append((float(r @ r), _branch(problem, s, state, it, conv)))
    tried = [t for t in tried if np.isfinite(t[0])]
    if not tried:
        return best, True
    return min(tried, key=lambda t: t[0])[1], True
