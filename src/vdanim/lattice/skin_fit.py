"""Making a lattice follow an artist's skin: cell copies, fitted weights, error estimate.

Array forms: the lattice ``vertices (L, 3)``, ``tets (T, 4)``, ``cell_bones (T,)``; the mesh
``(V, 3)``, its ``faces (F, 3)`` or ``edges (E, 2)``, the cell of each mesh vertex
``mesh_cells (V,)`` and its barycentric coordinates ``bary (V, 4)``; the skin in compact
form ``skin_joints (V, K)``, ``skin_weights (V, K)`` or sparse ``skin (V, J)``; weights
``W (L, J)``. Nothing here needs the ``Lattice`` class: these are array functions.

Used by :func:`vdanim.lattice.build.build_lattice` when the mesh comes with skin weights (see
docs/lattice.md, "Following the artist's skin"). Three pieces:

- :func:`separate_cells` — **cell copies.** A coarse cell often holds parts of the mesh that
  the artist's skin moves independently (the two legs a few centimetres apart; the wooden
  shells of a mannequin that interpenetrate at a joint). Inside each cell the mesh vertices
  are grouped into *fragments* (vertices linked when their skin supports share a bone, or by
  a mesh edge); each fragment gets its own copy of the cell, with its own bone, and at each
  lattice vertex the copies are joined again when their bone sets share a bone or a mesh
  edge crosses between them. Copies sit exactly on top of each other at rest. This is the
  *virtual node* construction of Molino, Bao & Fedkiw, "A virtual node algorithm for changing
  mesh topology during simulation", SIGGRAPH 2004 (there: one copy of a cell per connected
  piece of material inside it), with "connected" read from the skin. A mesh edge never joins
  two copies that do not share their common corners, so no connected mesh piece is torn.
- :func:`fit_skin_weights` — **weights fitted to the skin.** The lattice vertex weights are
  chosen so that interpolating them, *and* the bones blending through them, reproduce the
  artist's linear blend skinning at the mesh vertices to first order in the joint rotations
  (the objective below), with the volume-fraction weights of §4.3.1 where no mesh vertex sees
  a lattice vertex.
- :func:`skin_error` — the first-order error estimate that drives the adaptive refinement.

**First-order error.** Let joint i rotate by a small world rotation ωᵢ about its rest position
pᵢ; bone j then moves x by Σ_{i ∈ anc*(j)} ωᵢ × (x − pᵢ) (anc*(j): j and its ancestors). The
difference between the lattice-carried mesh vertex v (barycentric bᵥ꜀ in its cell, lattice
weights W꜀ⱼ) and the artist's LBS of v (weights wᵥⱼ) is then, to first order,

    Σᵢ ωᵢ × uᵥᵢ,   uᵥᵢ = Σ꜀ bᵥ꜀ D꜀ᵢ (x꜀ − pᵢ) − dᵥᵢ (xᵥ − pᵢ)

with Dᵢ = Σ_{j ∈ desc*(i)} Wⱼ and dᵢ = Σ_{j ∈ desc*(i)} wⱼ the weights of the subtree of i. For
independent rotations with unit variance per axis, E‖error‖² = 2 Σᵢ ‖uᵥᵢ‖². The objective
separates over joints: for each i, a linear least-squares problem in the column D·ᵢ (three
rows per mesh vertex). The weights are recovered as Wⱼ = Dⱼ − Σ_{children k} D_k.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import splu

from vdanim.errors import InputError
from vdanim.lattice.bones import skinned_ancestor
from vdanim.lattice.cells import vertex_adjacency
from vdanim.skeleton import Skeleton

__all__ = [
    "SEPARATE_MODES",
    "mesh_edges",
    "skin_matrix",
    "subtree_matrix",
    "separate_cells",
    "fit_skin_weights",
    "skin_error",
]

#: how :func:`separate_cells` decides which fragments stay joined
SEPARATE_MODES = ("skin", "limbs")
#: ridge weight (relative to the cell size squared) pulling fitted columns toward the
#: volume-fraction weights; only makes the small systems well posed (results are insensitive
#: to it between 1e-4 and 1)
FIT_RIDGE = 1e-2


def skin_matrix(skin_joints: np.ndarray, skin_weights: np.ndarray, n_bones: int) -> sp.csr_matrix:
    """(V, J) sparse skin weights from the compact ``joints (V, K)``, ``weights (V, K)``."""
    V, K = skin_joints.shape
    return sp.csr_matrix((skin_weights.ravel(), (np.repeat(np.arange(V), K),
                                                 skin_joints.ravel())), shape=(V, n_bones))


def subtree_matrix(parents: np.ndarray) -> np.ndarray:
    """(J, J) float: A[i, j] = 1 when joint j is i or a descendant of i."""
    J = int(parents.shape[0])
    A = np.eye(J)
    for j in range(J):
        p = int(parents[j])
        while p >= 0:
            A[p, j] = 1.0
            p = int(parents[p])
    return A


def mesh_edges(faces: np.ndarray | None) -> np.ndarray:
    """(E, 2) the distinct edges of triangles ``faces`` (F, 3), smaller index first."""
    if faces is None or len(faces) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    F = np.asarray(faces, dtype=np.int64)
    a = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    b = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    n = int(F.max()) + 1
    key = np.unique(np.minimum(a, b) * n + np.maximum(a, b))
    return np.stack([key // n, key % n], axis=1)


def separate_cells(
    vertices: np.ndarray,
    tets: np.ndarray,
    cell_bones: np.ndarray,
    mesh_cells: np.ndarray,
    skin_joints: np.ndarray,
    skin_weights: np.ndarray,
    *,
    faces: np.ndarray | None = None,
    edges: np.ndarray | None = None,
    parents: np.ndarray | None = None,
    mode: str = "skin",
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Copy each cell once per independently skinned fragment of the mesh inside it.

    vertices (L, 3), tets (T, 4), cell_bones (T,): the lattice. mesh_cells (V,): the cell of
    each mesh vertex. skin_joints, skin_weights (V, K): the artist's skin. faces (F, 3): mesh
    triangles (their edges keep what they join together), or their ``edges`` (E, 2) (see
    :func:`mesh_edges`). mode: ``"skin"`` — fragments stay
    joined where their skin supports share a bone; ``"limbs"`` — also where one's bone is the
    nearest skinned ancestor of the other's (keeps a limb's lattice continuous across its
    joints; ``parents`` needed).

    Returns ``vertices (L′, 3)`` (copies at their original's position), ``tets (T′, 4)``,
    ``cell_bones (T′,)`` (a cell that is not copied keeps its bone; each copy of one that is
    takes the dominant bone of its fragment), ``origin (T′,)`` (the input cell each cell
    copies) and ``mesh_cells (V,)`` (the copy each mesh vertex belongs to). Copy 0 of every
    cell keeps its number (cells ``0 … T − 1``, the fragment with the largest skin weight);
    further copies follow.
    """
    if mode not in SEPARATE_MODES:
        raise InputError(f"unknown separate mode {mode!r}; choose one of "
                         f"{', '.join(SEPARATE_MODES)} or 'none'")
    T = np.asarray(tets, dtype=np.int64)
    cb = np.asarray(cell_bones, dtype=np.int64)
    mc = np.asarray(mesh_cells, dtype=np.int64)
    sj = np.asarray(skin_joints, dtype=np.int64)
    sw = np.asarray(skin_weights, dtype=np.float64)
    nT, V = T.shape[0], mc.shape[0]
    J = int(max(cb.max(initial=0), sj.max(initial=0))) + 1
    if parents is not None:
        J = max(J, int(parents.shape[0]))
    K = sj.shape[1]
    dom = sj[np.arange(V), np.argmax(sw, axis=1)]

    # -- fragments: nodes (cell, bone) for the bones in the skins of the cell's vertices ----
    sv = np.repeat(np.arange(V), K)
    on = sw.ravel() > 0
    occupied = np.zeros(nT, dtype=bool)
    occupied[mc] = True
    empty = np.flatnonzero(~occupied)
    keys = np.unique(np.concatenate([mc[sv[on]] * J + sj.ravel()[on], empty * J + cb[empty]]))
    n_keys = keys.size
    key_cell = keys // J
    key_bone = keys % J

    def key_of(cells: np.ndarray, bones: np.ndarray) -> np.ndarray:
        return np.searchsorted(keys, cells * J + bones)

    # a vertex joins all the bones of its skin (consecutive non-zero influences)
    vk = key_of(mc[sv], sj.ravel()).reshape(V, K)
    vk = np.where(sw > 0, vk, vk[np.arange(V), np.argmax(sw, axis=1)][:, None])
    ra, rb = [vk[:, :-1].ravel()], [vk[:, 1:].ravel()]
    edges = mesh_edges(faces) if edges is None else np.asarray(edges, dtype=np.int64)
    if edges.size:
        ea, eb = edges[:, 0], edges[:, 1]
        inside = mc[ea] == mc[eb]
        ra.append(key_of(mc[ea[inside]], dom[ea[inside]]))
        rb.append(key_of(mc[eb[inside]], dom[eb[inside]]))
    if mode == "limbs":
        assert parents is not None, "mode 'limbs' needs the skeleton's parents"
        has = np.zeros(J, dtype=bool)
        has[sj[sw > 0]] = True
        anc = skinned_ancestor(np.asarray(parents), has)
        a = anc[key_bone]
        cand = np.where(a >= 0, key_cell * J + np.maximum(a, 0), -1)
        pos = np.clip(np.searchsorted(keys, cand), 0, n_keys - 1)
        ok = (a >= 0) & (keys[pos] == cand)
        ra.append(np.flatnonzero(ok))
        rb.append(pos[ok])
    ra_, rb_ = np.concatenate(ra), np.concatenate(rb)
    G = sp.coo_matrix((np.ones(ra_.size), (ra_, rb_)), shape=(n_keys, n_keys))
    n_frag, key_frag = connected_components(G, directed=False)
    frag_cell = np.zeros(n_frag, dtype=np.int64)
    frag_cell[key_frag] = key_cell
    vfrag = key_frag[vk[:, 0]]                                      # (V,) fragment of vertex

    # fragment bone: largest summed skin weight of its vertices (empty cells: the cell's)
    acc = sp.coo_matrix((sw.ravel(), (np.repeat(vfrag, K), sj.ravel())),
                        shape=(n_frag, J)).toarray()
    frag_bone = np.argmax(acc, axis=1)
    total = acc.sum(axis=1)
    alone = np.bincount(frag_cell, minlength=nT)[frag_cell] == 1     # a cell not copied
    keep = alone | (total <= 0)
    frag_bone[keep] = cb[frag_cell[keep]]                           # keeps its bone
    order = np.lexsort((-total, frag_cell))
    first = np.r_[True, frag_cell[order][1:] != frag_cell[order][:-1]]
    new_id = np.empty(n_frag, dtype=np.int64)
    new_id[order[first]] = frag_cell[order[first]]                  # copy 0 keeps the number
    new_id[order[~first]] = nT + np.arange(int((~first).sum()))
    if not np.array_equal(np.sort(frag_cell[order[first]]), np.arange(nT)):
        raise AssertionError("every cell must keep one copy")      # pragma: no cover

    # -- lattice vertex copies: nodes (corner of a fragment's cell), hubs (vertex, bone) -----
    corners = T[frag_cell]                                          # (nF, 4)
    n_nodes = 4 * n_frag
    pf, pb = key_frag, key_bone                                     # (fragment, bone) pairs
    hub_v = corners[pf].ravel()                                     # 4 corners per pair
    hub_b = np.repeat(pb, 4)
    node_of_pair = (4 * pf[:, None] + np.arange(4)[None]).ravel()
    hubs, hub_idx = np.unique(hub_v * J + hub_b, return_inverse=True)
    ra, rb = [node_of_pair], [n_nodes + hub_idx]
    if mode == "limbs":
        hb = hubs % J
        a = anc[hb]
        cand = np.where(a >= 0, (hubs // J) * J + np.maximum(a, 0), -1)
        pos = np.clip(np.searchsorted(hubs, cand), 0, hubs.size - 1)
        ok = (a >= 0) & (hubs[pos] == cand)
        ra.append(n_nodes + np.flatnonzero(ok))
        rb.append(n_nodes + pos[ok])
    if edges.size:
        across = ~inside
        fa, fb = vfrag[ea[across]], vfrag[eb[across]]
        ca, cb2 = corners[fa], corners[fb]
        for i in range(4):
            for k in range(4):
                m = ca[:, i] == cb2[:, k]
                ra.append(4 * fa[m] + i)
                rb.append(4 * fb[m] + k)
    ra_, rb_ = np.concatenate(ra), np.concatenate(rb)
    n_all = n_nodes + hubs.size
    G = sp.coo_matrix((np.ones(ra_.size), (ra_, rb_)), shape=(n_all, n_all))
    _, label = connected_components(G, directed=False)
    node_label = label[:n_nodes]
    copy_key = corners.ravel() * (int(label.max()) + 1) + node_label
    uniq, copy_idx = np.unique(copy_key, return_inverse=True)
    out_vertices = np.asarray(vertices, dtype=np.float64)[uniq // (int(label.max()) + 1)]
    n_out = n_frag
    out_tets = np.empty((n_out, 4), dtype=np.int64)
    out_tets[new_id] = copy_idx.reshape(n_frag, 4)
    out_bones = np.empty(n_out, dtype=np.int64)
    out_bones[new_id] = frag_bone
    origin = np.empty(n_out, dtype=np.int64)
    origin[new_id] = frag_cell
    return out_vertices, out_tets, out_bones, origin, new_id[vfrag]


def fit_skin_weights(
    lattice_vertices: np.ndarray,
    tets: np.ndarray,
    cell_weights: np.ndarray,
    cells: np.ndarray,
    bary: np.ndarray,
    mesh: np.ndarray,
    skin: sp.spmatrix,
    skeleton: Skeleton,
    *,
    max_influences: int,
    cell_size: float,
) -> np.ndarray:
    """(L, J) lattice vertex weights fitted to the artist's skin (first-order objective).

    lattice_vertices (L, 3), tets (T, 4): the lattice. cell_weights (L, J): the
    volume-fraction weights (§4.3.1), kept where no mesh vertex sees a lattice vertex and the
    ridge target elsewhere. cells (V,), bary (V, 4): the binding of the mesh vertices
    ``mesh`` (V, 3). skin (V, J): the artist's weights. For each joint i the subtree weights
    D·ᵢ are fitted (module docstring) on the lattice vertices where the skin's subtree weight
    is not the same for every mesh vertex that sees them, plus one ring around those;
    elsewhere D꜀ᵢ is that common value (no mesh vertex sees it: the volume-fraction value).
    The weights Wⱼ = Dⱼ − Σ_children D_k are then clipped at 0, renormalised, and each row
    keeps its ``max_influences`` largest.

    The least-squares problem is assembled per (cell, joint): the rows of the mesh vertices
    of one cell share the corners, so their normal-equation block is M꜀ ∘ (Y Yᵀ) with
    M꜀ = Σᵥ bᵥ bᵥᵀ and Y the corners relative to the joint.
    """
    X = np.asarray(lattice_vertices, dtype=np.float64)
    T = np.asarray(tets, dtype=np.int64)
    cells = np.asarray(cells, dtype=np.int64)
    corners = T[cells]
    L, nT, V = X.shape[0], T.shape[0], bary.shape[0]
    J = skeleton.n_joints
    A = subtree_matrix(skeleton.parents)
    d = _subtree_skin(skin, A)                                      # (V, J) sparse d_vi
    D0 = np.clip(cell_weights @ A.T, 0.0, 1.0)                       # (L, J)
    P = skeleton.rest_positions

    # per lattice vertex and joint: is d the same for every mesh vertex that sees it?
    live = bary > 0
    See = sp.csr_matrix((np.ones(int(live.sum())), (corners[live], np.nonzero(live)[0])),
                        shape=(L, V))
    cnt = np.asarray(See.sum(axis=1)).ravel()
    seen = cnt > 0
    c_safe = np.where(seen, cnt, 1.0)[:, None]
    mean = (See @ d).toarray() / c_safe
    var = (See @ d.multiply(d)).toarray() / c_safe - mean * mean
    fixed_val = np.where(seen[:, None], mean, D0)
    mixed = seen[:, None] & (var > 1e-12)
    Adj = vertex_adjacency(T, L)
    free_all = mixed | (((Adj @ mixed.astype(np.float64)) > 0) & seen[:, None])
    Dfit = fixed_val.copy()
    n_free = int(free_all.sum())
    if n_free == 0:
        return _weights_from_subtrees(Dfit, cell_weights, skeleton.parents, max_influences)
    uid = np.full((L, J), -1, dtype=np.int64)
    uid[free_all] = np.arange(n_free)

    # (cell, joint) pairs with a free corner and a mesh vertex inside
    occupied = np.zeros(nT, dtype=bool)
    occupied[cells] = True
    hot = (free_all[T[:, 0]] | free_all[T[:, 1]] | free_all[T[:, 2]] | free_all[T[:, 3]])
    hot &= occupied[:, None]                                        # (T, J)
    pc, pj = np.nonzero(hot)
    n_pairs = pc.size
    # per cell: M = Σ_v b_v b_vᵀ
    M = np.zeros((nT, 4, 4))
    for k in range(4):
        for m in range(k, 4):
            M[:, k, m] = M[:, m, k] = np.bincount(cells, weights=bary[:, k] * bary[:, m],
                                                  minlength=nT)
    # per pair: Q_k = Σ_v b_vk d_vi and R_k = Σ_v b_vk d_vi x_v over the vertices in the cell
    vorder = np.argsort(cells, kind="stable")
    vstart = np.r_[0, np.cumsum(np.bincount(cells, minlength=nT))]
    per_pair = vstart[pc + 1] - vstart[pc]
    pid = np.repeat(np.arange(n_pairs), per_pair)
    offset = np.arange(pid.size) - np.repeat(np.cumsum(per_pair) - per_pair, per_pair)
    pv = vorder[vstart[pc][pid] + offset]
    pi = pj[pid]
    Pd = sp.csr_matrix((np.asarray(d[pv, pi]).ravel(), (pid, pv)), shape=(n_pairs, V))
    Q = Pd @ bary                                                   # (n_pairs, 4)
    R = (Pd @ (bary[:, :, None] * mesh[:, None, :]).reshape(V, 12)).reshape(n_pairs, 4, 3)
    pp = P[pj]                                                      # (n_pairs, 3)
    c4 = T[pc]                                                      # (n_pairs, 4)
    Y = X[c4] - pp[:, None, :]                                      # (n_pairs, 4, 3)
    G = M[pc] * np.matmul(Y, np.swapaxes(Y, 1, 2))                  # (n_pairs, 4, 4)
    u = uid[c4, pj[:, None]]                                        # (n_pairs, 4), −1: fixed
    fixed = u < 0
    Dfix = np.where(fixed, Dfit[c4, pj[:, None]], 0.0)
    rhs4 = (np.einsum("pkd,pkd->pk", Y, R - pp[:, None, :] * Q[:, :, None])
            - np.matmul(G, Dfix[:, :, None])[:, :, 0])
    both = ~fixed[:, :, None] & ~fixed[:, None, :]
    ui = np.broadcast_to(u[:, :, None], G.shape)[both]
    uj = np.broadcast_to(u[:, None, :], G.shape)[both]
    ridge = FIT_RIDGE * cell_size ** 2
    N = sp.coo_matrix((np.r_[G[both], np.full(n_free, ridge)],
                       (np.r_[ui, np.arange(n_free)], np.r_[uj, np.arange(n_free)])),
                      shape=(n_free, n_free)).tocsc()
    rhs = np.bincount(u[~fixed], weights=rhs4[~fixed], minlength=n_free) + ridge * D0[free_all]
    Dfit[free_all] = splu(N).solve(rhs)
    return _weights_from_subtrees(Dfit, cell_weights, skeleton.parents, max_influences)


def _subtree_skin(skin: sp.spmatrix, A: np.ndarray) -> sp.csr_matrix:
    """(V, J) sparse d = skin · Aᵀ: each vertex's skin weight of the subtree of every joint."""
    return (sp.csr_matrix(skin) @ sp.csr_matrix(A.T)).tocsr()


def _weights_from_subtrees(Dfit: np.ndarray, cell_weights: np.ndarray, parents: np.ndarray,
                           max_influences: int) -> np.ndarray:
    """Wⱼ = Dⱼ − Σ_children D_k from subtree weights D (L, J), clipped, renormalised and
    cut to ``max_influences`` bones per row."""
    J = Dfit.shape[1]
    D = np.clip(Dfit, 0.0, 1.0)
    W = D.copy()
    par = parents
    for j in range(J):
        if par[j] >= 0:
            W[:, par[j]] -= D[:, j]
    W[W < 1e-9] = 0.0
    s = W.sum(axis=1, keepdims=True)
    bad = s[:, 0] <= 0
    if np.any(bad):                                                 # cannot happen with a
        W[bad] = cell_weights[bad]                                  # single root; be safe
        s = W.sum(axis=1, keepdims=True)
    W /= s
    if max_influences and max_influences < J:
        drop = np.argsort(-W, axis=1, kind="stable")[:, int(max_influences):]
        np.put_along_axis(W, drop, 0.0, axis=1)
        W /= W.sum(axis=1, keepdims=True)
    return W


def skin_error(lattice_vertices: np.ndarray, weights: np.ndarray, bary: np.ndarray,
               corners: np.ndarray, mesh: np.ndarray, skin: sp.spmatrix, skeleton: Skeleton
               ) -> np.ndarray:
    """(V,) first-order distance between the lattice-carried mesh and the artist's LBS, per
    radian: sqrt(2 Σᵢ ‖uᵥᵢ‖²) metres for independent joint rotations of unit variance per axis
    (module docstring). Multiply by σ (rad) for the rms error at rotations N(0, σ²)."""
    X = np.asarray(lattice_vertices, dtype=np.float64)
    V = bary.shape[0]
    A = subtree_matrix(skeleton.parents)
    d = _subtree_skin(skin, A).tocsc()                              # (V, J) sparse
    D = weights @ A.T                                               # (L, J)
    P = skeleton.rest_positions
    e2 = np.zeros(V)
    Dt = np.ascontiguousarray(D.T)                                  # joint-major columns
    cT = np.ascontiguousarray(corners.T)                            # (4, V)
    di = np.zeros(V)
    # u_vi vanishes where every corner of v's cell carries D_ci = d_vi: evaluate the rest
    for i in range(D.shape[1]):
        Di = Dt[i]
        di[:] = 0.0
        lo, hi = d.indptr[i], d.indptr[i + 1]
        di[d.indices[lo:hi]] = d.data[lo:hi]
        off = np.abs(Di[cT[0]] - di) > 1e-12
        for k in range(1, 4):
            off |= np.abs(Di[cT[k]] - di) > 1e-12
        act = np.flatnonzero(off)
        if act.size == 0:
            continue
        c = corners[act]
        u = (np.einsum("vk,vkd->vd", bary[act] * Di[c], X[c] - P[i])
             - di[act, None] * (mesh[act] - P[i]))
        e2[act] += np.einsum("vd,vd->v", u, u)
    return np.sqrt(2.0 * e2)
