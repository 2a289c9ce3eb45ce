"""Generate the bundled example project, ``examples/mannequin/``: six pencil-like line drawings
of the posed mannequin from the paper's six directions (Fig. 6a: front, back, left, right, top
and bottom, the top and bottom ones close up with strong perspective), each in its own pose,
the right-hand one with its right leg stretched by a lattice (DFFD) deformation that no pose
can give — and the marks a user would click on them, jittered like hand clicks; then the
shot (issue 15): three more sketches of a second pose (arms up: ``cheer_front``,
``cheer_left``, ``cheer_back``) and the project's ``timeline`` — IK keys, a view-dependent
segment with two keyframes (front/left/back, then the three cheer sketches), IK again —
with its own keyframed camera through the key viewpoints (``timeline.camera_path``); the
view sphere (``view_sphere.sketches``) stays the six.

    .venv/bin/python examples/make_mannequin_example.py            # writes examples/mannequin
    .venv/bin/python examples/make_mannequin_example.py --out DIR

What it writes:

- ``project.json`` — the project as a user would set it up: the mannequin, the surface points
  used as rigid marks, one entry per sketch (image, camera model, rigid / joint / point
  marks), the camera path of the demo's orbit, the view sphere's six keys, the shot's
  timeline;
- ``sketches/<view>.png`` — 512 × 512 line drawings: the posed (and deformed) mannequin
  rendered with the toon renderer in white, then turned into wobbly pencil strokes with
  light hatching on paper (numpy + scipy + Pillow);
- ``ground_truth.json`` — the cameras, poses and deformation the drawings were made with and
  the marks before jitter. The pipeline never reads it; only the tests do.

Everything is seeded: running it again gives the same marks, and the same drawings on the
same renderer.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vdanim.atomic import atomic_write_text
from vdanim.camera import Camera
from vdanim.deform import KeyDeformation, deformed_vertices
from vdanim.io import load_character
from vdanim.pose import Pose
from vdanim.project import MarksUpdate, create_project

SEED = 2004          #: the paper's year
SIZE = 512           #: sketch width and height, pixels
JITTER_PX = 1.5      #: σ of the hand-click jitter on every mark, pixels per coordinate
FILL = 0.86          #: the drawing fills this fraction of the sketch's larger side

#: points on the mesh used as rigid marks (paper §4.2: "a point on the base mesh itself"):
#: name → mesh vertex of the mannequin (found by their rest positions: the nose is the
#: head's most forward vertex, the heels the feet's most backward ones, …)
SURFACE_POINTS = {
    "nose": 14263, "occiput": 14205, "crown": 14225, "chest": 1092, "upper_back": 1864,
    "belly": 2249, "lower_back": 2392, "groin": 3207, "buttocks": 3203,
    "L_toe": 20200, "R_toe": 18998, "L_heel": 20106, "R_heel": 18904,
}

TORSO = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "Spine2", "Spine3", "Neck", "L_Collar",
         "R_Collar", "L_Shoulder", "R_Shoulder"]
HEAD = ["Head"]
LEGS = {"L": ["L_Knee", "L_Ankle", "L_Foot"], "R": ["R_Knee", "R_Ankle", "R_Foot"]}
ARMS = {"L": ["L_Elbow", "L_Wrist"], "R": ["R_Elbow", "R_Wrist"]}
#: the chains an animator selects for a moved limb (paper §4.3.1: short chains, one bone
#: each here): chain root first, marked end effector last
CHAINS = {
    "L_arm": [["L_Shoulder", "L_Elbow"], ["L_Elbow", "L_Wrist"]],
    "R_arm": [["R_Shoulder", "R_Elbow"], ["R_Elbow", "R_Wrist"]],
    "L_leg": [["L_Hip", "L_Knee"], ["L_Knee", "L_Ankle"], ["L_Ankle", "L_Foot"]],
    "R_leg": [["R_Hip", "R_Knee"], ["R_Knee", "R_Ankle"], ["R_Ankle", "R_Foot"]],
    "head": [["Neck", "Head"]],
}
#: a rigid mark must stay this close to its rest position in the drawing (metres); marks that
#: the pose or the lattice drags further are left out of the camera's marks
RIGID_TOL_M = 0.002
#: the proportions of the sketch drawn unlike the mannequin: broad shoulders (collar bones
#: ×1.3) and hips (×1.25), short legs (thigh and shin ×0.85)
WIDE_SHORT = {"L_Shoulder": 1.3, "R_Shoulder": 1.3, "L_Hip": 1.25, "R_Hip": 1.25,
              "L_Knee": 0.85, "R_Knee": 0.85, "L_Ankle": 0.85, "R_Ankle": 0.85}


def _rot(axis: str, deg: float) -> list[float]:
    v = [0.0, 0.0, 0.0]
    v["xyz".index(axis)] = float(np.radians(deg))
    return v


def _swing(rest: tuple[float, float, float], target: tuple[float, float, float]
           ) -> list[float]:
    """Exponential map of the rotation turning the rest bone direction ``rest`` toward
    ``target`` about an axis perpendicular to both: a swing with no twist about the bone
    (which the marks of a sketch cannot show, so the pose stays recoverable)."""
    a = np.asarray(rest, float) / np.linalg.norm(rest)
    b = np.asarray(target, float) / np.linalg.norm(target)
    axis = np.cross(a, b)
    angle = float(np.arctan2(np.linalg.norm(axis), a @ b))
    return (axis / np.linalg.norm(axis) * angle).tolist()


@dataclass
class Scene:
    """One sketch: where it is seen from, how, in which pose.

    direction: the viewpoint (from the root toward the camera). distance: metres (projective).
    model: camera model of the drawing and of its recovery. up: image up. pose: {joint:
    exponential map, radians}. limbs: the moved limbs (keys of :data:`CHAINS`), posed by
    their chains. rigid: candidate rigid marks (joints and surface points; those that moved
    are dropped, :data:`RIGID_TOL_M`). stretch: (joint, factor) — the bone below the joint
    stretched by a lattice deformation. points: silhouette points of the stretched limb to
    mark (Algorithm 2). silhouette: the key deformation also follows the drawn outline
    (issue 14). scales: {joint: factor} — the figure drawn in other proportions than the
    mannequin's (its bones' lengths, ``Pose.scales``), recovered by the project with
    ``recover_model`` and the ``view`` hint (the stretch fit, issue 10).
    """

    name: str
    direction: tuple[float, float, float]
    model: str
    pose: dict[str, list[float]]
    limbs: list[str]
    rigid: list[str]
    distance: float = 12.0
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    stretch: tuple[str, float] | None = None
    points: int = 0
    silhouette: bool = False
    scales: dict[str, float] | None = None
    recover_model: str | None = None
    view: str | None = None
    notes: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def chains(self) -> list[list[str]]:
        return [c for limb in self.limbs for c in CHAINS[limb]]


def scenes() -> list[Scene]:
    """The six sketches (paper Fig. 6a)."""
    legs = LEGS["L"] + LEGS["R"]
    return [
        Scene("front", (0.18, 0.10, 0.98), "weak_perspective",
              {"L_Shoulder": _rot("z", 65), "L_Elbow": _rot("y", -70),
               "R_Shoulder": _rot("z", 75), "R_Elbow": _rot("y", 25)},
              ["L_arm", "R_arm"],
              TORSO + HEAD + legs + ["nose", "chest", "belly", "groin", "L_toe", "R_toe"],
              silhouette=True, notes="waving with the left hand; its outline followed"),
        Scene("back", (-0.22, 0.14, -0.96), "affine",
              {"L_Shoulder": _rot("z", -55), "L_Elbow": _rot("y", 95),
               "R_Shoulder": _rot("z", 55), "R_Elbow": _rot("y", -95)},
              ["L_arm", "R_arm"],
              TORSO + HEAD + legs + ["occiput", "upper_back", "lower_back", "buttocks",
                                     "L_heel", "R_heel"],
              scales=WIDE_SHORT, recover_model="auto", view="back",
              notes="hands on the hips, drawn broad-shouldered and short-legged: not the "
                    "mannequin's proportions (the stretch fit finds them)"),
        Scene("left", (0.97, 0.12, 0.20), "affine",
              {"L_Hip": _rot("x", -35), "L_Knee": _rot("x", 30), "R_Hip": _rot("x", 25),
               "R_Knee": _rot("x", 20), "L_Shoulder": _swing((1, 0, 0), (0.3, -0.85, -0.45)),
               "R_Shoulder": _swing((-1, 0, 0), (-0.3, -0.85, 0.45)),
               "L_Elbow": _rot("y", -40)},
              ["L_arm", "R_arm", "L_leg", "R_leg"],
              TORSO + HEAD + ["nose", "occiput", "chest", "upper_back", "belly"],
              notes="striding, arms swinging"),
        Scene("right", (-0.96, 0.15, -0.22), "projective",
              {"R_Hip": _rot("x", -70), "R_Knee": _rot("x", 10),
               "L_Shoulder": _rot("z", -30), "R_Shoulder": _rot("z", 30),
               "R_Elbow": _rot("y", 40), "L_Elbow": _rot("y", -40)},
              ["L_arm", "R_arm", "R_leg"],
              TORSO + HEAD + LEGS["L"] + ["nose", "occiput", "chest", "upper_back", "belly",
                                          "L_toe", "L_heel"],
              distance=3.6, stretch=("R_Knee", 1.45), points=16,
              notes="a high kick with the right leg stretched (the paper's Hugo): a mesh "
                    "deformation, not a pose"),
        Scene("top", (0.16, 0.96, 0.24), "projective",
              {"L_Shoulder": _swing((1, 0, 0), (0.35, 0.0, 0.9)),
               "R_Shoulder": _swing((-1, 0, 0), (-0.35, 0.0, 0.9)),
               "L_Elbow": _rot("y", -15), "R_Elbow": _rot("y", 15)},
              ["L_arm", "R_arm"],
              TORSO + HEAD + legs + ["nose", "crown", "occiput", "chest", "L_toe", "R_toe"],
              distance=1.8, up=(0.0, 0.0, -1.0),
              notes="arms stretched forward, seen from close above: strong perspective"),
        Scene("bottom", (0.10, -0.96, 0.26), "projective",
              {"Neck": _rot("x", 30), "L_Shoulder": _rot("z", 50),
               "R_Shoulder": _rot("z", -50), "L_Elbow": _rot("z", 40),
               "R_Elbow": _rot("z", -40)},
              ["L_arm", "R_arm", "head"],
              TORSO + legs + ["chest", "belly", "groin", "L_toe", "R_toe", "L_heel",
                              "R_heel"],
              distance=2.0, up=(0.0, 0.0, 1.0),
              notes="arms up, looking down at a camera close below: strong perspective"),
    ]


#: the view sphere's sketches (the orbit's keys); the others are keyframes of the shot only
VIEWS = ["front", "back", "left", "right", "top", "bottom"]


def shot_scenes() -> list[Scene]:
    """The shot's second keyframe (issue 15): three sketches of another pose — arms up in a
    V, the left knee lifted — seen from about the directions of the first keyframe's three
    (front, left, back), so the view sphere itself changes over the shot."""
    pose = {"L_Shoulder": _rot("z", 55), "R_Shoulder": _rot("z", -55),
            "L_Elbow": _rot("y", -35), "R_Elbow": _rot("y", 35),
            "L_Hip": _rot("x", -60), "L_Knee": _rot("x", 70)}
    limbs = ["L_arm", "R_arm", "L_leg"]
    still = TORSO + HEAD + LEGS["R"]
    return [
        Scene("cheer_front", (0.08, 0.16, 0.98), "weak_perspective", pose, limbs,
              still + ["nose", "chest", "belly", "R_toe"],
              notes="the shot's second keyframe: arms up, left knee lifted (front)"),
        Scene("cheer_left", (0.94, 0.20, 0.28), "affine", pose, limbs,
              still + ["nose", "occiput", "chest", "upper_back", "belly"],
              notes="the shot's second keyframe (left)"),
        Scene("cheer_back", (-0.10, 0.18, -0.98), "affine", pose, limbs,
              still + ["occiput", "upper_back", "lower_back", "buttocks", "R_heel"],
              notes="the shot's second keyframe (back)"),
    ]


#: the shot's IK poses (issue 15): standing with the arms down, then turning toward the
#: camera while the left arm rises (the wave of the front sketch)
SHOT_POSES = {
    "arms_down": {"L_Shoulder": _rot("z", -70), "R_Shoulder": _rot("z", 70)},
    "turn_and_reach": {"Spine2": _rot("y", 20), "Head": _rot("y", 15),
                       "L_Shoulder": _rot("z", 35), "R_Shoulder": _rot("z", 65),
                       "L_Elbow": _rot("y", -30)},
}
#: the shot's camera (time s, azimuth °, elevation °), or a sketch's name: the camera
#: passes through that sketch's viewpoint (as drawn) at that time
SHOT_CAMERA = [(0.0, -55.0, 12.0), (1.5, -25.0, 10.0), (2.4, "front"), (3.3, "left"),
               (4.5, "back"), (6.0, 235.0, 16.0)]
#: IK [0, 1.5] → view-dependent [1.5, 4.5] (keyframes at 1.5 and 4.5) → IK [4.5, 6]
SHOT_TIMES = (0.0, 1.5, 4.5, 6.0)


def shot_timeline(ch, root: np.ndarray) -> dict:
    """The ``timeline`` of project.json: the shot, with its own camera path."""
    sk = ch.skeleton

    def pose(name: str) -> dict:
        p = Pose.rest(sk)
        for j, v in SHOT_POSES[name].items():
            p.rotations[sk.index(j)] = v
        return p.to_dict()

    dirs = {sc.name: np.asarray(sc.direction, float) for sc in scenes()}
    keys = []
    for t, *where in SHOT_CAMERA:
        if isinstance(where[0], str):
            d = dirs[where[0]] / np.linalg.norm(dirs[where[0]])
            eye = [round(float(c), 6) for c in root + 3.2 * d]
        else:
            eye = _eye(root, *where)
        keys.append({"time": t, "eye": eye, "target": "root", "fov_deg": 40.0})
    t0, t1, t2, t3 = SHOT_TIMES
    return {
        # layered: the key poses blended as rotations, so the limbs keep their length while
        # arms-down and arms-up keys mix (Eq. 5's vertex blend shortens them; animation.md)
        "mode": "layered",
        "camera_path": {"keys": keys, "interpolation": "smooth"},
        "segments": [
            {"kind": "ik", "start": t0, "end": t1,
             "keys": [{"time": t0, "pose": pose("arms_down")},
                      {"time": t1, "pose": pose("turn_and_reach")}]},
            {"kind": "view_dependent", "start": t1, "end": t2,
             "keyframes": [{"time": t1, "sketches": ["front", "left", "back"]},
                           {"time": t2, "sketches": [sc.name for sc in shot_scenes()]}]},
            {"kind": "ik", "start": t2, "end": t3,
             "keys": [{"time": t3, "pose": pose("arms_down")}]},
        ]}


# ------------------------------------------------------------------------------------------
# ground truth: pose, deformation, camera
# ------------------------------------------------------------------------------------------
def with_surface_points(ch):
    """The mannequin with :data:`SURFACE_POINTS` as named surface points (one corner of a
    face holding the vertex, barycentric one-hot)."""
    F = ch.faces
    for name, v in SURFACE_POINTS.items():
        f, k = np.argwhere(F == v)[0]
        b = [0.0, 0.0, 0.0]
        b[int(k)] = 1.0
        ch = ch.add_surface_point(name, int(f), b)
    return ch


def scene_scales(ch, scene: Scene) -> np.ndarray | None:
    """(J,) the scene's bone scales (None: the mannequin's proportions)."""
    if not scene.scales:
        return None
    s = np.ones(ch.skeleton.n_joints)
    for j, v in scene.scales.items():
        s[ch.skeleton.index(j)] = v
    return s


def scene_pose(ch, scene: Scene) -> Pose:
    sk = ch.skeleton
    p = Pose.rest(sk)
    for j, v in scene.pose.items():
        p.rotations[sk.index(j)] = v
    scales = scene_scales(ch, scene)
    return p if scales is None else p.with_scales(scales)


def stretch_deformation(ch, joint: str, factor: float) -> KeyDeformation:
    """A key deformation stretching the segment of limb below ``joint`` by ``factor``: each
    lattice vertex of the segment (and everything beyond it) moves along the bone, in the rest
    frame, by (factor − 1) × its distance below the joint, weighted by its bones."""
    lat = ch.default_rig.lattice
    sk = ch.skeleton
    j = sk.index(joint)
    child = [c for c in range(sk.n_joints) if sk.parents[c] == j][0]
    a, b = sk.rest_positions[j], sk.rest_positions[child]
    axis = (b - a) / np.linalg.norm(b - a)
    length = np.linalg.norm(b - a)
    below = np.zeros(sk.n_joints, bool)
    below[j] = True
    for c in range(sk.n_joints):   # topological order: parents first
        if sk.parents[c] >= 0 and below[sk.parents[c]]:
            below[c] = True
    w = np.asarray(lat.weights)[:, below].sum(axis=1)
    s = np.clip((lat.vertices - a) @ axis, 0.0, length)   # along the bone, clamped at its end
    offsets = ((factor - 1.0) * s * w)[:, None] * axis
    return KeyDeformation(offsets)


def frame_camera(scene: Scene, root: np.ndarray, mesh: np.ndarray) -> Camera:
    """The scene's camera, framed so the drawing fills :data:`FILL` of the sketch: the
    viewpoint exactly the scene's, the focal length (or scale) and principal point (or
    image offset) fitted to the projected mesh."""
    d = np.asarray(scene.direction, float)
    d /= np.linalg.norm(d)
    if scene.model == "projective":
        probe = Camera.look_at(root + scene.distance * d, root, scene.up, 1.0, (SIZE, SIZE))
        K, R, t = probe.decompose()
        xc = (R @ mesh.T).T + t
        u = xc[:, :2] / xc[:, 2:3]
        lo, hi = u.min(axis=0), u.max(axis=0)
        f = FILL * SIZE / float((hi - lo).max())
        c = SIZE / 2 - f * (lo + hi) / 2
        K = np.array([[f, 0, c[0]], [0, f, c[1]], [0, 0, 1.0]])
        return Camera.from_KRt(K, R, t, (SIZE, SIZE))
    probe = Camera.affine_look_at(d, root, scene.up, 1.0, (SIZE, SIZE), scene.model)
    u = probe.project(mesh)
    lo, hi = u.min(axis=0), u.max(axis=0)
    s = FILL * SIZE / float((hi - lo).max())
    P = probe.P.copy()
    P[:2, :3] *= s
    P[:2, 3] = 0.0
    u = mesh @ P[:2, :3].T
    P[:2, 3] = SIZE / 2 - (u.min(axis=0) + u.max(axis=0)) / 2
    return Camera(P, scene.model, (SIZE, SIZE))


def drawn_joints(ch, pose: Pose, key: KeyDeformation | None, names: list[str]) -> np.ndarray:
    """(N, 3) where the drawing shows the named joints: carried by the lattice with the
    deformation, as the mesh around them is (a stretched shin shows its ankle further down
    than the skeleton's, and that is where an animator clicks it)."""
    X = ch.marker_positions(names, pose)
    if key is None:
        return X
    lat = ch.default_rig.lattice
    moved = lat.bind(ch.marker_positions(names), clamp=True).apply(
        key.to_world(lat, ch.skeleton, pose))
    return X + moved


def silhouette_points(ch, scene: Scene, pose: Pose, key: KeyDeformation, cam: Camera,
                      mesh: np.ndarray, n: int) -> list[int]:
    """``n`` mesh vertices on the silhouette of the stretched limb, as an animator clicks
    them along the outline of the sketch: at evenly spaced stations down the limb, the vertex
    furthest out on either side of its projected axis."""
    sk = ch.skeleton
    joint = scene.stretch[0]
    j = sk.index(joint)
    limb = np.zeros(sk.n_joints, bool)
    limb[j] = True
    for c in range(sk.n_joints):
        if sk.parents[c] >= 0 and limb[sk.parents[c]]:
            limb[c] = True
    owner = ch.skin_joints[np.arange(ch.n_vertices), np.argmax(ch.skin_weights, axis=1)]
    verts = np.flatnonzero(limb[owner])
    X = sk.joint_positions(pose)
    child = [c for c in range(sk.n_joints) if sk.parents[c] == j][0]
    a2, b2 = cam.project(X[[j, child]])
    u = cam.project(mesh[verts])
    axis = b2 - a2
    along = (u - a2) @ axis / (axis @ axis)
    side = (u - a2) @ np.array([-axis[1], axis[0]]) / np.linalg.norm(axis)
    out = []
    stations = np.linspace(0.15, along.max() - 0.04, n // 2)
    for s in stations:
        near = np.abs(along - s) < 0.04
        if not near.any():
            continue
        idx = np.flatnonzero(near)
        out += [int(verts[idx[np.argmax(side[idx])]]), int(verts[idx[np.argmin(side[idx])]])]
    return list(dict.fromkeys(out))[:n]


# ------------------------------------------------------------------------------------------
# drawing
# ------------------------------------------------------------------------------------------
def pencil(render_rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A toon render of a white model (H, W, 3) uint8 → a pencil-like line drawing (H, W)
    uint8: the outlines as wobbly graphite strokes with grain, the shadow band as light
    diagonal hatching, on faintly textured paper."""
    from scipy import ndimage

    g = render_rgb.astype(np.float64).mean(axis=2) / 255.0
    H, W = g.shape
    ink = np.clip((0.55 - g) / 0.35, 0.0, 1.0)                     # outlines
    shade = ((g > 0.55) & (g < 0.9)).astype(float)                  # the shadow band
    yy, xx = np.mgrid[0:H, 0:W]
    hatch = ((xx + yy) % 6 < 1).astype(float) * shade * 0.35
    # a smooth random displacement: the hand does not follow the contour exactly
    disp = [ndimage.gaussian_filter(rng.normal(0, 1, (H, W)), 9) for _ in range(2)]
    disp = [d / (np.abs(d).max() + 1e-12) * 1.4 for d in disp]
    coords = np.array([yy + disp[0], xx + disp[1]])
    ink = ndimage.map_coordinates(ink, coords, order=1, mode="nearest")
    hatch = ndimage.map_coordinates(hatch, coords, order=1, mode="nearest")
    grain = 0.65 + 0.35 * rng.random((H, W))
    dark = np.clip(np.maximum(ink * grain, hatch * grain), 0.0, 1.0)
    dark = ndimage.gaussian_filter(dark, 0.55)
    paper = 0.975 + 0.02 * ndimage.gaussian_filter(rng.normal(0, 1, (H, W)), 2)
    img = paper * (1.0 - 0.85 * dark)
    return np.clip(img * 255.0, 0, 255).astype(np.uint8)


def draw(ch, mesh: np.ndarray, cam: Camera, rng: np.random.Generator, renderer) -> np.ndarray:
    rgb = renderer.render(mesh, ch.faces, cam, style="toon", color=(1.0, 1.0, 1.0),
                          background=(1.0, 1.0, 1.0))
    return pencil(rgb, rng)


# ------------------------------------------------------------------------------------------
# the project
# ------------------------------------------------------------------------------------------
def _xy(a: np.ndarray) -> list[float]:
    return [round(float(a[0]), 2), round(float(a[1]), 2)]


def make(out: Path) -> dict:
    """Write the example project to ``out`` (replacing it); returns the ground truth."""
    from PIL import Image

    from vdanim.render import Renderer

    base = load_character("mannequin")
    ch = with_surface_points(base)

    sk = ch.skeleton
    root = sk.rest_positions[0]
    if out.exists():
        shutil.rmtree(out)
    proj = create_project(out, "mannequin", name="mannequin")
    proj.character_spec.surface_points = {
        n: (int(ch.surface_points.faces[i]), tuple(float(b) for b in
                                                   ch.surface_points.barycentric[i]))
        for i, n in enumerate(ch.surface_points.names)}
    truth: dict = {"format": "vdanim-example-truth", "seed": SEED, "jitter_px": JITTER_PX,
                   "size": [SIZE, SIZE], "sketches": {}}
    with Renderer(SIZE, SIZE, outline_px=2.0) as renderer:
        for i, scene in enumerate(scenes() + shot_scenes()):
            # one random stream per use, so that changing one (e.g. a mark dropped as not
            # rigid) leaves the others as they were
            rng_draw, rng_rigid, rng_joint, rng_point = (
                np.random.default_rng([SEED, i, k]) for k in range(4))
            pose = scene_pose(ch, scene)
            key = None if scene.stretch is None else stretch_deformation(ch, *scene.stretch)
            mesh = deformed_vertices(ch, pose, key)
            cam = frame_camera(scene, root, mesh)
            png = out / "sketches" / f"{scene.name}.png"
            Image.fromarray(draw(ch, mesh, cam, rng_draw, renderer)).save(png, optimize=True)
            proj.add_sketch(png, scene.name, camera_model=scene.recover_model or scene.model,
                            silhouette=scene.silhouette, view=scene.view)
            # marks: rigid joints and surface points (the camera's), the chains' joints
            # (posing), silhouette points of the stretched limb (Algorithm 2)
            # (rigid: unmoved on the figure as drawn, in its own proportions)
            rest = Pose.rest(sk)
            if scene_scales(ch, scene) is not None:
                rest = rest.with_scales(scene_scales(ch, scene))
            rest_mesh = deformed_vertices(ch, rest, None)
            moved = np.linalg.norm(
                ch.marker_positions(scene.rigid, pose, vertices=mesh)
                - ch.marker_positions(scene.rigid, rest, vertices=rest_mesh), axis=1)
            rigid = [n for n, d in zip(scene.rigid, moved, strict=True) if d < RIGID_TOL_M]
            rigid_x = cam.project(ch.marker_positions(rigid, pose, vertices=mesh))
            joint_names = list(dict.fromkeys(j for c in scene.chains for j in c))
            joint_x = cam.project(drawn_joints(ch, pose, key, joint_names))
            pts = [] if not scene.points else silhouette_points(
                ch, scene, pose, key, cam, mesh, scene.points)
            pt_x = cam.project(mesh[pts]) if pts else np.zeros((0, 2))

            def jitter(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
                return x + rng.normal(0.0, JITTER_PX, x.shape)

            rj, jj = jitter(rigid_x, rng_rigid), jitter(joint_x, rng_joint)
            pj = jitter(pt_x, rng_point)
            proj.set_marks(scene.name, MarksUpdate(
                {n: tuple(_xy(x)) for n, x in zip(rigid, rj, strict=True)},
                {n: tuple(_xy(x)) for n, x in zip(joint_names, jj, strict=True)},
                [(int(v), tuple(_xy(x))) for v, x in zip(pts, pj, strict=True)],
                chains=scene.chains))
            truth["sketches"][scene.name] = {
                "notes": scene.notes, "dropped_rigid": [n for n in scene.rigid
                                                        if n not in rigid],
                "camera": cam.to_dict(), "model": scene.model,
                "scales": scene.scales,
                "viewpoint": cam.viewpoint(root).tolist(),
                "pose": pose.to_dict(),
                "deformation": None if scene.stretch is None else {
                    "kind": "stretch", "joint": scene.stretch[0], "factor": scene.stretch[1]},
                "marks_exact": {
                    "rigid": {n: x.tolist() for n, x in zip(rigid, rigid_x, strict=True)},
                    "joints": {n: x.tolist() for n, x in zip(joint_names, joint_x,
                                                             strict=True)},
                    "points": [[int(v), x.tolist()] for v, x in zip(pts, pt_x, strict=True)]},
                "deformed_points": [[int(v), mesh[v].tolist()] for v in pts],
            }
    proj.camera_path_spec = {
        "keys": [{"time": 0.0, "eye": _eye(root, 0, 25), "target": "root", "fov_deg": 40.0},
                 {"time": 1.0, "eye": _eye(root, 90, -30), "target": "root", "fov_deg": 40.0},
                 {"time": 2.0, "eye": _eye(root, 180, 30), "target": "root", "fov_deg": 40.0},
                 {"time": 3.0, "eye": _eye(root, 270, -30), "target": "root", "fov_deg": 40.0},
                 {"time": 4.0, "eye": _eye(root, 360, 25), "target": "root", "fov_deg": 40.0}],
        "interpolation": "smooth"}
    proj.view_sphere = {**proj.view_sphere, "sketches": list(VIEWS)}
    proj.timeline_spec = shot_timeline(ch, root)
    proj.render = {"size": [512, 512], "fps": 24.0, "style": "toon"}
    proj.save()
    atomic_write_text(out / "ground_truth.json", json.dumps(truth, indent=1) + "\n")
    return truth


def _eye(root: np.ndarray, az_deg: float, el_deg: float, radius: float = 3.2) -> list[float]:
    a, e = np.radians(az_deg), np.radians(el_deg)
    d = np.array([np.cos(e) * np.sin(a), np.sin(e), np.cos(e) * np.cos(a)])
    return [round(float(c), 6) for c in root + radius * d]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "mannequin"),
                    help="the project folder to write (replaced)")
    args = ap.parse_args(argv)
    truth = make(Path(args.out))
    for name, t in truth["sketches"].items():
        print(f"{name:<7} {t['model']:<17} viewpoint "
              + " ".join(f"{c:+.3f}" for c in t["viewpoint"])
              + f"  {len(t['marks_exact']['rigid'])} rigid, {len(t['marks_exact']['joints'])}"
              f" joint, {len(t['marks_exact']['points'])} point marks"
              + (f"  (not rigid: {', '.join(t['dropped_rigid'])})" if t["dropped_rigid"]
                 else ""))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
