"""Cell bones: the one bone each lattice cell belongs to (paper §4.3.1), and the relations
between the bones of neighbouring cells that decide where a lattice stays joined.

Array forms: ``vertices (L, 3)`` float64 metres and ``tets (T, 4)`` int64 (the lattice);
``cell_bones (T,)`` int64 joint numbers; ``parents (J,)`` int64, −1 for a root; the mesh
``(V, 3)`` with its skin ``skin_joints (V, K)`` int and ``skin_weights (V, K)`` float.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from vdanim.errors import InputError, as_points
from vdanim.lattice.binding import TetLocator, locate
from vdanim.lattice.grid import GridInfo
from vdanim.skeleton import Skeleton

__all__ = [
    "CELL_BONE_RULES",
    "assign_cell_bones",
    "nearest_bones",
    "skinned_ancestor",
    "split_unrelated_bones",
]

#: how :func:`assign_cell_bones` picks a cell's bone
CELL_BONE_RULES = ("auto", "skin", "nearest")


def skinned_ancestor(parents: np.ndarray, has_skin: np.ndarray) -> np.ndarray:
    """(J,) the nearest proper ancestor of each joint with ``has_skin`` (J,) bool set (some
    mesh vertex is weighted to it, or some cell belongs to it), or −1 if none."""
    out = np.full(parents.shape[0], -1, dtype=np.int64)
    for b in range(parents.shape[0]):
        p = int(parents[b])
        while p >= 0 and not has_skin[p]:
            p = int(parents[p])
        out[b] = p
    return out


def _segments(skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bone segments (S, 3) starts, (S, 3) ends, (S,) bone: joint i → each child; a leaf
    continues its parent's direction for half the parent's length (a point for a lone root).
    Artificial joints (marks only) carry no segment and are not children."""
    P = skeleton.rest_positions
    par = skeleton.parents
    art = skeleton.artificial
    starts, ends, bones = [], [], []
    real = ~art
    child_of = {int(i): [] for i in range(skeleton.n_joints)}
    for c in range(1, skeleton.n_joints):
        if real[c] and real[par[c]]:
            child_of[int(par[c])].append(c)
    for i in np.flatnonzero(real):
        kids = child_of[int(i)]
        if kids:
            for c in kids:
                starts.append(P[i])
                ends.append(P[c])
                bones.append(i)
        else:
            p = par[i]
            d = P[i] - P[p] if p >= 0 else np.zeros(3)
            starts.append(P[i])
            ends.append(P[i] + 0.5 * d)
            bones.append(i)
    return np.array(starts), np.array(ends), np.array(bones, dtype=np.int64)


