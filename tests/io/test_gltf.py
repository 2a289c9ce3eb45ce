"""Tests of vdanim.io.gltf: a rigged cylinder built here with pygltflib, the Khronos sample
files RiggedSimple/RiggedFigure (CC-BY 4.0, donated by Cesium), and bad assets.

The glTF skinning formula x′ = Σ wᵢ · jointWorldᵢ · inverseBindᵢ · x_bind (glTF 2.0 §3.7.3) is
evaluated here independently of vdanim: node transforms with scipy's rotations, buffers decoded
with plain ``np.frombuffer``.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pygltflib as gl
import pytest
from scipy.spatial.transform import Rotation

from _common import gltf_sample
from vdanim.errors import AssetError
from vdanim.io import load_character, save_character
from vdanim.io.gltf import GltfFile
from vdanim.pose import Pose


# ----------------------------------------------------------------------------------------
# independent glTF evaluation
# ----------------------------------------------------------------------------------------
def trs(t=(0, 0, 0), q=(0, 0, 0, 1), s=(1, 1, 1)) -> np.ndarray:
    M = np.eye(4)
    M[:3, :3] = Rotation.from_quat(q).as_matrix() @ np.diag(s)  # scipy: (x, y, z, w)
    M[:3, 3] = t
    return M


def local_of(node) -> np.ndarray:
    if node.get("matrix") is not None:
        return np.asarray(node["matrix"], float).reshape(4, 4).T
    return trs(node.get("translation", (0, 0, 0)), node.get("rotation", (0, 0, 0, 1)),
               node.get("scale", (1, 1, 1)))


def world_of(nodes: list[dict], local: np.ndarray) -> np.ndarray:
    parent = {c: n for n, nd in enumerate(nodes) for c in nd.get("children", [])}
    world = np.zeros_like(local)

    def get(n):
        if not world[n].any():
            world[n] = local[n] if n not in parent else get(parent[n]) @ local[n]
        return world[n]

    for n in range(len(nodes)):
        get(n)
    return world


def gltf_skinning(world, joint_nodes, ibm, x_bind, joints, weights) -> np.ndarray:
    """Σ wᵢ · world[joint_nodes[i]] · ibm[i] · x_bind, straight from the spec."""
    M = world[np.asarray(joint_nodes)] @ ibm  # (J, 4, 4)
    xh = np.c_[x_bind, np.ones(len(x_bind))]
    per = np.einsum("vkij,vj->vki", M[joints], xh)[..., :3]
    return np.einsum("vk,vki->vi", weights, per)


def rot4(v) -> np.ndarray:
    M = np.eye(4)
    M[:3, :3] = Rotation.from_rotvec(v).as_matrix()
    return M


# ----------------------------------------------------------------------------------------
# a rigged cylinder built with pygltflib
# ----------------------------------------------------------------------------------------
class Blob:
    def __init__(self):
        self.data = bytearray()
        self.views: list[gl.BufferView] = []

    def add(self, arr: np.ndarray, stride: int | None = None) -> int:
        while len(self.data) % 4:
            self.data += b"\0"
        raw = np.ascontiguousarray(arr).tobytes()
        self.views.append(gl.BufferView(buffer=0, byteOffset=len(self.data), byteLength=len(raw),
                                        byteStride=stride))
        self.data += raw
        return len(self.views) - 1


CHAIN = ["root_bone", "mid_bone", "tip_bone"]


def cylinder_nodes() -> list[dict]:
    """Node hierarchy: scaled non-joint Armature → root_bone (matrix) → offset (non-joint TRS)
    → mid_bone (TRS) → tip_bone (TRS); node 5 is the mesh node (its transform must be ignored)."""
    root_m = trs((0.0, 0.5, 0.0), Rotation.from_euler("x", -70, degrees=True).as_quat())
    return [
        {"name": "Armature", "children": [1], "translation": [0.1, 0.0, 0.2],
         "rotation": Rotation.from_euler("y", 30, degrees=True).as_quat().tolist(),
         "scale": [2.0, 2.0, 2.0]},
        {"name": "root_bone", "children": [2], "matrix": root_m.T.reshape(-1).tolist()},
        {"name": "offset", "children": [3], "translation": [0.0, 0.1, 0.0],
         "rotation": Rotation.from_euler("z", 10, degrees=True).as_quat().tolist()},
        {"name": "mid_bone", "children": [4], "translation": [0.0, 0.3, 0.02],
         "rotation": Rotation.from_euler("xz", [15, -20], degrees=True).as_quat().tolist()},
        {"name": "tip_bone", "translation": [0.01, 0.35, 0.0],
         "rotation": Rotation.from_euler("y", 40, degrees=True).as_quat().tolist()},
        {"name": "body", "mesh": 0, "skin": 0, "translation": [5.0, 5.0, 5.0]},
    ]


SKIN_JOINTS = [4, 1, 3]  # deliberately not parent-first: tip, root, mid
CHAIN_NODES = [1, 3, 4]


def cylinder_geometry(nodes):
    """World-space tube around the joint chain, its weights (chain order) and triangles."""
    world = world_of(nodes, np.stack([local_of(n) for n in nodes]))
    P = world[CHAIN_NODES, :3, 3]
    P = np.vstack([P, P[2] + (P[2] - P[1])])
    rings, weights, joints = [], [], []
    n_around, per_seg, radius = 8, 4, 0.12
    for k in range(3):
        d = P[k + 1] - P[k]
        e1 = np.cross(d, [0.3, 0.1, 1.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(d / np.linalg.norm(d), e1)
        for r in range(per_seg):
            f = r / per_seg
            c = P[k] + f * d
            ang = 2 * np.pi * np.arange(n_around) / n_around
            rings.append(c + radius * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2))
            w_self = 1.0 if (k == 0 or f >= 0.5) else 0.5 + f
            joints.append(np.tile([k, max(k - 1, 0)], (n_around, 1)))
            weights.append(np.tile([w_self, 1 - w_self], (n_around, 1)))
    X = np.concatenate(rings)
    F = []
    for r in range(len(rings) - 1):
        for a in range(n_around):
            i0, i1 = r * n_around + a, r * n_around + (a + 1) % n_around
            F += [(i0, i1, i1 + n_around), (i0, i1 + n_around, i0 + n_around)]
    return X, np.concatenate(joints), np.concatenate(weights), np.asarray(F)


M_BIND = trs((0.0, -1.0, 0.5), Rotation.from_euler("z", 20, degrees=True).as_quat(),
             (0.5, 0.5, 0.5))


def build_cylinder(path: Path, *, packed: bool = False) -> dict:
    """Write the rigged cylinder; returns what the test needs to evaluate glTF independently.

    packed=False: float32 weights, uint16 joints, uint32 indices, tight arrays.
    packed=True: interleaved POSITION (byteStride 16), sparse POSITION entries, normalized
    uint8 weights, uint8 joints, uint16 indices.
    """
    nodes = cylinder_nodes()
    X_world, J_chain, W, F = cylinder_geometry(nodes)
    local = np.stack([local_of(n) for n in nodes])
    world = world_of(nodes, local)
    ibm = np.linalg.inv(world[SKIN_JOINTS]) @ M_BIND
    x_bind = (np.linalg.inv(M_BIND) @ np.c_[X_world, np.ones(len(X_world))].T).T[:, :3]
    chain_to_skin = np.array([SKIN_JOINTS.index(n) for n in CHAIN_NODES])
    J_skin = np.zeros((len(X_world), 4), dtype=np.int64)
    W4 = np.zeros((len(X_world), 4))
    J_skin[:, [2, 0]] = chain_to_skin[J_chain]  # scatter over slots 2 and 0, others unused
    W4[:, [2, 0]] = W
    blob = Blob()
    V = len(X_world)
    accessors = []

    def acc(view, ctype, count, type_, **kw):
        accessors.append(gl.Accessor(bufferView=view, componentType=ctype, count=count,
                                     type=type_, **kw))
        return len(accessors) - 1

    if packed:
        inter = np.zeros((V, 4), dtype="<f4")
        inter[:, :3] = x_bind
        hidden = np.arange(0, V, 7)
        inter[hidden, :3] = 0.0  # the sparse substitution puts them back
        pos = acc(blob.add(inter, stride=16), 5126, V, "VEC3",
                  min=x_bind.min(0).tolist(), max=x_bind.max(0).tolist(),
                  sparse=gl.Sparse(
                      count=len(hidden),
                      indices=gl.AccessorSparseIndices(
                          bufferView=blob.add(hidden.astype("<u2")), componentType=5123),
                      values=gl.AccessorSparseValues(
                          bufferView=blob.add(x_bind[hidden].astype("<f4")))))
        q = np.round(W4 * 255).astype(np.int64)
        q[:, 2] = 255 - q[:, 0] - q[:, 1] - q[:, 3]
        W_file = q / 255.0
        wts = acc(blob.add(q.astype("<u1")), 5121, V, "VEC4", normalized=True)
        jts = acc(blob.add(J_skin.astype("<u1")), 5121, V, "VEC4")
        ind = acc(blob.add(F.reshape(-1).astype("<u2")), 5123, F.size, "SCALAR")
    else:
        W_file = W4
        pos = acc(blob.add(x_bind.astype("<f4")), 5126, V, "VEC3",
                  min=x_bind.min(0).tolist(), max=x_bind.max(0).tolist())
        wts = acc(blob.add(W4.astype("<f4")), 5126, V, "VEC4")
        jts = acc(blob.add(J_skin.astype("<u2")), 5123, V, "VEC4")
        ind = acc(blob.add(F.reshape(-1).astype("<u4")), 5125, F.size, "SCALAR")
    ibm_acc = acc(blob.add(ibm.transpose(0, 2, 1).reshape(-1, 16).astype("<f4")), 5126, 3,
                  "MAT4")

    g = gl.GLTF2(
        scene=0,
        scenes=[gl.Scene(nodes=[0, 5])],
        nodes=[gl.Node(**n) for n in nodes],
        meshes=[gl.Mesh(name="tube", primitives=[gl.Primitive(
            attributes=gl.Attributes(POSITION=pos, JOINTS_0=jts, WEIGHTS_0=wts),
            indices=ind)])],
        skins=[gl.Skin(name="rig", joints=SKIN_JOINTS, inverseBindMatrices=ibm_acc)],
        accessors=accessors,
        bufferViews=blob.views,
        buffers=[gl.Buffer(byteLength=len(blob.data),
                           uri="data:application/octet-stream;base64,"
                           + base64.b64encode(bytes(blob.data)).decode())],
    )
    g.save(str(path))
    # read back the f32-rounded file values for the independent evaluation
    ibm32 = ibm.astype(np.float32).astype(np.float64)
    xb32 = x_bind.astype(np.float32).astype(np.float64)
    return dict(nodes=nodes, local=local, world=world, ibm=ibm32, x_bind=xb32, joints=J_skin,
                weights=W_file, faces=F, x_world=X_world)


@pytest.fixture(scope="module")
def cylinder(tmp_path_factory):
    d = tmp_path_factory.mktemp("cyl")
    info = build_cylinder(d / "cylinder.gltf")
    return load_character(d / "cylinder.gltf"), info


def test_cylinder_loads_joints_in_order_with_rest_positions(cylinder):
    ch, info = cylinder
    sk = ch.skeleton
    assert sk.names == CHAIN  # reordered parent-first from the skin's [tip, root, mid]
    assert sk.parents.tolist() == [-1, 0, 1]  # the non-joint 'offset' node is folded in
    np.testing.assert_allclose(sk.rest_positions, info["world"][CHAIN_NODES, :3, 3], atol=1e-12)
    # rest frames are rigid: scale 2 of the Armature is baked into positions only
    R = sk.rest_world[:, :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.tile(np.eye(3), (3, 1, 1)),
                               atol=1e-12)
    assert ch.meta["nonuniform_scale_joints"] == []


def test_cylinder_rest_mesh_is_the_node_rest_pose_skinning(cylinder):
    ch, info = cylinder
    expected = gltf_skinning(info["world"], SKIN_JOINTS, info["ibm"], info["x_bind"],
                             info["joints"], info["weights"])
    np.testing.assert_allclose(ch.vertices, expected, atol=1e-9)
    np.testing.assert_allclose(ch.vertices, info["x_world"], atol=1e-5)  # f32 file precision
    np.testing.assert_array_equal(ch.faces, info["faces"])
    assert ch.meta["bind_pose_offset"] < 1e-5
    np.testing.assert_allclose(ch.skinned_vertices(Pose.rest(ch.skeleton)), ch.vertices,
                               atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cylinder_posed_skinning_matches_gltf(cylinder, seed):
    """Rotate each joint node by Rot(v) in its own frame (glTF: node matrix · Rot(v)); vdanim's
    Pose with the same v per joint must skin to glTF's formula."""
    ch, info = cylinder
    rng = np.random.default_rng(seed)
    v = rng.normal(0, 0.7, (3, 3))
    local = info["local"].copy()
    for k, n in enumerate(CHAIN_NODES):
        local[n] = local[n] @ rot4(v[k])
    world = world_of(info["nodes"], local)
    expected = gltf_skinning(world, SKIN_JOINTS, info["ibm"], info["x_bind"], info["joints"],
                             info["weights"])
    sk = ch.skeleton
    pose = Pose(sk.rest_positions[0], v)  # ch joint order == CHAIN order
    # exact up to the float32 rounding of the file's inverse bind matrices (~1e-7 m)
    np.testing.assert_allclose(ch.skinned_vertices(pose), expected, atol=1e-7)
    np.testing.assert_allclose(sk.joint_positions(pose), world[CHAIN_NODES, :3, 3], atol=1e-12)
    # and the same pose recovered from the glTF world matrices (scale 2 in them)
    back = sk.pose_from_world_transforms(world[CHAIN_NODES])
    np.testing.assert_allclose(ch.skinned_vertices(back), expected, atol=1e-7)


