"""A small Levenberg–Marquardt solver for the camera refinements (a handful of parameters).

The state may live on a manifold (a rotation, a unit-norm camera): the caller gives
``fun(state) -> (r, J)`` with residuals ``r`` (m,) and Jacobian ``J`` (m, k) with respect to a
local step ``h`` (k,), and ``step(state, h) -> state``. ``J`` may instead be a function of no
arguments returning it: it is then called only for the states the solver keeps, so a step it
rejects costs the residuals alone. Damping follows Madsen, Nielsen &
Tingleff, *Methods for Non-Linear Least Squares Problems* (2004), Alg. 3.16 (the gain-ratio
update of μ). Written with plain numpy: for 4–50 parameters scipy's optimiser wrappers cost
more than the whole solve. The damped normal equations (JᵀJ + μI) h = −Jᵀr, symmetric positive
definite for μ > 0, are solved by Cholesky (LAPACK's dposv, called directly: numpy's
``linalg.solve`` costs 3–4 times as much for these sizes, in its checks).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import lapack

__all__ = ["LMResult", "levenberg_marquardt"]


@dataclass(frozen=True)
class LMResult:
    state: Any
    cost: float  #: ‖r‖² at ``state``
    iterations: int
    converged: bool


def levenberg_marquardt(
    fun: Callable[[Any], tuple[np.ndarray, np.ndarray]],
    state: Any,
    step: Callable[[Any, np.ndarray], Any],
    *,
    max_iterations: int = 100,
    ftol: float = 1e-10,
    xtol: float = 1e-12,
    gtol: float = 1e-15,
    tau: float = 1e-6,
    geodesic: bool = False,
) -> LMResult:
    """Minimise ‖r(state)‖² from ``state``.

    Stops (converged) when the gradient ‖Jᵀr‖∞ ≤ gtol, the step ‖h‖ ≤ xtol (parameters are
    expected to be O(1), e.g. in normalised coordinates), or the cost decrease that the
    linear model predicts for the next step, or that an accepted step achieved, is below
    ftol relative. A non-finite residual counts as an infinitely bad step. The small initial
    damping (``tau`` × max diag JᵀJ) suits starts near the optimum, like a DLT.

    ``geodesic``: add the geodesic acceleration of Transtrum & Sethna, *Improvements to the
    Levenberg–Marquardt algorithm for nonlinear least-squares minimization* (2012, §4): the
    second directional derivative of r along the step v by one more residual,
    r_vv ≈ (2/ε)((r(x + εv) − r(x))/ε − J v) with ε = 0.1, the acceleration
    a = −(JᵀJ + μI)⁻¹ Jᵀ r_vv, and the step v + a/2 — kept only while 2‖a‖ ≤ α‖v‖ (α = 0.75),
    else v alone (the paper rejects the step there; falling back to v keeps the plain
    method's progress). It follows curved valleys in fewer iterations, each costing one
    residual more (no Jacobian: see ``fun`` above).
    """
    r, J = fun(state)
    cost = float(r @ r)
    if not math.isfinite(cost):
        return LMResult(state, cost, 0, False)
    J = J() if callable(J) else J
    A = J.T @ J
    g = J.T @ r
    eye = np.eye(A.shape[0])
    mu = tau * max(float(A.diagonal().max()), 1e-300)
    nu = 2.0
    for it in range(1, max_iterations + 1):
        if float(np.abs(g).max()) <= gtol:
            return LMResult(state, cost, it - 1, True)
        chol, h, info = _dposv(A + mu * eye, g)           # (A + μI) h = g, then h ← −h
        if info != 0:                                      # not positive definite: damp more
            mu *= nu
            nu *= 2.0
            continue
        h = -h
        predicted = float(h @ (mu * h - g))  # cost decrease the linear model expects
        if math.sqrt(float(h @ h)) <= xtol or predicted <= ftol * cost:
            return LMResult(state, cost, it - 1, True)
        if geodesic:
            h = h + 0.5 * _acceleration(fun, step, state, r, J, chol, h)
        new_state = step(state, h)
        r_new, J_new = fun(new_state)
        cost_new = float(r_new @ r_new)
        rho = (cost - cost_new) / predicted
        if rho > 0 and math.isfinite(cost_new):
            decrease = cost - cost_new
            state, cost, r = new_state, cost_new, r_new
            J = J_new() if callable(J_new) else J_new
            A = J.T @ J
            g = J.T @ r_new
            mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            if decrease <= ftol * cost_new:
                return LMResult(state, cost, it, True)
        else:
            mu *= nu
            nu *= 2.0
    return LMResult(state, cost, max_iterations, False)


#: Transtrum & Sethna (2012): the finite-difference step of the directional second
#: derivative (relative to the step) and the largest acceleration kept, 2‖a‖/‖v‖
_GEODESIC_EPS = 0.1
_GEODESIC_ALPHA = 0.75


def _acceleration(fun: Callable[[Any], tuple[np.ndarray, Any]],
                  step: Callable[[Any, np.ndarray], Any], state: Any, r: np.ndarray,
                  J: np.ndarray, chol: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The geodesic acceleration a of step ``v`` at ``state`` (residuals ``r``, Jacobian
    ``J``, the damped normal matrix's Cholesky factor ``chol``), or zeros when it is too
    large or not finite."""
    eps = _GEODESIC_EPS
    r2 = fun(step(state, eps * v))[0]
    rvv = (2.0 / eps) * ((r2 - r) / eps - J @ v)
    if not np.all(np.isfinite(rvv)):
        return np.zeros_like(v)
    a, info = _dpotrs(chol, J.T @ rvv)
    a = -a
    if info != 0 or 2.0 * math.sqrt(float(a @ a)) > _GEODESIC_ALPHA * math.sqrt(float(v @ v)):
        return np.zeros_like(v)
    return a


_dposv = lapack.dposv    # (M, b) → (its Cholesky factor, M⁻¹b, info); M upper-triangle used
_dpotrs = lapack.dpotrs  # (Cholesky factor, b) → (M⁻¹b, info)
