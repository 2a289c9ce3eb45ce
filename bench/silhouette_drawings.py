"""Loose pencil drawings of humanoids in other proportions than the mannequin, with their joints
known: the "real" test set of the silhouette fit (issue 14).

Each drawing is made from a pose of the mannequin's skeleton seen through a camera: its joints
are projected, and the figure is drawn around them in 2D in its own proportions — a wider body
(capsules along the spine, ``body`` × the mannequin's), thicker limbs (``limbs`` ×), a round
head (a circle, ``head`` metres in radius), mitten hands and feet — which is the true figure
(a mask). Its outer boundary is then drawn as a pencil would: wobbly strokes of random length
that do not always meet (``gaps`` of up to 12 px) or overlap, sometimes doubled, 1.6–2.6 px
wide, grey on a slightly uneven paper with specks of dust; interior lines (a belt, an arm
drawn across the body, a neck line, the knees) are drawn inside it. The joint marks are the
projected joints with 0.7 px of noise.

``python bench/silhouette_drawings.py`` writes ``tests/data/drawings/<name>.png`` (the
drawing, grey), ``<name>_truth.png`` (the true figure, 1 bit) and ``<name>.json`` (the joint
marks, the camera, the proportions) for every drawing of :data:`DRAWINGS`; everything is
seeded, so the files are reproduced exactly.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFilter
from scipy import ndimage
from skimage import measure

from vdanim.atomic import atomic_path, atomic_write_text
from vdanim.camera import Camera
from vdanim.io import load_character
from vdanim.pose import Pose
from vdanim.rotations import expmap_to_matrix, matrix_to_expmap

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "tests" / "data" / "drawings"
SIZE = (640, 800)                        # width, height of every drawing
#: the joints an animator marks on a drawing (posing moves the chains between them)
MARKED = ["Pelvis", "Spine1", "Spine3", "Neck", "Head", "L_Shoulder", "R_Shoulder", "L_Elbow",
          "R_Elbow", "L_Wrist", "R_Wrist", "L_Hip", "R_Hip", "L_Knee", "R_Knee", "L_Ankle",
          "R_Ankle"]


@dataclass(frozen=True)
class Drawing:
    """One drawing: a pose (joint → world direction of its bone, or an exp map), a camera
    (``front``/``three_quarter`` weak perspective, or ``perspective``), proportions and what
    is drawn inside."""

    name: str
    aims: dict = field(default_factory=dict)
    camera: str = "front"
    body: float = 1.25          # torso half-widths × the mannequin's
    limbs: float = 1.4          # limb radii × the mannequin's
    head: float = 0.11          # head radius, metres
    gaps: int = 3               # strokes that leave a 6–12 px gap
    interior: tuple[str, ...] = ("neck", "knees")
    seed: int = 0


DRAWINGS = (
    Drawing("stocky", {"L_Shoulder": (1, -1.4, 0.1), "R_Shoulder": (-1, -1.4, 0.1),
                       "L_Hip": (0.18, -1, 0), "R_Hip": (-0.18, -1, 0)},
            body=1.35, limbs=1.55, head=0.115, gaps=3, interior=("belt", "neck", "knees"),
            seed=1),
    Drawing("crossed_arm", {"L_Shoulder": (1, -1.2, 0), "R_Shoulder": (-0.3, -1, 0.3),
                            "R_Elbow": (1, 0.15, 0.6), "L_Hip": (0.1, -1, 0),
                            "R_Hip": (-0.15, -1, 0.1)},
            body=1.25, limbs=1.45, head=0.105, gaps=4, interior=("arm", "neck", "knees"),
            seed=2),
    Drawing("arms_up", {"L_Shoulder": (0.8, 1.0, 0), "R_Shoulder": (-0.9, 0.6, 0.2),
                        "R_Elbow": (-0.3, 1, 0.3), "L_Hip": (0.3, -1, 0),
                        "R_Hip": (-0.3, -1, 0)},
            camera="arms_up", body=1.2, limbs=1.4, head=0.11, gaps=3,
            interior=("belt", "knees"), seed=3),
    Drawing("three_quarter", {"L_Shoulder": (0.9, -1.3, -0.2), "R_Shoulder": (-0.8, -1.1, 0.5),
                              "R_Elbow": (-0.4, -0.5, 1.0), "L_Hip": (0.12, -1, -0.25),
                              "R_Hip": (-0.1, -1, 0.3), "R_Knee": (0, -1, -0.1)},
            camera="three_quarter", body=1.3, limbs=1.5, head=0.11, gaps=3,
            interior=("belt", "neck"), seed=4),
    Drawing("perspective", {"L_Shoulder": (1, -0.5, 0.3), "R_Shoulder": (-1, -0.8, 0),
                            "R_Elbow": (-0.6, -1, 0.4), "L_Elbow": (1, 0.6, 0.2),
                            "L_Hip": (0.25, -1, 0.1), "R_Hip": (-0.2, -1, -0.1)},
            camera="perspective", body=1.2, limbs=1.6, head=0.12, gaps=2,
            interior=("belt", "neck", "knees"), seed=5),
)

#: capsule radii (metres) of the mannequin's bones, measured on its mesh (median distance
#: of each bone's vertices from its axis), scaled by ``limbs`` or ``body``
LIMBS = {("L_Shoulder", "L_Elbow"): 0.048, ("L_Elbow", "L_Wrist"): 0.036,
         ("L_Hip", "L_Knee"): 0.066, ("L_Knee", "L_Ankle"): 0.042}
TORSO = {("Pelvis", "Spine1"): 0.125, ("Spine1", "Spine2"): 0.105, ("Spine2", "Spine3"): 0.12,
         ("Spine3", "Neck"): 0.125, ("L_Hip", "R_Hip"): 0.10,
         ("L_Shoulder", "R_Shoulder"): 0.055}


def camera_for(kind: str) -> Camera:
    target = (0.0, 0.9, 0.0)
    if kind == "front":
        return Camera.affine_look_at((0.0, 0.0, 1.0), target, scale=340, image_size=SIZE,
                                     model="weak_perspective")
    if kind == "arms_up":
        return Camera.affine_look_at((0.0, 0.0, 1.0), (0.0, 1.02, 0.0), scale=310,
                                     image_size=SIZE, model="weak_perspective")
    if kind == "three_quarter":
        return Camera.affine_look_at((0.55, 0.1, 1.0), target, scale=340, image_size=SIZE,
                                     model="weak_perspective")
    if kind == "perspective":
        return Camera.look_at((0.4, 1.1, 3.2), target, focal_px=1100, image_size=SIZE)
    raise ValueError(kind)


def pose_for(skeleton, aims: dict) -> Pose:
    """The pose whose bones in ``aims`` ({joint: world direction of the bone to its first
    child}) point that way, by the smallest rotation, the others at rest."""
    pose = Pose.rest(skeleton)
    for name, direction in aims.items():
        j = skeleton.index(name)
        child = [c for c in skeleton.children(j) if not skeleton.artificial[c]][0]
        W = skeleton.world_transforms(pose)
        parent_R = W[skeleton.parents[j], :3, :3]
        rest_R = skeleton.rest_local[j, :3, :3]
        offset = skeleton.rest_local[child, :3, 3]
        a = rest_R @ (offset / np.linalg.norm(offset))            # bone at rest, parent frame
        b = parent_R.T @ (np.asarray(direction, float) / np.linalg.norm(direction))
        axis = np.cross(a, b)
        s, c = np.linalg.norm(axis), float(a @ b)
        v = axis / s * np.arctan2(s, c) if s > 1e-12 else np.zeros(3)
        # rotation about the joint in its parent frame, expressed in the joint's rest frame
        R = rest_R.T @ expmap_to_matrix(v) @ rest_R
        pose.rotations[j] = matrix_to_expmap(R)
    return pose


def _capsule(draw: ImageDraw.ImageDraw, a: np.ndarray, b: np.ndarray, r: float) -> None:
    d = b - a
    n = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-9) * r
    draw.polygon([tuple(a + n), tuple(b + n), tuple(b - n), tuple(a - n)], fill=255)
    for p in (a, b):
        draw.ellipse([p[0] - r, p[1] - r, p[0] + r, p[1] + r], fill=255)


def figure_parts(spec: Drawing, camera: Camera, pose: Pose, skeleton) -> dict[str, np.ndarray]:
    """Masks (H, W) bool of the drawn figure's parts, in the drawing's proportions."""
    P3 = skeleton.joint_positions(pose)
    px = camera.project(P3)
    J = {n: px[skeleton.index(n)] for n in skeleton.names}

    def scale_at(name: str) -> float:          # pixels per metre at a joint
        X = P3[skeleton.index(name)]
        e = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0]]) + X
        q = camera.project(e)
        return float(np.mean(np.linalg.norm(q[1:] - q[0], axis=1)) / 0.01)

    W, H = SIZE
    parts: dict[str, Image.Image] = {}

    def part(name: str) -> ImageDraw.ImageDraw:
        parts[name] = Image.new("L", (W, H), 0)
        return ImageDraw.Draw(parts[name])

    d = part("torso")
    for (a, b), r in TORSO.items():
        _capsule(d, J[a], J[b], r * spec.body * scale_at(a))
    for side in "LR":
        for arm in ("arm", "leg"):
            d = part(f"{side}_{arm}")
            for (a, b), r in LIMBS.items():
                if (arm == "arm") != ("Shoulder" in a or "Elbow" in a):
                    continue
                a2, b2 = side + a[1:], side + b[1:]
                _capsule(d, J[a2], J[b2], r * spec.limbs * scale_at(a2))
            end, prev = (f"{side}_Wrist", f"{side}_Elbow") if arm == "arm" else \
                (f"{side}_Foot", f"{side}_Ankle")
            tip_dir = J[end] - J[prev]
            tip_dir /= max(np.linalg.norm(tip_dir), 1e-9)
            s = scale_at(end)
            if arm == "arm":                              # a mitten beyond the wrist
                _capsule(d, J[end], J[end] + 0.09 * s * tip_dir, 0.045 * s)
            else:                                         # a foot from the ankle to the toes
                _capsule(d, J[prev], J[end] + 0.06 * s * tip_dir, 0.042 * s)
    d = part("head")
    s = scale_at("Head")
    up = J["Head"] - J["Neck"]
    up /= max(np.linalg.norm(up), 1e-9)
    c = J["Head"] + 0.07 * s * up
    r = spec.head * s
    d.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=255)
    _capsule(d, J["Neck"], J["Head"], 0.05 * s)
    return {k: np.asarray(v) > 127 for k, v in parts.items()}


def _strokes(poly: np.ndarray, rng: np.random.Generator, gaps: int) -> list[np.ndarray]:
    """Pencil strokes along the polyline ``poly`` (K, 2): pieces of random length, wobbled,
    with small overlaps and ``gaps`` gaps of 6–12 px."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    total = s[-1]
    if total < 8:
        return []
    t = np.arange(0.0, total, 2.0)
    pts = np.column_stack([np.interp(t, s, poly[:, 0]), np.interp(t, s, poly[:, 1])])
    tang = np.gradient(pts, axis=0)
    normal = np.column_stack([-tang[:, 1], tang[:, 0]])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-9)
    cuts, pos = [], 0.0
    while pos < total:
        pos += rng.uniform(50, 180)
        cuts.append(min(pos, total))
    big = set(rng.choice(len(cuts), size=min(gaps, len(cuts)), replace=False).tolist())
    out, start = [], 0.0
    for k, end in enumerate(cuts):
        gap = rng.uniform(6, 12) if k in big else rng.uniform(-6, 2)
        a, b = start, end - max(gap, 0.0) + max(-gap, 0.0) * 0.5
        i = (t >= a) & (t <= min(b, total))
        if i.sum() >= 3:
            q = pts[i]
            u = np.linspace(0, 1, q.shape[0])
            wob = (rng.uniform(0.6, 1.6) * np.sin(2 * np.pi * (u * rng.uniform(0.5, 1.5)
                                                                 + rng.uniform())) +
                   rng.normal(0, 0.25, q.shape[0]))
            hook = rng.uniform(-2.5, 2.5) * np.maximum(0, (u - 0.85) / 0.15) ** 2
            out.append(q + (wob + hook)[:, None] * normal[i])
            if rng.uniform() < 0.25:                       # a second, sketchier pass
                out.append(q + (wob + rng.uniform(1.0, 2.0))[:, None] * normal[i])
        start = end if k in big else end + min(gap, 0.0)
    return out