def test_packed_accessors_and_glb_decode_to_the_same_character(cylinder, tmp_path):
    ch, _ = cylinder
    info = build_cylinder(tmp_path / "packed.gltf", packed=True)
    packed = load_character(tmp_path / "packed.gltf")
    expected = gltf_skinning(info["world"], SKIN_JOINTS, info["ibm"], info["x_bind"],
                             info["joints"], info["weights"])
    np.testing.assert_allclose(packed.vertices, expected, atol=1e-9)
    np.testing.assert_allclose(packed.vertices, ch.vertices, atol=1e-2)  # uint8 weights
    # the same document as GLB (pygltflib writes the binary chunk)
    g = gl.GLTF2().load(str(tmp_path / "packed.gltf"))
    g.save(str(tmp_path / "packed.glb"))
    glb = load_character(tmp_path / "packed.glb")
    np.testing.assert_array_equal(glb.vertices, packed.vertices)
    np.testing.assert_array_equal(glb.skin_joints, packed.skin_joints)


def test_character_npz_round_trip(cylinder, tmp_path):
    ch, _ = cylinder
    ch = ch.add_surface_point("elbow_skin", near=ch.vertices[40] + 0.001)
    back = load_character(save_character(ch, tmp_path / "cyl.npz"))
    np.testing.assert_array_equal(back.vertices, ch.vertices)
    np.testing.assert_array_equal(back.skin_weights, ch.skin_weights)
    np.testing.assert_array_equal(back.skeleton.rest_local, ch.skeleton.rest_local)
    assert back.surface_points.names == ("elbow_skin",)
    np.testing.assert_array_equal(back.surface_points.barycentric, ch.surface_points.barycentric)


