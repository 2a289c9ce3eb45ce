"""View-sphere blending cost per frame, against the memory bandwidth bound of the same run.

Rows (for 10k, 100k and 1M vertices):

- ``vertex``: paper Eq. 5 over 3 key meshes (:meth:`vdanim.blending.KeyMeshes.blend`, output
  preallocated), float32 and float64. **Baseline**: ``np.copyto`` of a 2-mesh buffer into
  another, which moves the same bytes through memory as the blend: the blend reads 3 meshes
  and writes 1 (4 mesh-sized streams), the copy reads 2 and writes 2 (4 streams). The blend and
  the copy take turns in batches of 5 back-to-back calls (each warm on its own data, as in a
  frame loop), so load from other jobs falls on both alike; the row's value is the blend's
  median, the baseline the copy's median, and the note gives both minima, the ratio of
  minima, and the ratio to a copy of the output mesh alone. (This machine reports a 480 MB L3
  shared with other guests, so at 1 M vertices both may run partly from cache; the copy is
  measured under the same conditions, which is the point of timing it in the same run.)
- ``layered``: a whole frame of the layered mode (3 key poses blended as quaternions, lattice
  skinning, offsets carried by the bone rotations, mesh = B · lattice), float32 and float64,
  on the mannequin's skeleton and lattice with a synthetic mesh of N vertices bound at random
  points of its cells. Baseline: the 30 fps budget (33.3 ms).
- ``weights``: one view-sphere weight lookup (hull point location + sharpening), 12 keys.
- ``timeline frame``: :meth:`vdanim.timeline.Timeline.frame` inside a view-dependent segment of
  animated view-dependent models (two keyframe spheres of 6 keys each, on the mannequin,
  V = 24 256), both modes. Baseline: the blend alone for the same view
  (:meth:`ViewSphere.deform` of one sphere): a frame blends twice (one per keyframe sphere)
  and builds the camera, and must not rebuild anything.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))

from _common import row, time_call  # noqa: E402
from vdanim.blending import KeyLayers, KeyMeshes, MeshBlender  # noqa: E402
from vdanim.character import Character  # noqa: E402
from vdanim.deform import KeyDeformation  # noqa: E402
from vdanim.io import load_character  # noqa: E402
from vdanim.lattice.binding import Binding  # noqa: E402
from vdanim.pose import Pose  # noqa: E402
from vdanim.rig import Rig  # noqa: E402
from vdanim.viewsphere import ViewSphere  # noqa: E402

SIZES = (10_000, 100_000, 1_000_000)


def _repeat(n: int) -> int:
    return 200 if n <= 10_000 else 60 if n <= 100_000 else 20


def _interleaved(fns: list, repeat: int, batch: int = 5, warmup: int = 2
                 ) -> list[tuple[float, float]]:
    """(min, median) milliseconds per call of each fn. The fns take turns in batches of
    ``batch`` back-to-back calls (each warm on its own data, as in a frame loop), ``repeat``
    calls each in all, so load from other jobs on the machine falls on all of them alike."""
    for f in fns:
        for _ in range(warmup):
            f()
    runs: list[list[float]] = [[] for _ in fns]
    for _ in range(max(1, repeat // batch)):
        for f, r in zip(fns, runs, strict=True):
            for _ in range(batch):
                t0 = time.perf_counter()
                f()
                r.append(time.perf_counter() - t0)
    return [(1e3 * min(r), 1e3 * float(np.median(r))) for r in runs]


def _vertex_rows(n: int, dtype: type) -> list[dict]:
    rng = np.random.default_rng(0)
    km = KeyMeshes(rng.normal(size=(6, n, 3)).astype(dtype), rng.normal(size=(n, 3)), dtype)
    out = np.empty((n, 3), dtype)
    idx, w = [0, 2, 4], [0.2, 0.3, 0.5]
    two = np.empty((2, n, 3), dtype)
    src2 = km.meshes[:2]
    (bmin, bmed), (cmin, cmed), (omin, omed) = _interleaved(
        [lambda: km.blend(idx, w, 0.0, out=out), lambda: np.copyto(two, src2),
         lambda: np.copyto(out, km.meshes[0])], 2 * _repeat(n))
    mb = n * 3 * np.dtype(dtype).itemsize / 1e6
    name = np.dtype(dtype).name
    return [row(f"viewsphere: vertex blend {name}, V={n:,}", bmed, "ms", cmed,
                note=(f"baseline: copy of 2 meshes (2 × {mb:.1f} MB read + written = the "
                      f"blend's 3 read + 1 written); min {bmin:.3f} vs {cmin:.3f} ms "
                      f"(ratio of minima {bmin / cmin:.2f}); vs a copy of the output alone: "
                      f"{bmed / omed:.2f}×"))]


def _synthetic_rig(ch, n: int, dtype: type) -> MeshBlender:
    """A MeshBlender of n synthetic points bound in the mannequin's lattice (a character of
    n vertices and no faces on the mannequin's skeleton)."""
    lat = ch.default_rig.lattice
    rng = np.random.default_rng(1)
    cells = np.sort(rng.integers(0, lat.n_cells, n))  # sorted: mesh-like locality
    bary = rng.random((n, 4))
    bary /= bary.sum(axis=1, keepdims=True)
    binding = Binding(cells, bary, lat.tets[cells], lat.n_vertices, np.zeros(n, bool))
    fake = Character(binding.apply(lat.vertices), np.zeros((0, 3), np.int64), ch.skeleton)
    return MeshBlender(Rig(fake, lat, binding), dtype=dtype)


