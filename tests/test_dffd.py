"""DFFD: minimum-norm lattice solves (HHK92), surface points, radial decay."""

from __future__ import annotations

import numpy as np
import pytest

from lattice_helpers import make_arm
from vdanim.dffd import (
    DffdSolver,
    RadialDecay,
    SurfacePoint,
    decay_weights,
    displacement,
    point_positions,
    point_rows,
    solve_dffd,
)
from vdanim.errors import InputError
from vdanim.lattice import build_lattice


@pytest.fixture(scope="module")
def arm():
    return make_arm()


@pytest.fixture(scope="module")
def lat(arm):
    return build_lattice(arm.vertices, arm.skeleton, faces=arm.faces,
                         skin_joints=arm.skin_joints, skin_weights=arm.skin_weights,
                         resolution=12)


@pytest.fixture(scope="module")
def binding(arm, lat):
    return lat.bind(arm.vertices)


@pytest.mark.parametrize("n", [1, 3, 8])
def test_points_hit_their_targets_with_the_minimum_norm_change(arm, binding, n):
    rng = np.random.default_rng(n)
    idx = rng.choice(arm.vertices.shape[0], n, replace=False)
    targets = arm.vertices[idx] + rng.normal(0.0, 0.01, (n, 3))
    sol = solve_dffd(binding, idx, targets, arm.vertices)
    moved = arm.vertices + displacement(binding, sol.offsets)
    if sol.rank == n:
        assert sol.exact
        np.testing.assert_allclose(moved[idx], targets, atol=1e-12)
    # minimum norm: the same as numpy's pseudo-inverse and lstsq on the dense rows
    Bs = binding.matrix[idx].toarray()
    D = targets - arm.vertices[idx]
    np.testing.assert_allclose(sol.offsets, np.linalg.pinv(Bs) @ D, atol=1e-12)
    np.testing.assert_allclose(sol.offsets, np.linalg.lstsq(Bs, D, rcond=None)[0], atol=1e-12)


def test_conflicting_targets_give_the_least_squares_solution(arm, binding):
    idx = np.array([7, 7, 40])                                     # vertex 7 twice
    targets = arm.vertices[idx] + [[0.01, 0, 0], [-0.01, 0, 0], [0, 0.02, 0]]
    sol = solve_dffd(binding, idx, targets, arm.vertices)
    assert sol.rank == 2 and not sol.exact
    moved = arm.vertices + displacement(binding, sol.offsets)
    np.testing.assert_allclose(moved[7], arm.vertices[7], atol=1e-12)   # the average
    np.testing.assert_allclose(moved[40], targets[2], atol=1e-12)
    Bs = binding.matrix[idx].toarray()
    np.testing.assert_allclose(sol.offsets, np.linalg.pinv(Bs) @ (targets - arm.vertices[idx]),
                               atol=1e-12)


def test_surface_point_rows_combine_the_face_vertices(arm, binding):
    sp_ = SurfacePoint(11, (0.2, 0.3, 0.5))
    rows = point_rows(binding, [sp_], arm.faces).toarray()[0]
    f = arm.faces[11]
    expect = 0.2 * binding.matrix[f[0]] + 0.3 * binding.matrix[f[1]] + 0.5 * binding.matrix[f[2]]
    np.testing.assert_allclose(rows, expect.toarray()[0])
    p = point_positions([sp_], arm.vertices, arm.faces)[0]
    target = p + [0.0, 0.0, 0.015]
    for pt in (sp_, (11, (0.2, 0.3, 0.5))):
        sol = solve_dffd(binding, [pt], [target], arm.vertices, faces=arm.faces)
        moved = arm.vertices + displacement(binding, sol.offsets)
        np.testing.assert_allclose(point_positions([sp_], moved, arm.faces)[0], target,
                                   atol=1e-12)


def test_without_decay_only_the_cells_around_the_point_move(arm, lat, binding):
    i = int(np.argmin(np.linalg.norm(arm.vertices - [0.3, 0.05, 0.0], axis=1)))
    sol = solve_dffd(binding, [i], [arm.vertices[i] + [0, 0.02, 0]], arm.vertices)
    d = np.linalg.norm(displacement(binding, sol.offsets), axis=1)
    touched = np.flatnonzero(np.abs(sol.offsets).sum(1) > 0)
    assert set(touched) <= set(lat.tets[binding.cells[i]])           # the point's cell only
    far = np.linalg.norm(arm.vertices - arm.vertices[i], axis=1) > 2 * lat.cell_size
    assert np.all(d[far] == 0)


