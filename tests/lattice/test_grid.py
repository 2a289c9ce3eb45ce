"""Kuhn/Freudenthal grid: the 6 tetrahedra of a cube, a conforming grid lattice, and O(1)
location in it (vdanim.lattice.grid)."""

from __future__ import annotations

import numpy as np

from lattice_helpers import (  # noqa: F401  (the arm, arm_lattice, lat fixtures)
    arm_fixture,
    arm_lattice_fixture,
    face_multiplicity,
    inside_points,
    lat_fixture,
)
from vdanim.lattice.cells import tet_volumes
from vdanim.lattice.grid import KUHN_CORNERS, locate_grid


def test_kuhn_cube_is_six_positive_tets_that_tile_it():
    V = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)
    code = KUHN_CORNERS @ np.array([1, 2, 4])                     # corner bit codes
    vol = tet_volumes(V, code)
    np.testing.assert_allclose(vol, 1 / 6)
    # every tet holds the main diagonal, and the 6 are distinct
    assert np.all((code == 0).any(1) & (code == 7).any(1))
    assert len({tuple(sorted(c)) for c in code.tolist()}) == 6


def test_grid_lattice_is_conforming_and_positive(arm_lattice):
    lat = arm_lattice
    assert np.all(lat.volumes > 0)
    assert face_multiplicity(lat.tets).max() == 2                 # no face in 3 cells
    h = lat.grid.spacing
    np.testing.assert_allclose(lat.volumes.sum(), lat.grid.cubes.shape[0] * h**3)


def test_grid_location_finds_the_cell_and_coordinates(lat):
    p, cells, b = inside_points(lat, 2000)
    c, bb, found = locate_grid(lat.grid, p)
    assert found.all()
    np.testing.assert_array_equal(c, cells)
    np.testing.assert_allclose(bb, b, atol=1e-12)
