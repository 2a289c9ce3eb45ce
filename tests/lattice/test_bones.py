"""Cell bones: from the skin or the nearest bone segment, and cutting the lattice between
unrelated bones (vdanim.lattice.bones)."""

from __future__ import annotations

import numpy as np
import pytest

from lattice_helpers import arm_fixture  # noqa: F401  (the arm fixture)
from vdanim.lattice import KUHN_CORNERS, build_lattice


@pytest.mark.parametrize("rule", ["skin", "nearest"])
def test_cell_bones_follow_the_limb(arm, rule):
    lat = build_lattice(arm.vertices, arm.skeleton, faces=arm.faces,
                        skin_joints=arm.skin_joints, skin_weights=arm.skin_weights,
                        resolution=12, cell_bones=rule)
    x = lat.centroids[:, 0]
    assert np.all(lat.cell_bones[x < 0.2] == 0)
    assert np.all(lat.cell_bones[(x > 0.4) & (x < 0.58)] == 1)


def test_splitting_unrelated_bones_separates_touching_limbs():
    from vdanim.lattice import split_unrelated_bones

    # two cubes side by side: left cells bone 1, right cells bone 2, both children of bone 0
    cubes = np.array([[0, 0, 0], [1, 0, 0]])
    V = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1, 2)], float)
    key = {tuple(p): i for i, p in enumerate(V.astype(int).tolist())}
    T = np.array([[key[tuple((c + o).tolist())] for o in KUHN_CORNERS[k]]
                  for c in cubes for k in range(6)])
    cb = np.repeat([1, 2], 6)
    parents = np.array([-1, 0, 0])
    V2, T2 = split_unrelated_bones(V, T, cb, parents)
    assert V2.shape[0] == V.shape[0] + 4                            # the shared face's 4
    assert not set(T2[:6].ravel()) & set(T2[6:].ravel())
    np.testing.assert_array_equal(V2[T2], V[T])                    # same geometry
    cb[0] = 0                                                       # a parent cell joins them
    V3, _ = split_unrelated_bones(V, T, cb, parents)
    assert V3.shape[0] < V2.shape[0]