# ----------------------------------------------------------------------------------------
# the Khronos sample files
# ----------------------------------------------------------------------------------------
def sample(name: str) -> Path:
    return gltf_sample(name)


def _decode(doc: dict, buffers: list[bytes], index: int) -> np.ndarray:
    """Plain decoder for tightly packed accessors (what the sample files use)."""
    acc = doc["accessors"][index]
    bv = doc["bufferViews"][acc["bufferView"]]
    dt = {5121: "<u1", 5123: "<u2", 5125: "<u4", 5126: "<f4"}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc["type"]]
    assert bv.get("byteStride") in (None, width * np.dtype(dt).itemsize)
    off = bv.get("byteOffset", 0) + acc.get("byteOffset", 0)
    a = np.frombuffer(buffers[bv["buffer"]], dt, acc["count"] * width, off)
    return a.reshape(acc["count"], width).astype(np.float64 if dt == "<f4" else np.int64)


def _animated_world(doc, buffers, key: int) -> np.ndarray:
    """Node world matrices with every animation channel set to its keyframe ``key``."""
    nodes = [dict(n) for n in doc["nodes"]]
    anim = doc["animations"][0]
    for ch in anim["channels"]:
        out = _decode(doc, buffers, anim["samplers"][ch["sampler"]]["output"])
        nodes[ch["target"]["node"]][ch["target"]["path"]] = out[min(key, len(out) - 1)].tolist()
    return world_of(nodes, np.stack([local_of(n) for n in nodes]))


