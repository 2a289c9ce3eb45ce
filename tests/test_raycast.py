"""vdanim.raycast on meshes whose crossings are known: a unit cube (entry, exit, the
midpoint, a shared edge counted once), two overlapping cubes (one part), two cubes apart
(the first only), a ray that misses (the plane), bad rays (a clear error)."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.errors import InputError
from vdanim.raycast import place_on_ray, ray_mesh_hits, ray_plane_point


def cube(lo=(0.0, 0.0, 0.0), size=1.0):
    """A closed cube, its faces counter-clockwise seen from outside (outward normals)."""
    V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * size
    V += np.asarray(lo, float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    F = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    # make every face point outward (the test's own check, from the cube's centre)
    ctr = V.mean(0)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    flip = np.einsum("ij,ij->i", n, V[F].mean(1) - ctr) < 0
    F[flip] = F[flip][:, ::-1]
    return V, F


def join(*meshes):
    Vs, Fs, off = [], [], 0
    for V, F in meshes:
        Vs.append(V)
        Fs.append(F + off)
        off += len(V)
    return np.vstack(Vs), np.vstack(Fs)


def test_a_ray_through_a_cube_enters_and_leaves_it():
    V, F = cube()
    h = ray_mesh_hits(V, F, [0.3, 0.4, 5.0], [0, 0, -2.0])
    assert h.t == pytest.approx([4.0, 5.0])
    assert h.entering.tolist() == [True, False]
    p = place_on_ray(V, F, [0.3, 0.4, 5.0], [0, 0, -1], plane_point=[0, 0, 0])
    assert p.on == "mesh" and p.position == pytest.approx([0.3, 0.4, 0.5])
    assert p.depth == pytest.approx(1.0)


def test_a_ray_along_a_shared_edge_crosses_once():
    V, F = cube()
    # through the diagonal of the front face: both of its triangles meet the ray there
    h = ray_mesh_hits(V, F, [0.5, 0.5, 3.0], [0, 0, -1])
    assert h.t.size == 2 and h.t == pytest.approx([2.0, 3.0])


def test_overlapping_parts_are_one_part_and_a_part_behind_is_not():
    a, b = cube((0, 0, 0)), cube((0, 0, -0.5))        # overlapping: z from −0.5 to 1
    V, F = join(a, b)
    p = place_on_ray(V, F, [0.5, 0.3, 4.0], [0, 0, -1], [0, 0, 0])
    assert p.position == pytest.approx([0.5, 0.3, 0.25]) and p.depth == pytest.approx(1.5)
    far = cube((0, 0, -3.0))                           # apart: z from −3 to −2
    V, F = join(cube(), far)
    p = place_on_ray(V, F, [0.5, 0.3, 4.0], [0, 0, -1], [0, 0, 0])
    assert p.position == pytest.approx([0.5, 0.3, 0.5])


def test_a_ray_that_misses_meets_the_plane():
    V, F = cube()
    p = place_on_ray(V, F, [3.0, 2.0, 5.0], [0, 0, -1], plane_point=[9.0, 9.0, 0.25])
    assert p.on == "plane" and p.position == pytest.approx([3.0, 2.0, 0.25])
    # a slanted ray and a plane facing another way
    q = ray_plane_point([0, 0, 0], [1, 1, 0], [2, 0, 0], [1, 0, 0])
    assert q == pytest.approx([2, 2, 0])
    assert ray_plane_point([0, 0, 0], [1, 0, 0], [5, 0, 0], [0, 1, 0]) is None   # parallel
    with pytest.raises(InputError, match="misses the model"):
        place_on_ray(V, F, [3.0, 2.0, 5.0], [0, 0, 1], plane_point=[0, 0, 0])  # plane behind


def test_bad_rays_are_refused():
    V, F = cube()
    with pytest.raises(InputError, match="must not be all 0"):
        ray_mesh_hits(V, F, [0, 0, 1], [0, 0, 0])
    with pytest.raises(InputError, match="3 finite numbers"):
        ray_mesh_hits(V, F, [0, np.nan, 1], [0, 0, 1])
