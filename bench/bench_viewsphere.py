"""View-sphere blending cost per frame, against the memory bandwidth bound of the same run.

Rows (for 10k, 100k and 1M vertices):

- ``vertex``: paper Eq. 5 over 3 key meshes (:meth:`vdanim.blending.KeyMeshes.blend`, output
  preallocated), float64 and float32. Baseline: ``np.copyto`` of a buffer of 2 meshes, which
  moves the same bytes through memory as the blend (it reads 3 meshes and writes 1; the copy
  reads 2 and writes 2). The note also gives the ratio to a copy of one mesh (the output).
- ``layered``: a whole frame of the layered mode (3 key poses blended as quaternions, lattice
  skinning, offsets carried by the bone rotations, mesh = B · lattice), float32 and float64,
  on the mannequin's skeleton and lattice with a synthetic mesh of N vertices bound at random
  points of its cells. Baseline: the 30 fps budget (33.3 ms).
- ``weights``: one view-sphere weight lookup (hull point location + sharpening), 12 keys.
"""

from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))

from _common import row, time_call  # noqa: E402
from vdanim.binding import Binding  # noqa: E402
from vdanim.blending import KeyLayers, KeyMeshes, LatticeRig  # noqa: E402
from vdanim.character import load_character  # noqa: E402
from vdanim.deform import KeyDeformation  # noqa: E402
from vdanim.lattice import character_lattice  # noqa: E402
from vdanim.pose import Pose  # noqa: E402
from vdanim.viewsphere import ViewSphere  # noqa: E402

SIZES = (10_000, 100_000, 1_000_000)


def _repeat(n: int) -> int:
    return 200 if n <= 10_000 else 60 if n <= 100_000 else 20


def _vertex_rows(n: int, dtype: type) -> list[dict]:
    rng = np.random.default_rng(0)
    km = KeyMeshes(rng.normal(size=(6, n, 3)).astype(dtype), rng.normal(size=(n, 3)), dtype)
    out = np.empty((n, 3), dtype)
    idx, w = [0, 2, 4], [0.2, 0.3, 0.5]
    two = np.empty((2, n, 3), dtype)
    src2 = km.meshes[:2]
    r = _repeat(n)
    t = time_call(lambda: km.blend(idx, w, 0.0, out=out), repeat=r)
    same = time_call(lambda: np.copyto(two, src2), repeat=r)
    one = time_call(lambda: np.copyto(out, km.meshes[0]), repeat=r)
    mb = n * 3 * np.dtype(dtype).itemsize / 1e6
    name = np.dtype(dtype).name
    return [row(f"viewsphere: vertex blend {name}, V={n:,}", t.median_ms, "ms", same.median_ms,
                note=(f"baseline: memcpy of the same bytes moved (2 × {mb:.1f} MB); "
                      f"vs memcpy of the output only: {t.median_ms / one.median_ms:.2f}×; "
                      f"min {t.min_ms:.3f} ms"))]


def _synthetic_rig(ch, n: int, dtype: type) -> LatticeRig:
    lat = character_lattice(ch)
    rng = np.random.default_rng(1)
    cells = np.sort(rng.integers(0, lat.n_cells, n))  # sorted: mesh-like locality
    bary = rng.random((n, 4))
    bary /= bary.sum(axis=1, keepdims=True)
    binding = Binding(cells, bary, lat.tets[cells], lat.n_vertices, np.zeros(n, bool))
    return LatticeRig(ch, dtype=dtype, binding=binding)


def _layered_rows(ch, n: int, dtype: type) -> list[dict]:
    sk = ch.skeleton
    lat = character_lattice(ch)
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


def run() -> list[dict]:
    ch = load_character("mannequin")
    rows = [_weights_row()]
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
