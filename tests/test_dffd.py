"""DFFD: minimum-norm lattice solves (HHK92), surface points, radial decay."""

from __future__ import annotations

import numpy as np
import pytest

from lattice_helpers import arm_fixture, lat_fixture  # noqa: F401  (the arm, lat fixtures)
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
from vdanim.lattice import COPIES, build_lattice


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


# -- copies of lattice nodes (the default lattice of a skinned character) ---------------------

def dominant_bones(ch):
    return ch.skin_joints[np.arange(ch.n_vertices), np.argmax(ch.skin_weights, axis=1)]


@pytest.mark.parametrize("copies", COPIES)
def test_solves_over_unknowns_are_minimum_norm_and_move_copies_as_one(mannequin, copies):
    ch, lat = mannequin, mannequin.default_rig.lattice
    b = lat.bind(ch.vertices)
    u = lat.unknowns(copies, ch.skeleton)
    assert u.shape == (lat.n_vertices,) and u.min() == 0
    n_u = int(u.max()) + 1
    first = np.full(n_u, -1)                # a representative lattice vertex per unknown
    first[u[::-1]] = np.arange(lat.n_vertices)[::-1]
    if copies == "apart":
        np.testing.assert_array_equal(u, np.arange(lat.n_vertices))
    else:                                   # split copies exist, and some are merged
        assert n_u < lat.n_vertices
    # unknowns never merge lattice vertices at different rest positions
    np.testing.assert_array_equal(lat.vertices, lat.vertices[first[u]])
    rng = np.random.default_rng(4)
    idx = rng.choice(ch.n_vertices, 40, replace=False)
    targets = ch.vertices[idx] + rng.normal(0.0, 0.01, (40, 3))
    sol = solve_dffd(b, idx, targets, ch.vertices, unknowns=u)
    # the lattice vertices of one unknown move alike
    np.testing.assert_array_equal(sol.offsets, sol.offsets[first[u]])
    # ΔL = E (B_S E)⁺ D with E the (L, G) expansion of the unknowns, against numpy
    E = np.zeros((lat.n_vertices, n_u))
    E[np.arange(lat.n_vertices), u] = 1.0
    BsE = b.matrix[idx].toarray() @ E
    D = targets - ch.vertices[idx]
    np.testing.assert_allclose(sol.offsets, E @ (np.linalg.pinv(BsE) @ D), atol=1e-12)
    assert sol.rank == np.linalg.matrix_rank(BsE)
    if sol.rank == 40:
        moved = ch.vertices + displacement(b, sol.offsets)
        np.testing.assert_allclose(moved[idx], targets, atol=1e-12)


def test_copies_together_is_the_dffd_of_the_lattice_without_copies(mannequin):
    """Moving every copy of a node as one is exactly the paper's DFFD on the same cells
    without copies (same grid, same binding of the mesh)."""
    ch = mannequin
    kw = dict(faces=ch.faces, skin_joints=ch.skin_joints, skin_weights=ch.skin_weights,
              weights="cells", refine_error=None)
    copied = build_lattice(ch.vertices, ch.skeleton, separate="skin", **kw)
    plain = build_lattice(ch.vertices, ch.skeleton, separate="none", **kw)
    assert copied.n_vertices > plain.n_vertices and copied.n_cells > plain.n_cells
    rng = np.random.default_rng(5)
    idx = rng.choice(ch.n_vertices, 25, replace=False)
    targets = ch.vertices[idx] + rng.normal(0.0, 0.01, (25, 3))
    moves = {}
    for name, lat, u in (("together", copied, copied.unknowns("together")),
                         ("apart", copied, None), ("plain", plain, None)):
        b = lat.bind(ch.vertices)
        moves[name] = displacement(b, solve_dffd(b, idx, targets, ch.vertices,
                                                 unknowns=u).offsets)
    np.testing.assert_allclose(moves["together"], moves["plain"], atol=1e-12)
    assert np.abs(moves["apart"] - moves["plain"]).max() > 1e-3     # copies do change it