def render(spec: Drawing) -> tuple[np.ndarray, np.ndarray, dict[str, list[float]], Camera]:
    """(drawing (H, W) uint8, true figure (H, W) bool, joint marks, camera) of ``spec``."""
    ch = load_character("mannequin")
    sk = ch.skeleton
    rng = np.random.default_rng(spec.seed)
    cam = camera_for(spec.camera)
    pose = pose_for(sk, spec.aims)
    parts = figure_parts(spec, cam, pose, sk)
    truth = np.zeros(parts["torso"].shape, dtype=bool)
    for m in parts.values():
        truth |= m
    W, H = SIZE
    k = 2                                                   # draw at 2×, then downsample
    img = Image.new("L", (W * k, H * k), 255)
    d = ImageDraw.Draw(img)
    lines: list[np.ndarray] = []
    for c in measure.find_contours(np.pad(truth, 1).astype(float), 0.5):
        lines += _strokes(np.column_stack([c[:, 1] - 0.5, c[:, 0] - 0.5]), rng, spec.gaps)
    for what in spec.interior:
        lines += _interior(what, spec, parts, truth, cam, pose, sk, rng)
    for ln in lines:
        grey = int(rng.uniform(60, 125))
        width = rng.uniform(1.6, 2.6) * k
        d.line([tuple(p) for p in ln * k], fill=grey, width=int(round(width)), joint="curve")
    img = img.filter(ImageFilter.GaussianBlur(0.6 * k)).resize((W, H), Image.LANCZOS)
    a = np.asarray(img, dtype=np.float64)
    yy, xx = np.mgrid[0:H, 0:W]
    paper = np.round(242 - 6 * (yy / H) + 4 * np.sin(xx / W * 3.0))   # uneven paper
    grain = np.where(rng.uniform(size=a.shape) < 0.02, rng.uniform(-35, -8, a.shape), 0.0)
    drawing = np.clip(np.round(paper * a / 255.0 + grain), 0, 255).astype(np.uint8)
    P = sk.joint_positions(pose)
    marks = {n: (cam.project(P[sk.index(n)]) + rng.normal(0, 0.7, 2)).round(2).tolist()
             for n in MARKED}
    return drawing, truth, marks, cam


