"""Following an artist's skin: cell copies between limbs that touch (never tearing a
connected mesh), the limbs mode, fitted weights and the first-order error estimate
(vdanim.lattice.skin_fit)."""

from __future__ import annotations

import numpy as np

from lattice_helpers import (  # noqa: F401  (the arm, arm_lattice, mannequin fixtures)
    arm_fixture,
    arm_lattice_fixture,
    lattice_vs_skin,
    legs_pose,
    random_poses,
    two_legs,
)
from vdanim.lattice import build_lattice
from vdanim.pose import Pose


def test_cells_are_copied_between_limbs_that_touch():
    ch = two_legs()
    kw = dict(faces=ch.faces, skin_joints=ch.skin_joints, skin_weights=ch.skin_weights,
              resolution=8)
    lat = build_lattice(ch.vertices, ch.skeleton, **kw)
    plain = build_lattice(ch.vertices, ch.skeleton, separate="none", refine_error=None, **kw)
    cells = build_lattice(ch.vertices, ch.skeleton, weights="cells", **kw)
    assert lat.n_vertices > plain.n_vertices                       # vertices between legs
    assert lat.n_cells == plain.n_cells == cells.n_cells            # split, cells the same
    np.testing.assert_array_equal(lat.cell_bones, cells.cell_bones)  # not copied: same bone
    np.testing.assert_array_equal(lat.vertices[lat.tets], plain.vertices[plain.tets])
    # each leg is carried by its own copies: the rigid skin is reproduced exactly
    err = lattice_vs_skin(ch, lat, [legs_pose(ch.skeleton)])
    assert err.max() < 1e-12
    assert lattice_vs_skin(ch, plain, [legs_pose(ch.skeleton)]).max() > 0.05
    assert lattice_vs_skin(ch, cells, [legs_pose(ch.skeleton)]).max() > 0.05


def test_copies_never_tear_a_connected_mesh():
    ch = two_legs(bridge=True)
    kw = dict(faces=ch.faces, skin_joints=ch.skin_joints, skin_weights=ch.skin_weights,
              resolution=8)
    lat = build_lattice(ch.vertices, ch.skeleton, refine_error=None, **kw)
    b = lat.bind(ch.vertices)
    # wherever two cells holding the two ends of a mesh edge meet, they share the lattice
    # vertex there: the piecewise-linear map is continuous along every edge
    from vdanim.lattice.skin_fit import mesh_edges

    E = mesh_edges(ch.faces)
    ca, cb = lat.tets[b.cells[E[:, 0]]], lat.tets[b.cells[E[:, 1]]]
    pa, pb = lat.vertices[ca], lat.vertices[cb]
    same_place = np.all(pa[:, :, None] == pb[:, None, :], axis=3)   # (E, 4, 4)
    same_index = ca[:, :, None] == cb[:, None, :]
    assert np.array_equal(same_place, same_index)
    plain = build_lattice(ch.vertices, ch.skeleton, separate="none", refine_error=None, **kw)
    assert lat.n_vertices > plain.n_vertices                       # still cut elsewhere
    # the bridge cannot follow both legs in a coarse cell; refinement narrows what it drags
    coarse = lattice_vs_skin(ch, lat, [legs_pose(ch.skeleton)]).max()
    fine = build_lattice(ch.vertices, ch.skeleton, **kw)
    assert lattice_vs_skin(ch, fine, [legs_pose(ch.skeleton)]).max() < 0.2 * coarse


def test_limbs_mode_keeps_a_chain_continuous(mannequin):
    ch = mannequin
    kw = dict(faces=ch.faces, skin_joints=ch.skin_joints, skin_weights=ch.skin_weights,
              refine_error=None)
    skin = build_lattice(ch.vertices, ch.skeleton, **kw)
    limbs = build_lattice(ch.vertices, ch.skeleton, separate="limbs", **kw)
    none = build_lattice(ch.vertices, ch.skeleton, separate="none", **kw)
    assert none.n_vertices < limbs.n_vertices < skin.n_vertices

    def split_along_the_leg(lat):
        """Nodes where a thigh cell and a shin cell use different lattice vertices."""
        hip, knee = ch.skeleton.index("L_Hip"), ch.skeleton.index("L_Knee")
        corner = lat.tets.ravel()
        bone = np.repeat(lat.cell_bones, 4)
        node = lat.nodes[corner]
        thigh = {(n, v) for n, v in zip(node[bone == hip], corner[bone == hip], strict=True)}
        shin = {(n, v) for n, v in zip(node[bone == knee], corner[bone == knee], strict=True)}
        by_node: dict = {}
        for n, v in thigh | shin:
            by_node.setdefault(n, set()).add(v)
        both = {n for n, _ in thigh} & {n for n, _ in shin}
        return sum(len(by_node[n]) > 1 and not ({v for m, v in thigh if m == n}
                                                & {v for m, v in shin if m == n})
                   for n in both)

    assert split_along_the_leg(limbs) == 0 < split_along_the_leg(skin)


def test_fitted_weights_follow_a_smooth_skin_better_than_volume_fractions(arm, arm_lattice):
    assert arm_lattice.weights_from == "skin" and arm_lattice.grid is not None  # not refined
    W = arm_lattice.weights
    assert np.all(W >= 0)
    np.testing.assert_allclose(W.sum(axis=1), 1.0, atol=1e-12)
    # a smooth skin is already followed well by the volume fractions (measured rms error at
    # resolution 4 / 8 / 12: 0.77 / 0.73 / 0.86 of theirs); the fit still does better
    kw = dict(faces=arm.faces, skin_joints=arm.skin_joints, skin_weights=arm.skin_weights,
              resolution=8, refine_error=None)
    fitted = build_lattice(arm.vertices, arm.skeleton, **kw)
    cells = build_lattice(arm.vertices, arm.skeleton, weights="cells", **kw)
    poses = random_poses(arm.skeleton, 0.3, 8, seed=3)
    rms = [np.sqrt((lattice_vs_skin(arm, lat, poses) ** 2).mean()) for lat in (fitted, cells)]
    assert rms[0] < 0.85 * rms[1]


def test_first_order_error_estimate_matches_small_rotations(arm, arm_lattice):
    """skin_error is sqrt(Σ over joints and three orthogonal axes of |d(error)/dθ|²)."""
    from vdanim.lattice.skin_fit import skin_error, skin_matrix

    lat = arm_lattice
    b = lat.bind(arm.vertices)
    S = skin_matrix(arm.skin_joints, arm.skin_weights, lat.n_bones)
    est = skin_error(lat.vertices, lat.weights, b.bary, b.corners, arm.vertices, S,
                     arm.skeleton)
    t = 1e-6
    total = np.zeros(arm.vertices.shape[0])
    for j in range(arm.skeleton.n_joints):
        for axis in np.eye(3):
            pose = Pose.rest(arm.skeleton)
            pose.rotations[j] = t * axis
            total += (lattice_vs_skin(arm, lat, [pose])[0] / t) ** 2
    assert est.max() > 1e-3                                         # something to compare
    np.testing.assert_allclose(np.sqrt(total), est, rtol=1e-4, atol=1e-7)
