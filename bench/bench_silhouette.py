"""Silhouette fitting (issue 14): how well ``fit_silhouette`` makes the mannequin follow a drawn
outline, and how long it takes; the figures of docs/silhouette.md.

Rows (value = after the fit, baseline = before it, the posed mesh, in the same run):

- *synthetic truth*: the mannequin deformed by known smooth lattice offsets (a bulge away from
  the bones of up to ``size`` metres, modulated by random bumps, ``tests/silhouette/
  helpers.smooth_offsets``), its silhouette given to the undeformed posed mannequin with the
  joints marked; per deformation size (3–12 cm) and camera (weak perspective, projective):
  the IoU, the mean outline distance (px, drawn figure's boundary → the model mask's), and the
  share of the offset recovered on the true contour (1 − median image error of the true
  outer-contour vertices after / before).
- *loose drawings*: the five pencil drawings of ``tests/data/drawings`` (humanoids in other
  proportions, ``bench/silhouette_drawings.py``), posed by ``pose_to_sketch`` from their joint
  marks, then fitted to the sketch image (segmented automatically): the IoU with the true
  figure, the segmentation's IoU, and the outline distance.
- *time*: ``fit_silhouette`` per drawing (median of 3 after a warm-up; the goal is ≤ 1 s)
  against ``pose_to_sketch`` on the same sketch (Algorithm 1, what the animator already waits
  for); and the one-off precomputation of a rig's first fit against a warm fit.

``python bench/bench_silhouette.py --pictures`` also writes docs/img/silhouette_<name>.png,
one small picture per drawing (before | after: the segmented figure's edge blue, the model's
mask red over a light fill).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw
from scipy.spatial import cKDTree

from _common import row, time_call

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))        # the synthetic scenes of the silhouette tests

from silhouette.helpers import (  # noqa: E402
    arms_down_pose,
    front_camera,
    load_drawing,
    smooth_offsets,
)
from vdanim.atomic import atomic_path  # noqa: E402
from vdanim.camera import Camera  # noqa: E402
from vdanim.io import load_character  # noqa: E402
from vdanim.posing import pose_to_sketch  # noqa: E402
from vdanim.render.outline import draw_figure_edge  # noqa: E402
from vdanim.rig import Rig  # noqa: E402
from vdanim.silhouette import fit_silhouette, iou, mesh_edges, model_silhouette  # noqa: E402
from vdanim.silhouette.segment import mask_boundary_points  # noqa: E402
from vdanim.silhouette.solve import lattice_system  # noqa: E402

DRAWINGS = ("stocky", "crossed_arm", "arms_up", "three_quarter", "perspective")
SIZES = (0.03, 0.06, 0.09, 0.12)
SEEDS = (3, 7)
MARKED = ["Pelvis", "Spine2", "Neck", "Head", "L_Shoulder", "R_Shoulder", "L_Elbow", "R_Elbow",
          "L_Wrist", "R_Wrist", "L_Hip", "R_Hip", "L_Knee", "R_Knee", "L_Ankle", "R_Ankle"]
CAMERAS = {
    "weak perspective": front_camera,
    "projective": lambda: Camera.look_at([0.6, 1.2, 3.4], [0.0, 0.88, 0.0], focal_px=1050,
                                         image_size=(640, 800)),
}
IMG = ROOT / "docs" / "img"


def _distance(mask: np.ndarray, truth: np.ndarray) -> float:
    """Mean distance (px) from the true figure's boundary to the mask's."""
    d, _ = cKDTree(mask_boundary_points(mask)).query(mask_boundary_points(truth))
    return float(d.mean())


def synthetic(rig: Rig) -> list[dict]:
    rows = []
    pose = arms_down_pose(rig.skeleton)
    P = rig.skeleton.joint_positions(pose)
    V0 = rig.posed_vertices(pose)
    for cam_name, make in CAMERAS.items():
        cam = make()
        W, H = cam.image_size
        marks = {n: cam.project(P[rig.skeleton.index(n)]) for n in MARKED}
        before_mask = model_silhouette(V0, rig.faces, cam, (H, W)).mask
        for size in SIZES:
            ious, ious0, dist, dist0, rec = [], [], [], [], []
            for seed in SEEDS:
                V_true = rig.binding.apply(rig.posed_lattice(pose)
                                           + smooth_offsets(rig, pose, size, seed))
                sil = model_silhouette(V_true, rig.faces, cam, (H, W))
                truth = sil.mask
                res = fit_silhouette(rig, pose, cam, truth, joint_marks=marks)
                ious += [iou(res.mask, truth)]
                ious0 += [iou(before_mask, truth)]
                dist += [_distance(res.mask, truth)]
                dist0 += [_distance(before_mask, truth)]
                on = np.unique(sil.edges[sil.outer])          # the true outer contour's ends
                q = cam.project(V_true[on])
                err = np.linalg.norm(cam.project(res.vertices[on]) - q, axis=1)
                err0 = np.linalg.norm(cam.project(V0[on]) - q, axis=1)
                rec += [1.0 - float(np.median(err) / np.median(err0))]
            case = f"{cam_name}, {size * 100:.0f} cm"
            note = f"mean of seeds {SEEDS}; baseline: the posed mesh"
            rows += [
                row(f"silhouette: synthetic IoU, {case}", np.mean(ious), "IoU", np.mean(ious0),
                    note=note + "; goal ≥ 0.9"),
                row(f"silhouette: synthetic outline distance, {case}", np.mean(dist), "px",
                    np.mean(dist0), note=note + "; goal ≤ 2 px"),
                row(f"silhouette: synthetic offset recovered, {case}", np.mean(rec), "share",
                    note="1 - median image error of the true outer-contour vertices, after "
                    "/ before"),
            ]
    return rows


def drawings(rig: Rig, pictures: bool = False) -> list[dict]:
    rows = []
    for name in DRAWINGS:
        img, truth, cam, marks = load_drawing(name)
        pose = pose_to_sketch(rig, cam, marks).pose
        before = model_silhouette(rig.posed_vertices(pose), rig.faces, cam, truth.shape).mask
        res = fit_silhouette(rig, pose, cam, img, joint_marks=marks)
        rows += [
            row(f"silhouette: drawing IoU, {name}", iou(res.mask, truth), "IoU",
                iou(before, truth), note=f"with the true figure; segmentation IoU "
                f"{iou(res.figure.mask, truth):.3f}; {res.iterations} solves; goal ≥ 0.85"),
            row(f"silhouette: drawing outline distance, {name}", _distance(res.mask, truth),
                "px", _distance(before, truth), note="true figure's boundary → model mask's"),
        ]
        fit_t = time_call(lambda img=img, pose=pose, cam=cam, marks=marks: fit_silhouette(
            rig, pose, cam, img, joint_marks=marks), repeat=3, warmup=1)
        pose_t = time_call(lambda cam=cam, marks=marks: pose_to_sketch(rig, cam, marks),
                           repeat=3, warmup=1)
        rows.append(row(f"silhouette: fit time, {name}", fit_t.median_ms, "ms",
                        pose_t.median_ms, note=f"baseline: pose_to_sketch; min "
                        f"{fit_t.min_ms:.0f} ms; goal ≤ 1000 ms"))
        if pictures:
            picture(name, img, res.figure.mask, before, res.mask, iou(before, truth),
                    iou(res.mask, truth))
    return rows


def picture(name: str, img: np.ndarray, figure: np.ndarray, before: np.ndarray,
            after: np.ndarray, iou0: float, iou1: float, height: int = 320) -> Path:
    """docs/img/silhouette_<name>.png: before | after, each the sketch with the model's mask
    (light red fill, red edge) and the edge of the figure followed (blue: the segmented
    sketch); the IoU printed is with the true figure."""
    k = height / img.shape[0]
    w = round(img.shape[1] * k)
    base = np.asarray(Image.fromarray(img).convert("RGB").resize((w, height),
                                                                Image.Resampling.LANCZOS))
    panels = []
    for mask, label in ((before, f"posed  IoU {iou0:.2f}"), (after, f"fitted  IoU {iou1:.2f}")):
        small = np.asarray(Image.fromarray(mask).resize((w, height), Image.Resampling.BOX))
        p = base.astype(float)
        p[small] = 0.75 * p[small] + 0.25 * np.array([230, 60, 40])
        p = draw_figure_edge(p.astype(np.uint8), figure, width=2)
        p = draw_figure_edge(p, mask, color=(210, 40, 30), width=1)
        im = Image.fromarray(p)
        ImageDraw.Draw(im).text((6, 4), label, fill=(20, 20, 20))
        panels.append(np.asarray(im))
    out = np.concatenate([panels[0], np.full((height, 6, 3), 255, np.uint8), panels[1]], axis=1)
    path = IMG / f"silhouette_{name}.png"
    with atomic_path(path) as tmp:
        Image.fromarray(out).quantize(64).save(tmp, format="PNG", optimize=True)
    return path


def precomputation(rig: Rig) -> list[dict]:
    """The one-off work of a rig's first fit (kept while the rig lives): its mesh edges and
    lattice system, against one warm fit of the first drawing."""
    t = time_call(lambda: (mesh_edges(rig.faces, rig.n_vertices), lattice_system(rig, "limbs")),
                  repeat=3, warmup=0)
    img, _, cam, marks = load_drawing(DRAWINGS[0])
    pose = pose_to_sketch(rig, cam, marks).pose
    f = time_call(lambda: fit_silhouette(rig, pose, cam, img, joint_marks=marks), repeat=3,
                  warmup=1)
    return [row("silhouette: first fit's precomputation per rig", t.median_ms, "ms",
                f.median_ms, note=f"mesh edges + lattice system; baseline: a warm fit of "
                f"{DRAWINGS[0]}")]


def run(pictures: bool = False) -> list[dict]:
    rig = Rig.of(load_character("mannequin"))
    t0 = time.perf_counter()
    rows = synthetic(rig) + drawings(rig, pictures) + precomputation(rig)
    rows.append(row("silhouette: whole benchmark", time.perf_counter() - t0, "s"))
    return rows


if __name__ == "__main__":
    from _common import format_table  # run as a script

    print(format_table(run(pictures="--pictures" in sys.argv)))