def _interior(what: str, spec: Drawing, parts: dict, truth: np.ndarray, cam: Camera,
              pose: Pose, sk, rng: np.random.Generator) -> list[np.ndarray]:
    """Interior lines: ``belt`` (across the waist), ``arm`` (the right arm's outline where it
    lies over the body), ``neck`` (where head and torso meet), ``knees``."""
    P = cam.project(sk.joint_positions(pose))
    J = {n: P[sk.index(n)] for n in sk.names}
    inside = ndimage.binary_erosion(truth, iterations=4)

    def clipped(poly: np.ndarray) -> list[np.ndarray]:
        ok = inside[np.clip(poly[:, 1].astype(int), 0, truth.shape[0] - 1),
                    np.clip(poly[:, 0].astype(int), 0, truth.shape[1] - 1)]
        runs, cur = [], []
        for p, o in zip(poly, ok, strict=True):
            if o:
                cur.append(p)
            elif len(cur) > 4:
                runs.append(np.array(cur))
                cur = []
            else:
                cur = []
        if len(cur) > 4:
            runs.append(np.array(cur))
        return runs

    out: list[np.ndarray] = []
    if what == "belt":
        c = 0.55 * J["Spine1"] + 0.45 * J["Pelvis"]
        x = np.linspace(c[0] - 200, c[0] + 200, 200)
        y = c[1] + 0.0008 * (x - c[0]) ** 2 * rng.uniform(0.5, 1.5)
        for run in clipped(np.column_stack([x, y])):
            out += _strokes(run, rng, 0)
    elif what == "arm":
        arm = parts["R_arm"]
        for cont in measure.find_contours(np.pad(arm, 1).astype(float), 0.5):
            poly = np.column_stack([cont[:, 1] - 0.5, cont[:, 0] - 0.5])
            for run in clipped(poly):
                out += _strokes(run, rng, 1)
    elif what == "neck":
        n = J["Neck"]
        x = np.linspace(n[0] - 30, n[0] + 30, 40)
        y = n[1] + 0.01 * (x - n[0]) ** 2 / 3
        for run in clipped(np.column_stack([x, y])):
            out += _strokes(run, rng, 0)
    elif what == "knees":
        for side in "LR":
            k = J[f"{side}_Knee"]
            a = np.linspace(-0.9, 0.9, 20) + np.pi / 2
            poly = k + 9 * np.column_stack([np.cos(a), 0.6 * np.sin(a)])
            for run in clipped(poly):
                out += _strokes(run, rng, 0)
    return out


def write(spec: Drawing, folder: Path = OUT) -> None:
    drawing, truth, marks, cam = render(spec)
    folder.mkdir(parents=True, exist_ok=True)
    with atomic_path(folder / f"{spec.name}.png") as tmp:
        Image.fromarray(drawing).save(tmp, optimize=True)
    with atomic_path(folder / f"{spec.name}_truth.png") as tmp:
        Image.fromarray(truth).save(tmp, optimize=True)
    meta = {"name": spec.name, "image_size": list(SIZE), "camera": cam.to_dict(),
            "joint_marks": marks, "proportions": {"body": spec.body, "limbs": spec.limbs,
                                                  "head_radius_m": spec.head},
            "interior_lines": list(spec.interior), "gaps": spec.gaps,
            "made_by": "bench/silhouette_drawings.py"}
    atomic_write_text(folder / f"{spec.name}.json", json.dumps(meta, indent=1) + "\n")


def main(argv: list[str]) -> int:
    names = set(argv) or {d.name for d in DRAWINGS}
    for spec in DRAWINGS:
        if spec.name in names:
            write(spec)
            print(f"wrote {OUT / spec.name}.png, _truth.png, .json")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
