"""Synthetic characters for the lattice, binding, DFFD and deformation tests.

``make_arm()``: a closed tube along +x (shoulder at the origin, elbow at x = 0.3 m, wrist at
x = 0.6 m, radius 5 cm) with a smooth artist-style skin around the elbow, and its 3-joint
skeleton. Small (~500 vertices) so tests stay fast. ``two_legs()``: two rigidly skinned
tubes a few centimetres apart (limbs that touch). Shared fixtures (``arm``, ``lat`` /
``arm_lattice``, ``arm_cells``, ``mannequin``, ``mannequin_lattice``) and measures
(``lattice_vs_skin``, ``face_multiplicity``) of the tests in tests/lattice/ and
tests/test_io_lattice.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.character import Character
from vdanim.lattice import build_lattice, skin_lattice
from vdanim.pose import Pose
from vdanim.rotations import expmap_to_matrix
from vdanim.skeleton import Skeleton
from vdanim.skinning import linear_blend


def translation(t: np.ndarray) -> np.ndarray:
    M = np.eye(4)
    M[:3, 3] = t
    return M


def arm_skeleton() -> Skeleton:
    rest = np.stack([translation([0.0, 0.0, 0.0]), translation([0.3, 0.0, 0.0]),
                     translation([0.3, 0.0, 0.0])])
    return Skeleton(["shoulder", "elbow", "wrist"], np.array([-1, 0, 1]), rest)


def tube(length: float = 0.6, radius: float = 0.05, n_around: int = 16, n_along: int = 31
         ) -> tuple[np.ndarray, np.ndarray]:
    """A closed tube along +x: (V, 3) vertices and (F, 3) outward triangles."""
    x = np.linspace(0.0, length, n_along)
    a = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    X, A = np.meshgrid(x, a, indexing="ij")
    ring = np.stack([X, radius * np.cos(A), radius * np.sin(A)], axis=-1).reshape(-1, 3)
    V = np.concatenate([ring, [[0.0, 0.0, 0.0], [length, 0.0, 0.0]]])
    idx = np.arange(n_along * n_around).reshape(n_along, n_around)
    i0 = idx[:-1]
    i1 = idx[1:]
    j0 = i0
    j1 = np.roll(i0, -1, axis=1)
    k0 = i1
    k1 = np.roll(i1, -1, axis=1)
    F = np.concatenate([np.stack([j0, k0, j1], -1).reshape(-1, 3),
                        np.stack([j1, k0, k1], -1).reshape(-1, 3)])
    c0, c1 = V.shape[0] - 2, V.shape[0] - 1
    first = idx[0]
    last = idx[-1]
    caps0 = np.stack([np.full(n_around, c0), np.roll(first, -1), first], -1)
    caps1 = np.stack([np.full(n_around, c1), last, np.roll(last, -1)], -1)
    return V, np.concatenate([F, caps0, caps1]).astype(np.int64)


def arm_skin(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A smooth two-bone skin: weight of the forearm rises from x = 0.25 to 0.35 m."""
    t = np.clip((V[:, 0] - 0.25) / 0.1, 0.0, 1.0)
    w1 = t * t * (3 - 2 * t)
    joints = np.tile(np.array([0, 1]), (V.shape[0], 1))
    return joints, np.stack([1 - w1, w1], axis=1)


def make_arm(skin: bool = True) -> Character:
    V, F = tube()
    sj, sw = arm_skin(V) if skin else (None, None)
    return Character(V, F, arm_skeleton(), sj, sw, name="arm")


def build_arm_lattice(arm: Character, **options):
    """The arm's lattice at resolution 12 from its skin (``options`` go to build_lattice)."""
    return build_lattice(arm.vertices, arm.skeleton, faces=arm.faces,
                         skin_joints=arm.skin_joints, skin_weights=arm.skin_weights,
                         resolution=12, **options)


# Module-scoped fixtures shared by the lattice tests, test_dffd and test_io_lattice: a test
# module imports the *_fixture objects and its tests ask for ``arm`` and ``lat`` /
# ``arm_lattice`` (the same lattice under each file's name), ``arm_cells``, ``mannequin``,
# ``mannequin_lattice``.

@pytest.fixture(scope="module", name="arm")
def arm_fixture() -> Character:
    return make_arm()


@pytest.fixture(scope="module", name="lat")
def lat_fixture(arm):
    return build_arm_lattice(arm)


@pytest.fixture(scope="module", name="arm_lattice")
def arm_lattice_fixture(arm):
    return build_arm_lattice(arm)


@pytest.fixture(scope="module", name="arm_cells")
def arm_cells_fixture(arm):
    """The paper's rule: vertex weights = volume fractions of the cells' bones."""
    return build_arm_lattice(arm, weights="cells")



@pytest.fixture(scope="module", name="mannequin_lattice")
def mannequin_lattice_fixture(mannequin):
    """The mannequin's default lattice (its default rig's, built on first use)."""
    rest = mannequin.posed_vertices(Pose.rest(mannequin.skeleton))     # built with defaults
    np.testing.assert_allclose(rest, mannequin.vertices, atol=1e-12)   # rest: exact
    return mannequin.default_rig.lattice


