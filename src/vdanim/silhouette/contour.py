"""The model's silhouette through a camera: its contour generators, which of them are visible,
which lie on the outer silhouette, and the model's projected mask.

Array forms: mesh ``vertices (V, 3)`` float metres, ``faces (F, 3)`` int; mesh edges
``(E, 2)`` int vertex pairs; contour samples: ``points (N, 3)`` metres, ``pixels (N, 2)``,
``normals (N, 2)`` unit outward image normals, with the mesh edge ``(N,)`` and the parameter
``t (N,)`` along it (the sample is ``(1 − t) V[a] + t V[b]``).

**Contour generators** (ALGORITHMS.md, "Silhouette fitting"): a face faces the camera when
its normal n (right-handed corner order) points toward it, n·(c − p) > 0 for a camera with
centre c (p a corner of the face) and −n·f > 0 for an affine camera looking along f. A mesh
edge is a contour edge when one of its two faces faces the camera and the other does not;
an edge with a single face (the border of an open mesh) always is. Each contour edge is
sampled every :data:`DEFAULT_SPACING` pixels of its projection (at least once, at its middle).

**Visible** (a z-buffer at the sketch's resolution, :mod:`vdanim.silhouette.raster`): a sample
is hidden when the depth buffer :data:`PROBE` pixels beside it, on its outward side, holds a surface
nearer than the sample by more than ``depth_tolerance``. The probe sits outside the sample's
own surface — at a contour both faces of the edge project to its inner side — so the
grazing surface next to a contour does not hide it, while an occluder that covers it does.
The outward side of an edge comes from its own projection (away from the third corner of the
front face). A closed mesh (every edge with two faces) is rasterised front faces only, which
covers the same pixels at the same nearest depth in half the time.

**Outer**: a visible sample whose probe finds no surface at all: it lies on the boundary of
the model's projected mask. Only those are compared with a drawn outline's boundary: a
contour inside the model's mask (an arm in front of the body) has no counterpart there.
Their outward normals are those of the model's mask, blurred by σ = 1.5 px
(:func:`vdanim.silhouette.field.normals_at`), which turn smoothly where the contour
generator of a triangle mesh zigzags.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from vdanim.camera import Camera
from vdanim.errors import InputError, as_number, as_points
from vdanim.silhouette.field import normals_at
from vdanim.silhouette.raster import Raster, rasterize

__all__ = [
    "MeshEdges",
    "ModelSilhouette",
    "mesh_edges",
    "facing",
    "view_depth",
    "contour_edges",
    "model_silhouette",
    "DEFAULT_SPACING",
    "PROBE",
]

#: pixels between samples along a contour edge's projection
DEFAULT_SPACING = 2.0
#: how far (pixels) outside its edge the visibility probe looks
PROBE = 1.5
#: σ (pixels) of the Gaussian through which the model mask's normals are taken
NORMAL_SIGMA = 1.5


@dataclass(frozen=True, eq=False)
class MeshEdges:
    """The edges of a triangle mesh and their faces.

    edges: (E, 2) int vertex pairs (a < b). faces: (E, 2) int, the two faces of each edge
    (−1 for the missing second face of a border edge). opposite: (E, 2) int, the corner of
    each face that is not on the edge (−1 likewise). closed: every edge has exactly two faces.
    n_nonmanifold: edges with more than two faces (left out: they are not contours of a
    surface).
    """

    edges: np.ndarray
    faces: np.ndarray
    opposite: np.ndarray
    closed: bool
    n_nonmanifold: int


def mesh_edges(faces: np.ndarray, n_vertices: int) -> MeshEdges:
    """The :class:`MeshEdges` of ``faces`` (F, 3) int over ``n_vertices`` vertices (once per
    mesh: the topology does not change as the mesh deforms)."""
    F = np.asarray(faces)
    if F.ndim != 2 or F.shape[1] != 3 or F.dtype.kind not in "iu" or F.shape[0] == 0:
        raise InputError(f"faces must be (F, 3) ints with F ≥ 1, got {F.dtype} {F.shape}")
    if F.min() < 0 or F.max() >= n_vertices:
        raise InputError(f"faces index vertices 0..{n_vertices - 1}")
    F = F.astype(np.int64)
    nF = F.shape[0]
    a = F[:, [0, 1, 2]].ravel()
    b = F[:, [1, 2, 0]].ravel()
    opp = F[:, [2, 0, 1]].ravel()
    face = np.repeat(np.arange(nF), 3)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * n_vertices + hi
    order = np.argsort(key, kind="stable")
    key, lo, hi, opp, face = key[order], lo[order], hi[order], opp[order], face[order]
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    count = np.diff(np.r_[start, key.size])
    good = count <= 2
    start, count = start[good], count[good]
    edges = np.stack([lo[start], hi[start]], axis=1)
    pair = np.full((start.size, 2), -1, dtype=np.int64)
    oppo = np.full((start.size, 2), -1, dtype=np.int64)
    pair[:, 0] = face[start]
    oppo[:, 0] = opp[start]
    two = count == 2
    pair[two, 1] = face[start[two] + 1]
    oppo[two, 1] = opp[start[two] + 1]
    return MeshEdges(edges, pair, oppo, bool(np.all(two) and np.all(good)),
                     int((~good).sum()))


def view_depth(camera: Camera, points: np.ndarray) -> np.ndarray:
    """(N,) depth of ``points`` (N, 3) along the camera's viewing direction, metres (world
    units): from the centre for a projective camera (> 0 in front), from the world origin's
    plane for an affine one; larger is farther."""
    f = camera.forward()
    if camera.is_affine:
        return points @ f
    C = camera.center()
    return (points - C[:3] / C[3]) @ f


def facing(camera: Camera, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) float, positive for the faces that face the camera: n·(c − p₀) for a projective
    camera with centre c, −n·f for an affine one looking along f (n the unnormalised normal
    of the right-handed corner order, p₀ the first corner)."""
    V = np.asarray(vertices, dtype=np.float64)
    c = [np.ascontiguousarray(V[:, k]) for k in range(3)]
    p0 = [ck[faces[:, 0]] for ck in c]
    e1 = [ck[faces[:, 1]] - q for ck, q in zip(c, p0, strict=True)]
    e2 = [ck[faces[:, 2]] - q for ck, q in zip(c, p0, strict=True)]
    n = (e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
         e1[0] * e2[1] - e1[1] * e2[0])                     # e1 × e2, by components
    if camera.is_affine:
        f = camera.forward()
        return -(n[0] * f[0] + n[1] * f[1] + n[2] * f[2])
    C = camera.center()
    C = C[:3] / C[3]
    return n[0] * (C[0] - p0[0]) + n[1] * (C[1] - p0[1]) + n[2] * (C[2] - p0[2])


