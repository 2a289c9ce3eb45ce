"""Write the test vectors the TypeScript runtime (web/vdanim-three) is checked against.

    python scripts/make_web_vectors.py            # (re)write web/vdanim-three/test/vectors/
    python scripts/make_web_vectors.py --check    # exit 1 if the committed files are stale

Every number comes from vdanim's own code path: :class:`vdanim.viewsphere.ViewSphere` for the
weights, :meth:`vdanim.blending.KeyLayers.state` for the layered pose blend,
:func:`vdanim.pose.interpolate_poses` for the slerp between poses and
:meth:`vdanim.blending.KeyMeshes.blend` for the vertex blend. Everything is seeded, so a run
gives the same files on any machine up to the last bits of the floating point.

tests/export/test_viewsphere_data.py regenerates them in memory (:func:`build_vectors`) and
checks that the committed files still match (1e-9), so a change in Python that the
TypeScript side does not follow fails the Python suite, and the Vitest suite fails until the
TypeScript follows the regenerated files.

Files (``viewsphere_<name>.json``, ``pose_blend.json``, ``vertex_blend.json``):

- viewsphere: ``viewpoints`` (K, 3) as given to ViewSphere, ``directions`` (N, 3) (random
  lengths), and per rule ``cases[]``: ``data`` (:func:`view_sphere_data`), ``idx`` (N, 3)
  (−1: a virtual or unused corner), ``w`` (N, 3), ``rest`` (N,).
- pose_blend: ``keys`` / ``base`` poses ``{"root": (3,), "quats": (J, 4) (w, x, y, z)}``
  (and ``"scales": (J,)`` for a pose with bone scales; ``stretched`` holds ``keys``,
  ``base`` and ``blends`` of poses with bone scales, blended in log space);
  ``blends[]`` ``{"idx", "w", "rest", "root", "quats"}``; ``interpolate`` ``{"poses",
  "cases": [{"a", "b", "t", "root", "quats"}]}``.
- vertex_blend: ``keys`` (K, V, 3), ``base`` (V, 3), ``blends[]`` ``{"idx", "w", "rest",
  "vertices" (V, 3)}``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from vdanim.atomic import atomic_write_text
from vdanim.blending import KeyLayers, KeyMeshes
from vdanim.export.viewsphere_data import view_sphere_data
from vdanim.pose import Pose, interpolate_poses
from vdanim.rotations import expmap_to_matrix
from vdanim.skeleton import Skeleton
from vdanim.viewsphere import ViewSphere

ROOT = Path(__file__).resolve().parents[1]
VECTORS = ROOT / "web" / "vdanim-three" / "test" / "vectors"

_AXES = np.vstack([np.eye(3), -np.eye(3)])
_TILT = expmap_to_matrix(np.array([0.3, -0.5, 0.2]))  # a generic turn, so no key is on an axis

#: name → key viewpoints (K, 3), any length; together they cover every ViewSphere kind
SPHERES: dict[str, np.ndarray] = {
    "single": np.array([[0.3, 0.2, 1.0]]),
    "pair": np.array([[0.0, 0.0, 2.0], [1.0, 0.4, -0.3]]),
    "pair_antipodal": np.array([[0.2, 0.1, 1.0], [-0.2, -0.1, -1.0]]),
    "hull_axes": _AXES @ _TILT.T,
    "hull_random12": np.random.default_rng(12).normal(size=(12, 3)),
    "great_circle_4": np.array([[1.0, 0, 0], [0, 0, 1.0], [-1.0, 0, 0], [0, 0, -1.0]]),
    "great_circle_3": np.array([[1.0, 0, 0], [0, 0, 1.0], [-1.0, 0, 0]]) @ _TILT.T,
    "one_sided_3": np.array([[0.0, 0, 1], [1.0, 0, 0.3], [0.2, 1.0, 0.5]]),
    "one_sided_face": np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0],
                                [0, 0, -1.0]]),
}
#: the sharpening rules and exponents each sphere is evaluated with
SETTINGS: list[tuple[str, float]] = [
    ("angular", 1.0), ("angular", 0.5), ("angular", 3.0), ("angular", np.inf),
    ("power", 2.5), ("power", np.inf),
]
N_DIRECTIONS = 200


def _directions(viewpoints: np.ndarray, sphere: ViewSphere, seed: int) -> np.ndarray:
    """N_DIRECTIONS random directions of random length (0.1 … 10), then every key and virtual
    viewpoint exactly (the snapping cases) and the antipode of every key."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(N_DIRECTIONS, 3)) * np.exp(rng.uniform(np.log(0.1), np.log(10.0),
                                                                (N_DIRECTIONS, 1)))
    extra = [viewpoints, -viewpoints]
    if sphere.triangulation is not None:
        extra.append(sphere.triangulation.virtual)
    return np.vstack([d, *extra])


