"""The **baked** export: a glTF 2.0 file any viewer plays as vdanim renders it (vertex mode).

One mesh, not skinned: its base is the posed mesh model at the rest pose; its morph targets
are the key models (each key's posed, deformed mesh minus the base: POSITION and NORMAL
deltas, names in ``mesh.extras.targetNames``), the base poses of spheres whose base is not the
rest pose, and — for IK segments, whose mesh follows the skeleton and not the view — one
target per sampled frame. The project's camera path is an animated camera node, and the
weights of every target along it a ``weights`` animation channel sampled at ``fps``: at every
sample the file's mesh, ``base + Σ wᵢ targetᵢ``, is vdanim's frame (paper Eq. 5, time-blended
across animated view-dependent models), to float32 rounding; between samples a viewer
interpolates linearly. ``VDANIM_view_dependent`` carries the view-sphere data too, so the
runtime (``web/vdanim-three``) can also drive the targets from a live camera.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pygltflib as gl

from vdanim.camerapath import CameraPath
from vdanim.errors import InputError
from vdanim.export.document import MorphTarget, add_key_cameras, add_mesh, add_path_camera, f32
from vdanim.export.extension import EXTENSION, common_fields, vec
from vdanim.export.gltf_buffers import GltfBuilder
from vdanim.export.shot import collect_shot, default_timeline, sample_times
from vdanim.pose import Pose
from vdanim.rig import Rig
from vdanim.sketch import ViewDependentModel
from vdanim.timeline import Timeline
from vdanim.viewsphere import ViewSphere

__all__ = ["export_baked", "ExportReport", "DEFAULT_FPS"]

#: samples per second of the baked animation when none is given
DEFAULT_FPS = 24.0


@dataclass
class ExportReport:
    """What an export wrote: ``files``, the ``form``, sizes and counts, timings (seconds) and
    measured errors (``details``), and ``warnings``."""

    form: str
    files: list[Path]
    vertices: int
    morph_targets: int
    samples: int
    seconds: float
    details: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def bytes(self) -> int:
        return sum(p.stat().st_size for p in self.files)

    def to_dict(self) -> dict[str, Any]:
        return {"form": self.form, "files": [str(p) for p in self.files], "bytes": self.bytes,
                "vertices": self.vertices, "morph_targets": self.morph_targets,
                "samples": self.samples, "seconds": self.seconds, **self.details,
                "warnings": list(self.warnings)}


def _key_mesh(tl: Timeline, m: ViewDependentModel) -> np.ndarray:
    keys = [] if m.deformation is None else [(1.0, m.deformation)]
    return tl.blender.mesh(m.pose, keys)


def export_baked(rig: Rig, models: Mapping[str, ViewDependentModel], sphere: ViewSphere,
                 camera_path: CameraPath, timeline: Timeline | None, path: str | Path, *,
                 fps: float = DEFAULT_FPS, verify: bool = True) -> ExportReport:
    """Write the baked form of a shot to ``path`` (``.glb``, or ``.gltf`` + ``.bin``).

    rig: the character's rig. models: {name: ViewDependentModel} (the project's key models,
    in order). sphere: the view sphere over them. camera_path: the shot's camera. timeline:
    the shot (None: one view-dependent segment with every model over the whole path); it is
    evaluated in "vertex" mode whatever its own mode. fps: samples per second (> 0) of the
    animation. verify: measure, at every sample, how far the file's float32 mesh lands from
    vdanim's frame (``details["max_error_mm"]``).
    """
    t0 = time.perf_counter()
    if not isinstance(camera_path, CameraPath):
        raise InputError(f"camera_path must be a CameraPath, got {type(camera_path).__name__}")
    if timeline is None:
        tl = default_timeline(rig, models, sphere, camera_path, "vertex")
    elif isinstance(timeline, Timeline):
        tl = timeline if timeline.mode == "vertex" else timeline.with_mode("vertex")
    else:
        raise InputError(f"timeline must be a Timeline or None, got {type(timeline).__name__}")
    shot = collect_shot(rig, models, sphere, tl)
    times = sample_times(tl.start, tl.end, fps)
    rest = Pose.rest(rig.skeleton)
    base = tl.blender.mesh(rest)
    targets: list[MorphTarget] = []
    key_morph: list[int | None] = []
    for name, m in shot.keys:
        key_morph.append(len(targets))
        targets.append(MorphTarget(f"key:{name}", _key_mesh(tl, m)))
    base_morph: list[int | None] = []
    for b, p in enumerate(shot.bases):
        if np.array_equal(p.root, rest.root) and np.array_equal(p.rotations, rest.rotations):
            base_morph.append(None)
        else:
            base_morph.append(len(targets))
            targets.append(MorphTarget(f"base:{b}", tl.blender.mesh(p)))
    rows: list[dict[int, float]] = []
    ik_frames: dict[int, dict[str, list[Any]]] = {}
    for t in times:
        t = float(t)
        d = tl.camera.viewpoint(t)
        kw = shot.key_weights(t, d)
        if kw is None:                             # an IK segment: bake the frame
            seg = tl.segment_at(t)
            frames = ik_frames.setdefault(seg, {"times": [], "morphs": []})
            frames["times"].append(t)
            frames["morphs"].append(len(targets))
            rows.append({len(targets): 1.0})
            targets.append(MorphTarget(f"ik{seg}:{t:.4f}", tl.frame(t).vertices.copy()))
            continue
        row = {key_morph[k]: w for k, w in kw[0].items() if w != 0.0}
        for b, w in kw[1].items():
            if base_morph[b] is not None:
                row[base_morph[b]] = row.get(base_morph[b], 0.0) + w
        rows.append({int(k): float(v) for k, v in row.items()})
    T = len(targets)
    W = np.zeros((len(times), T))
    for i, row in enumerate(rows):
        for k, w in row.items():
            W[i, k] = w

    b = GltfBuilder()
    mesh = add_mesh(b, base, rig.faces, targets, weights=W[0].tolist() if T else None)
    mesh_node = b.add("nodes", gl.Node(name="character", mesh=mesh))
    cam_node, channels, samplers, cam_info = add_path_camera(b, tl.camera, times, shot.origin)
    if T:
        samplers.append(gl.AnimationSampler(input=samplers[0].input,
                                            output=b.accessor(f32(W.reshape(-1))),
                                            interpolation=gl.ANIM_LINEAR))
        channels.append(gl.AnimationChannel(
            sampler=len(samplers) - 1,
            target=gl.AnimationChannelTarget(node=mesh_node, path="weights")))
    anim = b.add("animations", gl.Animation(name="shot", channels=channels, samplers=samplers))
    key_cams = add_key_cameras(b, shot)
    nodes = [mesh_node, cam_node] + [n for n in key_cams if n is not None]
    b.add("scenes", gl.Scene(name="vdanim", nodes=nodes))
    ext = common_fields(shot, "baked", "vertex", mesh_node, key_morph, [None] * len(shot.keys),
                        key_cams, base_morph, [None] * len(shot.bases))
    for i, seg in enumerate(shot.plan):
        if seg.kind == "ik":
            fr = ik_frames.get(i, {"times": [], "morphs": []})
            ext["segments"][i] = {"kind": "ik", "start": seg.start, "end": seg.end,
                                  "frames": {"times": vec(fr["times"]), "morphs": fr["morphs"]}}
    ext["cameraPath"] = {"node": cam_node, "animation": anim,
                         "fovRangeDeg": cam_info["fov_range_deg"]}
    b.gltf.extensionsUsed = [EXTENSION]
    b.gltf.extensions = {EXTENSION: ext}
    warnings = []
    fr = cam_info["fov_range_deg"]
    if fr is not None and fr[1] - fr[0] > 1e-6:
        warnings.append(f"the camera path's field of view varies ({fr[0]:.3g}–{fr[1]:.3g}°); "
                        "glTF cannot animate it, so the file keeps the first")
    details: dict[str, Any] = {"fps": float(fps), "animation_seconds": float(tl.end - tl.start),
                               "camera_path": cam_info}
    if verify:
        details["max_error_mm"] = _verify(tl, times, base, targets, W)
    files = b.write(path)
    return ExportReport("baked", files, rig.n_vertices, T, len(times),
                        time.perf_counter() - t0, details, warnings)


def _verify(tl: Timeline, times: np.ndarray, base: np.ndarray, targets: list[MorphTarget],
            W: np.ndarray) -> float:
    """The largest distance (mm) over every sample between the file's mesh (float32 base and
    deltas, float32 weights) and vdanim's frame."""
    base32 = f32(base)
    deltas = [f32(t.positions) - base32 if t.delta is None else f32(t.delta) for t in targets]
    W32 = f32(W)
    worst = 0.0
    for i, t in enumerate(times):
        mesh = base32.astype(np.float64)
        for k in np.flatnonzero(W32[i]):
            mesh += float(W32[i, k]) * deltas[k]
        err = np.linalg.norm(mesh - tl.frame(float(t)).vertices, axis=1).max(initial=0.0)
        worst = max(worst, float(err) * 1000.0)
    return worst