def _check_against_gltf(path: Path, keys):
    ch = load_character(path)
    doc = json.loads(path.read_text())
    buffers = [base64.b64decode(b["uri"].split(",", 1)[1]) for b in doc["buffers"]]
    skin = doc["skins"][0]
    node = next(n for n in doc["nodes"] if n.get("skin") == 0)
    attrs = doc["meshes"][node["mesh"]]["primitives"][0]["attributes"]
    x_bind = _decode(doc, buffers, attrs["POSITION"])
    joints = _decode(doc, buffers, attrs["JOINTS_0"])
    weights = _decode(doc, buffers, attrs["WEIGHTS_0"])
    ibm = _decode(doc, buffers, skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
    names = [doc["nodes"][j]["name"] for j in skin["joints"]]
    ours = [skin["joints"][names.index(n)] for n in ch.skeleton.names]
    rest_world = world_of(doc["nodes"], np.stack([local_of(n) for n in doc["nodes"]]))
    np.testing.assert_allclose(
        ch.vertices, gltf_skinning(rest_world, skin["joints"], ibm, x_bind, joints, weights),
        atol=1e-9)
    np.testing.assert_allclose(ch.skeleton.rest_positions, rest_world[ours, :3, 3], atol=1e-12)
    size = np.ptp(ch.vertices, axis=0).max()
    moved = 0.0
    for key in keys:
        world = _animated_world(doc, buffers, key)
        expected = gltf_skinning(world, skin["joints"], ibm, x_bind, joints, weights)
        pose = ch.skeleton.pose_from_world_transforms(world[ours])
        got = ch.skinned_vertices(pose)
        assert np.abs(got - expected).max() < 1e-5 * size
        moved = max(moved, np.abs(expected - ch.vertices).max())
    assert moved > 0.02 * size  # the animation does move the mesh
    return ch


def test_rigged_simple_loads_and_animates_like_gltf():
    ch = _check_against_gltf(sample("RiggedSimple.gltf"), keys=range(0, 50, 7))
    assert ch.skeleton.n_joints == 2 and ch.vertices.shape == (160, 3)
    assert ch.skeleton.names == ["Bone", "Bone.001"]
    lo, hi = ch.bounds()
    np.testing.assert_allclose(hi[1] - lo[1], 9.15, atol=0.01)  # the cylinder stands along +Y


def test_rigged_figure_loads_y_up_and_animates_like_gltf():
    ch = _check_against_gltf(sample("RiggedFigure.gltf"), keys=[0, 1])
    sk = ch.skeleton
    assert sk.n_joints == 19 and ch.vertices.shape == (370, 3)
    lo, hi = ch.bounds()
    assert abs((hi[1] - lo[1]) - 1.45) < 0.01  # Z-up file under a root matrix → 1.45 m in Y
    assert abs(lo[1]) < 0.01
    assert sk.rest_positions[sk.index("neck_joint_2"), 1] > sk.rest_positions[0, 1] + 0.4
    # faces +Z: the toes (leg_joint_*_5) are in front of the ankles (leg_joint_*_3)
    for side in "LR":
        toe = sk.rest_positions[sk.index(f"leg_joint_{side}_5")]
        ankle = sk.rest_positions[sk.index(f"leg_joint_{side}_3")]
        assert toe[2] > ankle[2] + 0.02
    assert sk.rest_positions[sk.index("arm_joint_L_3"), 0] > 0.3  # its left is +X


# ----------------------------------------------------------------------------------------
# bad assets
# ----------------------------------------------------------------------------------------
def _edit(tmp_path: Path, edit) -> Path:
    """Write the plain cylinder, apply ``edit(doc, arrays)`` to its JSON, save as .gltf."""
    src = tmp_path / "base.gltf"
    build_cylinder(src)
    doc = json.loads(src.read_text())
    edit(doc)
    out = tmp_path / "bad.gltf"
    out.write_text(json.dumps(doc))
    return out


def _set_accessor(doc, index, values: np.ndarray):
    """Replace accessor ``index``'s data by ``values`` (same dtype/shape), in a new buffer."""
    raw = np.ascontiguousarray(values).tobytes()
    doc["buffers"].append({"byteLength": len(raw), "uri": "data:application/octet-stream;base64,"
                           + base64.b64encode(raw).decode()})
    doc["bufferViews"].append({"buffer": len(doc["buffers"]) - 1, "byteLength": len(raw)})
    doc["accessors"][index]["bufferView"] = len(doc["bufferViews"]) - 1
    doc["accessors"][index]["byteOffset"] = 0
    doc["accessors"][index].pop("min", None)
    doc["accessors"][index].pop("max", None)


def _prim(doc):
    return doc["meshes"][0]["primitives"][0]["attributes"]


def _weights_edit(fn):
    def edit(doc):
        buf = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
        a = doc["accessors"][_prim(doc)["WEIGHTS_0"]]
        bv = doc["bufferViews"][a["bufferView"]]
        w = np.frombuffer(buf, "<f4", a["count"] * 4, bv["byteOffset"]).reshape(-1, 4).copy()
        _set_accessor(doc, _prim(doc)["WEIGHTS_0"], fn(w).astype("<f4"))
    return edit


def _joints_edit(fn):
    def edit(doc):
        buf = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
        a = doc["accessors"][_prim(doc)["JOINTS_0"]]
        bv = doc["bufferViews"][a["bufferView"]]
        j = np.frombuffer(buf, "<u2", a["count"] * 4, bv["byteOffset"]).reshape(-1, 4).copy()
        _set_accessor(doc, _prim(doc)["JOINTS_0"], fn(j).astype("<u2"))
    return edit


def _no_skin(doc):
    del doc["skins"]
    del doc["nodes"][5]["skin"]


def _cycle(doc):
    doc["nodes"][4]["children"] = [0]


def _two_parents(doc):
    doc["nodes"][0]["children"] = [1, 4]


def _several_roots(doc):
    doc["nodes"][2]["children"] = []  # detach mid_bone/tip_bone from the root
    doc["scenes"][0]["nodes"].append(3)


def _zero_scale(doc):
    doc["nodes"][3]["scale"] = [0.0, 0.0, 0.0]


def _nan_node(doc):
    doc["nodes"][3]["translation"] = [0.0, float("nan"), 0.0]


def _nan_position(doc):
    buf = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    a = doc["accessors"][_prim(doc)["POSITION"]]
    bv = doc["bufferViews"][a["bufferView"]]
    x = np.frombuffer(buf, "<f4", a["count"] * 3, bv["byteOffset"]).reshape(-1, 3).copy()
    x[7, 1] = np.nan
    _set_accessor(doc, _prim(doc)["POSITION"], x)


def _missing_joint(j):
    j[5, 2] = 7  # slot 2 carries the weight: joint 7 of a 3-joint skin
    return j


def _half_weights(w):
    w[3] *= 0.5
    return w


def _zero_weights(w):
    w[9] = 0
    return w


def _no_weights_attr(doc):
    del _prim(doc)["WEIGHTS_0"]
    del _prim(doc)["JOINTS_0"]


def _mirrored(doc):
    doc["nodes"][0]["scale"] = [-2.0, 2.0, 2.0]


def _draco(doc):
    doc["extensionsUsed"] = ["KHR_draco_mesh_compression"]
    doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]


