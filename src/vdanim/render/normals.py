"""Per-vertex normals of a triangle mesh ``V (V, 3)``, ``F (F, 3)``, recomputed every frame.

The topology is fixed across an animation, so its one costly part, the vertex–face incidence
matrix, is built once (:func:`vertex_face_matrix`) and each frame is then a gather, a cross
product and one sparse product (:func:`vertex_normals`), with no Python loop and no
``np.add.at`` (which is unbuffered and slow).

Normals are area-weighted: the sum over a vertex's faces of the unnormalised face normal
``(b − a) × (c − a)`` (twice the area times the unit normal), then normalised — the classic
Gouraud average weighted by area (see Max, "Weights for computing vertex normals from facet
normals", JGT 1999, for this and the alternatives).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

__all__ = ["vertex_face_matrix", "face_normals", "vertex_normals"]


def vertex_face_matrix(faces: np.ndarray, n_vertices: int) -> sparse.csr_matrix:
    """Incidence matrix (V, F), float32, with a 1 where vertex v is a corner of face f.

    ``faces``: (F, 3) int indices in ``[0, n_vertices)``. Build once per topology.
    """
    faces = np.asarray(faces)
    n_faces = faces.shape[0]
    rows = faces.reshape(-1)
    cols = np.repeat(np.arange(n_faces), 3)
    data = np.ones(rows.shape[0], dtype=np.float32)
    return sparse.csr_matrix((data, (rows, cols)), shape=(n_vertices, n_faces))


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unnormalised face normals (F, 3), same dtype as ``vertices``: ``(b − a) × (c − a)``.

    Their length is twice the triangle's area; the direction follows the winding (a, b, c).
    """
    # one coordinate at a time, gathered for all three corners at once with np.take from a
    # contiguous (3, F) index (the fastest gather numpy offers: ~3× fancy indexing of rows),
    # and the cross product written out (np.cross is several times slower on (F, 3))
    corners = np.ascontiguousarray(np.asarray(faces).T)
    g = [np.take(np.ascontiguousarray(vertices[:, k]), corners) for k in range(3)]
    u = [c[1] - c[0] for c in g]
    v = [c[2] - c[0] for c in g]
    n = np.empty((corners.shape[1], 3), dtype=np.result_type(vertices.dtype, np.float32))
    n[:, 0] = u[1] * v[2] - u[2] * v[1]
    n[:, 1] = u[2] * v[0] - u[0] * v[2]
    n[:, 2] = u[0] * v[1] - u[1] * v[0]
    return n


def vertex_normals(
    vertices: np.ndarray, faces: np.ndarray, incidence: sparse.csr_matrix | None = None
) -> np.ndarray:
    """Unit area-weighted vertex normals (V, 3) float32.

    ``vertices``: (V, 3) positions (any float dtype; computed in float32). ``faces``: (F, 3)
    int. ``incidence``: :func:`vertex_face_matrix` of ``faces``, built here if not given.
    A vertex that no face uses (or whose faces all have zero area) gets (0, 0, 1).
    """
    V = np.asarray(vertices, dtype=np.float32)
    if incidence is None:
        incidence = vertex_face_matrix(faces, V.shape[0])
    n = np.asarray(incidence @ face_normals(V, faces), dtype=np.float32)
    length = np.sqrt(np.einsum("ij,ij->i", n, n))
    bad = length <= np.finfo(np.float32).tiny
    n[bad] = (0.0, 0.0, 1.0)
    length[bad] = 1.0
    n /= length[:, None]
    return n
