"""The **rigged** export: the character with its skeleton, for live cameras.

- The skin: the lattice's bones blending as per-vertex joint weights (:mod:`vdanim.export.skin`:
  the barycentric sum of the cell corners' weights, the 4 — or 8, with ``JOINTS_1`` — largest
  kept), measured against vdanim's lattice-posed mesh at every pose the shot uses.
- The joints: one node per joint, rest TRS from the skeleton's rest frames; the inverse bind
  matrices are the rest world transforms inverted, so ``jointWorld · inverseBind`` is vdanim's
  ``Skeleton.bone_transforms`` (:mod:`vdanim.skinning`).
- The key offsets (:class:`~vdanim.rig.KeyDeformation`) as bind-space morph targets: a key's
  offsets ``o`` (L, 3) are in its bones' frames, which at the rest pose are the world, so its
  target is ``B · o`` (times the radial decay weights); skinning then carries it with the
  blended bone matrices, as vdanim carries it with the blended bone rotations.
- Animations: each key pose (``pose:<name>``, one keyframe), each IK segment (``ik<i>``: its
  PoseTrack's keys, LINEAR = slerp per joint as vdanim's), and the camera path
  (``camera_path``). The key viewpoints' recovered cameras are camera nodes.
- ``VDANIM_view_dependent`` (mode "layered"): the key poses as quaternions, which key uses
  which pose and morph, the spheres, the timeline's segments; the runtime blends the poses
  (hemisphere quaternion blend, as :class:`vdanim.blending.KeyLayers`) and sets the morph
  weights for the view of a live camera.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pygltflib as gl

from vdanim.camerapath import CameraPath
from vdanim.errors import InputError
from vdanim.export.baked import ExportReport
from vdanim.export.document import MorphTarget, add_key_cameras, add_mesh, add_path_camera, f32
from vdanim.export.extension import EXTENSION, common_fields, vec
from vdanim.export.gltf_buffers import GltfBuilder, quat_xyzw
from vdanim.export.shot import Shot, collect_shot, default_timeline, sample_times
from vdanim.export.skin import INFLUENCES, VertexSkin, skin_error, vertex_skin
from vdanim.pose import Pose
from vdanim.rig import KeyDeformation, Rig
from vdanim.rotations import matrix_to_quat, quat_multiply
from vdanim.sketch import ViewDependentModel
from vdanim.timeline import Timeline
from vdanim.viewsphere import ViewSphere

__all__ = ["export_rigged", "node_rotations", "rest_quaternions"]


def rest_quaternions(rig: Rig) -> np.ndarray:
    """(J, 4) (w, x, y, z) the rotations of the joints' rest transforms relative to their
    parents (the root's relative to the world)."""
    q = matrix_to_quat(rig.skeleton.rest_local[:, :3, :3])
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def node_rotations(rest_q: np.ndarray, pose: Pose) -> np.ndarray:
    """(J, 4) (w, x, y, z) the joint nodes' rotations at ``pose``: ``q_rest ⊗ q_pose``, as
    vdanim's forward kinematics ``rest_local · Rot(v)`` (:mod:`vdanim.kinematics`)."""
    q = quat_multiply(rest_q, pose.quaternions())
    return q / np.linalg.norm(q, axis=1, keepdims=True)


class _Poses:
    """Distinct poses by identity (then by value), each written once."""

    def __init__(self) -> None:
        self.poses: list[Pose] = []

    def index(self, p: Pose) -> int:
        for i, q in enumerate(self.poses):
            if q is p or (np.array_equal(q.root, p.root)
                          and np.array_equal(q.rotations, p.rotations)):
                return i
        self.poses.append(p)
        return len(self.poses) - 1


def _pose_animation(b: GltfBuilder, name: str, joint_nodes: list[int], rest_q: np.ndarray,
                    times: np.ndarray, poses: list[Pose]) -> int:
    """An animation of every joint's rotation and the root's translation through ``poses``
    at ``times`` (LINEAR: slerp, the short way, as vdanim's PoseTrack)."""
    q = np.stack([quat_xyzw(node_rotations(rest_q, p)) for p in poses])    # (N, J, 4)
    for i in range(1, len(q)):                                             # short way round
        flip = np.einsum("ji,ji->j", q[i], q[i - 1]) < 0
        q[i][flip] = -q[i][flip]
    inp = b.accessor(f32(times))
    samplers = [gl.AnimationSampler(input=inp, output=b.accessor(
        f32(np.stack([p.root for p in poses]))), interpolation=gl.ANIM_LINEAR)]
    channels = [gl.AnimationChannel(sampler=0, target=gl.AnimationChannelTarget(
        node=joint_nodes[0], path="translation"))]
    for j, node in enumerate(joint_nodes):
        qj = f32(q[:, j])
        qj /= np.linalg.norm(qj, axis=1, keepdims=True)
        samplers.append(gl.AnimationSampler(input=inp, output=b.accessor(qj),
                                            interpolation=gl.ANIM_LINEAR))
        channels.append(gl.AnimationChannel(sampler=len(samplers) - 1,
                                             target=gl.AnimationChannelTarget(node=node,
                                                                              path="rotation")))
    return b.add("animations", gl.Animation(name=name, channels=channels, samplers=samplers))


def _skeleton_nodes(b: GltfBuilder, rig: Rig, rest_q: np.ndarray) -> list[int]:
    sk = rig.skeleton
    first = len(b.gltf.nodes)
    nodes = []
    for j in range(sk.n_joints):
        q = quat_xyzw(rest_q[j])
        nodes.append(b.add("nodes", gl.Node(
            name=sk.names[j], translation=vec(sk.rest_local[j, :3, 3]),
            rotation=[float(v) for v in f32(q) / np.linalg.norm(f32(q))])))
    for j in range(1, sk.n_joints):
        parent = b.gltf.nodes[first + int(sk.parents[j])]
        parent.children = [*parent.children, first + j]
    return nodes


def _deformation_targets(rig: Rig, shot: Shot) -> tuple[list[MorphTarget], dict[int, int]]:
    """One bind-space morph target per distinct key deformation: ``w ∘ (B · o)``."""
    targets: list[MorphTarget] = []
    index: dict[int, int] = {}
    for name, m in shot.keys:
        d = m.deformation
        if d is None or id(d) in index:
            continue
        if not isinstance(d, KeyDeformation):
            raise InputError(f"key {name!r}: its deformation is a {type(d).__name__}, not a "
                             "KeyDeformation")
        d.check(rig.lattice, rig.n_vertices)
        delta = rig.binding.apply(np.asarray(d.offsets))
        if d.vertex_weights is not None:
            delta = delta * d.vertex_weights[:, None]
        index[id(d)] = len(targets)
        targets.append(MorphTarget(f"offsets:{name}", delta=delta))
    return targets, index


def export_rigged(rig: Rig, models: Mapping[str, ViewDependentModel], sphere: ViewSphere,
                  camera_path: CameraPath, timeline: Timeline | None, path: str | Path, *,
                  max_influences: int = 4, fps: float = 24.0) -> ExportReport:
    """Write the rigged form of a shot to ``path`` (``.glb``, or ``.gltf`` + ``.bin``).

    Arguments as :func:`vdanim.export.baked.export_baked`; the timeline is evaluated in
    "layered" mode (the runtime blends poses and offsets). max_influences: 4 (``JOINTS_0``)
    or 8 (``JOINTS_0`` and ``JOINTS_1``). fps: samples per second of the camera path's
    animation. The report's ``details["skin"]`` is what the skin costs against vdanim's
    lattice-posed mesh over every pose the file holds (mm).
    """
    t0 = time.perf_counter()
    if not isinstance(camera_path, CameraPath):
        raise InputError(f"camera_path must be a CameraPath, got {type(camera_path).__name__}")
    if max_influences not in INFLUENCES:
        raise InputError(f"max_influences must be 4 or 8, got {max_influences!r}")
    if timeline is None:
        tl = default_timeline(rig, models, sphere, camera_path, "layered")
    elif isinstance(timeline, Timeline):
        tl = timeline if timeline.mode == "layered" else timeline.with_mode("layered")
    else:
        raise InputError(f"timeline must be a Timeline or None, got {type(timeline).__name__}")
    if tl.blender.blend != "linear":
        raise InputError("the key deformations use the dual-quaternion lattice blend; glTF skins "
                         "blend linearly: build them with the linear blend to export a rig")
    shot = collect_shot(rig, models, sphere, tl)
    _refuse_bone_scales(shot)
    stretched = {name: _rigid(m.pose) for name, m in shot.keys if _is_stretched(m)}
    sk = rig.skeleton
    rest_q = rest_quaternions(rig)
    poses = _Poses()
    key_pose = [poses.index(stretched.get(name, m.pose)) for name, m in shot.keys]
    base_pose = [poses.index(p) for p in shot.bases]
    for seg in shot.plan:
        if seg.kind == "ik":
            assert seg.track is not None
            for k in seg.track.keys:
                poses.index(k.pose)
    skin = vertex_skin(rig, max_influences)
    err = skin_error(rig, skin, poses.poses)

    b = GltfBuilder()
    targets, morph_of = _deformation_targets(rig, shot)
    key_target: dict[str, int] = {}
    for name, m in shot.keys:
        if name in stretched:
            key_target[name] = len(targets)
            targets.append(_stretch_target(rig, tl, skin, name, m, stretched[name]))
    jt = np.uint8 if sk.n_joints <= 255 else np.uint16
    w32 = skin.float32_weights()
    attrs = {}
    for s in range(max_influences // 4):
        cols = slice(4 * s, 4 * s + 4)
        attrs[f"JOINTS_{s}"] = b.accessor(np.ascontiguousarray(skin.joints[:, cols], dtype=jt),
                                          target=gl.ARRAY_BUFFER)
        attrs[f"WEIGHTS_{s}"] = b.accessor(np.ascontiguousarray(w32[:, cols]),
                                           target=gl.ARRAY_BUFFER)
    mesh = add_mesh(b, rig.vertices, rig.faces, targets, skin_attributes=attrs)
    ibm = b.accessor(f32(np.linalg.inv(sk.rest_world)))
    mesh_node = b.add("nodes", gl.Node(name="character", mesh=mesh))
    joint_nodes = _skeleton_nodes(b, rig, rest_q)
    skin_i = b.add("skins", gl.Skin(name="vdanim", joints=joint_nodes, skeleton=joint_nodes[0],
                                    inverseBindMatrices=ibm))
    b.gltf.nodes[mesh_node].skin = skin_i
    for name, m in shot.keys:
        _pose_animation(b, f"pose:{name}", joint_nodes, rest_q, np.zeros(1),
                        [stretched.get(name, m.pose)])
    ik_anim: dict[int, int] = {}
    for i, seg in enumerate(shot.plan):
        if seg.kind == "ik":
            assert seg.track is not None
            ik_anim[i] = _pose_animation(b, f"ik{i}", joint_nodes, rest_q, seg.track.times,
                                         [k.pose for k in seg.track.keys])
    times = sample_times(tl.start, tl.end, fps)
    cam_node, channels, samplers, cam_info = add_path_camera(b, tl.camera, times, shot.origin)
    cam_anim = b.add("animations", gl.Animation(name="camera_path", channels=channels,
                                                samplers=samplers))
    key_cams = add_key_cameras(b, shot)
    b.add("scenes", gl.Scene(name="vdanim", nodes=[mesh_node, joint_nodes[0]]
                             + [n for n in key_cams if n is not None] + [cam_node]))
    key_morph = [key_target[name] if name in key_target
                 else None if m.deformation is None else morph_of[id(m.deformation)]
                 for name, m in shot.keys]
    ext = common_fields(shot, "rigged", "layered", mesh_node, key_morph, key_pose, key_cams,
                        [None] * len(shot.bases), base_pose)
    for i, seg in enumerate(shot.plan):
        if seg.kind != "ik":
            continue
        assert seg.track is not None
        fade = []
        for w, key in seg.fade_keys:
            if id(key) not in morph_of:
                raise InputError(f"IK segment {i} fades a key deformation that no key has")
            fade.append({"morph": morph_of[id(key)], "weight": float(w)})
        ext["segments"][i] = {
            "kind": "ik", "start": seg.start, "end": seg.end, "animation": ik_anim[i],
            "track": [{"time": float(k.time), "pose": poses.index(k.pose)}
                      for k in seg.track.keys],
            "fade": {"end": float(seg.fade_end), "morphs": fade}}
    ext["joints"] = joint_nodes
    ext["restRotations"] = vec(rest_q)
    ext["poses"] = [{"root": vec(p.root), "quats": vec(p.quaternions())} for p in poses.poses]
    ext["cameraPath"] = {"node": cam_node, "animation": cam_anim,
                         "fovRangeDeg": cam_info["fov_range_deg"]}
    ext["skin"] = {"maxInfluences": max_influences, **_camel(err.to_dict())}
    b.gltf.extensionsUsed = [EXTENSION]
    b.gltf.extensions = {EXTENSION: ext}
    files = b.write(path)
    details: dict[str, Any] = {"skin": err.to_dict(), "poses": len(poses.poses),
                               "max_dropped_weight": float(skin.dropped.max(initial=0.0)),
                               "camera_path": cam_info}
    return ExportReport("rigged", files, rig.n_vertices, len(targets), len(times),
                        time.perf_counter() - t0, details, [])


def _is_stretched(m: ViewDependentModel) -> bool:
    scales = [m.pose.scales, getattr(m.deformation, "bone_scales", None)]
    return any(x is not None and not np.allclose(x, 1.0) for x in scales)


def _rigid(p: Pose) -> Pose:
    """``p`` without its bone scales (its rotations and root)."""
    return Pose(p.root.copy(), p.rotations.copy())


def _refuse_bone_scales(shot: Shot) -> None:
    """Squash and stretch reaches the rigged form through the key meshes (a stretched key's
    morph target, :func:`_stretch_target`); a base pose, an IK track pose or a faded IK key
    that stretches bones has no such target, and is refused (the baked form holds its
    meshes as they are)."""
    def bad(x):
        return x is not None and not np.allclose(x, 1.0)

    where = [f"base {i}" for i, p in enumerate(shot.bases) if bad(p.scales)]
    for i, seg in enumerate(shot.plan):
        if seg.kind == "ik":
            assert seg.track is not None
            where += [f"IK segment {i}" for k in seg.track.keys if bad(k.pose.scales)][:1]
            where += [f"IK segment {i}'s fade" for _, key in seg.fade_keys
                      if bad(getattr(key, "bone_scales", None))][:1]
    if where:
        raise InputError(f"{where[0]} stretches bones (squash and stretch); the rigged form "
                         "carries stretch only in key models — export the baked form "
                         "(--form baked), which holds the stretched meshes")


def _stretch_target(rig: Rig, tl: Timeline, skin: VertexSkin, name: str,
                    m: ViewDependentModel, rigid: Pose) -> MorphTarget:
    """A stretched key's morph target ``key:<name>``: the bind-space mesh whose glTF skin
    (the file's weights) at the key's unstretched pose is vdanim's stretched key mesh — per
    vertex ``x = Mv⁻¹ · y`` with ``Mv = Σ ω_k M_k`` (skinning is affine in the vertex for
    fixed matrices), so at the key viewpoint the file shows the key model exactly (its
    offsets included); between keys the target's weight fades it linearly where vdanim blends
    the bone scales in log space (the difference is measured: docs/export.md)."""
    keys = [] if m.deformation is None else [(1.0, m.deformation)]
    y = tl.blender.mesh(m.pose, keys).astype(np.float64)
    M = rig.bone_transforms(rigid)
    w = skin.float32_weights().astype(np.float64)
    Mv = np.zeros((rig.n_vertices, 3, 4))
    for k in range(skin.max_influences):
        Mv += w[:, k, None, None] * M[skin.joints[:, k], :3, :]
    x = np.linalg.solve(Mv[:, :, :3], (y - Mv[:, :, 3])[:, :, None])[:, :, 0]
    return MorphTarget(f"key:{name}", delta=x - rig.vertices)


def _camel(d: dict[str, Any]) -> dict[str, Any]:
    names = {"max_mm": "maxErrorMm", "rms_mm": "rmsErrorMm",
             "unpruned_max_mm": "unprunedMaxErrorMm", "poses": "poses"}
    return {names[k]: v for k, v in d.items() if k in names}
