"""The small Levenberg–Marquardt solver (vdanim.camera.lm): minima with known truth, the
deferred Jacobian, with and without the geodesic acceleration (Transtrum & Sethna 2012;
its gain on the stretch fit: tests/posing/test_stretch_fit.py)."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.camera.lm import levenberg_marquardt


def _rosenbrock(calls: dict[str, int]):
    """Rosenbrock's valley as least squares, r = (10 (y − x²), 1 − x): one minimum, (1, 1),
    at the end of a curved valley. Counts the residual and the Jacobian evaluations."""
    def fun(s: np.ndarray):
        calls["r"] += 1
        x, y = s
        r = np.array([10.0 * (y - x * x), 1.0 - x])

        def jac() -> np.ndarray:
            calls["J"] += 1
            return np.array([[-20.0 * x, 10.0], [-1.0, 0.0]])
        return r, jac
    return fun


def _step(s: np.ndarray, h: np.ndarray) -> np.ndarray:
    return s + h


@pytest.mark.parametrize("geodesic", [False, True])
def test_the_valley_is_followed_to_its_minimum(geodesic):
    calls = {"r": 0, "J": 0}
    res = levenberg_marquardt(_rosenbrock(calls), np.array([-1.2, 1.0]), _step,
                              max_iterations=500, ftol=1e-15, geodesic=geodesic)
    assert res.converged
    np.testing.assert_allclose(res.state, [1.0, 1.0], atol=1e-6)
    assert res.cost < 1e-12
    # the Jacobian is asked for the kept states only: never more often than residuals
    assert calls["J"] < calls["r"]


def test_a_deferred_jacobian_gives_the_same_path_as_an_eager_one():
    calls = {"r": 0, "J": 0}
    lazy = _rosenbrock(calls)

    def eager(s):
        r, jac = lazy(s)
        return r, jac()
    a = levenberg_marquardt(lazy, np.array([-1.2, 1.0]), _step, max_iterations=500)
    b = levenberg_marquardt(eager, np.array([-1.2, 1.0]), _step, max_iterations=500)
    assert a.iterations == b.iterations
    np.testing.assert_array_equal(a.state, b.state)
