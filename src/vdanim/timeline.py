"""The view-dependent animation (VDA) timeline (paper §5): normal (IK) and view-dependent
segments one after the other, under one camera path, with transitions that do not jump.

Segments cover consecutive time intervals ``[start, end]``; a time on a boundary belongs to
the later segment (both give the same mesh there).

- :class:`IKSegment` — a :class:`~vdanim.animation.PoseTrack` (per-joint slerp, Shoemake 1985);
  the mesh is the posed mesh model, which does not respond to the view.
- :class:`ViewDependentSegment` — *animated view-dependent models* (Rademacher 1999): a view
  sphere per keyframe ``(time, models)``; at time t the spheres of the two keyframes around t
  are each evaluated at the current view and the results interpolated in time (held before
  the first keyframe and after the last). One keyframe is a static view-dependent model.

Transitions (paper §5):

- **IK → view-dependent**: the last IK pose becomes a key deformation of the following
  segment's first sphere, at the viewpoint of the camera at the boundary (or, given
  ``entry_sketch``, of the camera recovered from it, which must then agree with the camera
  path there). At the boundary the view is exactly on that key, so the mesh is the IK pose's.
  It is also the segment's default *base* pose, which fills directions no key covers.
- **view-dependent → IK**: the view-dependent result at the boundary becomes the first IK key:
  its blended pose is keyed at the boundary, and what the pose does not explain (the blended
  offsets in "layered" mode, the mesh difference in "vertex" mode) fades out linearly until
  the track's next key (or over ``fade`` seconds), and at the latest by the segment's end.

The view direction of a frame is the camera path's viewpoint (unit vector from its target to
its eye); aim the path at the character's root. Everything is precomputed when the timeline is
built (hulls, lattice binding, key meshes); :meth:`Timeline.frame` only blends.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vdanim.animation import PoseKey, PoseTrack
from vdanim.blending import MeshBlender, _check_dtype, blend_vertices
from vdanim.camera import Camera
from vdanim.camerapath import CameraPath
from vdanim.character import Character
from vdanim.errors import DegenerateInputError, InputError, as_real
from vdanim.pose import Pose, interpolate_poses
from vdanim.rig import Rig
from vdanim.sketch import Sketch, ViewDependentModel, model_from_pose
from vdanim.stages import camera_stage
from vdanim.viewsphere import MIN_SEPARATION_DEG, ViewSphere, lattice_blend

__all__ = ["IKSegment", "ViewDependentSegment", "Timeline", "Frame", "Blend", "SegmentPlan",
           "MODES"]

MODES = ("vertex", "layered")
#: the camera recovered from an entry sketch must agree with the path this well (radians)
_VIEW_MATCH = 1e-6


@dataclass
class IKSegment:
    """Normal animation over [start, end]: the poses of ``track`` (absolute times)."""

    start: float
    end: float
    track: PoseTrack


@dataclass
class ViewDependentSegment:
    """View-dependent animation over [start, end].

    keyframes: [(time, [ViewDependentModel, …]), …] — one view sphere per keyframe of the
    character's motion (absolute times); a single keyframe is a static view-dependent model.
    sharpness: the sharpening α for every sphere, and sharpening its rule ("angular" or
    "power", see :class:`~vdanim.viewsphere.ViewSphere`). base: the pose that directions no key
    covers fall back to (default: the previous IK segment's last pose, else the rest pose).
    entry_sketch: a sketch of the previous IK segment's last pose: its recovered camera gives
    the transition key's viewpoint.
    """

    start: float
    end: float
    keyframes: Sequence[tuple[float, Sequence[ViewDependentModel]]]
    sharpness: float = 1.0
    base: Pose | None = None
    entry_sketch: Sketch | None = None
    min_separation_deg: float = MIN_SEPARATION_DEG
    sharpening: str = "angular"


@dataclass(frozen=True)
class Frame:
    """One frame: time (s), camera, vertices (V, 3) (the posed, deformed mesh), the view
    direction (3,), the index of its segment and that segment's kind ("ik" or
    "view_dependent")."""

    time: float
    camera: Camera
    vertices: np.ndarray = field(repr=False)
    viewpoint: np.ndarray
    segment: int
    kind: str


@dataclass(frozen=True)
class Blend:
    """What the mesh at ``time`` is made of (:meth:`Timeline.blend`).

    keys: ((keyframe, key, weight), …) — in a view-dependent segment, the weight of key
    ``key`` of keyframe ``keyframe`` (indices into the segment's keyframes sorted by time and
    into that keyframe's models as given; key −1 is the transition key, the previous IK
    segment's last pose); weights > 0 only, largest first. base: the weight of the base pose
    (directions no key covers). ik: 1 in an IK segment (its track's pose), else 0. fade: in
    an IK segment after a view-dependent one, how much of the view-dependent leftover is
    still added (1 at the boundary, 0 once faded). The weights sum to 1 (keys + base + ik).
    """

    time: float
    segment: int
    kind: str
    keys: tuple[tuple[int, int, float], ...]
    base: float = 0.0
    ik: float = 0.0
    fade: float = 0.0


@dataclass(frozen=True)
class SegmentPlan:
    """What a built timeline evaluates in one segment (:meth:`Timeline.plan`; the exporter
    writes it out). kind: "ik" or "view_dependent"; start, end: seconds.

    View-dependent: ``spheres`` one :class:`ViewSphere` per keyframe (the transition key of a
    preceding IK segment included, as key 0 of the first), ``times`` (n,) their times.
    IK: ``track`` the :class:`PoseTrack` (with the transition key of a preceding
    view-dependent segment), and the leftover deformation that fades out by ``fade_end``
    (seconds, linearly from 1 at ``start``): ``fade_keys`` [(weight, KeyDeformation), …]
    ("layered" mode) or ``fade_mesh`` (V, 3) ("vertex" mode); none when nothing fades.
    """

    kind: str
    start: float
    end: float
    spheres: tuple[ViewSphere, ...] = ()
    times: np.ndarray | None = field(default=None, repr=False)
    track: PoseTrack | None = None
    fade_end: float = 0.0
    fade_keys: tuple[tuple[float, Any], ...] = ()
    fade_mesh: np.ndarray | None = field(default=None, repr=False)


class _IK:
    def __init__(self, seg: IKSegment) -> None:
        self.seg = seg
        self.track = seg.track
        self.fade_keys: list[tuple[float, Any]] = []   # layered leftovers: (weight, key)
        self.fade_mesh: np.ndarray | None = None       # vertex leftovers (V, 3)
        self.fade_end = seg.start

    def fade(self, t: float) -> float:
        if self.fade_end <= self.seg.start:
            return 0.0
        return float(np.clip(1.0 - (t - self.seg.start) / (self.fade_end - self.seg.start),
                             0.0, 1.0))


class _VD:
    def __init__(self, seg: ViewDependentSegment, spheres: list[ViewSphere],
                 times: np.ndarray) -> None:
        self.seg = seg
        self.spheres = spheres
        self.times = times
        self.entry = False   # the first sphere's key 0 is the transition key (IK → VD)

    def around(self, t: float) -> tuple[int, int, float]:
        n = len(self.times)
        if n == 1 or t <= self.times[0]:
            return 0, 0, 0.0
        if t >= self.times[-1]:
            return n - 1, n - 1, 0.0
        i = int(np.searchsorted(self.times, t, side="right") - 1)
        return i, i + 1, float((t - self.times[i]) / (self.times[i + 1] - self.times[i]))


class Timeline:
    """Segments (consecutive, ≥ 1) under one camera path.

    character: the :class:`~vdanim.character.Character`. camera: a
    :class:`~vdanim.camerapath.CameraPath`. mode: "vertex" (paper Eq. 5) or "layered" (see
    :mod:`vdanim.blending`). dtype: float64 or float32 meshes. fade: seconds (> 0) over which a
    view-dependent → IK transition's leftover deformation fades (default: until the IK
    track's next key); it is gone by the IK segment's end whatever the value.

    Two IK segments or two view-dependent segments in a row have no transition rule: the
    mesh must already agree on both sides of their boundary (to 1e-9 of the character's
    size), else :class:`DegenerateInputError` (merge them, or put the other kind between).
    """

    def __init__(self, character: Rig | Character,
                 segments: Sequence[IKSegment | ViewDependentSegment], camera: CameraPath, *,
                 mode: str = "vertex", dtype: Any = np.float64,
                 fade: float | None = None) -> None:
        if not isinstance(mode, str) or mode not in MODES:
            raise InputError(f"unknown blend mode {mode!r}; use 'vertex' or 'layered'")
        if not isinstance(character, Rig | Character):
            raise InputError(f"character must be a Rig or a Character, got "
                             f"{type(character).__name__}")
        rig = Rig.of(character)
        character = rig.character
        if isinstance(segments, str | bytes) or not isinstance(segments, Iterable):
            raise InputError(f"segments must be a sequence of IKSegment / ViewDependentSegment, "
                             f"got {type(segments).__name__}")
        segments = list(segments)
        if not segments:
            raise InputError("a Timeline needs at least one segment")
        if not isinstance(camera, CameraPath):
            raise InputError(f"camera must be a CameraPath, got {type(camera).__name__}")
        for i, s in enumerate(segments):
            if not isinstance(s, IKSegment | ViewDependentSegment):
                raise InputError(f"segment {i} is a {type(s).__name__}, not a segment")
            start = _time(f"segment {i} start", s.start)
            end = _time(f"segment {i} end", s.end)
            if not end > start:
                raise InputError(f"segment {i} ends ({s.end}) before it starts ({s.start})")
            if i and abs(start - segments[i - 1].end) > 1e-9:
                raise InputError(f"segment {i} starts at {s.start} but segment {i - 1} ends at "
                                 f"{segments[i - 1].end}; segments must be consecutive, in "
                                 "order, without gaps or overlaps")
            if isinstance(s, IKSegment) and not isinstance(s.track, PoseTrack):
                raise InputError(f"segment {i}: an IKSegment needs a PoseTrack, got "
                                 f"{type(s.track).__name__}")
            if isinstance(s, IKSegment):
                s.track.keys[0].pose.check_matches(character.skeleton)
        if fade is not None:
            fade = _time("fade", fade)
            if not fade > 0:
                raise InputError(f"fade must be a positive number of seconds (or None), got "
                                 f"{fade}")
        self.character = character
        self.fade = fade
        #: the rig the mesh is carried by
        self.rig = rig
        self.camera = camera
        self.mode = mode
        self.dtype = _check_dtype(dtype)
        models = [m for i, s in enumerate(segments) if isinstance(s, ViewDependentSegment)
                  for _, ms in _keyframes(i, s)[1] for m in ms]
        self.blender = MeshBlender(rig, blend=lattice_blend(models) or "linear",
                                   dtype=self.dtype)
        self.segments = segments
        self.starts = np.array([float(s.start) for s in segments])
        self.start, self.end = float(segments[0].start), float(segments[-1].end)
        size = np.ptp(character.vertices, axis=0) if character.n_vertices else np.ones(3)
        self._jump_tol = 1e-9 * max(1.0, float(np.linalg.norm(size)))
        self._parts: list[_IK | _VD] = []
        for i, s in enumerate(segments):
            prev = self._parts[i - 1] if i else None
            if isinstance(s, IKSegment):
                part: _IK | _VD = self._build_ik(s, prev, fade)
            else:
                part = self._build_vd(i, s, prev)
            if prev is not None and type(prev) is type(part):
                self._check_no_jump(i, prev, part)
            self._parts.append(part)

    # -- building -----------------------------------------------------------------------------
    def _check_no_jump(self, i: int, prev: _IK | _VD, part: _IK | _VD) -> None:
        """Two segments of one kind in a row: the mesh must agree at their boundary."""
        T = float(self.segments[i].start)
        d = self.camera.viewpoint(T)
        left, right = self._part_mesh(prev, T, d, None), self._part_mesh(part, T, d, None)
        jump = float(np.abs(left - right).max()) if left.size else 0.0
        if jump > self._jump_tol:
            kind = "IK" if isinstance(part, _IK) else "view-dependent"
            how = ("key the same pose at that time in both tracks, or merge them into one "
                   "IKSegment" if isinstance(part, _IK) else
                   "merge them into one ViewDependentSegment with keyframes (animated "
                   "view-dependent models), or put an IK segment between them")
            raise DegenerateInputError(
                f"segments {i - 1} and {i} are both {kind} and the mesh jumps by {jump:.3g} m "
                f"at their boundary t={T}: there is no transition between two {kind} "
                f"segments; {how}")

    def _build_vd(self, i: int, seg: ViewDependentSegment, prev: _IK | _VD | None) -> _VD:
        times, kfs = _keyframes(i, seg)
        kfs = [(t, list(ms)) for t, ms in kfs]
        base = seg.base
        if base is not None and not isinstance(base, Pose):
            raise InputError(f"view-dependent segment {i}: base must be a Pose (or None), got "
                             f"{type(base).__name__}")
        if isinstance(prev, _IK) and times[0] < seg.start - 1e-12:
            raise InputError(
                f"view-dependent segment {i} follows an IK segment, so its first keyframe "
                f"(t={times[0]}) must not come before its start ({seg.start}): the last IK "
                "pose joins the first keyframe's sphere")
        if isinstance(prev, _IK):
            last = prev.track.pose(seg.start)
            path_vp = self.camera.viewpoint(seg.start)
            vp = path_vp
            cam = None
            if seg.entry_sketch is not None:
                cam = camera_stage(self.rig, seg.entry_sketch).value
                vp = cam.viewpoint(last.root)
                ang = float(np.arccos(np.clip(vp @ path_vp, -1.0, 1.0)))
                if ang > _VIEW_MATCH:
                    raise DegenerateInputError(
                        f"at t={seg.start} the camera path looks from {np.round(path_vp, 4)} "
                        f"but the entry sketch's camera from {np.round(vp, 4)} "
                        f"({np.degrees(ang):.3g}° apart): key the path to the recovered camera "
                        "(path.with_key(CameraKey.from_camera(t, camera, root)))")
            kfs[0][1].insert(0, model_from_pose(last, vp, camera=cam))
            if base is None:
                base = last
        spheres = []
        for t, ms in kfs:
            try:
                sph = ViewSphere(ms, seg.sharpness, sharpening=seg.sharpening,
                                 character=self.rig, base=base, dtype=self.dtype,
                                 blender=self.blender, min_separation_deg=seg.min_separation_deg)
            except DegenerateInputError as exc:
                extra = (" (key 0 is the previous IK segment's last pose, added as the "
                         "transition key at the camera's viewpoint)") if isinstance(prev, _IK) \
                    and t == kfs[0][0] else ""
                raise DegenerateInputError(
                    f"view-dependent segment {i}, keyframe t={t}: {exc}{extra}") from None
            if self.mode == "vertex":
                sph.vertex_blender()
            else:
                sph.layered_blender()
            spheres.append(sph)
        part = _VD(seg, spheres, times)
        part.entry = isinstance(prev, _IK)
        return part

    def _build_ik(self, seg: IKSegment, prev: _IK | _VD | None, fade: float | None) -> _IK:
        part = _IK(seg)
        if isinstance(prev, _VD):
            T = seg.start
            d = self.camera.viewpoint(T)
            pose, keys = self._vd_state(prev, T, d)
            track = seg.track.with_key(PoseKey(T, pose))
            part.track = track
            later = track.times[track.times > T + 1e-12]
            end = T + fade if fade is not None else (float(later[0]) if later.size else seg.end)
            # gone by the segment's end, so a following view-dependent segment's transition
            # key (the plain IK pose) meets it without a jump
            part.fade_end = min(end, float(seg.end))
            if self.mode == "layered":
                part.fade_keys = keys
            else:
                mesh = self._vd_mesh(prev, T, d, None)
                part.fade_mesh = mesh - self.blender.mesh(pose)
                self._fade_buf = np.empty_like(part.fade_mesh)
        return part

    # -- what was built ---------------------------------------------------------------------
    def plan(self) -> tuple[SegmentPlan, ...]:
        """One :class:`SegmentPlan` per segment: the spheres, tracks and fades the timeline
        evaluates (read-only views of what was precomputed; the exporter writes them)."""
        out = []
        for seg, part in zip(self.segments, self._parts, strict=True):
            if isinstance(part, _VD):
                out.append(SegmentPlan("view_dependent", float(seg.start), float(seg.end),
                                       tuple(part.spheres), part.times.copy()))
            else:
                fade_mesh = None if part.fade_mesh is None else part.fade_mesh.copy()
                out.append(SegmentPlan("ik", float(seg.start), float(seg.end), track=part.track,
                                       fade_end=float(part.fade_end),
                                       fade_keys=tuple(part.fade_keys), fade_mesh=fade_mesh))
        return tuple(out)

    def with_mode(self, mode: str) -> Timeline:
        """The same segments, camera path, dtype and fade, blended in ``mode``."""
        return Timeline(self.rig, self.segments, self.camera, mode=mode, dtype=self.dtype,
                        fade=self.fade)

    # -- evaluating ----------------------------------------------------------------------------
    def _sphere_state(self, sph: ViewSphere, d: np.ndarray
                      ) -> tuple[Pose, list[tuple[float, Any]]]:
        idx, w = sph.weights(d)
        rest = max(0.0, 1.0 - float(w.sum()))
        return sph.layered_blender().state(idx, w, rest)

    def _vd_state(self, part: _VD, t: float, d: np.ndarray
                  ) -> tuple[Pose, list[tuple[float, Any]]]:
        """Layered result: the blended pose and weighted key deformations at time t, view d."""
        i, j, s = part.around(t)
        p0, k0 = self._sphere_state(part.spheres[i], d)
        if s == 0.0:
            return p0, k0
        p1, k1 = self._sphere_state(part.spheres[j], d)
        return (interpolate_poses(p0, p1, s),
                [((1 - s) * w, k) for w, k in k0] + [(s * w, k) for w, k in k1])

    def _vd_mesh(self, part: _VD, t: float, d: np.ndarray, out: np.ndarray | None
                 ) -> np.ndarray:
        if self.mode == "layered":
            pose, keys = self._vd_state(part, t, d)
            return self.blender.mesh(pose, keys, out=out)
        i, j, s = part.around(t)
        meshes, ws = [], []
        for k, f in ((i, 1.0 - s), (j, s)):
            if f == 0.0:
                continue
            sph = part.spheres[k]
            km = sph.vertex_blender()
            idx, w = sph.weights(d)
            for a, b in zip(idx, w, strict=True):
                if b != 0:
                    meshes.append(km.meshes[int(a)])
                    ws.append(f * float(b))
            rest = 1.0 - float(w.sum())
            if rest > 1e-15:
                meshes.append(km.base)
                ws.append(f * rest)
        if out is None:
            out = np.empty((self.blender.n_vertices, 3), dtype=self.dtype)
        return blend_vertices(meshes, ws, out)

    def segment_at(self, t: float) -> int:
        """Index of the segment holding t (a boundary belongs to the later segment)."""
        return int(np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0,
                           len(self.segments) - 1))

    def _part_mesh(self, part: _IK | _VD, t: float, d: np.ndarray, out: np.ndarray | None
                   ) -> np.ndarray:
        """The mesh of one segment's part at time t and view d."""
        if isinstance(part, _VD):
            return self._vd_mesh(part, t, d, out)
        pose = part.track.pose(t)
        c = part.fade(t)
        keys = [(c * w, key) for w, key in part.fade_keys] if c > 0 else []
        mesh = self.blender.mesh(pose, keys, out=out)
        if part.fade_mesh is not None and c > 0:
            blend_vertices([part.fade_mesh], [c], self._fade_buf)
            mesh += self._fade_buf
        return mesh

    def _locate(self, t: float) -> tuple[float, int, Any]:
        """``t`` checked and clamped into [start, end], its segment's index and part."""
        t = _time("t", t)
        if not self.start - _T_SLACK <= t <= self.end + _T_SLACK:
            raise InputError(f"t={t} is outside the timeline [{self.start}, {self.end}]")
        t = min(max(t, self.start), self.end)
        k = self.segment_at(t)
        return t, k, self._parts[k]

    def frame(self, t: float, out: np.ndarray | None = None) -> Frame:
        """The camera and the posed, deformed mesh at time t (seconds, in [start, end]; a time
        outside is an error). out: optional preallocated (V, 3) array of the timeline's dtype."""
        t, k, part = self._locate(t)
        state = self.camera.state(t)
        d = state.viewpoint
        mesh = self._part_mesh(part, t, d, out)
        kind = "view_dependent" if isinstance(part, _VD) else "ik"
        return Frame(t, state.camera(), mesh, d, k, kind)

    def blend(self, t: float) -> Blend:
        """Which key models the mesh at time t blends, and with what weights (see
        :class:`Blend`): the weights :meth:`frame` uses, at the camera path's view."""
        t, k, part = self._locate(t)
        if isinstance(part, _IK):
            return Blend(t, k, "ik", (), ik=1.0, fade=part.fade(t))
        d = self.camera.viewpoint(t)
        i, j, s = part.around(t)
        acc: dict[tuple[int, int], float] = {}
        base = 0.0
        for kf, f in ((i, 1.0 - s), (j, s)) if j != i else ((i, 1.0),):
            if f == 0.0:
                continue
            idx, w = part.spheres[kf].weights(d)
            for a, b in zip(idx, w, strict=True):
                if b > 0:
                    key = int(a) - 1 if part.entry and kf == 0 else int(a)
                    acc[kf, key] = acc.get((kf, key), 0.0) + f * float(b)
            base += f * max(0.0, 1.0 - float(w.sum()))
        keys = tuple(sorted(((a, b, w) for (a, b), w in acc.items()), key=lambda x: -x[2]))
        return Blend(t, k, "view_dependent", keys, base=base)

    def frames(self, fps: float = 24.0) -> Iterator[Frame]:
        """Frames at ``fps`` (finite, > 0) from start to end (inclusive of the start)."""
        rate = _time("fps", fps, "frames per second")
        if not rate > 0:
            raise InputError(f"fps must be positive, got {fps}")
        n = int(np.floor((self.end - self.start) * rate + 1e-9)) + 1
        for i in range(n):
            yield self.frame(min(self.start + i / rate, self.end))


#: a frame time this close outside [start, end] (seconds) is taken as the end (rounding)
_T_SLACK = 1e-9


def _time(name: str, value: object, unit: str = "seconds") -> float:
    """A finite number (a time, by default), or an InputError naming the argument."""
    return as_real(name, value, what=f"a number of {unit}")


def _keyframes(i: int, seg: ViewDependentSegment
               ) -> tuple[np.ndarray, list[tuple[float, list[Any]]]]:
    """The segment's keyframes checked and sorted by time: (times (n,), [(t, models), …])."""
    raw = seg.keyframes
    if isinstance(raw, str | bytes) or not isinstance(raw, Iterable):
        raise InputError(f"view-dependent segment {i}: keyframes must be a list of (time, "
                         f"models), got {type(raw).__name__}")
    kfs = []
    for j, kf in enumerate(raw):
        try:
            t, ms = kf
        except (TypeError, ValueError):
            raise InputError(f"view-dependent segment {i}: keyframe {j} must be (time, "
                             f"[ViewDependentModel, …]), got {type(kf).__name__}") from None
        if isinstance(ms, str | bytes) or not isinstance(ms, Iterable):
            raise InputError(f"view-dependent segment {i}: keyframe {j}'s models must be a list "
                             f"of ViewDependentModel, got {type(ms).__name__}")
        ms = list(ms)
        for m in ms:
            if not isinstance(m, ViewDependentModel):
                raise InputError(f"view-dependent segment {i}: keyframe {j} holds a "
                                 f"{type(m).__name__}, not a ViewDependentModel")
        kfs.append((_time(f"view-dependent segment {i}, keyframe {j} time", t), ms))
    kfs.sort(key=lambda k: k[0])
    if not kfs or any(not ms for _, ms in kfs):
        raise InputError(f"view-dependent segment {i} needs keyframes with ≥ 1 model each")
    times = np.array([t for t, _ in kfs])
    if np.any(np.diff(times) <= 0):
        raise InputError(f"view-dependent segment {i}: keyframe times must be distinct")
    return times, kfs