def contour_edges(topology: MeshEdges, face_facing: np.ndarray) -> np.ndarray:
    """(K,) int the contour edges: one face toward the camera and the other not, or a border
    edge (one face)."""
    front = face_facing > 0
    f0, f1 = topology.faces[:, 0], topology.faces[:, 1]
    border = f1 < 0
    flip = np.zeros(f0.size, dtype=bool)
    flip[~border] = front[f0[~border]] != front[f1[~border]]
    return np.flatnonzero(flip | border)


@dataclass(frozen=True, eq=False)
class ModelSilhouette:
    """The model seen through a camera at an image's resolution.

    edges (N, 2) int and t (N,): the mesh edge and parameter of each contour sample.
    points (N, 3): the samples on the mesh, metres. pixels (N, 2): their projections.
    depth (N,): their view depth. visible (N,) bool: not hidden by a nearer surface.
    outer (N,) bool: visible and on the outer boundary of the model's mask. normals (N, 2):
    unit outward image normals of the model's mask at the outer samples (zero for the
    others). raster: the depth buffer (its ``mask`` is the model's projected mask).
    """

    edges: np.ndarray
    t: np.ndarray
    points: np.ndarray
    pixels: np.ndarray
    depth: np.ndarray
    visible: np.ndarray
    outer: np.ndarray
    normals: np.ndarray
    raster: Raster

    @cached_property
    def mask(self) -> np.ndarray:
        """(H, W) bool, the model's projected mask."""
        return self.raster.mask

    @property
    def n_points(self) -> int:
        return int(self.t.shape[0])