@pytest.mark.parametrize("copies", COPIES)
def test_a_dffd_edit_never_tears_a_connected_mesh_piece(mannequin, copies):
    """Wherever the cells of a mesh edge's two ends meet they use the same lattice vertex, so
    the displacement is one continuous piecewise-linear field along every edge: no edge
    stretches by more than the field's largest gradient allows, and lattice vertices that
    shared a position at rest still share it after the edit. A lattice with one node split
    under an edge (the control) fails the same check."""
    from lattice_helpers import max_gradient, split_nodes_across_edges, stretch_ratio
    from vdanim.lattice import Lattice
    from vdanim.lattice.skin_fit import mesh_edges

    ch, lat = mannequin, mannequin.default_rig.lattice
    b = lat.bind(ch.vertices)
    E = mesh_edges(ch.faces)
    assert not split_nodes_across_edges(lat, b, E).any()
    u = lat.unknowns(copies, ch.skeleton)
    rng = np.random.default_rng(6)
    for _ in range(2):
        idx = rng.choice(ch.n_vertices, 30, replace=False)
        targets = ch.vertices[idx] + rng.normal(0.0, 0.02, (30, 3))
        sol = solve_dffd(b, idx, targets, ch.vertices, unknowns=u)
        d = displacement(b, sol.offsets)
        assert stretch_ratio(ch.vertices, d, E, max_gradient(lat, sol.offsets)).max() <= 1.0
        after = lat.vertices + sol.offsets
        ca, cb = lat.tets[b.cells[E[:, 0]]], lat.tets[b.cells[E[:, 1]]]
        same_rest = np.all(lat.vertices[ca][:, :, None] == lat.vertices[cb][:, None], axis=3)
        same_after = np.all(after[ca][:, :, None] == after[cb][:, None], axis=3)
        assert np.array_equal(same_rest & same_after, same_rest)
    if copies != "apart":
        return
    # control: give the second cell of a mesh edge its own copy of a node it shares with the
    # first (the rest mesh is unchanged), then move the edge's first end
    cross = np.flatnonzero(b.cells[E[:, 0]] != b.cells[E[:, 1]])
    k = cross[0]
    va, vb = E[k]
    shared = np.intersect1d(lat.tets[b.cells[va]], lat.tets[b.cells[vb]])
    n = int(shared[np.argmax(b.bary[vb][np.isin(lat.tets[b.cells[vb]], shared)])])
    T = lat.tets.copy()
    row = T[b.cells[vb]]
    row[row == n] = lat.n_vertices
    T[b.cells[vb]] = row
    torn = Lattice(np.concatenate([lat.vertices, lat.vertices[n:n + 1]]), T, lat.cell_bones,
                   np.concatenate([lat.weights, lat.weights[n:n + 1]]), lat.bone_names,
                   None, mesh_vertices=ch.vertices, mesh_cells=lat.mesh_cells)
    tb = torn.bind(ch.vertices)
    np.testing.assert_allclose(tb.apply(torn.vertices), ch.vertices, atol=1e-12)
    assert split_nodes_across_edges(torn, tb, E)[k]
    sol = solve_dffd(tb, [va], [ch.vertices[va] + [0.0, 0.0, 0.02]], ch.vertices)
    d = displacement(tb, sol.offsets)
    assert stretch_ratio(ch.vertices, d, E, max_gradient(torn, sol.offsets))[k] > 1.5


def test_copies_decide_what_a_thigh_move_drags(mannequin):
    """The default lattice copies the cells where the mannequin's thigh shell and the knee
    ball inside it meet (their skins share no bone). A 3 cm DFFD move of the thigh 3 cm above
    the knee: with copies="apart" the knee ball and shin stay (0 cm); with "limbs" (Algorithm
    2's default) and "together" they follow (1.6 cm on average within 12 cm, as with the
    paper's lattice without copies); a move of the inner left knee drags the right leg only
    with "together"."""
    ch, lat = mannequin, mannequin.default_rig.lattice
    sk, b = ch.skeleton, lat.bind(ch.vertices)
    dom = dominant_bones(ch)
    knee, hip = sk.rest_positions[sk.index("L_Knee")], sk.rest_positions[sk.index("L_Hip")]
    thigh = dom == sk.index("L_Hip")
    p = knee + 0.03 * (hip - knee) / np.linalg.norm(hip - knee)
    i = np.flatnonzero(thigh)[np.argmin(np.linalg.norm(ch.vertices[thigh] - p, axis=1))]
    near = np.linalg.norm(ch.vertices - ch.vertices[i], axis=1) < 0.12
    others = near & ~thigh
    assert others.sum() > 100
    right = np.isin(dom, [sk.index(n) for n in sk.names if n.startswith("R_")])
    left = np.isin(dom, [sk.index(n) for n in sk.names if n.startswith("L_")])
    inner = np.flatnonzero(left & (np.abs(ch.vertices[:, 1] - 0.45) < 0.02))
    j = inner[np.argmin(ch.vertices[inner, 0])]                     # nearest the right leg
    dragged, other_leg = {}, {}
    for copies in COPIES:
        u = lat.unknowns(copies, sk)
        sol = solve_dffd(b, [i], [ch.vertices[i] + [0.0, 0.0, 0.03]], ch.vertices, unknowns=u)
        m = np.linalg.norm(displacement(b, sol.offsets), axis=1)
        assert m[i] == pytest.approx(0.03, abs=1e-12)
        dragged[copies] = m[others].mean()
        sol = solve_dffd(b, [j], [ch.vertices[j] + [-0.03, 0.0, 0.0]], ch.vertices,
                         unknowns=u)
        other_leg[copies] = np.linalg.norm(displacement(b, sol.offsets), axis=1)[right].max()
    assert dragged["apart"] == 0.0
    assert dragged["limbs"] > 0.01 and dragged["together"] > 0.01
    assert other_leg["apart"] == 0.0 and other_leg["limbs"] == 0.0
    assert other_leg["together"] > 0.005


def test_unknowns_options_are_checked(mannequin):
    ch, lat = mannequin, mannequin.default_rig.lattice
    with pytest.raises(InputError, match="unknown copies"):
        lat.unknowns("merged", ch.skeleton)
    with pytest.raises(InputError, match="needs the skeleton"):
        lat.unknowns("limbs")
    b = lat.bind(ch.vertices)
    with pytest.raises(InputError, match="unknowns"):
        solve_dffd(b, [0], [ch.vertices[0]], ch.vertices, unknowns=np.zeros(3, int))
    with pytest.raises(InputError, match="damping"):
        solve_dffd(b, [0], [ch.vertices[0]], ch.vertices, damping="a")