def nearest_bones(points: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """(N,) the joint whose bone segment is nearest each point (N, 3), metres."""
    a, b, bone = _segments(skeleton)
    d = b - a
    dd = np.einsum("sd,sd->s", d, d)
    dd_safe = np.where(dd > 0, dd, 1.0)
    out = np.empty(points.shape[0], dtype=np.int64)
    step = max(1, 2_000_000 // max(a.shape[0], 1))
    for s in range(0, points.shape[0], step):       # chunks bound the (N, S) memory
        p = points[s:s + step]
        t = np.clip(np.einsum("nsd,sd->ns", p[:, None] - a[None], d) / dd_safe, 0.0, 1.0)
        t = np.where(dd > 0, t, 0.0)
        q = a[None] + t[..., None] * d[None]
        dist = np.einsum("nsd,nsd->ns", p[:, None] - q, p[:, None] - q)
        out[s:s + step] = bone[np.argmin(dist, axis=1)]
    return out


def assign_cell_bones(
    vertices: np.ndarray, tets: np.ndarray, skeleton: Skeleton, mesh: np.ndarray | None,
    skin_joints: np.ndarray | None, skin_weights: np.ndarray | None, rule: str,
    grid: GridInfo | None = None,
    locator: TetLocator | Callable[[], TetLocator] | None = None,
    mesh_cells: np.ndarray | None = None,
    keep: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """(T,) the bone of each cell of ``vertices (L, 3)``, ``tets (T, 4)`` by ``rule``.

    rule: ``"skin"`` — the bone with the largest summed skin weight of the ``mesh`` (V, 3)
    vertices inside the cell (``mesh_cells`` (V,) when known, else located, with ``grid`` or
    ``locator``); empty cells take the dominant bone of the nearest mesh vertex; needs the
    skin arrays (V, K). ``"nearest"`` — the nearest bone segment to the cell centroid.
    ``"auto"`` — ``"skin"`` when the skin is given, else ``"nearest"``. ``keep``: a mask of
    cells (T,) and their bones (T,) to keep as they are if no mesh vertex lies in them.
    """
    if rule not in CELL_BONE_RULES:
        raise InputError(f"unknown cell_bones rule {rule!r}; choose 'auto', 'skin' or 'nearest'")
    have_skin = skin_joints is not None and skin_weights is not None and mesh is not None
    if rule == "skin" and not have_skin:
        raise InputError("cell_bones='skin' needs the mesh vertices, skin_joints and "
                         "skin_weights; use 'nearest' for a mesh without a skin")
    centroids = vertices[tets].mean(axis=1)
    if rule == "nearest" or not have_skin:
        return nearest_bones(centroids, skeleton)
    assert mesh is not None
    sj = np.asarray(skin_joints, dtype=np.int64)
    sw = as_points("skin_weights", skin_weights, (mesh.shape[0], None))
    if sj.shape != sw.shape:
        raise InputError(f"skin_joints {sj.shape} and skin_weights {sw.shape} must match")
    if sj.size and (sj.min() < 0 or sj.max() >= skeleton.n_joints):
        raise InputError(f"skin_joints must be joint numbers 0..{skeleton.n_joints - 1}")
    if mesh_cells is None:
        cells, _, outside = locate(vertices, tets, mesh, grid=grid, locator=locator)
    else:                                            # the mesh's recorded cells
        cells, outside = mesh_cells, np.zeros(mesh.shape[0], dtype=bool)
    inside = ~outside
    J = skeleton.n_joints
    acc = sp.coo_matrix(
        (sw[inside].ravel(), (np.repeat(cells[inside], sj.shape[1]), sj[inside].ravel())),
        shape=(tets.shape[0], J)).toarray()
    bones = np.argmax(acc, axis=1)
    empty = acc.max(axis=1) <= 0
    if keep is not None:
        kept = empty & keep[0]
        bones[kept] = keep[1][kept]
        empty &= ~kept
    if np.any(empty):
        _, nearest = cKDTree(mesh).query(centroids[empty])
        dom = sj[nearest, np.argmax(sw[nearest], axis=1)]
        bones[empty] = dom
    return bones.astype(np.int64)


def split_unrelated_bones(vertices: np.ndarray, tets: np.ndarray, cell_bones: np.ndarray,
                          parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cut the lattice between cells of unrelated bones.

    At each lattice vertex, the bones of its cells are linked when one is the other's parent;
    each connected group of them gets its own copy of the vertex (same position), and each
    cell uses the copy of its bone's group. A vertex shared by the left and right thigh cells
    (siblings) is thus split in two, unless a cell of their parent (the pelvis) meets them
    there too. Returns the new vertices (L′, 3) and cells (T, 4); cell order is unchanged.
    """
    J = int(parents.shape[0])
    v = tets.ravel()
    b = np.repeat(cell_bones, 4)
    uk, inv = np.unique(v * J + b, return_inverse=True)            # one node per (vertex, bone)
    uv, ub = uk // J, uk % J
    par = parents[ub]
    pk = uv * J + np.where(par >= 0, par, 0)
    pos = np.clip(np.searchsorted(uk, pk), 0, uk.size - 1)
    linked = (par >= 0) & (uk[pos] == pk)
    n = uk.size
    G = sp.coo_matrix((np.ones(int(linked.sum())), (np.flatnonzero(linked), pos[linked])),
                      shape=(n, n))
    n_new, label = connected_components(G, directed=False)
    out = np.zeros((n_new, 3))
    out[label] = vertices[uv]
    return out, label[inv].reshape(-1, 4).astype(np.int64)
