"""Meshes and scenes with known silhouettes for the silhouette-fit tests (plain helpers; the
fixtures are in conftest.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from vdanim.camera import Camera
from vdanim.pose import Pose

DRAWINGS = Path(__file__).resolve().parents[1] / "data" / "drawings"


def uv_sphere(radius: float = 1.0, centre=(0.0, 0.0, 0.0), n_lat: int = 48, n_lon: int = 96
              ) -> tuple[np.ndarray, np.ndarray]:
    """A closed UV sphere: (V, 3) vertices and (F, 3) outward (right-handed) triangles."""
    theta = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    T, P = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(T) * np.cos(P), np.cos(T), np.sin(T) * np.sin(P)], -1)
    V = np.concatenate([[[0, 1, 0]], ring.reshape(-1, 3), [[0, -1, 0]]]) * radius
    V = V + np.asarray(centre, dtype=float)
    idx = 1 + np.arange((n_lat - 1) * n_lon).reshape(n_lat - 1, n_lon)
    nxt = np.roll(idx, -1, axis=1)
    F = [np.stack([np.zeros(n_lon, int), nxt[0], idx[0]], -1)]
    F.append(np.stack([idx[:-1], nxt[:-1], idx[1:]], -1).reshape(-1, 3))
    F.append(np.stack([nxt[:-1], nxt[1:], idx[1:]], -1).reshape(-1, 3))
    south = V.shape[0] - 1
    F.append(np.stack([np.full(n_lon, south), idx[-1], nxt[-1]], -1))
    F = np.concatenate(F).astype(np.int64)
    return V, _outward(V, F, np.asarray(centre, dtype=float))


def cylinder(radius: float = 0.5, height: float = 2.0, n_around: int = 96, n_along: int = 20
             ) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder along y, centred at the origin (caps fanned from their centres)."""
    y = np.linspace(-height / 2, height / 2, n_along)
    a = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    Y, A = np.meshgrid(y, a, indexing="ij")
    ring = np.stack([radius * np.cos(A), Y, radius * np.sin(A)], -1).reshape(-1, 3)
    V = np.concatenate([ring, [[0, -height / 2, 0], [0, height / 2, 0]]])
    idx = np.arange(n_along * n_around).reshape(n_along, n_around)
    nxt = np.roll(idx, -1, axis=1)
    F = [np.stack([idx[:-1], idx[1:], nxt[:-1]], -1).reshape(-1, 3),
         np.stack([nxt[:-1], idx[1:], nxt[1:]], -1).reshape(-1, 3)]
    bottom, top = V.shape[0] - 2, V.shape[0] - 1
    F.append(np.stack([np.full(n_around, bottom), idx[0], nxt[0]], -1))
    F.append(np.stack([np.full(n_around, top), nxt[-1], idx[-1]], -1))
    F = np.concatenate(F).astype(np.int64)
    return V, _outward(V, F, np.zeros(3))


