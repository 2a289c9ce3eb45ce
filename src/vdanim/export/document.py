"""Pieces both export forms write: the mesh primitive with morph targets, the camera nodes
(the camera path animated, the key viewpoints still), and the ``VDANIM_view_dependent``
extension's common fields (:mod:`vdanim.export.extension` documents them)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pygltflib as gl

from vdanim.camerapath import CameraPath
from vdanim.export.gltf_buffers import GltfBuilder, gltf_camera
from vdanim.export.shot import Shot
from vdanim.render.normals import vertex_face_matrix, vertex_normals

__all__ = ["add_mesh", "add_path_camera", "add_key_cameras", "MorphTarget", "f32"]

def _material() -> gl.Material:
    """The exported mesh's material: a plain matte grey (the look is the viewer's business);
    two-sided, as vdanim draws meshes that are not closed."""
    return gl.Material(name="vdanim", doubleSided=True,
                       pbrMetallicRoughness=gl.PbrMetallicRoughness(
                           baseColorFactor=[0.8, 0.8, 0.8, 1.0], metallicFactor=0.0,
                           roughnessFactor=0.8))


def f32(a: np.ndarray) -> np.ndarray:
    """A C-contiguous float32 copy of ``a``."""
    return np.ascontiguousarray(a, dtype=np.float32)


class MorphTarget:
    """A morph target to write: ``name``, ``positions`` (V, 3) the target's mesh (metres; the
    delta to the base is taken when written) — or ``delta`` (V, 3) directly."""

    def __init__(self, name: str, positions: np.ndarray | None = None,
                 delta: np.ndarray | None = None) -> None:
        self.name = name
        self.positions = positions
        self.delta = delta


def add_mesh(b: GltfBuilder, base: np.ndarray, faces: np.ndarray,
             targets: Sequence[MorphTarget], *, skin_attributes: dict[str, int] | None = None,
             weights: Sequence[float] | None = None) -> int:
    """Add the mesh: base positions (V, 3) and normals, triangles (F, 3), one morph target
    per ``targets`` entry (POSITION and NORMAL deltas to the base, float32), names in
    ``mesh.extras.targetNames``; skin_attributes: JOINTS_n/WEIGHTS_n accessors. Returns the
    mesh index."""
    inc = vertex_face_matrix(faces, base.shape[0])
    base32 = f32(base)
    n0 = vertex_normals(base32, faces, inc)
    attrs = gl.Attributes(POSITION=b.accessor(base32, target=gl.ARRAY_BUFFER),
                          NORMAL=b.accessor(n0, target=gl.ARRAY_BUFFER))
    for name, acc in (skin_attributes or {}).items():
        setattr(attrs, name, acc)
    prim_targets = []
    for t in targets:
        if t.delta is not None:
            d = f32(t.delta)
            mesh = base32 + d
        else:
            assert t.positions is not None
            mesh = f32(t.positions)
            d = mesh - base32
        dn = vertex_normals(mesh, faces, inc) - n0
        prim_targets.append({"POSITION": b.accessor(f32(d), target=gl.ARRAY_BUFFER),
                             "NORMAL": b.accessor(f32(dn), target=gl.ARRAY_BUFFER)})
    material = b.add("materials", _material())
    prim = gl.Primitive(attributes=attrs, mode=gl.TRIANGLES, material=material,
                        indices=b.accessor(np.ascontiguousarray(faces, dtype=np.uint32).reshape(-1),
                                           target=gl.ELEMENT_ARRAY_BUFFER))
    mesh = gl.Mesh(name="character", primitives=[prim])
    if prim_targets:
        prim.targets = prim_targets
        mesh.weights = [float(w) for w in (weights or [0.0] * len(targets))]
        mesh.extras = {"targetNames": [t.name for t in targets]}
    return b.add("meshes", mesh)


def add_path_camera(b: GltfBuilder, path: CameraPath, times: np.ndarray, target: np.ndarray
                    ) -> tuple[int, list[gl.AnimationChannel], list[gl.AnimationSampler], dict]:
    """The camera path as one camera node, animated: its translation and rotation sampled at
    ``times`` (N,) (LINEAR; rotations kept in one hemisphere so slerp takes the short way).
    glTF cannot animate a field of view, so the camera's is the path's at the start; the
    returned info says how far it strays (``fov_range_deg``). Returns (node, channels,
    samplers — samplers index from 0, the caller offsets them —, info)."""
    states = [path.state(float(t)) for t in times]
    cams = [gltf_camera(s.camera(), "camera_path", target=s.target) for s in states]
    tr = np.array([c.translation for c in cams])
    rot = np.array([c.rotation for c in cams])
    for i in range(1, len(rot)):
        if rot[i] @ rot[i - 1] < 0:
            rot[i] = -rot[i]
    node = b.add("nodes", gl.Node(name="camera_path", camera=b.add("cameras", cams[0].camera),
                                  translation=[float(v) for v in tr[0]],
                                  rotation=[float(v) for v in rot[0] / np.linalg.norm(rot[0])]))
    inp = b.accessor(f32(times))
    samplers = [gl.AnimationSampler(input=inp, output=b.accessor(f32(tr)),
                                    interpolation=gl.ANIM_LINEAR),
                gl.AnimationSampler(input=inp, output=b.accessor(f32(_unit_rows(rot))),
                                    interpolation=gl.ANIM_LINEAR)]
    channels = [gl.AnimationChannel(sampler=0, target=gl.AnimationChannelTarget(
                    node=node, path="translation")),
                gl.AnimationChannel(sampler=1, target=gl.AnimationChannelTarget(
                    node=node, path="rotation"))]
    fovs = [s.fov_deg for s in states if s.fov_deg is not None]
    info = {"samples": int(len(times)),
            "fov_range_deg": [float(min(fovs)), float(max(fovs))] if fovs else None}
    return node, channels, samplers, info


def add_key_cameras(b: GltfBuilder, shot: Shot) -> list[int | None]:
    """One still camera node per shot key that has a recovered camera (``camera:<name>``);
    the node index per key (None for keys without a camera)."""
    out: list[int | None] = []
    for name, m in shot.keys:
        if m.camera is None:
            out.append(None)
            continue
        c = gltf_camera(m.camera, f"camera:{name}", target=m.pose.root)
        out.append(b.add("nodes", gl.Node(
            name=f"camera:{name}", camera=b.add("cameras", c.camera),
            translation=[float(v) for v in c.translation],
            rotation=[float(v) for v in c.rotation])))
    return out


def _unit_rows(q: np.ndarray) -> np.ndarray:
    q32 = f32(q)
    return q32 / np.linalg.norm(q32, axis=1, keepdims=True)
