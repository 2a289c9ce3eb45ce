"""Skinned characters from glTF 2.0 (``.gltf`` with external or data-URI buffers, or ``.glb``).

:mod:`vdanim.io.gltf_container` reads and checks the container (JSON, GLB chunks, the files it
references); everything numeric is decoded here with numpy: accessors of every component
type, ``normalized`` integers, ``byteStride``, matrix column padding and sparse accessors
(glTF 2.0 spec §3.6.2 "Accessors"), node transforms as ``matrix`` or TRS (§3.5.3
"Transformations": ``M = T · R · S``, quaternions stored (x, y, z, w)), and skins (§3.7.3
"Skins"). References are to the Khronos glTF 2.0.1 specification.

What the loader makes of a skin
-------------------------------
- **Joints** are the skin's ``joints`` nodes, reordered parent-first (stably) with the skin
  indices of every vertex remapped. A joint's parent is its nearest *joint* ancestor; the
  transforms of non-joint nodes in between (and above the root joint: an "Armature" node, a
  Z-up → Y-up matrix, a 0.01 scale, …) are folded into the rest transforms.
- vdanim's own rigged exports with squash and stretch list one more skin joint per joint
  (``<joint>:skin``, at its joint's frame at rest, carrying the bone's stretch; the extension
  ``VDANIM_view_dependent`` names them): they are folded into their joints, so such a file
  loads as the character it was exported from.
- **Rest frames** are the joints' world transforms in the file's node rest pose (the nodes'
  own ``matrix``/TRS, not an animation), with **scale baked out**: each world matrix
  ``G_j = [s·R_j | t_j]`` becomes the rigid ``W_j = [R_j | t_j]`` (R_j from the polar
  decomposition), so scale only shows up in the joint *positions*. For uniform scale (the usual
  case) posing is then exactly what glTF does: rotating joint j by ``Rot(v)`` in its node frame
  moves vertices by ``W_j(pose) W_j(rest)⁻¹ = G_j(pose) G_j(rest)⁻¹``. Joints with non-uniform
  world scale are listed in ``meta["nonuniform_scale_joints"]``; for them glTF's own
  skinning shears, and vdanim's stays rigid. Zero scale or a mirroring (det < 0) joint matrix
  is an :class:`AssetError`.
- **Rest mesh**: ``vertices = Σᵢ wᵢ · G_i · inverseBind_i · x_bind`` — the mesh as the file's
  node rest pose skins it. The skinned mesh node's own transform is ignored, as the spec
  requires (§3.7.3). When the node rest pose is the bind pose (``G_i · inverseBind_i`` the
  same for all joints of a vertex — true for Blender, Maya and Mixamo exports) vdanim's
  skinning ``x′ = Σ w_b W_b(pose) W_b(rest)⁻¹ x`` reproduces the asset's skinning exactly for
  every pose. Otherwise the largest disagreement (metres, at the rest pose, over the joints of
  a vertex) is ``meta["bind_pose_offset"]`` and a warning is issued.
- **Weights**: ``JOINTS_n``/``WEIGHTS_n`` (all sets, K = 4·n), normalized integers decoded.
  Rows must sum to 1 within 0.01 (quantised weights) and are then renormalised.
- **Mesh**: every triangle primitive (TRIANGLES, strips, fans) of every mesh node using the
  skin, concatenated; primitives sharing the same vertex accessors share vertices. Point and
  line primitives are skipped (listed in ``meta["skipped_primitives"]``). Morph targets are
  ignored (the base shape is used).
- **Frame**: glTF's frame *is* vdanim's (+Y up, metres, facing +Z), so nothing is converted.

Errors are :class:`AssetError` naming the file and the node, joint, accessor or vertex.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from vdanim.character import Character
from vdanim.errors import AssetError, InputError, VdanimError
from vdanim.io.gltf_container import (
    COMPONENTS,
    WIDTH,
    JsonView,
    gltf_dependencies,
    read_container,
)
from vdanim.rotations import quat_to_matrix
from vdanim.skeleton import Skeleton, orthonormalize, rigid_inverse, topological_order
from vdanim.skinning import linear_blend

__all__ = ["load_gltf", "GltfFile", "node_local_matrix", "gltf_dependencies"]

#: vdanim's own extension (its rigged exports' squash and stretch nodes: :func:`_stretch_folds`)
_VDANIM_EXTENSION = "VDANIM_view_dependent"
#: extensions that do not change geometry or are handled by the accessor decoder
_HARMLESS = ("KHR_mesh_quantization", "KHR_materials_", "KHR_texture_", "KHR_lights_punctual",
             "EXT_texture_", "KHR_xmp", "KHR_animation_pointer")
#: rows of glTF skin weights must sum to 1 within this before renormalisation
ASSET_WEIGHT_SUM_TOL = 1e-2


def _node_name(gltf, n: int) -> str:
    name = gltf.nodes[n].name
    return f"node {n} ({name!r})" if name else f"node {n}"


def node_local_matrix(node: Any, where: str = "node") -> np.ndarray:
    """(4, 4) local transform of a pygltflib node: ``matrix`` (column-major in the file) or
    ``T · R · S`` from translation, rotation (x, y, z, w) and scale (§3.5.3)."""
    if node.matrix is not None:
        m = np.asarray(node.matrix, dtype=np.float64)
        if m.shape != (16,) or not np.all(np.isfinite(m)):
            raise AssetError(f"{where}: matrix must be 16 finite numbers")
        M = m.reshape(4, 4).T
        if not np.allclose(M[3], (0, 0, 0, 1), atol=1e-9):
            raise AssetError(f"{where}: matrix is not affine (last row {M[3].tolist()})")
        return M
    t = np.zeros(3) if node.translation is None else np.asarray(node.translation, float)
    q = np.array([0, 0, 0, 1.0]) if node.rotation is None else np.asarray(node.rotation, float)
    s = np.ones(3) if node.scale is None else np.asarray(node.scale, float)
    if t.shape != (3,) or q.shape != (4,) or s.shape != (3,):
        raise AssetError(f"{where}: translation/rotation/scale must have 3/4/3 numbers")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q)) and np.all(np.isfinite(s))):
        raise AssetError(f"{where}: translation, rotation or scale contains NaN or inf")
    if np.linalg.norm(q) < 1e-6:
        raise AssetError(f"{where}: rotation quaternion is zero")
    M = np.eye(4)
    M[:3, :3] = quat_to_matrix(q[[3, 0, 1, 2]]) * s[None, :]
    M[:3, 3] = t
    return M


class GltfFile:
    """A parsed glTF/GLB file: the checked document, its buffers as bytes, and numpy views.

    path: the file; ``gltf``: the checked JSON document as a
    :class:`~vdanim.io.gltf_container.JsonView` (``gltf.nodes[3].children``, fields named as in
    the spec); ``container``: the :class:`~vdanim.io.gltf_container.GltfContainer`;
    ``buffers``: list of bytes-like;
    ``parents``: (N,) int parent node of each node (−1 for scene roots);
    ``local``: (N, 4, 4) node local transforms; ``world``: (N, 4, 4) node world transforms.

    The file, its JSON fields and the files it references are read and checked by
    :mod:`vdanim.io.gltf_container` first (:class:`AssetError` for a malformed file,
    :class:`InputError` for a reference outside the asset's folder, a non-regular file or one
    over the size limit). (pygltflib's dataclass decoding took 6 ms a node — a minute for a
    10,000-node file — so the checked JSON is read through a plain view instead.)
    """

    def __init__(self, path: str | os.PathLike[str]):
        self.path = Path(path)
        self.container = read_container(self.path)
        self.gltf = JsonView(self.container.doc)
        version = str(getattr(self.gltf.asset, "version", "") or "")
        if not version.startswith("2"):
            raise AssetError(f"{self.path}: glTF version {version!r}; vdanim reads glTF 2.0")
        required = [e for e in (self.gltf.extensionsRequired or [])
                    if not e.startswith(_HARMLESS)]
        if required:
            raise AssetError(
                f"{self.path}: requires unsupported extension(s) {required} (e.g. Draco or "
                "meshopt compression); re-export it uncompressed"
            )
        self.buffers = [self.container.buffer(i) for i in range(len(self.gltf.buffers or []))]
        self.parents = self._hierarchy()
        self.local = np.stack([node_local_matrix(nd, self.fail_where(_node_name(self.gltf, i)))
                               for i, nd in enumerate(self.gltf.nodes)]) \
            if self.gltf.nodes else np.zeros((0, 4, 4))
        with np.errstate(over="ignore", invalid="ignore"):
            self.world = self.world_matrices(self.local)
        bad = np.flatnonzero(~np.isfinite(self.world).all(axis=(1, 2)))
        if bad.size:
            raise self.error(f"the world transform of {_node_name(self.gltf, int(bad[0]))} "
                             "overflows (huge scales or translations multiplied along the "
                             "hierarchy); fix the node transforms")

    # -- plumbing ------------------------------------------------------------------------
    def fail_where(self, what: str) -> str:
        return f"{self.path}: {what}"

    def error(self, message: str) -> AssetError:
        return AssetError(f"{self.path}: {message}")

    def _hierarchy(self) -> np.ndarray:
        nodes = self.gltf.nodes or []
        N = len(nodes)
        parents = np.full(N, -1, dtype=np.int64)
        for n, nd in enumerate(nodes):
            for c in nd.children or []:
                if not 0 <= c < N:
                    raise self.error(f"{_node_name(self.gltf, n)} has child {c}, "
                                     "which is not a node")
                if parents[c] >= 0:
                    raise self.error(
                        f"{_node_name(self.gltf, c)} has two parents "
                        f"({_node_name(self.gltf, int(parents[c]))} and "
                        f"{_node_name(self.gltf, n)}); the node hierarchy must be a forest"
                    )
                parents[c] = n
        # a cycle has no root: walking up never ends. Each node is walked once (0: not
        # seen, 1: on the current walk, 2: leads to a root), so a long chain stays linear
        state = np.zeros(N, dtype=np.int8)
        for n in range(N):
            walk = []
            k = n
            while k >= 0 and state[k] == 0:
                state[k] = 1
                walk.append(k)
                k = int(parents[k])
            if k >= 0 and state[k] == 1:
                raise self.error(f"the node hierarchy has a cycle through "
                                 f"{_node_name(self.gltf, k)}")
            state[walk] = 2
        return parents

    def world_matrices(self, local: np.ndarray) -> np.ndarray:
        """(N, 4, 4) world transforms of all nodes from local transforms ``local`` (N, 4, 4)."""
        N = local.shape[0]
        world = np.zeros_like(local)
        done = np.zeros(N, dtype=bool)
        for n in range(N):
            chain = []
            k = n
            while k >= 0 and not done[k]:
                chain.append(k)
                k = int(self.parents[k])
            for k in reversed(chain):
                p = int(self.parents[k])
                world[k] = local[k] if p < 0 else world[p] @ local[k]
                done[k] = True
        return world

    # -- accessors (§3.6.2) --------------------------------------------------------------
    def accessor(self, index: int, *, what: str = "accessor") -> np.ndarray:
        """Accessor ``index`` as an array (count, width): float64 for float and normalized
        components, int64 otherwise. Matrix elements are in column-major order, as stored."""
        acc_list = self.gltf.accessors or []
        if index is None or not 0 <= index < len(acc_list):
            raise self.error(f"{what} refers to accessor {index}, which does not exist")
        acc = acc_list[index]
        name = f"accessor {index}" + (f" ({acc.name!r})" if acc.name else "") + f" ({what})"
        if acc.componentType not in COMPONENTS or acc.type not in WIDTH:
            raise self.error(f"{name}: unknown componentType {acc.componentType} or "
                             f"type {acc.type!r}")
        dt = COMPONENTS[acc.componentType]
        width = WIDTH[acc.type]
        count = int(acc.count or 0)
        if acc.bufferView is None:
            out = np.zeros((count, width), dtype=dt)
        else:
            out = self._view(acc.bufferView, acc.byteOffset or 0, dt, acc.type, count, name)
        if acc.sparse is not None and acc.sparse.count:
            out = out.copy()
            sp = acc.sparse
            if sp.indices.componentType not in (5121, 5123, 5125):
                raise self.error(f"{name}: sparse indices must be unsigned integers")
            idx = self._view(sp.indices.bufferView, sp.indices.byteOffset or 0,
                             COMPONENTS[sp.indices.componentType], "SCALAR", sp.count,
                             name + " sparse indices")[:, 0].astype(np.int64)
            if idx.size and (idx.min() < 0 or idx.max() >= count):
                raise self.error(f"{name}: sparse index out of range 0..{count - 1}")
            vals = self._view(sp.values.bufferView, sp.values.byteOffset or 0, dt, acc.type,
                              sp.count, name + " sparse values")
            out[idx] = vals
        if dt.kind == "f":
            res = out.astype(np.float64)
            if not np.all(np.isfinite(res)):
                bad = int(np.argwhere(~np.isfinite(res))[0, 0])
                raise self.error(f"{name}: element {bad} contains NaN or inf")
            return res
        if acc.normalized:
            bits = dt.itemsize * 8
            if dt.kind == "u":
                return out.astype(np.float64) / (2.0**bits - 1)
            return np.maximum(out.astype(np.float64) / (2.0 ** (bits - 1) - 1), -1.0)
        return out.astype(np.int64)

    def _view(self, bv_index: int, byte_offset: int, dt: np.dtype, type_: str, count: int,
              name: str) -> np.ndarray:
        views = self.gltf.bufferViews or []
        if bv_index is None or not 0 <= bv_index < len(views):
            raise self.error(f"{name}: bufferView {bv_index} does not exist")
        bv = views[bv_index]
        if bv.buffer is None or not 0 <= bv.buffer < len(self.buffers):
            raise self.error(f"bufferView {bv_index}: buffer {bv.buffer} does not exist")
        if bv.byteLength is None:
            raise self.error(f"bufferView {bv_index} has no byteLength")
        buf = self.buffers[bv.buffer]
        width = WIDTH[type_]
        if type_.startswith("MAT"):
            rows = int(round(width**0.5))
            col_stride = -(-rows * dt.itemsize // 4) * 4  # columns start on 4-byte boundaries
            elem = rows * col_stride
            inner_shape, inner_strides = (rows, rows), (col_stride, dt.itemsize)
        else:
            elem = width * dt.itemsize
            inner_shape, inner_strides = (width,), (dt.itemsize,)
        stride = bv.byteStride or elem
        if stride < elem:
            raise self.error(f"{name}: bufferView {bv_index} has byteStride {stride}, less "
                             f"than one {type_} element ({elem} bytes)")
        start = (bv.byteOffset or 0) + byte_offset
        need = stride * (count - 1) + elem if count else 0
        if byte_offset + need > bv.byteLength or start + need > len(buf):
            raise self.error(f"{name} reads past the end of bufferView {bv_index}")
        arr = np.ndarray((count, *inner_shape), dtype=dt, buffer=buf, offset=start,
                         strides=(stride, *inner_strides))
        return arr.reshape(count, width)


# ----------------------------------------------------------------------------------------
# loading a character
# ----------------------------------------------------------------------------------------
def _pick_skin(doc: GltfFile, skin: int | str | None) -> int:
    g = doc.gltf
    if not g.skins:
        raise doc.error(
            "has no skin: vdanim needs a rigged character (a mesh with JOINTS_0/WEIGHTS_0 and "
            "a skin); export it with its armature (Blender: include 'Skinning')"
        )
    used = sorted({nd.skin for nd in g.nodes or [] if nd.skin is not None and nd.mesh is not None})
    if not used:
        raise doc.error("has skins but no mesh node uses one (a node with both 'mesh' and "
                        "'skin'); nothing to animate")
    for s in used:
        if not 0 <= s < len(g.skins):
            raise doc.error(f"a node uses skin {s}, which does not exist")
    if skin is None:
        if len(used) > 1:
            names = ", ".join(f"{s} ({g.skins[s].name!r})" for s in used)
            raise doc.error(f"has several skinned meshes with different skins ({names}); "
                            "choose one with skin=<index or name>")
        return used[0]
    if isinstance(skin, str):
        hits = [s for s in used if g.skins[s].name == skin]
        if not hits:
            raise InputError(f"{doc.path}: no skin named {skin!r} is used by a mesh; skins: "
                             + ", ".join(repr(g.skins[s].name) for s in used))
        return hits[0]
    if int(skin) not in used:
        raise InputError(f"{doc.path}: skin {skin} is not used by any mesh; used: {used}")
    return int(skin)


def _triangles(mode: int, idx: np.ndarray) -> np.ndarray:
    if mode == 4:
        return idx[: len(idx) // 3 * 3].reshape(-1, 3)
    n = len(idx) - 2
    if n <= 0:
        return np.zeros((0, 3), dtype=np.int64)
    i = np.arange(n)
    if mode == 5:  # strip: p_i = {v_i, v_{i+(1+i%2)}, v_{i+(2−i%2)}}
        return np.stack([idx[i], idx[i + 1 + i % 2], idx[i + 2 - i % 2]], axis=1)
    return np.stack([np.full(n, idx[0]), idx[i + 1], idx[i + 2]], axis=1)  # fan


def _stretch_folds(doc: GltfFile, joint_nodes: list[int]) -> dict[int, int]:
    """vdanim's own rigged exports with squash and stretch (``VDANIM_view_dependent.stretch``,
    docs/export.md): each joint's ``<joint>:skin`` node is a skin joint that sits, at rest, on
    its joint's frame and carries the bone's stretch; the vertices weighted to it belong to
    the joint. Returns {skin slot of such a node: skin slot of its joint} ({} for any other
    file)."""
    ext = (doc.container.doc.get("extensions") or {}).get(_VDANIM_EXTENSION)
    st = ext.get("stretch") if isinstance(ext, dict) else None
    if not isinstance(st, dict):
        return {}
    joints, pairs = ext.get("joints"), st.get("nodes")
    if (not isinstance(joints, list) or not isinstance(pairs, list)
            or len(joints) != len(pairs)
            or not all(isinstance(p, list) and len(p) == 2 for p in pairs)):
        raise doc.error(f"{_VDANIM_EXTENSION}: stretch.nodes must hold one [stretch, skin] "
                        "node pair per joint")
    slot = {n: k for k, n in enumerate(joint_nodes)}
    return {slot[p[1]]: slot[j] for j, p in zip(joints, pairs, strict=True)
            if p[1] in slot and j in slot}


def load_gltf(
    path: str | os.PathLike[str], *, skin: int | str | None = None, name: str | None = None
) -> Character:
    """A :class:`~vdanim.character.Character` from a skinned glTF 2.0 / GLB file.

    skin: which skin to use when meshes in the file use several (index or name).
    See the module docstring for how joints, rest frames, the rest mesh and weights are built.
    """

    doc = GltfFile(path)
    g = doc.gltf
    s = _pick_skin(doc, skin)
    sk_def = g.skins[s]
    skin_label = f"skin {s}" + (f" ({sk_def.name!r})" if sk_def.name else "")
    joint_nodes = [int(j) for j in (sk_def.joints or [])]
    if not joint_nodes:
        raise doc.error(f"{skin_label} has no joints")
    N = len(g.nodes)
    for j in joint_nodes:
        if not 0 <= j < N:
            raise doc.error(f"{skin_label} lists joint node {j}, which does not exist")
    if len(set(joint_nodes)) != len(joint_nodes):
        dup = next(j for j in joint_nodes if joint_nodes.count(j) > 1)
        raise doc.error(f"{skin_label} lists {_node_name(g, dup)} twice")
    J_all = len(joint_nodes)
    folds = _stretch_folds(doc, joint_nodes)
    kept = [k for k in range(J_all) if k not in folds]
    new_slot = {k: i for i, k in enumerate(kept)}
    remap = np.array([new_slot[folds.get(k, k)] for k in range(J_all)], dtype=np.int64)
    joint_nodes = [joint_nodes[k] for k in kept]
    J = len(joint_nodes)
    slot = {n: k for k, n in enumerate(joint_nodes)}

    # joint names: node names, made unique
    names, renamed, taken = [], {}, set()
    for n in joint_nodes:
        base = str(g.nodes[n].name or f"node{n}")
        nm = base if base not in taken else f"{base}_{n}"
        if nm != (g.nodes[n].name or ""):
            renamed[nm] = n
        names.append(nm)
        taken.add(nm)

    # parent = nearest joint ancestor (non-joint nodes in between are folded in)
    jparents = np.full(J, -1, dtype=np.int64)
    for k, n in enumerate(joint_nodes):
        a = int(doc.parents[n])
        while a >= 0 and a not in slot:
            a = int(doc.parents[a])
        jparents[k] = slot[a] if a >= 0 else -1
    roots = np.flatnonzero(jparents < 0)
    if roots.size > 1:
        raise doc.error(
            f"{skin_label} has several root joints ("
            + ", ".join(_node_name(g, joint_nodes[r]) for r in roots[:6])
            + "); vdanim needs one root joint: parent them under a common joint"
        )
    order = topological_order(names, jparents)
    old_to_new = np.empty(J, dtype=np.int64)
    old_to_new[order] = np.arange(J)

    # rest frames: node world matrices, scale baked out
    G = doc.world[joint_nodes]  # (J, 4, 4), skin order
    R = np.zeros((J, 3, 3))
    nonuniform = []
    for k in order:  # parent-first, so a bad joint is reported before its descendants
        M = G[k, :3, :3]
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[-1] <= 1e-12 * max(sv[0], 1e-300) or sv[0] == 0:
            raise doc.error(f"joint {_node_name(g, joint_nodes[k])} has a zero scale in its "
                            "world transform (a zero-length bone); fix the rig")
        if np.linalg.det(M) < 0:
            raise doc.error(f"joint {_node_name(g, joint_nodes[k])} is mirrored (negative "
                            "scale in its world transform); apply the mirror to the mesh")
        if sv[0] - sv[-1] > 1e-5 * sv[0]:
            nonuniform.append(names[k])
        try:
            R[k] = orthonormalize(M)
        except VdanimError as exc:
            raise doc.error(f"joint {_node_name(g, joint_nodes[k])} has a degenerate world "
                            f"transform ({exc})") from None
    W = np.tile(np.eye(4), (J, 1, 1))
    W[:, :3, :3] = R
    W[:, :3, 3] = G[:, :3, 3]
    Wn = W[order]
    pn = np.where(jparents[order] >= 0, old_to_new[np.maximum(jparents[order], 0)], -1)
    rest_local = Wn.copy()
    rest_local[1:] = rigid_inverse(Wn[pn[1:]]) @ Wn[1:]
    rest_local[:, 3] = (0.0, 0.0, 0.0, 1.0)

    # inverse bind matrices
    if sk_def.inverseBindMatrices is not None:
        ibm = doc.accessor(sk_def.inverseBindMatrices, what=f"{skin_label} inverseBindMatrices")
        if ibm.shape[1] != 16 or ibm.shape[0] < J_all:
            raise doc.error(f"{skin_label}: inverseBindMatrices must hold {J_all} MAT4, got "
                            f"{ibm.shape}")
        IBM = ibm[:J_all].reshape(J_all, 4, 4).transpose(0, 2, 1)[kept]
        bad = np.flatnonzero(np.abs(IBM[:, 3] - (0, 0, 0, 1)).max(axis=1) > 1e-6)
        if bad.size:
            raise doc.error(f"{skin_label}: the inverse bind matrix of joint "
                            f"{_node_name(g, joint_nodes[bad[0]])} is not affine")
    else:
        IBM = np.tile(np.eye(4), (J, 1, 1))

    # mesh primitives of every node using this skin
    blocks: dict[tuple, int] = {}
    Xs, Js, Ws, Fs, skipped = [], [], [], [], []
    nverts = 0
    mesh_nodes = [n for n, nd in enumerate(g.nodes) if nd.skin == s and nd.mesh is not None]
    for n in mesh_nodes:
        m = g.nodes[n].mesh
        if not 0 <= m < len(g.meshes or []):
            raise doc.error(f"{_node_name(g, n)} uses mesh {m}, which does not exist")
        mesh = g.meshes[m]
        for pi, prim in enumerate(mesh.primitives):
            label = f"mesh {m}" + (f" ({mesh.name!r})" if mesh.name else "") + f" primitive {pi}"
            mode = 4 if prim.mode is None else int(prim.mode)
            if mode not in (4, 5, 6):
                skipped.append(label)
                continue
            attrs = prim.attributes
            if attrs.POSITION is None:
                raise doc.error(f"{label} has no POSITION attribute")
            sets = []
            k = 0
            while getattr(attrs, f"JOINTS_{k}", None) is not None or \
                    getattr(attrs, f"WEIGHTS_{k}", None) is not None:
                ja, wa = getattr(attrs, f"JOINTS_{k}", None), getattr(attrs, f"WEIGHTS_{k}", None)
                if ja is None or wa is None:
                    raise doc.error(f"{label} has JOINTS_{k} without WEIGHTS_{k} or vice versa")
                sets.append((ja, wa))
                k += 1
            if not sets:
                raise doc.error(f"{label} is used with {skin_label} but has no JOINTS_0/WEIGHTS_0 "
                                "(no skin weights)")
            key = (attrs.POSITION, tuple(sets))
            if key not in blocks:
                X = doc.accessor(attrs.POSITION, what=f"{label} POSITION")
                if X.shape[1] != 3:
                    raise doc.error(f"{label}: POSITION must be VEC3")
                jj = [doc.accessor(a, what=f"{label} JOINTS_{i}") for i, (a, _) in
                      enumerate(sets)]
                ww = [doc.accessor(b, what=f"{label} WEIGHTS_{i}") for i, (_, b) in
                      enumerate(sets)]
                Jm, Wm = np.concatenate(jj, axis=1), np.concatenate(ww, axis=1)
                if Jm.shape != Wm.shape or Jm.shape[0] != X.shape[0]:
                    raise doc.error(f"{label}: JOINTS/WEIGHTS must be VEC4 with one entry per "
                                    "vertex")
                if Jm.dtype.kind == "f" or (Jm.size and Jm.min() < 0):
                    raise doc.error(f"{label}: JOINTS must be unsigned integers")
                blocks[key] = nverts
                Xs.append(X)
                Js.append(Jm)
                Ws.append(Wm)
                nverts += X.shape[0]
            base = blocks[key]
            count = doc.gltf.accessors[attrs.POSITION].count
            idx = (np.arange(count, dtype=np.int64) if prim.indices is None
                   else doc.accessor(prim.indices, what=f"{label} indices")[:, 0])
            if idx.dtype.kind == "f":
                raise doc.error(f"{label}: indices must be unsigned integers")
            if idx.size and (idx.min() < 0 or idx.max() >= count):
                raise doc.error(f"{label}: index {int(idx.max())} is out of range 0..{count - 1}")
            Fs.append(_triangles(mode, idx) + base)
    if not Fs or sum(len(f) for f in Fs) == 0:
        raise doc.error(f"the meshes using {skin_label} have no triangles")

    K = max(j.shape[1] for j in Js)
    pad = lambda a, fill: np.pad(a, ((0, 0), (0, K - a.shape[1])), constant_values=fill)  # noqa: E731
    Xb = np.concatenate(Xs)
    Jk = np.concatenate([pad(j, 0) for j in Js]).astype(np.int64)
    Wk = np.concatenate([pad(w, 0.0) for w in Ws])
    F = np.concatenate(Fs)

    # weight checks (vertex indices are into the concatenated vertex list)
    bad = (Jk >= J_all) & (Wk != 0)
    if np.any(bad):
        v = int(np.argwhere(bad)[0, 0])
        raise doc.error(f"vertex {v} is weighted to joint {int(Jk[bad][0])} of {skin_label}, "
                        f"which has only joints 0..{J_all - 1}")
    Jk = remap[np.where(Jk < J_all, Jk, 0)]
    if np.any(Wk < -1e-6):
        v = int(np.argwhere(Wk < -1e-6)[0, 0])
        raise doc.error(f"vertex {v} has a negative skin weight")
    Wk = np.maximum(Wk, 0.0)
    total = Wk.sum(axis=1)
    zero = np.flatnonzero(total == 0)
    if zero.size:
        raise doc.error(f"vertices {zero[:8].tolist()}{' …' if zero.size > 8 else ''} have "
                        "all-zero skin weights; every vertex needs a joint")
    off = np.flatnonzero(np.abs(total - 1) > ASSET_WEIGHT_SUM_TOL)
    if off.size:
        raise doc.error(f"skin weights of vertex {int(off[0])} sum to {total[off[0]]:.4g}, "
                        f"not 1 ({off.size} vertices); normalise the weights in your DCC tool")
    Wk = Wk / total[:, None]

    # the rest mesh: skinned by the node rest pose (§3.7.3)
    A = G @ IBM  # (J, 4, 4) skin order
    X_rest = linear_blend(Xb, Jk, Wk, A)
    per = np.einsum("vkij,vj->vki", A[Jk][:, :, :3, :3], Xb) + A[Jk][:, :, :3, 3]
    dev = np.where(Wk > 0, np.linalg.norm(per - X_rest[:, None, :], axis=2), 0.0)
    offset = float(dev.max()) if dev.size else 0.0
    size = float(np.ptp(X_rest, axis=0).max()) or 1.0
    if offset > 1e-6 * size:
        warnings.warn(
            f"{doc.path}: the node rest pose differs from the bind pose (by up to "
            f"{offset:.3g} m); vdanim's rest mesh is the mesh skinned by the node rest pose, so "
            "its skinning matches the asset's only approximately",
            stacklevel=2,
        )

    meta = {
        "format": "glTF 2.0",
        "skin": s,
        "skin_name": sk_def.name,
        "joint_nodes": [joint_nodes[k] for k in order],
        "mesh_nodes": mesh_nodes,
        "nonuniform_scale_joints": nonuniform,
        "bind_pose_offset": offset,
        "skipped_primitives": skipped,
        "renamed_joints": renamed,
    }
    try:
        skeleton = Skeleton([names[k] for k in order], pn, rest_local)
        return Character(
            vertices=X_rest,
            faces=F,
            skeleton=skeleton,
            skin_joints=old_to_new[Jk],
            skin_weights=Wk,
            name=name or doc.path.stem,
            source=str(doc.path),
            meta=meta,
        )
    except VdanimError as exc:   # Character's checks (AssetError, InputError) name no file
        raise doc.error(str(exc)) from None
