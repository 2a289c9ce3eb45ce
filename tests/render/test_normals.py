"""Vertex normals (vdanim.render.normals) against a plain loop, and on a sphere."""

from __future__ import annotations

import numpy as np

from vdanim.render.normals import face_normals, vertex_face_matrix, vertex_normals


def loop_normals(V, F):
    n = np.zeros_like(V)
    for a, b, c in F:
        fn = np.cross(V[b] - V[a], V[c] - V[a])
        n[[a, b, c]] += fn
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_matches_the_loop_on_a_random_mesh():
    rng = np.random.default_rng(1)
    V = rng.normal(size=(30, 3))
    F = np.array([rng.choice(30, 3, replace=False) for _ in range(80)])
    used = np.unique(F)
    got = vertex_normals(V, F)
    np.testing.assert_allclose(got[used], loop_normals(V, F)[used], atol=1e-5)
    unused = np.setdiff1d(np.arange(30), used)
    np.testing.assert_array_equal(got[unused], np.tile([0.0, 0.0, 1.0], (len(unused), 1)))


def test_sphere_normals_point_outward():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_renderer import uv_sphere

    V, F = uv_sphere(2.0, (1.0, 0.0, 0.0), 16, 32)
    n = vertex_normals(V, F, vertex_face_matrix(F, len(V)))
    radial = (V - [1.0, 0.0, 0.0]) / 2.0
    assert np.min(np.sum(n * radial, axis=1)) > 0.98
    assert n.dtype == np.float32


def test_face_normal_length_is_twice_the_area():
    V = np.array([[0.0, 0, 0], [2, 0, 0], [0, 3, 0]])
    np.testing.assert_allclose(face_normals(V, np.array([[0, 1, 2]])), [[0, 0, 6.0]])