def _round(x: Any, digits: int = 15) -> Any:
    """Outputs rounded to 1e-15 (inputs are stored exactly): the files stay small and both
    comparisons (1e-9 here, 1e-6 in Vitest) are far above the rounding."""
    return np.round(np.asarray(x, dtype=np.float64), digits).tolist()


def sphere_vectors(name: str) -> dict[str, Any]:
    """The vectors of one key set of :data:`SPHERES` under every rule of :data:`SETTINGS`."""
    vps = SPHERES[name]
    first = ViewSphere.from_viewpoints(vps)
    dirs = _directions(vps, first, seed=sum(map(ord, name)))
    cases = []
    for rule, alpha in SETTINGS:
        sphere = ViewSphere.from_viewpoints(vps, alpha, sharpening=rule)
        sw = sphere.weights_batch(dirs)
        cases.append({"data": view_sphere_data(sphere), "idx": sw.idx.tolist(),
                      "w": _round(sw.w), "rest": _round(sw.rest)})
    return {"name": name, "kind": first.kind, "viewpoints": vps.tolist(),
            "directions": dirs.tolist(), "cases": cases}


def _chain_skeleton(n: int) -> Skeleton:
    """A branching skeleton of n joints (parents 0, 0, 1, 2, ...), 0.3 apart."""
    parents = np.array([-1] + [max(0, k - 1) for k in range(1, n)])
    local = np.tile(np.eye(4), (n, 1, 1))
    local[1:, :3, 3] = [0.0, 0.3, 0.0]
    local[1, :3, 3] = [0.3, 0.0, 0.0]
    return Skeleton([f"j{k}" for k in range(n)], parents, local)


def _pose_dict(p: Pose) -> dict[str, Any]:
    """A pose as the vectors store it; ``scales`` only for a pose that has bone scales."""
    out = {"root": p.root.tolist(), "quats": p.quaternions().tolist()}
    if p.scales is not None:
        out["scales"] = _round(p.scales)
    return out


def _weight_cases(rng: np.random.Generator, n_keys: int) -> list[tuple[list[int], list[float],
                                                                       float]]:
    """Convex weight triples (idx, w, rest) of the kinds the view sphere gives: on a key, on
    an edge, inside a triangle, with and without the base, zero weights among the corners,
    and the base alone."""
    cases: list[tuple[list[int], list[float], float]] = [([k], [1.0], 0.0)
                                                         for k in range(n_keys)]
    cases += [([0, 2], [0.3, 0.7], 0.0), ([3, 1, 0], [0.5, 0.5, 0.0], 0.0), ([], [], 1.0),
              ([2], [0.25], 0.75), ([1, 3], [1.0, 0.0], 0.0), ([2, 0], [0.6, 0.0], 0.4)]
    for _ in range(24):
        m = int(rng.integers(1, 4))
        idx = rng.choice(n_keys, size=m, replace=False).tolist()
        with_base = bool(rng.random() < 0.4)
        w = rng.dirichlet(np.ones(m + with_base))
        cases.append((idx, w[:m].tolist(), float(w[m]) if with_base else 0.0))
    return cases


