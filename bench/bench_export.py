"""glTF export (issue 13): export time and file size, and the three.js runtime's cost per frame.

Rows:

- ``export <form>, <character>``: :func:`vdanim.export.export_baked` / ``export_rigged`` of the
  bundled example's shot (its 6 key models, camera path and timeline), wall time. Characters:
  the mannequin (24 256 vertices) and a synthetic 1 M-vertex character (points bound at random
  in the mannequin's lattice cells, as bench_viewsphere's; the key offsets without the radial
  decay weights, which are per mannequin vertex). **Baseline**: writing a file of the same
  size through ``vdanim.atomic`` (the I/O floor), measured in the same run.
- ``size <form>, <character>``: the file, MB. Baseline: the raw float32 payload the form must
  hold — positions and normals of the base mesh and of each morph target, the indices, and
  (rigged) 4 joint indices and weights a vertex — so the ratio is the container's overhead.
- ``runtime per frame, <form>``: ``VdanimCharacter.update`` (weights, pose blend, morph
  influences; not the render) in headless Chromium on the mannequin, ms per call, median of
  20 batches of 200 camera moves (``window.vdanim.bench``). Baseline: the goal, 1 ms.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))

from _common import row  # noqa: E402
from vdanim.atomic import atomic_write_bytes  # noqa: E402
from vdanim.character import Character  # noqa: E402
from vdanim.demo import bundled_example  # noqa: E402
from vdanim.export import export_baked, export_rigged  # noqa: E402
from vdanim.export.bundles import write_viewer  # noqa: E402
from vdanim.export.project_export import export_project  # noqa: E402
from vdanim.lattice.binding import Binding  # noqa: E402
from vdanim.project import load_project  # noqa: E402
from vdanim.rig import KeyDeformation, Rig  # noqa: E402
from vdanim.vdd import ViewDependentModel  # noqa: E402
from vdanim.viewsphere import ViewSphere  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "web" / "vdanim-three"
BIG = 1_000_000


def _example(work: Path):
    shutil.copytree(bundled_example(), work / "mannequin",
                    ignore=shutil.ignore_patterns("cache"))
    proj = load_project(work / "mannequin")
    built = proj.build()
    path = proj.camera_path()
    return proj, built, path, proj.timeline(built, path)


def _big_shot(rig0, built, n: int):
    """The example's keys on an n-vertex synthetic character (bench_viewsphere's points)."""
    lat = rig0.lattice
    rng = np.random.default_rng(1)
    cells = np.sort(rng.integers(0, lat.n_cells, n))
    bary = rng.random((n, 4))
    bary /= bary.sum(axis=1, keepdims=True)
    binding = Binding(cells, bary, lat.tets[cells], lat.n_vertices, np.zeros(n, bool))
    m = n - n % 3
    faces = np.arange(m, dtype=np.int64).reshape(-1, 3)
    ch = Character(binding.apply(lat.vertices), faces, rig0.skeleton)
    rig = Rig(ch, lat, binding)
    models = {k: ViewDependentModel(v.viewpoint, v.pose, None if v.deformation is None
                                    else KeyDeformation(np.asarray(v.deformation.offsets)))
              for k, v in built.models.items()}
    return rig, models, ViewSphere(list(models.values()), character=rig)


def _payload_mb(n_vertices: int, n_faces: int, n_targets: int, rigged: bool) -> float:
    floats = n_vertices * 3 * 4 * 2 * (1 + n_targets)          # POSITION + NORMAL, each
    skin = n_vertices * 4 * (1 + 4) if rigged else 0             # JOINTS_0 u8, WEIGHTS_0 f32
    return (floats + n_faces * 3 * 4 + skin) / 1e6


def _io_floor_s(n_bytes: int, work: Path) -> float:
    data = os.urandom(1024) * (n_bytes // 1024 + 1)
    t0 = time.perf_counter()
    atomic_write_bytes(work / "floor.bin", data[:n_bytes])
    dt = time.perf_counter() - t0
    (work / "floor.bin").unlink()
    return dt


def _export_rows(label, rig, models, sphere, path, tl, work: Path) -> list[dict]:
    rows = []
    for form, fn in (("baked", export_baked), ("rigged", export_rigged)):
        t0 = time.perf_counter()
        rep = fn(rig, models, sphere, path, tl, work / f"{label}_{form}.glb")
        dt = time.perf_counter() - t0
        floor = _io_floor_s(rep.bytes, work)
        rows.append(row(f"export {form}, {label}", dt * 1000, "ms", floor * 1000,
                        f"{rig.n_vertices} vertices, {rep.morph_targets} morph targets; "
                        f"baseline: writing {rep.bytes / 1e6:.1f} MB via vdanim.atomic"))
        rows.append(row(f"size {form}, {label}", rep.bytes / 1e6, "MB",
                        _payload_mb(rig.n_vertices, len(rig.faces), rep.morph_targets,
                                    form == "rigged"),
                        "baseline: the raw float32 payload (positions, normals, indices"
                        + (", 4-joint skin)" if form == "rigged" else ")")))
        for f in rep.files:
            f.unlink()
    return rows


def _runtime_rows(built, path, tl, proj, work: Path) -> list[dict]:
    node = shutil.which("node")
    if node is None or not (PKG / "dist" / "viewer.js").is_file():
        raise RuntimeError("the browser rows need Node.js and the built viewer bundle "
                           "(cd web && npm ci && npm run build)")
    rows = []
    for form in ("baked", "rigged"):
        rep = export_project(proj, work / f"rt_{form}.glb", form, built=built)
        page = write_viewer(rep.files[0], work / f"{form}.html")
        spec = work / "spec.json"
        spec.write_text(json.dumps({"page": str(page), "size": [64, 64], "out": str(work),
                                    "views": [], "bench": 200}))
        r = subprocess.run([node, str(PKG / "scripts" / "browser.mjs"), str(spec)],
                           capture_output=True, text=True, timeout=900)
        if r.returncode != 0:
            raise RuntimeError(f"browser.mjs failed: {r.stderr[-2000:]}")
        ms = np.asarray(json.loads(r.stdout)["bench"])
        rows.append(row(f"runtime per frame, {form} (Chromium)", float(np.median(ms)), "ms",
                        1.0, f"VdanimCharacter.update, {rep.morph_targets} morphs; min "
                        f"{ms.min():.3f} ms; baseline: the 1 ms goal"))
    return rows


def run() -> list[dict]:
    work = Path(tempfile.mkdtemp(prefix="vdanim-bench-export-"))
    try:
        proj, built, path, tl = _example(work)
        rig = proj.rig()
        rows = _export_rows("mannequin", rig, built.models, built.sphere, path, tl, work)
        rows += _runtime_rows(built, path, tl, proj, work)
        big_rig, big_models, big_sphere = _big_shot(rig, built, BIG)
        rows += _export_rows("1M vertices", big_rig, big_models, big_sphere, path, None, work)
        return rows
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    from _common import format_table  # only when run as a script

    print(format_table(run()))
