"""What an export writes, gathered from a built timeline: the key models (named), the view
spheres they sit on, the base poses, and per sample time the weights of every key — the
common ground of the baked and the rigged forms (:mod:`vdanim.export.baked`,
:mod:`vdanim.export.rigged`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vdanim.camerapath import CameraPath
from vdanim.errors import InputError
from vdanim.pose import Pose
from vdanim.rig import Rig
from vdanim.sketch import ViewDependentModel
from vdanim.timeline import SegmentPlan, Timeline, ViewDependentSegment
from vdanim.viewsphere import ViewSphere

__all__ = ["Shot", "SphereEntry", "collect_shot", "default_timeline", "sample_times"]


@dataclass
class SphereEntry:
    """A view sphere of the shot: ``keys`` (K,) the shot key of each of its models, ``base``
    the index of its base pose in :attr:`Shot.bases`."""

    sphere: ViewSphere
    keys: list[int]
    base: int


@dataclass
class Shot:
    """keys: [(name, ViewDependentModel)] — the project's models first, in their order, then
    models the timeline added (transition keys); spheres: the first is the ``sphere`` given to
    :func:`collect_shot` (the static view-dependent model a live camera sees), then every
    other sphere of the timeline; bases: distinct base poses; plan: the timeline's segments,
    with ``segment_spheres[i]`` the sphere index of each keyframe of a view-dependent
    segment i."""

    rig: Rig
    timeline: Timeline
    keys: list[tuple[str, ViewDependentModel]]
    spheres: list[SphereEntry]
    bases: list[Pose]
    plan: tuple[SegmentPlan, ...]
    segment_spheres: dict[int, list[int]] = field(default_factory=dict)

    @property
    def origin(self) -> np.ndarray:
        """(3,) the point view directions are measured from: the root's rest position (where
        the project's camera paths aim)."""
        return self.rig.skeleton.rest_positions[0].copy()

    def key_weights(self, t: float, direction: np.ndarray
                    ) -> tuple[dict[int, float], dict[int, float]] | None:
        """At time t seen from ``direction`` (3,): ({shot key: weight}, {base: weight}), the
        time-interpolated view-sphere weights of the view-dependent segment holding t; None
        in an IK segment."""
        k = self.timeline.segment_at(t)
        seg = self.plan[k]
        if seg.kind != "view_dependent":
            return None
        assert seg.times is not None
        times = seg.times
        if len(times) == 1 or t <= times[0]:
            parts = [(0, 1.0)]
        elif t >= times[-1]:
            parts = [(len(times) - 1, 1.0)]
        else:
            i = int(np.searchsorted(times, t, side="right") - 1)
            s = float((t - times[i]) / (times[i + 1] - times[i]))
            parts = [(i, 1.0 - s), (i + 1, s)]
        kw: dict[int, float] = {}
        bw: dict[int, float] = {}
        for i, f in parts:
            if f == 0.0:
                continue
            entry = self.spheres[self.segment_spheres[k][i]]
            idx, w = entry.sphere.weights(direction)
            for a, b in zip(idx, w, strict=True):
                key = entry.keys[int(a)]
                kw[key] = kw.get(key, 0.0) + f * float(b)
            rest = 1.0 - float(w.sum())
            if rest > 1e-15:
                bw[entry.base] = bw.get(entry.base, 0.0) + f * rest
        return kw, bw


def _same_sphere(a: ViewSphere, b: ViewSphere) -> bool:
    return (len(a.models) == len(b.models)
            and all(x is y for x, y in zip(a.models, b.models, strict=True))
            and a.sharpness == b.sharpness and a.sharpening == b.sharpening
            and np.array_equal(a.viewpoints, b.viewpoints))


def _base_pose(sph: ViewSphere, rig: Rig) -> Pose:
    return sph.base if sph.base is not None else Pose.rest(rig.skeleton)


def default_timeline(rig: Rig, models: Mapping[str, ViewDependentModel], sphere: ViewSphere,
                     camera_path: CameraPath, mode: str = "vertex") -> Timeline:
    """One view-dependent segment over the whole camera path with every model (what a
    project without a ``timeline`` plays), blended in ``mode``."""
    seg = ViewDependentSegment(camera_path.start, camera_path.end,
                               [(camera_path.start, list(models.values()))],
                               sphere.sharpness, sharpening=sphere.sharpening)
    return Timeline(rig, [seg], camera_path, mode=mode)


def collect_shot(rig: Rig, models: Mapping[str, ViewDependentModel], sphere: ViewSphere,
                 timeline: Timeline) -> Shot:
    """Gather the keys, spheres and bases of ``timeline`` (see :class:`Shot`); ``models``
    names the project's models, ``sphere`` is the project's view sphere over them."""
    if not isinstance(rig, Rig):
        raise InputError(f"an export needs a Rig, got {type(rig).__name__}")
    if not isinstance(timeline, Timeline):
        raise InputError(f"an export needs a Timeline, got {type(timeline).__name__}")
    if not isinstance(sphere, ViewSphere):
        raise InputError(f"an export needs a ViewSphere, got {type(sphere).__name__}")
    if timeline.rig is not rig and timeline.rig.lattice is not rig.lattice:
        raise InputError("the timeline was built for another rig than the one exported")
    keys: list[tuple[str, ViewDependentModel]] = []
    index: dict[int, int] = {}

    def key_of(m: Any, fallback: str) -> int:
        if id(m) not in index:
            index[id(m)] = len(keys)
            keys.append((fallback, m))
        return index[id(m)]

    for name, m in models.items():
        if not isinstance(m, ViewDependentModel):
            raise InputError(f"model {name!r} is a {type(m).__name__}, not a ViewDependentModel")
        key_of(m, str(name))
    bases: list[Pose] = []

    def base_of(p: Pose) -> int:
        for i, b in enumerate(bases):
            if (np.array_equal(b.root, p.root) and np.array_equal(b.rotations, p.rotations)
                    and np.array_equal(b.scale_factors, p.scale_factors)):
                return i
        bases.append(p)
        return len(bases) - 1

    for k, m in enumerate(sphere.models):
        if id(m) not in index:
            raise InputError(f"the view sphere's model {k} is not one of the models exported")
    spheres = [SphereEntry(sphere, [index[id(m)] for m in sphere.models],
                           base_of(_base_pose(sphere, rig)))]
    plan = timeline.plan()
    seg_spheres: dict[int, list[int]] = {}
    for i, seg in enumerate(plan):
        if seg.kind != "view_dependent":
            continue
        ids = []
        for j, sph in enumerate(seg.spheres):
            found = next((n for n, e in enumerate(spheres) if _same_sphere(e.sphere, sph)), None)
            if found is None:
                ks = [key_of(m, f"segment{i}.keyframe{j}.key{k}")
                      for k, m in enumerate(sph.models)]
                spheres.append(SphereEntry(sph, ks, base_of(_base_pose(sph, rig))))
                found = len(spheres) - 1
            ids.append(found)
        seg_spheres[i] = ids
    return Shot(rig, timeline, keys, spheres, bases, plan, seg_spheres)


def sample_times(start: float, end: float, fps: float) -> np.ndarray:
    """(N,) sample times from start to end inclusive at ``fps`` (> 0): every 1/fps seconds,
    and the end itself."""
    if not (isinstance(fps, int | float) and np.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be a positive number of frames per second, got {fps!r}")
    n = int(np.floor((end - start) * fps + 1e-9))
    t = start + np.arange(n + 1) / fps
    if end - t[-1] > 1e-9:
        t = np.append(t, end)
    return t