def pose_vectors() -> dict[str, Any]:
    """Layered-mode pose blends and pose slerps on a 6-joint skeleton."""
    rng = np.random.default_rng(7)
    sk = _chain_skeleton(6)
    J = sk.n_joints

    def random_pose(scale: float) -> Pose:
        axes = rng.normal(size=(J, 3))
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
        return Pose(rng.normal(scale=0.5, size=3), axes * rng.uniform(0, scale, (J, 1)))

    # wide poses (up to 3.1 rad: quaternions of opposite hemispheres), one with |v| > π
    # (w < 0 as vdanim stores it), and the base away from the rest pose
    keys = [random_pose(3.1) for _ in range(4)]
    wide = keys[0].rotations[:3] * (2.9 / np.linalg.norm(keys[0].rotations[:3], axis=1))[:, None]
    keys[0].rotations[:3] = wide
    keys[1].rotations[:3] = -0.97 * wide + rng.normal(scale=0.05, size=(3, 3))
    keys[3] = Pose(keys[3].root, keys[3].rotations * 1.35)
    base = random_pose(1.0)
    # KeyLayers.state reads only the rig's skeleton (it blends poses, not meshes)
    layers = KeyLayers(SimpleNamespace(skeleton=sk), keys, [None] * len(keys), base)
    blends = []
    for idx, w, rest in _weight_cases(rng, len(keys)):
        pose, _ = layers.state(idx, w, rest)
        blends.append({"idx": idx, "w": w, "rest": rest, **_pose_dict(pose)})
    # squash and stretch: the same poses, three of the keys and the base with bone scales
    # (key 2 without: it counts as ones), blended in log space (drawn from their own
    # generator, so the vectors above stay as they were)
    srng = np.random.default_rng(8)
    stretched = [k.with_scales(None if i == 2 else np.exp(srng.normal(scale=0.3, size=J)))
                 for i, k in enumerate(keys)]
    sbase = base.with_scales(np.exp(srng.normal(scale=0.3, size=J)))
    slayers = KeyLayers(SimpleNamespace(skeleton=sk), stretched, [None] * len(keys), sbase)
    sblends = []
    for idx, w, rest in _weight_cases(srng, len(keys)):
        pose, _ = slayers.state(idx, w, rest)
        sblends.append({"idx": idx, "w": w, "rest": rest, **_pose_dict(pose)})
    # slerp: wide pairs, a nearly equal pair (the lerp branch), t outside [0, 1]
    near = Pose(keys[0].root + 1e-3, keys[0].rotations + 1e-8)
    poses = [*keys, near, *stretched]          # 5, 6, 8: with scales; 7: without
    interp = []
    for a, b in [(0, 1), (1, 2), (2, 3), (3, 0), (0, 4), (5, 6), (6, 7), (0, 8)]:
        for t in (0.0, 0.2, 0.5, 0.9, 1.0, -0.3, 1.25):
            p = interpolate_poses(poses[a], poses[b], t)
            interp.append({"a": a, "b": b, "t": t, **_pose_dict(p)})
    return {"n_joints": J, "keys": [_pose_dict(p) for p in keys], "base": _pose_dict(base),
            "blends": blends,
            "stretched": {"keys": [_pose_dict(p) for p in stretched], "base": _pose_dict(sbase),
                          "blends": sblends},
            "interpolate": {"poses": [_pose_dict(p) for p in poses], "cases": interp}}


def vertex_vectors() -> dict[str, Any]:
    """Vertex-mode (paper Eq. 5) blends of 4 key meshes and a base of 30 vertices."""
    rng = np.random.default_rng(11)
    meshes = rng.normal(size=(4, 30, 3))
    base = rng.normal(size=(30, 3))
    km = KeyMeshes(meshes, base)
    blends = []
    for idx, w, rest in _weight_cases(rng, meshes.shape[0]):
        v = km.blend(idx, w, rest)
        blends.append({"idx": idx, "w": w, "rest": rest, "vertices": _round(v)})
    return {"keys": meshes.tolist(), "base": base.tolist(), "blends": blends}


def build_vectors() -> dict[str, dict[str, Any]]:
    """File name → the JSON object of every vector file."""
    out = {f"viewsphere_{name}.json": sphere_vectors(name) for name in SPHERES}
    out["pose_blend.json"] = pose_vectors()
    out["vertex_blend.json"] = vertex_vectors()
    return out


def dumps(obj: Any) -> str:
    """The files' JSON form: compact, strict (no NaN or Infinity), one trailing newline."""
    return json.dumps(obj, allow_nan=False, separators=(",", ":")) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="only compare with the committed files; exit 1 if any differs")
    args = ap.parse_args(argv)
    vectors = build_vectors()
    if args.check:
        stale = [n for n, v in vectors.items()
                 if not (VECTORS / n).is_file() or (VECTORS / n).read_text() != dumps(v)]
        for n in stale:
            print(f"stale: {VECTORS / n}")
        return 1 if stale else 0
    VECTORS.mkdir(parents=True, exist_ok=True)
    for name, obj in vectors.items():
        atomic_write_text(VECTORS / name, dumps(obj))
        print(f"wrote {VECTORS / name} ({(VECTORS / name).stat().st_size // 1024} KiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