def split_nodes_across_edges(lattice, binding, edges: np.ndarray) -> np.ndarray:
    """(E,) bool: mesh edges (E, 2) whose two cells use *different* lattice vertices at one
    rest position (a node the two cells share at rest, but as separate copies): where a
    lattice that moves those copies apart would tear the mesh."""
    ca = lattice.tets[binding.cells[edges[:, 0]]]
    cb = lattice.tets[binding.cells[edges[:, 1]]]
    pa, pb = lattice.vertices[ca], lattice.vertices[cb]
    same_place = np.all(pa[:, :, None] == pb[:, None, :], axis=3)    # (E, 4, 4)
    same_index = ca[:, :, None] == cb[:, None, :]
    return (same_place & ~same_index).any(axis=(1, 2))


def max_gradient(lattice, offsets: np.ndarray) -> float:
    """The largest spectral norm over the cells of the gradient of the piecewise-linear
    displacement field that lattice ``offsets`` (L, 3) define."""
    X = lattice.vertices[lattice.tets]
    D = np.asarray(offsets)[lattice.tets]
    Ex = np.swapaxes(X[:, 1:] - X[:, :1], 1, 2)
    Ed = np.swapaxes(D[:, 1:] - D[:, :1], 1, 2)
    return float(np.linalg.norm(Ed @ np.linalg.inv(Ex), ord=2, axis=(1, 2)).max())


def stretch_ratio(vertices: np.ndarray, displacement: np.ndarray, edges: np.ndarray,
                  gradient: float) -> np.ndarray:
    """(E,) ‖d_a − d_b‖ / (G ‖x_a − x_b‖) per mesh edge: at most 1 when the displacement d is
    a continuous piecewise-linear field of largest gradient G along the edge, far above 1
    where the mesh tears."""
    dd = np.linalg.norm(displacement[edges[:, 0]] - displacement[edges[:, 1]], axis=1)
    dx = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
    return dd / (gradient * dx)


def face_multiplicity(tets: np.ndarray) -> np.ndarray:
    """(F,) how many of the cells ``tets`` (T, 4) hold each distinct triangle (≤ 2: conforming)."""
    faces = np.sort(tets[:, [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]].reshape(-1, 3), axis=1)
    _, counts = np.unique(faces, axis=0, return_counts=True)
    return counts


def random_rigid(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random rotation (3, 3) and translation (3,)."""
    return expmap_to_matrix(rng.normal(size=3)), rng.normal(size=3)


def random_poses(skeleton, sigma: float, n: int, seed: int) -> list[Pose]:
    """``n`` seeded poses with every joint rotated by N(0, sigma) radians per axis."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        pose = Pose.rest(skeleton)
        pose.rotations[:] = rng.normal(0.0, sigma, size=pose.rotations.shape)
        out.append(pose)
    return out


def lattice_vs_skin(ch, lat, poses) -> np.ndarray:
    """(P, V) distances between the lattice-posed mesh and the asset's own LBS."""
    b = lat.bind(ch.vertices)
    out = []
    for pose in poses:
        M = ch.skeleton.bone_transforms(pose)
        ref = linear_blend(ch.vertices, ch.skin_joints, ch.skin_weights, M)
        out.append(np.linalg.norm(b.apply(skin_lattice(lat, M)) - ref, axis=1))
    return np.array(out)


def two_legs(gap: float = 0.02, bridge: bool = False):
    """Two vertical tubes (radius 3 cm, 0.5 m long) ``gap`` apart, each rigidly skinned to
    its own bone, children of a root with no skin (the legs of a T-pose). ``bridge`` adds one
    triangle joining their bottom rings: a connected mesh across two unrelated bones."""
    V0, F0 = tube(length=0.5, radius=0.03, n_around=12, n_along=21)
    V0 = V0[:, [1, 0, 2]] * [1.0, -1.0, 1.0]                       # along −y
    off = 0.03 + gap / 2
    n = V0.shape[0]
    V = np.concatenate([V0 + [off, 0.0, 0.0], V0 - [off, 0.0, 0.0]])
    F = np.concatenate([F0, F0 + n])
    if bridge:
        bottom = np.flatnonzero(np.isclose(V0[:, 1], -0.5))[:12]    # the last ring
        i = bottom[np.argmin(V0[bottom, 0])]                       # left tube, inner side
        k = bottom[np.argsort(V0[bottom, 0])[1]]
        j = n + bottom[np.argmax(V0[bottom, 0])]                   # right tube, inner side
        F = np.concatenate([F, [[i, j, k]]])
    sj = np.repeat([[1], [2]], n, axis=0)
    rest = np.stack([translation([0.0, 0.0, 0.0]), translation([off, 0.0, 0.0]),
                     translation([-off, 0.0, 0.0])])
    sk = Skeleton(["root", "left", "right"], np.array([-1, 0, 0]), rest)
    return Character(V, F, sk, sj, np.ones((2 * n, 1)), name="two legs")


def legs_pose(sk):
    """A pose of :func:`two_legs`'s skeleton that moves the two legs apart."""
    pose = Pose.rest(sk)
    pose.rotations[1] = [0.5, 0.0, 0.3]
    pose.rotations[2] = [-0.4, 0.2, 0.0]
    return pose


def inside_points(lat, n, seed=0):
    """Random points inside random cells (uniform barycentric)."""
    rng = np.random.default_rng(seed)
    cells = rng.integers(0, lat.n_cells, n)
    b = rng.dirichlet(np.ones(4), n)
    return np.einsum("nk,nkd->nd", b, lat.vertices[lat.tets[cells]]), cells, b
