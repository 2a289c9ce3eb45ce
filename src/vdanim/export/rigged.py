"""The **rigged** export: the character with its skeleton, for live cameras.

- The skin: the lattice's bones blending as per-vertex joint weights (:mod:`vdanim.export.skin`:
  the barycentric sum of the cell corners' weights, the 4 — or 8, with ``JOINTS_1`` — largest
  kept), measured against vdanim's lattice-posed mesh at every pose the shot uses.
- The joints: one node per joint, rest TRS from the skeleton's rest frames; the inverse bind
  matrices are the rest world transforms inverted, so ``jointWorld · inverseBind`` is vdanim's
  ``Skeleton.bone_transforms`` (:mod:`vdanim.skinning`).
- Squash and stretch (:mod:`vdanim.export.stretch`): every pose carries its bone scales (a
  key's deformation scales multiplied in); when any pose or IK fade stretches, each joint
  gets a ``<joint>:stretch`` node and under it a ``<joint>:skin`` node (identities at rest)
  that hold the bone's stretch, and the vertices follow the ``:skin`` nodes (listed in the
  skin after the joints), so the skin's matrices are vdanim's stretched bone transforms.
- The key offsets (:class:`~vdanim.rig.KeyDeformation`) as bind-space morph targets: a key's
  offsets ``o`` (L, 3) are in its bones' frames, which at the rest pose are the world, so its
  target is ``B · o`` (times the radial decay weights); skinning then carries it with the
  blended bone matrices, as vdanim carries it with the blended bone rotations.
- Animations: each key pose (``pose:<name>``, one keyframe), each IK segment (``ik<i>``: its
  PoseTrack's keys, LINEAR = slerp per joint as vdanim's), and the camera path
  (``camera_path``). The key viewpoints' recovered cameras are camera nodes.
- ``VDANIM_view_dependent`` (mode "layered"): the key poses as quaternions and bone scales,
  which key uses which pose and morph, the spheres, the timeline's segments, the stretch
  terms; the runtime blends the poses (hemisphere quaternion blend, as
  :class:`vdanim.blending.KeyLayers`; the scales in log space) and sets the morph weights and
  the stretch nodes for the view of a live camera.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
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
from vdanim.export.skin import INFLUENCES, skin_error, vertex_skin
from vdanim.export.stretch import StretchTerms, stretch_terms, stretch_trs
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


def _same_pose(a: Pose, b: Pose) -> bool:
    return (np.array_equal(a.root, b.root) and np.array_equal(a.rotations, b.rotations)
            and np.array_equal(a.scale_factors, b.scale_factors))


class _Poses:
    """Distinct poses by identity (then by value, bone scales included), each written once."""

    def __init__(self) -> None:
        self.poses: list[Pose] = []

    def index(self, p: Pose) -> int:
        for i, q in enumerate(self.poses):
            if q is p or _same_pose(q, p):
                return i
        self.poses.append(p)
        return len(self.poses) - 1


def _key_pose(m: ViewDependentModel) -> Pose:
    """A key's pose as the file holds it: its bone scales times its deformation's
    (``KeyDeformation.bone_scales``) — vdanim blends the two with the same weights, in log
    space, so their product blends as they do."""
    d = m.deformation
    return d.stretched(m.pose) if isinstance(d, KeyDeformation) else m.pose


@dataclass
class _Nodes:
    """The skeleton's nodes: ``joints`` (J), and for a file with squash and stretch each
    joint's ``stretch`` and ``skin`` nodes (:mod:`vdanim.export.stretch`), else None."""

    joints: list[int]
    rest_t: np.ndarray
    stretch: list[int] | None = None
    skin: list[int] | None = None

    @property
    def skin_joints(self) -> list[int]:
        return self.joints + (self.skin or [])


class _Accessors:
    """Animation accessors, each distinct array written once (identity stretches repeat)."""

    def __init__(self, b: GltfBuilder) -> None:
        self.b = b
        self.seen: dict[tuple[tuple[int, ...], bytes], int] = {}

    def __call__(self, a: np.ndarray) -> int:
        a = f32(a)
        key = (a.shape, a.tobytes())
        if key not in self.seen:
            self.seen[key] = self.b.accessor(a)
        return self.seen[key]


