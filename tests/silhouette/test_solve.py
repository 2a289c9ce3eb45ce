"""The lattice solve of the fit (vdanim.silhouette.solve): the lattice graph's Laplacian, data
met, marks held, smoothness spreading a pull."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from lattice_helpers import make_arm
from vdanim.rig import Rig
from vdanim.silhouette.solve import lattice_system


@pytest.fixture(scope="module")
def arm():
    return Rig.build(make_arm(), resolution=12)


def test_the_laplacian_kills_constants_and_affine_fields_inside(arm):
    S = lattice_system(arm, "together")
    G = S.n_unknowns
    np.testing.assert_allclose(S.laplacian @ np.ones(G), 0.0, atol=1e-12)
    assert S.smooth.shape == (G, G)
    # unknowns → lattice vertices: every lattice vertex gets its unknown's value
    d = np.arange(G, dtype=float)[:, None] * np.ones((1, 3))
    np.testing.assert_array_equal(S.expand(d)[:, 0], S.unknowns)


def test_rows_of_points_on_edges_interpolate_the_lattice(arm):
    S = lattice_system(arm, "apart")
    b = arm.binding
    a = np.array([0, 10, 50])
    c = np.array([1, 11, 60])
    t = np.array([0.25, 0.5, 0.9])
    A = S.vertex_rows(b, a, c, t)
    L = np.random.default_rng(0).normal(size=(arm.lattice.n_vertices, 3))
    V = b.apply(L)
    np.testing.assert_allclose(A @ L, (1 - t)[:, None] * V[a] + t[:, None] * V[c],
                               atol=1e-12)
    R = S.lattice_rows(b.matrix[a])
    np.testing.assert_allclose(R @ L, V[a], atol=1e-12)


def test_data_are_met_and_marks_held(arm):
    S = lattice_system(arm, "limbs")
    b = arm.binding
    rng = np.random.default_rng(1)
    idx = rng.choice(arm.n_vertices, 30, replace=False)
    A = S.lattice_rows(b.matrix[idx])
    r = np.tile([0.0, 0.01, 0.0], (30, 1))                 # everything up by 1 cm
    d = S.solve(A, r, smoothness=1e-6, damping=1e-9)
    np.testing.assert_allclose(A @ d, r, atol=1e-5)
    # hold a point still: the data pull around it, the point stays
    hold = S.lattice_rows(b.matrix[[200]])
    d2 = S.solve(A, r, smoothness=1.0, damping=1e-3, C=hold, c=np.zeros((1, 3)))
    assert np.abs(hold @ d2).max() < 1e-8
    assert np.abs(A @ d2 - r).mean() < 0.01


def test_smoothness_spreads_a_pull_over_the_neighbours(arm):
    S = lattice_system(arm, "limbs")
    b = arm.binding
    A = S.lattice_rows(b.matrix[[120]])
    r = np.array([[0.0, 0.0, 0.01]])
    stiff = S.solve(A, r, smoothness=10.0, damping=1e-3)
    loose = S.solve(A, r, smoothness=1e-4, damping=1e-3)
    moved = lambda d: np.count_nonzero(np.linalg.norm(d, axis=1) > 1e-4)   # noqa: E731
    assert moved(stiff) > moved(loose)
    # the stiffer solution is smoother: smaller Laplacian energy per unit of displacement
    e = lambda d: float(np.sum((S.laplacian @ d) ** 2) / np.sum(d ** 2))    # noqa: E731
    assert e(stiff) < e(loose)
    assert sp.issparse(S.laplacian)