@pytest.mark.parametrize("edit, match", [
    (_no_skin, r"has no skin"),
    (_cycle, r"cycle through node \d \('\w+'\)"),
    (_two_parents, r"node 4 \('tip_bone'\) has two parents"),
    (_several_roots, r"several root joints \(node 1 \('root_bone'\), node 3 \('mid_bone'\)"),
    (_zero_scale, r"joint node 3 \('mid_bone'\) has a zero scale"),
    (_mirrored, r"joint node 1 \('root_bone'\) is mirrored"),
    (_nan_node, r"node 3 \('mid_bone'\): translation.*NaN"),
    (_nan_position, r"accessor 0 .*POSITION.*element 7 contains NaN"),
    (_joints_edit(_missing_joint), r"vertex 5 is weighted to joint 7 of skin 0 \('rig'\)"),
    (_weights_edit(_half_weights), r"weights of vertex 3 sum to 0\.5"),
    (_weights_edit(_zero_weights), r"vertices \[9\] have all-zero skin weights"),
    (_no_weights_attr, r"primitive 0 is used with skin 0 \('rig'\) but has no JOINTS_0"),
    (_draco, r"unsupported extension.*draco"),
])
def test_bad_gltf_raises_asset_error_naming_the_culprit(tmp_path, edit, match):
    path = _edit(tmp_path, edit)
    with pytest.raises(AssetError, match=match) as info:
        load_character(path)
    assert "bad.gltf" in str(info.value)


def test_gltf_file_exposes_the_node_hierarchy(tmp_path):
    build_cylinder(tmp_path / "c.gltf")
    doc = GltfFile(tmp_path / "c.gltf")
    assert doc.parents.tolist() == [-1, 0, 1, 2, 3, -1]
    np.testing.assert_allclose(doc.world, world_of(cylinder_nodes(), doc.local), atol=1e-12)