def _short_way(q: np.ndarray) -> np.ndarray:
    """(N, J, 4) quaternion keyframes flipped so that each is within 90° of the one before
    (LINEAR animation = slerp the short way, as vdanim's PoseTrack), float32, unit."""
    q = q.copy()
    for i in range(1, len(q)):
        flip = np.einsum("ji,ji->j", q[i], q[i - 1]) < 0
        q[i][flip] = -q[i][flip]
    q = f32(q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _pose_animation(acc: _Accessors, name: str, nodes: _Nodes, rest_q: np.ndarray,
                    terms: StretchTerms, times: np.ndarray, poses: list[Pose]) -> int:
    """An animation of the skeleton through ``poses`` at ``times`` (LINEAR): every joint's
    rotation and the root's translation; with stretch nodes also every joint's translation
    (its rest offset times its bone scale) and the stretch and skin nodes' rotations and
    scales, so a plain viewer shows each key pose as vdanim does (between keyframes glTF
    interpolates these linearly, vdanim in log space: only the runtimes blend exactly)."""
    inp = acc(times)
    samplers: list[gl.AnimationSampler] = []
    channels: list[gl.AnimationChannel] = []

    def channel(node: int, path: str, values: np.ndarray) -> None:
        samplers.append(gl.AnimationSampler(input=inp, output=acc(values),
                                            interpolation=gl.ANIM_LINEAR))
        channels.append(gl.AnimationChannel(sampler=len(samplers) - 1,
                                            target=gl.AnimationChannelTarget(node=node,
                                                                             path=path)))

    J = len(nodes.joints)
    channel(nodes.joints[0], "translation", np.stack([p.root for p in poses]))
    if nodes.stretch is not None:
        t = np.stack([p.scale_factors[:, None] * nodes.rest_t for p in poses])   # (N, J, 3)
        for j in range(1, J):
            channel(nodes.joints[j], "translation", t[:, j])
    q = _short_way(np.stack([quat_xyzw(node_rotations(rest_q, p)) for p in poses]))
    for j, node in enumerate(nodes.joints):
        channel(node, "rotation", q[:, j])
    if nodes.stretch is not None and nodes.skin is not None:
        trs = [stretch_trs(terms.linear(p.scales)) for p in poses]
        qu = _short_way(np.stack([quat_xyzw(x[0]) for x in trs]))
        sig = np.stack([x[1] for x in trs])
        qv = _short_way(np.stack([quat_xyzw(x[2]) for x in trs]))
        for j in range(J):
            channel(nodes.stretch[j], "rotation", qu[:, j])
            channel(nodes.stretch[j], "scale", sig[:, j])
            channel(nodes.skin[j], "rotation", qv[:, j])
    return acc.b.add("animations", gl.Animation(name=name, channels=channels,
                                                samplers=samplers))


def _skeleton_nodes(b: GltfBuilder, rig: Rig, rest_q: np.ndarray, stretched: bool) -> _Nodes:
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
    out = _Nodes(nodes, sk.rest_local[:, :3, 3].copy())
    if stretched:     # identities at rest: <joint>:stretch under each joint, <joint>:skin below
        out.skin = [b.add("nodes", gl.Node(name=f"{n}:skin")) for n in sk.names]
        out.stretch = [b.add("nodes", gl.Node(name=f"{n}:stretch", children=[s]))
                       for n, s in zip(sk.names, out.skin, strict=True)]
        for j, s in zip(nodes, out.stretch, strict=True):
            b.gltf.nodes[j].children = [*b.gltf.nodes[j].children, s]
    return out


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
    sk = rig.skeleton
    J = sk.n_joints
    rest_q = rest_quaternions(rig)
    poses = _Poses()
    key_pose = [poses.index(_key_pose(m)) for _, m in shot.keys]
    base_pose = [poses.index(p) for p in shot.bases]
    fade_scales: dict[int, np.ndarray] = {}
    for i, seg in enumerate(shot.plan):
        if seg.kind == "ik":
            assert seg.track is not None
            for k in seg.track.keys:
                poses.index(k.pose)
            logs = sum((w * np.log(key.bone_scales) for w, key in seg.fade_keys
                        if getattr(key, "bone_scales", None) is not None), np.zeros(J))
            if np.any(logs != 0):
                fade_scales[i] = np.exp(logs)
    stretched = bool(fade_scales) or any(p.is_stretched for p in poses.poses)
    terms = stretch_terms(sk)
    skin = vertex_skin(rig, max_influences)
    err = skin_error(rig, skin, poses.poses)

    b = GltfBuilder()
    targets, morph_of = _deformation_targets(rig, shot)
    n_skin = 2 * J if stretched else J
    jt = np.uint8 if n_skin <= 255 else np.uint16
    # with stretch nodes the vertices follow the <joint>:skin nodes, listed after the joints
    vj = skin.joints + np.where(skin.weights > 0, J, 0) if stretched else skin.joints
    w32 = skin.float32_weights()
    attrs = {}
    for s in range(max_influences // 4):
        cols = slice(4 * s, 4 * s + 4)
        attrs[f"JOINTS_{s}"] = b.accessor(np.ascontiguousarray(vj[:, cols], dtype=jt),
                                          target=gl.ARRAY_BUFFER)
        attrs[f"WEIGHTS_{s}"] = b.accessor(np.ascontiguousarray(w32[:, cols]),
                                           target=gl.ARRAY_BUFFER)
    mesh = add_mesh(b, rig.vertices, rig.faces, targets, skin_attributes=attrs)
    inv_rest = np.linalg.inv(sk.rest_world)
    ibm = b.accessor(f32(np.concatenate([inv_rest] * (n_skin // J))))
    mesh_node = b.add("nodes", gl.Node(name="character", mesh=mesh))
    nodes = _skeleton_nodes(b, rig, rest_q, stretched)
    skin_i = b.add("skins", gl.Skin(name="vdanim", joints=nodes.skin_joints,
                                    skeleton=nodes.joints[0], inverseBindMatrices=ibm))
    b.gltf.nodes[mesh_node].skin = skin_i
    acc = _Accessors(b)
    for k, (name, _) in enumerate(shot.keys):
        _pose_animation(acc, f"pose:{name}", nodes, rest_q, terms, np.zeros(1),
                        [poses.poses[key_pose[k]]])
    ik_anim: dict[int, int] = {}
    for i, seg in enumerate(shot.plan):
        if seg.kind == "ik":
            assert seg.track is not None
            ik_anim[i] = _pose_animation(acc, f"ik{i}", nodes, rest_q, terms, seg.track.times,
                                         [k.pose for k in seg.track.keys])
    times = sample_times(tl.start, tl.end, fps)
    cam_node, channels, samplers, cam_info = add_path_camera(b, tl.camera, times, shot.origin)
    cam_anim = b.add("animations", gl.Animation(name="camera_path", channels=channels,
                                                samplers=samplers))
    key_cams = add_key_cameras(b, shot)
    b.add("scenes", gl.Scene(name="vdanim", nodes=[mesh_node, nodes.joints[0]]
                             + [n for n in key_cams if n is not None] + [cam_node]))
    key_morph = [None if m.deformation is None else morph_of[id(m.deformation)]
                 for _, m in shot.keys]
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
        fades: dict[str, Any] = {"end": float(seg.fade_end), "morphs": fade}
        if i in fade_scales:
            fades["scales"] = vec(fade_scales[i])
        ext["segments"][i] = {
            "kind": "ik", "start": seg.start, "end": seg.end, "animation": ik_anim[i],
            "track": [{"time": float(k.time), "pose": poses.index(k.pose)}
                      for k in seg.track.keys],
            "fade": fades}
    ext["joints"] = nodes.joints
    ext["restRotations"] = vec(rest_q)
    ext["poses"] = [{"root": vec(p.root), "quats": vec(p.quaternions()),
                     **({"scales": vec(p.scales)} if p.is_stretched else {})}
                    for p in poses.poses]
    if stretched:
        assert nodes.stretch is not None and nodes.skin is not None
        ext["stretch"] = {"nodes": [[a, c] for a, c in zip(nodes.stretch, nodes.skin,
                                                             strict=True)],
                          "terms": terms.to_list()}
    ext["cameraPath"] = {"node": cam_node, "animation": cam_anim,
                         "fovRangeDeg": cam_info["fov_range_deg"]}
    ext["skin"] = {"maxInfluences": max_influences, **_camel(err.to_dict())}
    b.gltf.extensionsUsed = [EXTENSION]
    b.gltf.extensions = {EXTENSION: ext}
    files = b.write(path)
    details: dict[str, Any] = {"skin": err.to_dict(), "poses": len(poses.poses),
                               "max_dropped_weight": float(skin.dropped.max(initial=0.0)),
                               "camera_path": cam_info, "stretch": stretched}
    return ExportReport("rigged", files, rig.n_vertices, len(targets), len(times),
                        time.perf_counter() - t0, details, [])


def _camel(d: dict[str, Any]) -> dict[str, Any]:
    names = {"max_mm": "maxErrorMm", "rms_mm": "rmsErrorMm",
             "unpruned_max_mm": "unprunedMaxErrorMm", "poses": "poses"}
    return {names[k]: v for k, v in d.items() if k in names}