def model_silhouette(
    vertices: np.ndarray,
    faces: np.ndarray,
    camera: Camera,
    image_shape: tuple[int, int],
    *,
    topology: MeshEdges | None = None,
    spacing: float = DEFAULT_SPACING,
    depth_tolerance: float | None = None,
) -> ModelSilhouette:
    """The contour generators of the mesh ``vertices`` (V, 3) / ``faces`` (F, 3) seen by
    ``camera``, at ``image_shape`` (H, W) pixels, with visibility and the projected mask.

    topology: :func:`mesh_edges` of the faces (pass it when calling again on the same mesh).
    spacing: pixels between samples along a contour edge (> 0). depth_tolerance: how much
    nearer (metres) a surface beside a sample must be to hide it; default 1 % of the mesh's
    bounding-box diagonal.
    """
    if not isinstance(camera, Camera):
        raise InputError(f"camera must be a vdanim.camera.Camera, got {type(camera).__name__}")
    V = as_points("vertices", vertices, (None, 3))
    F = np.asarray(faces)
    topo = topology if topology is not None else mesh_edges(F, V.shape[0])
    spacing = as_number("spacing", spacing, positive=True)
    if depth_tolerance is None:
        depth_tolerance = 0.01 * float(np.linalg.norm(np.ptp(V, axis=0)))
    depth_tolerance = as_number("depth_tolerance", depth_tolerance, nonnegative=True)
    H, W = (int(s) for s in image_shape)

    xy = camera.project(V)
    z = view_depth(camera, V)
    face_facing = facing(camera, V, F)
    raster = rasterize(xy, z, F, (H, W), perspective=not camera.is_affine,
                       draw=(face_facing > 0) if topo.closed else None)

    ce = contour_edges(topo, face_facing)
    ea, eb = topo.edges[ce, 0], topo.edges[ce, 1]
    length = np.linalg.norm(xy[eb] - xy[ea], axis=1)
    length = np.where(np.isfinite(length), length, 0.0)
    n_samples = np.maximum(1, np.ceil(length / spacing)).astype(np.int64)
    which = np.repeat(np.arange(ce.size), n_samples)
    k = np.arange(which.size) - np.repeat(np.cumsum(n_samples) - n_samples, n_samples)
    t = (k + 0.5) / n_samples[which]
    edge_idx = ce[which]
    a, b = topo.edges[edge_idx, 0], topo.edges[edge_idx, 1]
    points = (1 - t)[:, None] * V[a] + t[:, None] * V[b]
    pixels = camera.project(points)
    depth = view_depth(camera, points)

    # the outward side of each contour edge from its own projection
    e2 = xy[eb] - xy[ea]
    perp = np.stack([e2[:, 1], -e2[:, 0]], axis=1)
    front_face = np.where(face_facing[topo.faces[ce, 0]] > 0, 0, 1)
    third = topo.opposite[ce, front_face]
    third = np.where(third >= 0, third, topo.opposite[ce, 0])
    side = np.einsum("ij,ij->i", xy[third] - xy[ea], perp)
    perp = np.where((side > 0)[:, None], -perp, perp)
    pn = np.linalg.norm(perp, axis=1, keepdims=True)
    perp = np.where(pn > 1e-12, perp / np.where(pn > 1e-12, pn, 1.0), 0.0)
    probe_depth = raster.sample(pixels + PROBE * perp[which])
    finite = np.all(np.isfinite(pixels), axis=1)
    if not camera.is_affine:
        finite &= depth > 0
    visible = finite & (probe_depth >= depth - depth_tolerance)
    outer = visible & np.isinf(probe_depth)
    normals = np.zeros_like(pixels)
    r0, _, c0, _ = raster.window
    normals[outer] = normals_at(raster.face >= 0, pixels[outer], NORMAL_SIGMA, (r0, c0))
    return ModelSilhouette(np.stack([a, b], axis=1), t, points, pixels, depth, visible, outer,
                           normals, raster)
