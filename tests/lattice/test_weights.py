"""Lattice vertex weights from the cells' bones: volume fractions, smoothing
(vdanim.lattice.weights)."""

from __future__ import annotations

import numpy as np

from lattice_helpers import (  # noqa: F401  (the arm, arm_cells fixtures)
    arm_cells_fixture,
    arm_fixture,
)
from vdanim.lattice import build_lattice


def test_weights_come_from_the_cells_that_share_the_vertex(arm_cells):
    lat = arm_cells
    assert lat.weights_from == "cells" and lat.mesh_cells is None
    W = lat.weights
    np.testing.assert_allclose(W.sum(axis=1), 1.0)
    assert ((W > 0).sum(axis=1) <= lat.max_influences).all()
    # recompute by hand: fraction of each vertex's (equal-volume) cells of each bone
    counts = np.zeros_like(W)
    np.add.at(counts, (lat.tets.ravel(), np.repeat(lat.cell_bones, 4)), 1.0)
    np.testing.assert_allclose(W, counts / counts.sum(axis=1, keepdims=True))


def test_smoothing_widens_the_blend(arm):
    kw = dict(faces=arm.faces, skin_joints=arm.skin_joints, skin_weights=arm.skin_weights,
              resolution=12)
    a = build_lattice(arm.vertices, arm.skeleton, **kw)
    b = build_lattice(arm.vertices, arm.skeleton, smoothing=3, **kw)
    mixed = lambda lat: int(((lat.weights > 0).sum(1) > 1).sum())  # noqa: E731
    assert mixed(b) > mixed(a)
    np.testing.assert_allclose(b.weights.sum(axis=1), 1.0)
