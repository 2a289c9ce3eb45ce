"""Lattice, binding, skinning and DFFD: build and bind times for 10k / 100k / 1M vertices,
lattice posing per frame, DFFD solves with 10 / 100 / 1000 points, and how closely the
default lattice follows the mannequin's artist skin.

Baselines, timed in the same run: for build and bind, a numpy copy of the points (the bytes
every pass over them must at least touch); for posing, the asset's own linear blend skinning
of the mesh (``Character.skinned_vertices``); for the DFFD solve, ``numpy.linalg.lstsq`` on
the same dense point rows (numpy's minimum-norm least squares).

The large meshes are random points on the mannequin's surface (seeded), so the lattice
encloses the same body at every size.
"""

from __future__ import annotations

import time

import numpy as np

from _common import row, time_call
from vdanim.binding import bind
from vdanim.camera import Camera
from vdanim.character import load_character
from vdanim.deform import deform_to_sketch
from vdanim.dffd import point_rows, solve_dffd
from vdanim.lattice import DEFAULT_RESOLUTION, build_lattice, skin_lattice
from vdanim.pose import Pose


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
    b = time_call(lambda: ch.vertices.copy(), repeat=20)
    rows.append(row("lattice: build, mannequin, default resolution", t.median_ms, "ms",
                    b.median_ms, note=f"{lat.n_cells} cells, {lat.n_vertices} lattice vertices,"
                    f" h = {lat.cell_size * 100:.1f} cm, resolution {DEFAULT_RESOLUTION}; "
                    "baseline: copy of the mesh"))
    ch.lattice = lat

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
    posed = binding.apply(skin_lattice(lat, M))
    for s in (10, 100, 1000):
        idx = rng.choice(ch.n_vertices, s, replace=False)
        targets = posed[idx] + rng.normal(0.0, 0.01, (s, 3))
        reps = 5 if s < 1000 else 2
        td = time_call(lambda i=idx, x=targets: solve_dffd(binding, i, x, posed), repeat=reps,
                       warmup=1)
        dense = point_rows(binding, idx).toarray()
        D = targets - posed[idx]
        tl = time_call(lambda A=dense, d=D: np.linalg.lstsq(A, d, rcond=None), repeat=reps,
                       warmup=1)
        sol = solve_dffd(binding, idx, targets, posed)
        rows.append(row(f"dffd: solve, {s} points", td.median_ms, "ms", tl.median_ms,
                        note=f"rank {sol.rank}, max miss {sol.residuals.max():.2e} m; "
                        "baseline: numpy lstsq on the dense rows"))

    # -- Algorithm 2 end to end --------------------------------------------------------------
    cam = Camera.look_at([0.8, 1.2, 3.0], [0.0, 0.9, 0.0], focal_px=1200)
    idx = rng.choice(ch.n_vertices, 20, replace=False)
    marks = cam.project(posed[idx]) + rng.uniform(-5, 5, (20, 2))
    pm = list(zip(idx.tolist(), marks, strict=True))
    ta = time_call(lambda: deform_to_sketch(ch, pose, cam, pm), repeat=5, warmup=1)
    res = deform_to_sketch(ch, pose, cam, pm)
    rows.append(row("deform: Algorithm 2, 20 marks, mannequin", ta.median_ms, "ms",
                    base.median_ms, note=f"max residual {res.max_residual:.1e} px after "
                    f"{res.iterations} iteration(s); baseline: one asset LBS of the mesh"))

    # -- fidelity to the artist's skin -------------------------------------------------------
    height = float(np.ptp(ch.vertices[:, 1]))
    for sigma in (0.2, 0.35):
        means, maxes = [], []
        for _ in range(20):
            p = _random_pose(ch, rng, sigma)
            d = np.linalg.norm(ch.posed_vertices(p) - ch.skinned_vertices(p), axis=1) / height
            means.append(d.mean())
            maxes.append(d.max())
        note = (f"20 random poses, every joint N(0, {sigma} rad) per axis; lattice-skinned vs "
                "asset LBS, relative to the height")
        rows.append(row(f"fidelity: mean vertex distance, σ = {sigma}", 100 * np.mean(means),
                        "%", note=note))
        rows.append(row(f"fidelity: max vertex distance, σ = {sigma}", 100 * np.max(maxes),
                        "%", note=note + f"; median of the per-pose maxima "
                        f"{100 * np.median(maxes):.2f} %"))
    return rows
