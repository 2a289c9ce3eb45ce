"""Lattice, binding, skinning and DFFD: build and bind times for 10k / 100k / 1M vertices,
lattice posing per frame, DFFD solves with 10 / 100 / 1000 points, and how closely the
default lattice follows the mannequin's artist skin.

Baselines, timed in the same run: for the mannequin's default build, the same grid with the
paper's volume-fraction weights (``weights="cells"``, the default before the lattice was
fitted to the skin); for the other builds and binds, a numpy copy of the points (the bytes
every pass over them must at least touch); for posing, the asset's own linear blend skinning
of the mesh (``Character.skinned_vertices``); for the DFFD solve, ``numpy.linalg.lstsq`` on
the same dense point rows over the same unknowns (numpy's minimum-norm least squares); for
binding a million points to the default (copied, refined) lattice, the O(1) grid locator on
the ``weights="cells"`` lattice; for fidelity, the
``weights="cells"`` lattice on the same poses.

The large meshes are random points on the mannequin's surface (seeded), so the lattice
encloses the same body at every size.

``python bench/bench_lattice.py --table`` prints the before/after fidelity table of
docs/lattice.md ("Measured: the mannequin, before and after": every build option compared on
the same 20 seeded poses per σ).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from _common import row, time_call
from vdanim.camera import Camera
from vdanim.deform import deform_to_sketch
from vdanim.dffd import point_rows, solve_dffd
from vdanim.io import load_character
from vdanim.lattice import DEFAULT_RESOLUTION, build_lattice, skin_lattice
from vdanim.lattice.binding import bind
from vdanim.pose import Pose
from vdanim.rig import Rig

#: the rows of docs/lattice.md's before/after table: label, build_lattice options
TABLE_ROWS = [
    ('16, `weights="cells"` (**before**)', dict(weights="cells")),
    ("16, cells + `refine_boundaries=1`", dict(weights="cells", refine_boundaries=1)),
    ("16, cells + `split_unrelated`", dict(weights="cells", split_unrelated=True)),
    ('16, fit only (`separate="none"`, no refinement)', dict(separate="none",
                                                             refine_error=None)),
    ("16, copies only (volume fractions, no refinement)", dict(weights="cells",
                                                               separate="skin",
                                                               refine_error=None)),
    ("16, copies + fit (`refine_error=None`)", dict(refine_error=None)),
    ("16, copies + refinement, volume fractions", dict(weights="cells", separate="skin")),
    ("**16, default: copies + fit + refinement**", dict()),
    ('16, `separate="limbs"` + fit + refinement', dict(separate="limbs")),
    ("12, default", dict(resolution=12)),
    ("20, default", dict(resolution=20)),
    ("16, `refine_error=0.015, max_cells=8000`", dict(refine_error=0.015, max_cells=8000)),
]


def _surface_points(ch, n: int, rng: np.random.Generator) -> np.ndarray:
    F = ch.faces[rng.integers(0, len(ch.faces), n)]
    b = rng.dirichlet(np.ones(3), n)
    return np.einsum("nk,nkd->nd", b, ch.vertices[F])


def _once(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _random_pose(ch, rng: np.random.Generator, sigma: float) -> Pose:
    pose = Pose.rest(ch.skeleton)
    pose.rotations[:] = rng.normal(0.0, sigma, pose.rotations.shape)
    return pose


def run() -> list[dict]:
    rng = np.random.default_rng(0)
    ch = load_character("mannequin")
    rows = []

    # -- build the default lattice of the mannequin (24 256 vertices, 48 396 faces) ---------
    kw = dict(faces=ch.faces, skin_joints=ch.skin_joints, skin_weights=ch.skin_weights)
    t = time_call(lambda: build_lattice(ch.vertices, ch.skeleton, **kw), repeat=5, warmup=1)
    lat = build_lattice(ch.vertices, ch.skeleton, **kw)
    tc = time_call(lambda: build_lattice(ch.vertices, ch.skeleton, weights="cells", **kw),
                   repeat=5, warmup=1)
    cells = build_lattice(ch.vertices, ch.skeleton, weights="cells", **kw)
    rows.append(row("lattice: build, mannequin, default (fitted to the skin)", t.median_ms,
                    "ms", tc.median_ms,
                    note=f"{lat.n_cells} cells, {lat.n_vertices} lattice vertices (grid "
                    f"resolution {DEFAULT_RESOLUTION}, h = {lat.cell_size * 100:.1f} cm, cells "
                    f"copied and refined); baseline: weights='cells' ({cells.n_cells} cells, "
                    f"{cells.n_vertices} lattice vertices)"))
    rig = Rig.from_lattice(ch, lat)

    # -- build and bind at 10k / 100k / 1M vertices ------------------------------------------
    for n in (10_000, 100_000, 1_000_000):
        pts = _surface_points(ch, n, rng)
        reps = 3 if n < 1_000_000 else 1
        tb = time_call(lambda p=pts: build_lattice(p, ch.skeleton), repeat=reps, warmup=0)
        big = build_lattice(pts, ch.skeleton)
        tc = time_call(lambda p=pts: p.copy(), repeat=5)
        rows.append(row(f"lattice: build from {n:,} vertices", tb.median_ms, "ms",
                        tc.median_ms, note=f"{big.n_cells} cells (no faces, nearest-bone cells);"
                        " baseline: copy of the points"))
        tbind = time_call(lambda p=pts, lt=big: bind(lt, p), repeat=reps,
                          warmup=1)
        rows.append(row(f"binding: bind {n:,} vertices (Kuhn grid, O(1))", tbind.median_ms,
                        "ms", tc.median_ms, note="baseline: copy of the points"))
        if n == 100_000:
            moved = big.moved([0], [big.vertices[0] + 1e-4])          # no grid: general
            tg = time_call(lambda p=pts, m=moved: bind(m, p), repeat=3,
                           warmup=1)
            rows.append(row(f"binding: bind {n:,} vertices (general: k-d tree + barycentric)",
                            tg.median_ms, "ms", tbind.median_ms,
                            note="baseline: the O(1) grid locator on the same lattice"))
        bnd = big.bind(pts)
        tm = time_call(lambda bb=bnd, lv=big.vertices: bb.matrix @ lv, repeat=5)
        ta = time_call(lambda bb=bnd, lv=big.vertices: bb.apply(lv), repeat=5)
        rows.append(row(f"binding: mesh from lattice, {n:,} vertices", ta.median_ms, "ms",
                        tm.median_ms, note="gathered (V, 4) blend; baseline: sparse B @ L"))

    # -- binding 1M points to the mannequin's default lattice (copied and refined cells: the
    # general locator) --------------------------------------------------------------------
    pts = _surface_points(ch, 1_000_000, rng)
    tdl = time_call(lambda p=pts: bind(lat, p), repeat=1, warmup=0)
    tgrid = time_call(lambda p=pts: bind(cells, p), repeat=1, warmup=1)
    rows.append(row("binding: bind 1,000,000 vertices, mannequin's default lattice (general)",
                    tdl.median_ms, "ms", tgrid.median_ms,
                    note=f"{lat.n_cells} cells (copied and refined: no grid); baseline: the "
                    f"O(1) grid locator on weights='cells' ({cells.n_cells} cells)"))
    del pts

    # -- posing per frame -----------------------------------------------------------------
    binding = lat.bind(ch.vertices)
    pose = _random_pose(ch, rng, 0.3)
    M = ch.skeleton.bone_transforms(pose)
    base = time_call(lambda: ch.skinned_vertices(pose), repeat=20)
    for blend in ("linear", "dual_quaternion"):
        tp = time_call(lambda bl=blend: binding.apply(skin_lattice(lat, M, bl)), repeat=20)
        rows.append(row(f"skinning: posed mesh per frame, {blend}", tp.median_ms, "ms",
                        base.median_ms, note=f"lattice bones blending ({lat.n_vertices} "
                        f"vertices) + barycentric mesh ({ch.n_vertices}); baseline: the "
                        "asset's LBS of the mesh"))

    # -- DFFD solves with 10 / 100 / 1000 points ----------------------------------------------
    # copies="limbs" (the unknowns Algorithm 2 uses by default) and "apart" (every lattice
    # vertex its own unknown); the baseline is lstsq on the same dense rows (over unknowns)
    posed = binding.apply(skin_lattice(lat, M))
    for s in (10, 100, 1000):
        idx = rng.choice(ch.n_vertices, s, replace=False)
        targets = posed[idx] + rng.normal(0.0, 0.01, (s, 3))
        reps = 5 if s < 1000 else 2
        D = targets - posed[idx]
        for copies in ("limbs", "apart"):
            u = lat.unknowns(copies, ch.skeleton)
            td = time_call(lambda i=idx, x=targets, uu=u: solve_dffd(binding, i, x, posed,
                                                                      unknowns=uu),
                           repeat=reps, warmup=1)
            E = sp.csr_matrix((np.ones(lat.n_vertices), (np.arange(lat.n_vertices), u)))
            dense = (point_rows(binding, idx) @ E).toarray()
            tl = time_call(lambda A=dense, d=D: np.linalg.lstsq(A, d, rcond=None),
                           repeat=reps, warmup=1)
            sol = solve_dffd(binding, idx, targets, posed, unknowns=u)
            rows.append(row(f"dffd: solve, {s} points, copies={copies}", td.median_ms, "ms",
                            tl.median_ms, note=f"{int(u.max()) + 1} unknowns, rank "
                            f"{sol.rank}, max miss {sol.residuals.max():.2e} m; baseline: "
                            "numpy lstsq on the dense rows"))

    # -- Algorithm 2 end to end --------------------------------------------------------------
    cam = Camera.look_at([0.8, 1.2, 3.0], [0.0, 0.9, 0.0], focal_px=1200)
    idx = rng.choice(ch.n_vertices, 20, replace=False)
    marks = cam.project(posed[idx]) + rng.uniform(-5, 5, (20, 2))
    pm = list(zip(idx.tolist(), marks, strict=True))
    ta = time_call(lambda: deform_to_sketch(rig, pose, cam, pm), repeat=5, warmup=1)
    res = deform_to_sketch(rig, pose, cam, pm)
    rows.append(row("deform: Algorithm 2, 20 marks, mannequin", ta.median_ms, "ms",
                    base.median_ms, note=f"max residual {res.max_residual:.1e} px after "
                    f"{res.iterations} iteration(s); baseline: one asset LBS of the mesh"))

    # -- fidelity to the artist's skin -------------------------------------------------------
    height = float(np.ptp(ch.vertices[:, 1]))
    cells_binding = cells.bind(ch.vertices)
    for sigma in (0.2, 0.35):
        prng = np.random.default_rng(0)                            # the same poses each run
        d_new, d_old = [], []
        for _ in range(20):
            p = _random_pose(ch, prng, sigma)
            ref = ch.skinned_vertices(p)
            d_new.append(np.linalg.norm(rig.posed_vertices(p) - ref, axis=1) / height)
            Mp = ch.skeleton.bone_transforms(p)
            d_old.append(np.linalg.norm(cells_binding.apply(skin_lattice(cells, Mp)) - ref,
                                        axis=1) / height)
        new, old = np.array(d_new), np.array(d_old)
        note = (f"20 seeded poses, every joint N(0, {sigma} rad) per axis; lattice-posed vs "
                "asset LBS, relative to the height; baseline: weights='cells'")
        rows.append(row(f"fidelity: mean vertex distance, σ = {sigma}", 100 * new.mean(), "%",
                        100 * old.mean(), note=note))
        rows.append(row(f"fidelity: max vertex distance, σ = {sigma}", 100 * new.max(), "%",
                        100 * old.max(), note=note + "; median of the per-pose maxima "
                        f"{100 * np.median(new.max(axis=1)):.2f} % (baseline "
                        f"{100 * np.median(old.max(axis=1)):.2f} %)"))
    return rows


def fidelity_table() -> str:
    """The markdown before/after table of docs/lattice.md (slow: builds every variant)."""
    ch = load_character("mannequin")
    kw = dict(faces=ch.faces, skin_joints=ch.skin_joints, skin_weights=ch.skin_weights)
    height = float(np.ptp(ch.vertices[:, 1]))
    poses = {s: [_random_pose(ch, rng, s) for rng in [np.random.default_rng(0)]
                 for _ in range(20)] for s in (0.2, 0.35)}
    refs = {s: [ch.skinned_vertices(p) for p in poses[s]] for s in poses}
    lines = ["| lattice | cells | lattice vertices | σ = 0.2 mean | max | med. max "
             "| σ = 0.35 mean | max | build |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for label, opts in TABLE_ROWS:
        t = time_call(lambda o=opts: build_lattice(ch.vertices, ch.skeleton, **kw, **o),
                      repeat=2, warmup=0)
        lat = build_lattice(ch.vertices, ch.skeleton, **kw, **opts)
        b = lat.bind(ch.vertices)
        cols = []
        for s in (0.2, 0.35):
            d = np.array([np.linalg.norm(b.apply(skin_lattice(lat, ch.skeleton.bone_transforms(p)))
                                         - r, axis=1) for p, r in zip(poses[s], refs[s],
                                                                     strict=True)]) / height
            cols += [f"{100 * d.mean():.3f} %", f"{100 * d.max():.2f} %"]
            if s == 0.2:
                cols.append(f"{100 * np.median(d.max(axis=1)):.2f} %")
        n = f"{lat.n_cells:,} | {lat.n_vertices:,}".replace(",", " ")
        lines.append(f"| {label} | {n} | " + " | ".join(cols) + f" | {t.min_ms:.0f} ms |")
    return "\n".join(lines)


if __name__ == "__main__":
    import sys

    if "--table" in sys.argv:
        print(fidelity_table())
    else:
        print("usage: python bench/bench_lattice.py --table   (or: python bench/run.py -k lattice)")
