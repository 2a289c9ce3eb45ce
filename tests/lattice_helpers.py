"""Synthetic characters for the lattice, binding, DFFD and deformation tests.

``make_arm()``: a closed tube along +x (shoulder at the origin, elbow at x = 0.3 m, wrist at
x = 0.6 m, radius 5 cm) with a smooth artist-style skin around the elbow, and its 3-joint
skeleton. Small (~500 vertices) so tests stay fast.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from vdanim.skeleton import Skeleton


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


@dataclass
class ArmCharacter:
    """Stands in for vdanim.character.Character in these tests (same attribute names)."""

    vertices: np.ndarray
    faces: np.ndarray
    skeleton: Skeleton
    skin_joints: np.ndarray | None = None
    skin_weights: np.ndarray | None = None
    lattice: object = field(default=None)


def make_arm(skin: bool = True) -> ArmCharacter:
    V, F = tube()
    sj, sw = arm_skin(V) if skin else (None, None)
    return ArmCharacter(V, F, arm_skeleton(), sj, sw)


def build_arm_lattice(arm: ArmCharacter, **options):
    """The arm's lattice at resolution 12 from its skin (``options`` go to build_lattice)."""
    from vdanim.lattice import build_lattice

    return build_lattice(arm.vertices, arm.skeleton, faces=arm.faces,
                         skin_joints=arm.skin_joints, skin_weights=arm.skin_weights,
                         resolution=12, **options)


# Module-scoped fixtures shared by test_binding, test_dffd and test_lattice: a test module
# imports the *_fixture objects and its tests ask for ``arm`` and ``lat`` / ``arm_lattice``
# (the same lattice under each file's name).

@pytest.fixture(scope="module", name="arm")
def arm_fixture() -> ArmCharacter:
    return make_arm()


@pytest.fixture(scope="module", name="lat")
def lat_fixture(arm):
    return build_arm_lattice(arm)


@pytest.fixture(scope="module", name="arm_lattice")
def arm_lattice_fixture(arm):
    return build_arm_lattice(arm)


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