def _layered_rows(ch, n: int, dtype: type) -> list[dict]:
    sk = ch.skeleton
    lat = ch.default_rig.lattice
    rng = np.random.default_rng(2)
    poses, defs = [], []
    for _ in range(3):
        p = Pose.rest(sk)
        p.rotations[:] = 0.3 * rng.normal(size=(sk.n_joints, 3))
        p.rotations[0] = 0.0
        poses.append(p)
        defs.append(KeyDeformation(0.01 * rng.normal(size=(lat.n_vertices, 3))))
    layers = KeyLayers(_synthetic_rig(ch, n, dtype), poses, defs, Pose.rest(sk))
    out = np.empty((n, 3), dtype)
    t = time_call(lambda: layers.mesh([0, 1, 2], [0.2, 0.3, 0.5], 0.0, out=out),
                  repeat=max(10, _repeat(n) // 2))
    name = np.dtype(dtype).name
    return [row(f"viewsphere: layered frame {name}, V={n:,}", t.median_ms, "ms", 1000 / 30,
                note=(f"baseline: 30 fps budget; lattice L={lat.n_vertices}, "
                      f"J={sk.n_joints}; min {t.min_ms:.2f} ms"))]


def _weights_row() -> dict:
    sphere = ViewSphere.from_viewpoints(np.random.default_rng(3).normal(size=(12, 3)), 2.0)
    d = np.array([0.3, 0.5, 0.8])
    t = time_call(lambda: sphere.weights(d), repeat=500)
    return row("viewsphere: weights, K=12", t.median_ms * 1e3, "us",
               note=f"one direction; min {t.min_ms * 1e3:.1f} us")


def _timeline_rows(ch) -> list[dict]:
    from vdanim.animation import PoseTrack
    from vdanim.camerapath import orbit
    from vdanim.timeline import IKSegment, Timeline, ViewDependentSegment
    from vdanim.vdd import ViewDependentModel

    sk = ch.skeleton
    lat = ch.default_rig.lattice
    rng = np.random.default_rng(4)
    dirs = [[1, 0, 0], [0, 0, -1], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0.3, 0.2, 1]]

    def models(shift: float) -> list:
        out = []
        for i, d in enumerate(dirs):
            p = Pose.rest(sk)
            p.rotations[sk.index("L_Shoulder")] = [0.0, 0.0, 0.4 * i - 1.0 + shift]
            out.append(ViewDependentModel(d, p, KeyDeformation(
                0.01 * rng.normal(size=(lat.n_vertices, 3)))))
        return out

    root = sk.rest_positions[0]
    cam = orbit(root, 4.0, elevation_deg=20, turns=0.5, duration=3.0)
    ik = IKSegment(0.0, 1.0, PoseTrack.from_poses([0.0], [Pose.rest(sk)]))
    rows = []
    for mode in ("vertex", "layered"):
        vd = ViewDependentSegment(1.0, 3.0, [(1.0, models(0.0)), (3.0, models(0.3))])
        tl = Timeline(ch, [ik, vd], cam, mode=mode)
        out = np.empty((ch.n_vertices, 3))
        sphere = tl._parts[1].spheres[0]
        d = cam.viewpoint(2.0)
        (fmin, fmed), (bmin, bmed) = _interleaved(
            [lambda tl=tl, o=out: tl.frame(2.0, out=o),
             lambda s=sphere, d=d, m=mode, o=out: s.deform(d, m, out=o)], 100)
        rows.append(row(f"viewsphere: timeline frame {mode}, mannequin V={ch.n_vertices:,}",
                        fmed, "ms", bmed,
                        note=(f"baseline: one sphere's blend for the same view; a frame blends "
                              f"2 keyframe spheres + camera; min {fmin:.3f} vs {bmin:.3f} ms")))
    return rows


def run() -> list[dict]:
    ch = load_character("mannequin")
    rows = [_weights_row()]
    rows += _timeline_rows(ch)
    for n in SIZES:
        for dtype in (np.float32, np.float64):
            rows += _vertex_rows(n, dtype)
    for n in SIZES:
        for dtype in (np.float32, np.float64):
            rows += _layered_rows(ch, n, dtype)
    return rows


if __name__ == "__main__":
    from _common import format_table

    print(format_table(run()))