@pytest.mark.parametrize("function", ["wendland", "smoothstep", "linear"])
def test_decay_function(function):
    dec = RadialDecay(0.1, function)
    t = np.linspace(0, 1.5, 61)
    phi = dec.phi(t)
    assert phi[0] == 1.0 and np.all(phi[t >= 1] == 0)
    assert np.all(np.diff(phi) <= 1e-15)
    with pytest.raises(InputError):
        RadialDecay(0.1, "gaussian")
    with pytest.raises(InputError):
        RadialDecay(-1.0)


def test_decay_keeps_vertices_beyond_the_radius_still_and_hits_targets(arm, binding):
    idx = np.array([100, 300])
    targets = arm.vertices[idx] + [[0, 0.01, 0.01], [0, -0.01, 0.0]]
    r = 0.03
    sol = solve_dffd(binding, idx, targets, arm.vertices, decay=r)
    moved = arm.vertices + displacement(binding, sol.offsets, sol.vertex_weights)
    np.testing.assert_allclose(moved[idx], targets, atol=1e-12)
    dist = np.linalg.norm(arm.vertices[:, None] - arm.vertices[idx][None], axis=2).min(1)
    assert np.all(moved[dist >= r] == arm.vertices[dist >= r])
    assert np.any(np.abs(moved[dist < r] - arm.vertices[dist < r]).sum(1) > 0)
    # the weights are the max over points of φ(d / r)
    phi = RadialDecay(r).phi
    expect = np.maximum(phi(np.linalg.norm(arm.vertices - arm.vertices[100], axis=1) / r),
                        phi(np.linalg.norm(arm.vertices - arm.vertices[300], axis=1) / r))
    np.testing.assert_allclose(sol.vertex_weights, expect, atol=1e-12)


def test_decay_with_a_surface_point_still_hits_the_target(arm, binding):
    sp_ = SurfacePoint(200, (1 / 3, 1 / 3, 1 / 3))
    p = point_positions([sp_], arm.vertices, arm.faces)[0]
    sol = solve_dffd(binding, [sp_], [p + [0, 0.01, 0]], arm.vertices, faces=arm.faces,
                     decay=RadialDecay(0.04, "smoothstep"))
    moved = arm.vertices + displacement(binding, sol.offsets, sol.vertex_weights)
    np.testing.assert_allclose(point_positions([sp_], moved, arm.faces)[0], p + [0, 0.01, 0],
                               atol=1e-12)
    w = decay_weights(arm.vertices, p[None], RadialDecay(0.04, "smoothstep"))
    np.testing.assert_allclose(sol.vertex_weights, w)


def test_solver_is_factored_once_and_damping_shrinks_the_step(arm, binding):
    rows = point_rows(binding, [5, 50, 150])
    exact = DffdSolver(rows)
    damped = DffdSolver(rows, damping=1e-2)
    D = np.random.default_rng(0).normal(0, 0.01, (3, 3))
    for _ in range(2):                                             # reusable
        np.testing.assert_allclose(exact.apply(exact.solve(D)), D, atol=1e-12)
    assert np.linalg.norm(damped.solve(D)) < np.linalg.norm(exact.solve(D))


def test_bad_points_are_rejected(arm, binding):
    with pytest.raises(InputError, match="out of range"):
        solve_dffd(binding, [10**6], [[0, 0, 0]], arm.vertices)
    with pytest.raises(InputError, match="faces"):
        solve_dffd(binding, [SurfacePoint(0, (1, 0, 0))], [[0, 0, 0]], arm.vertices)
    with pytest.raises(InputError, match="no points"):
        solve_dffd(binding, [], np.zeros((0, 3)), arm.vertices)
    with pytest.raises(InputError):
        solve_dffd(binding, [1, 2], [[0, 0, 0]], arm.vertices)
    with pytest.raises(InputError, match="sum to 1"):
        SurfacePoint(0, (0.5, 0.6, 0.0))
    with pytest.raises(InputError, match="decay"):
        solve_dffd(binding, [1], [[0, 0, 0]], arm.vertices, decay="wide")