def box(lo, hi, n: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """A closed axis-aligned box from ``lo`` to ``hi`` (3,), each face an n × n grid."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    Vs, Fs, off = [], [], 0
    u = np.linspace(0, 1, n + 1)
    U, W = np.meshgrid(u, u, indexing="ij")
    for axis in range(3):
        for side in (0, 1):
            a, b = [k for k in range(3) if k != axis]
            P = np.zeros(U.shape + (3,))
            P[..., axis] = hi[axis] if side else lo[axis]
            P[..., a] = lo[a] + U * (hi[a] - lo[a])
            P[..., b] = lo[b] + W * (hi[b] - lo[b])
            idx = off + np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
            Fs.append(np.stack([idx[:-1, :-1], idx[1:, :-1], idx[:-1, 1:]], -1).reshape(-1, 3))
            Fs.append(np.stack([idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 3))
            Vs.append(P.reshape(-1, 3))
            off += (n + 1) ** 2
    V = np.concatenate(Vs)
    F = np.concatenate(Fs)
    # weld the faces' shared border vertices
    key = np.round(V, 9)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    V = V[first]
    F = inv.reshape(-1)[F]
    return V, _outward(V, F, (lo + hi) / 2)


def _outward(V: np.ndarray, F: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Flip the triangles whose normal points toward ``centre`` (convex meshes)."""
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    inward = np.einsum("ij,ij->i", n, V[F].mean(axis=1) - centre) < 0
    F = F.copy()
    F[inward] = F[inward][:, [0, 2, 1]]
    return F


def line_drawing(shape=(300, 240), gap: float = 0.0, width: int = 3, interior: bool = True
                 ) -> tuple[np.ndarray, np.ndarray]:
    """A synthetic drawing (H, W) uint8: a round head on a rounded body, dark lines ``width``
    px wide on white, the body's outline broken by a ``gap`` (pixels) on its right side, and
    with ``interior`` lines (a belt across the body, a line inside the head). Returns the
    drawing and the true filled figure (H, W) bool (the region the outline's stroke centres
    enclose)."""
    H, W = shape
    head = (W / 2 - 35, 30, W / 2 + 35, 100)
    body = (W / 2 - 60, 95, W / 2 + 60, 260)
    # PIL draws an outline inside its box: the strokes' middle is half a width further in
    h = width / 2
    truth = Image.new("L", (W, H), 0)
    dt = ImageDraw.Draw(truth)
    dt.ellipse((head[0] + h, head[1] + h, head[2] - h, head[3] - h), fill=255)
    dt.rounded_rectangle((body[0] + h, body[1] + h, body[2] - h, body[3] - h),
                         radius=30 - h, fill=255)
    truth_mask = np.asarray(truth) > 127
    img = Image.new("L", (W, H), 255)
    d = ImageDraw.Draw(img)
    d.ellipse(head, outline=40, width=width)
    d.rounded_rectangle(body, radius=30, outline=40, width=width)
    if gap > 0:
        y = (body[1] + body[3]) / 2
        d.rectangle((body[2] - width - 1, y - gap / 2, body[2] + 1, y + gap / 2), fill=255)
    if interior:
        y = 170
        d.line([(body[0] + 5, y), (body[2] - 5, y)], fill=40, width=width)      # a belt
        d.arc((W / 2 - 15, 55, W / 2 + 15, 80), 20, 160, fill=40, width=2)      # a mouth
    return np.asarray(img), truth_mask


def load_drawing(name: str) -> tuple[np.ndarray, np.ndarray, Camera, dict]:
    """(drawing (H, W) uint8, true figure (H, W) bool, camera, joint marks) of a drawing in
    tests/data/drawings."""
    meta = json.loads((DRAWINGS / f"{name}.json").read_text())
    img = np.asarray(Image.open(DRAWINGS / f"{name}.png"))
    truth = np.asarray(Image.open(DRAWINGS / f"{name}_truth.png")) > 0
    return img, truth, Camera.from_dict(meta["camera"]), meta["joint_marks"]


def front_camera(size=(640, 800), scale: float = 340.0) -> Camera:
    """The weak-perspective front camera the mannequin tests draw through."""
    return Camera.affine_look_at((0.0, 0.0, 1.0), (0.0, 0.9, 0.0), scale=scale,
                                 image_size=size, model="weak_perspective")


def arms_down_pose(skeleton) -> Pose:
    """The mannequin with its arms lowered 45°, away from the body, legs apart."""
    pose = Pose.rest(skeleton)
    pose.rotations[skeleton.index("L_Shoulder")] = [0.0, 0.0, -0.75]
    pose.rotations[skeleton.index("R_Shoulder")] = [0.0, 0.0, 0.75]
    pose.rotations[skeleton.index("L_Hip")] = [0.0, 0.0, 0.12]
    pose.rotations[skeleton.index("R_Hip")] = [0.0, 0.0, -0.12]
    return pose


def smooth_offsets(rig, pose: Pose, size: float, seed: int = 0, rounds: int = 6
                   ) -> np.ndarray:
    """(L, 3) smooth world lattice offsets at ``pose``: every lattice vertex pushed away from
    its nearest bone (a bulge) by up to ``size`` metres, modulated by a few random Gaussian
    bumps, then averaged over the lattice graph ``rounds`` times (no creases)."""
    sk = rig.skeleton
    Lp = rig.posed_lattice(pose)
    P = sk.joint_positions(pose)
    par = sk.parents
    real = ~sk.artificial
    seg = [(par[c], c) for c in range(1, sk.n_joints) if real[c] and real[par[c]]]
    a = np.array([P[i] for i, _ in seg])
    b = np.array([P[j] for _, j in seg])
    d = b - a
    dd = np.maximum((d * d).sum(1), 1e-12)
    t = np.clip(np.einsum("lsd,sd->ls", Lp[:, None] - a[None], d) / dd, 0, 1)
    foot = a[None] + t[..., None] * d[None]
    dist = np.linalg.norm(Lp[:, None] - foot, axis=2)
    k = np.argmin(dist, axis=1)
    rad = Lp - foot[np.arange(len(Lp)), k]
    rn = np.linalg.norm(rad, axis=1, keepdims=True)
    out = rad / np.maximum(rn, 1e-9) * np.minimum(rn / 0.05, 1.0)
    rng = np.random.default_rng(seed)
    mod = np.zeros(len(Lp))
    for c in Lp[rng.choice(len(Lp), 12, replace=False)]:
        mod += rng.uniform(0.3, 1.0) * np.exp(-((Lp - c) ** 2).sum(1) / (2 * 0.2 ** 2))
    out *= (0.4 + 0.6 * mod / mod.max())[:, None]
    T = rig.lattice.tets
    e = np.concatenate([T[:, [i, j]] for i in range(4) for j in range(i + 1, 4)])
    for _ in range(rounds):                          # neighbour averaging over cell edges
        acc = out.copy()
        cnt = np.ones(len(out))
        np.add.at(acc, e[:, 0], out[e[:, 1]])
        np.add.at(acc, e[:, 1], out[e[:, 0]])
        np.add.at(cnt, e[:, 0], 1)
        np.add.at(cnt, e[:, 1], 1)
        out = acc / cnt[:, None]
    return size * out / np.abs(out).max()
