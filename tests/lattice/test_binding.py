"""Binding: general location, the sparse B, outside points, and binding a lattice's own mesh
in its recorded cells (copied cells overlap) (vdanim.lattice.binding)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from lattice_helpers import (  # noqa: F401  (the arm, lat fixtures)
    arm_fixture,
    inside_points,
    lat_fixture,
)
from vdanim.errors import DegenerateInputError
from vdanim.lattice.binding import (
    OutsideLatticeError,
    TetLocator,
    barycentric,
    bind,
    bind_in_cells,
    locate,
    locate_in_children,
)


def test_barycentric_of_a_known_tetrahedron():
    C = np.array([[[0, 0, 0], [2, 0, 0], [0, 2, 0], [0, 0, 2]]], float)
    b = barycentric(np.array([[0.5, 0.5, 0.5]]), C)
    np.testing.assert_allclose(b, [[0.25, 0.25, 0.25, 0.25]])
    with pytest.raises(DegenerateInputError):
        barycentric(np.zeros((1, 3)), np.zeros((1, 4, 3)))


def test_general_location_agrees_with_the_grid(lat):
    p, _, _ = inside_points(lat, 2000, seed=1)
    c1, b1, o1 = locate(lat.vertices, lat.tets, p, grid=lat.grid)
    c2, b2, o2 = locate(lat.vertices, lat.tets, p)
    assert not o1.any() and not o2.any()
    for c, b in ((c1, b1), (c2, b2)):
        assert np.all(b >= 0)
        np.testing.assert_allclose(b.sum(1), 1.0)
        np.testing.assert_allclose(np.einsum("nk,nkd->nd", b, lat.vertices[lat.tets[c]]), p,
                                   atol=1e-12)


def test_points_on_lattice_vertices_and_faces_are_found(lat):
    interior = np.flatnonzero(np.bincount(lat.tets.ravel()) == 24)  # vertices inside the grid
    p = lat.vertices[interior[:50]]
    mid = 0.5 * (lat.vertices[lat.tets[:50, 0]] + lat.vertices[lat.tets[:50, 1]])
    for pts in (p, mid):
        c, b, out = locate(lat.vertices, lat.tets, pts, grid=lat.grid)
        assert not out.any()
        np.testing.assert_allclose(np.einsum("nk,nkd->nd", b, lat.vertices[lat.tets[c]]), pts,
                                   atol=1e-12)


def test_binding_matrix(arm, lat):
    b = lat.bind(arm.vertices)
    B = b.matrix
    assert sp.issparse(B) and B.shape == (arm.vertices.shape[0], lat.n_vertices)
    assert np.diff(B.indptr).max() <= 4
    np.testing.assert_allclose(np.asarray(B.sum(axis=1)).ravel(), 1.0)
    np.testing.assert_allclose(B @ lat.vertices, arm.vertices, atol=1e-12)
    assert lat.bind(arm.vertices) is b                             # cached on the lattice
    np.testing.assert_allclose(b.rows([3, 5]).toarray(), B[[3, 5]].toarray())


def test_outside_points_are_counted_and_located(arm, lat):
    far = np.array([[5.0, 0.0, 0.0], [0.3, 2.0, 0.0], [0.1, 0.0, -3.0]])
    pts = np.concatenate([arm.vertices[:10], far])
    with pytest.raises(OutsideLatticeError, match="3 of 13 points") as info:
        bind(lat, pts)
    np.testing.assert_array_equal(info.value.indices, [10, 11, 12])
    np.testing.assert_allclose(info.value.positions, far)
    assert isinstance(info.value, ValueError)


def test_clamping_snaps_outside_points_to_the_nearest_cell(arm, lat):
    top = arm.vertices[:, 1].argmax()
    just_out = arm.vertices[top] + [0.0, 0.2, 0.0]                 # above the lattice
    b = bind(lat, np.stack([arm.vertices[0], just_out]), clamp=True)
    assert b.clamped.tolist() == [False, True]
    assert np.all(b.bary >= 0)
    np.testing.assert_allclose(b.bary.sum(1), 1.0)
    q = b.apply(lat.vertices)[1]
    top_of_lattice = lat.vertices[:, 1].max()
    assert q[1] == pytest.approx(top_of_lattice, abs=1e-9)          # snapped onto the boundary
    assert np.linalg.norm(q[[0, 2]] - just_out[[0, 2]]) < lat.cell_size


def test_general_locator_on_a_refined_lattice(arm, lat):
    fine = lat.refined((np.array([0.3, 0.0, 0.0]), 0.06), rounds=2)
    loc = TetLocator(fine.vertices, fine.tets)
    p, _, _ = inside_points(fine, 3000, seed=4)
    c, b, out = loc.locate(p)
    assert not out.any()
    np.testing.assert_allclose(np.einsum("nk,nkd->nd", b, fine.vertices[fine.tets[c]]), p,
                               atol=1e-12)
    _, _, out = loc.locate(np.array([[9.0, 9.0, 9.0]]))
    assert out.all()


def test_binding_a_larger_mesh(lat):
    p, _, _ = inside_points(lat, 200_000, seed=5)
    b = lat.bind(p)
    np.testing.assert_allclose(b.apply(lat.vertices), p, atol=1e-12)


def test_the_lattices_own_mesh_is_bound_in_its_recorded_cells(arm, lat):
    assert lat.is_mesh(arm.vertices) and not lat.is_mesh(arm.vertices[:-1])
    b = lat.bind(arm.vertices)
    np.testing.assert_array_equal(b.cells, lat.mesh_cells)
    located = bind(lat, arm.vertices)                              # same cells: no copies
    np.testing.assert_array_equal(located.cells, b.cells)
    np.testing.assert_allclose(located.bary, b.bary, atol=1e-12)
    # other points are located as before
    p, cells, bb = inside_points(lat, 500, seed=7)
    other = lat.bind(p)
    np.testing.assert_allclose(other.apply(lat.vertices), p, atol=1e-12)


def test_bind_in_cells_of_overlapping_copies():
    # two copies of one tetrahedron on top of each other: location cannot tell them apart,
    # the recorded cells can
    from vdanim.lattice import Lattice

    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    L = np.concatenate([V, V])
    T = np.array([[0, 1, 2, 3], [4, 5, 6, 7]])
    W = np.tile([1.0, 0.0], (8, 1))
    W[4:] = [0.0, 1.0]
    pts = np.array([[0.1, 0.2, 0.3], [0.3, 0.2, 0.1]])
    lat = Lattice(L, T, np.array([0, 1]), W, ("a", "b"), mesh_vertices=pts,
                  mesh_cells=np.array([0, 1]))
    b = lat.bind(pts)
    assert b.cells.tolist() == [0, 1]
    np.testing.assert_allclose(b.apply(L), pts, atol=1e-15)
    moved = L.copy()
    moved[4:] += [5.0, 0.0, 0.0]                                   # carry copy 1 away
    np.testing.assert_allclose(b.apply(moved), pts + [[0, 0, 0], [5.0, 0, 0]], atol=1e-15)
    # a point an edit pushes out of its cell does not jump to the other copy (another part
    # of the mesh): it keeps its cell, extrapolated, and still follows its own part
    bent = lat.moved([1], [[0.15, 0.0, 0.0]])                       # cell 0 no longer holds
    bb = bent.bind(pts)                                             # point 0
    assert bb.cells.tolist() == [0, 1] and not bb.clamped.any()
    assert bb.bary[0].min() < 0                                    # outside, extrapolated
    np.testing.assert_allclose(bb.apply(bent.vertices), pts, atol=1e-12)
    carried = bent.vertices.copy()
    carried[4:] += [5.0, 0.0, 0.0]                                  # carry copy 1 away
    np.testing.assert_allclose(bb.apply(carried), pts + [[0, 0, 0], [5.0, 0, 0]], atol=1e-12)
    # without copies such a point moves to the neighbouring cell that holds it
    Vp = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0], [1, 1, 1.0]])
    Tp = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
    one = np.array([[0.3, 0.3, 0.3]])
    plain = Lattice(Vp, Tp, np.array([0, 1]), np.tile([1.0, 0.0], (5, 1)), ("a", "b"),
                    mesh_vertices=one, mesh_cells=np.array([0]))
    squeezed = plain.moved([1], [[0.5, 0.0, 0.0]])                  # the shared face tilts
    sb = squeezed.bind(one)
    assert sb.cells.tolist() == [1] and np.all(sb.bary >= 0)
    np.testing.assert_allclose(sb.apply(squeezed.vertices), one, atol=1e-12)
    far = np.array([[3.0, 3.0, 3.0], [0.3, 0.2, 0.1]])
    with pytest.raises(OutsideLatticeError, match="1 of 2 points") as info:
        bind_in_cells(bent, far, np.array([0, 1]))
    np.testing.assert_array_equal(info.value.indices, [0])
    snapped = bind_in_cells(bent, far, np.array([0, 1]), clamp=True)
    assert snapped.clamped.tolist() == [True, False]


def test_locate_in_children_after_refinement(arm, lat):
    fine = lat.refined((np.array([0.3, 0.0, 0.0]), 0.08), rounds=3)
    b = fine.bind(arm.vertices)                                    # carried to the children
    np.testing.assert_allclose(b.apply(fine.vertices), arm.vertices, atol=1e-12)
    assert np.all(b.bary >= 0)
    located = bind(fine, arm.vertices)
    np.testing.assert_allclose(located.apply(fine.vertices), arm.vertices, atol=1e-12)
    # the function itself: one parent split in two
    V = np.array([[0, 0, 0], [2, 0, 0], [0, 1, 0], [0, 0, 1.0], [1, 0, 0]])
    T = np.array([[0, 4, 2, 3], [4, 1, 2, 3]])
    pts = np.array([[0.2, 0.1, 0.1], [1.5, 0.1, 0.1]])
    assert locate_in_children(V, T, np.array([0, 0]), pts, np.array([0, 0])).tolist() == [0, 1]


def test_general_locator_in_chunks_and_past_the_nearest_centroids(arm, lat, monkeypatch):
    fine = lat.refined((np.array([0.3, 0.0, 0.0]), 0.08), rounds=3)  # graded cells
    p, _, _ = inside_points(fine, 4000, seed=9)
    whole = TetLocator(fine.vertices, fine.tets)
    c1, b1, o1 = whole.locate(p)
    monkeypatch.setattr(TetLocator, "CHUNK", 700)
    c2, b2, o2 = TetLocator(fine.vertices, fine.tets).locate(p)
    np.testing.assert_array_equal(c1, c2)
    np.testing.assert_array_equal(b1, b2)
    assert not o1.any() and not o2.any()
    # some points are in none of their 8 nearest cells' centroids, and still found exactly
    _, cand = whole.tree.query(p, k=8)
    held = (whole._bary(p, cand).min(axis=2) >= -1e-9).any(axis=1)
    assert (~held).sum() > 0
    np.testing.assert_allclose(np.einsum("nk,nkd->nd", b1, fine.vertices[fine.tets[c1]]), p,
                               atol=1e-12)


def test_located_points_get_the_first_copy_of_overlapping_cells():
    """Points that are not the lattice's own mesh are located; of copies of one cell (equal
    geometry) they get the first, on the grid and with the general locator alike."""
    from vdanim.lattice import Lattice

    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    L = np.concatenate([V, V, V])
    T = np.array([[0, 1, 2, 3], [4, 5, 6, 7], [8, 9, 10, 11]])
    lat = Lattice(L, T, np.array([0, 1, 1]), np.tile([1.0, 0.0], (12, 1)), ("a", "b"))
    rng = np.random.default_rng(3)
    p = rng.dirichlet(np.ones(4), 300) @ V
    b = lat.bind(p)
    assert np.all(b.cells == 0)
    np.testing.assert_allclose(b.apply(L), p, atol=1e-12)
    cells, _, out = TetLocator(L, T[[2, 1, 0]]).locate(p)             # copies listed backwards
    assert not out.any() and np.all(cells == 0)
