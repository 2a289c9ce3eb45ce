"""Mesh blending over the view sphere: both modes exact at keys, continuous, layered keeps limbs."""

import numpy as np
import pytest

from vdanim.blending import KeyMeshes, blend_vertices
from vdanim.character import load_character
from vdanim.deform import KeyDeformation
from vdanim.errors import InputError
from vdanim.lattice import character_lattice
from vdanim.pose import Pose
from vdanim.vdd import ViewDependentModel
from vdanim.viewsphere import ViewSphere


@pytest.fixture(scope="module")
def ch():
    return load_character("mannequin")


def _arm_pose(ch, angle):
    p = Pose.rest(ch.skeleton)
    p.rotations[ch.skeleton.index("L_Shoulder")] = [0.0, 0.0, angle]
    return p


def _bump(ch, seed, size=0.03, decay=False):
    lat = character_lattice(ch)
    rng = np.random.default_rng(seed)
    c = lat.vertices[rng.integers(lat.n_vertices)]
    r = np.linalg.norm(lat.vertices - c, axis=1)
    off = size * np.exp(-((r / 0.15) ** 2))[:, None] * rng.normal(size=3)
    vw = None
    if decay:
        vw = np.clip(1 - np.linalg.norm(ch.vertices - c, axis=1) / 0.3, 0, 1)
    return KeyDeformation(off, vw)


DIRS = np.array([[0, 0, 1], [1, 0, 0], [0, 0, -1], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], float)


@pytest.fixture(scope="module")
def models(ch):
    angles = [-1.2, -0.4, 0.4, 1.2, 0.0, 0.8]
    return [ViewDependentModel(d, _arm_pose(ch, a), _bump(ch, i, decay=(i == 2)))
            for i, (d, a) in enumerate(zip(DIRS, angles, strict=True))]


@pytest.mark.parametrize("mode", ["vertex", "layered"])
def test_exact_at_every_key_viewpoint(ch, models, mode):
    sphere = ViewSphere(models, character=ch)
    keys = sphere.vertex_blender().meshes
    for i, m in enumerate(models):
        out = sphere.deform(m.viewpoint, mode)
        np.testing.assert_array_equal(out, keys[i])  # bit for bit
        np.testing.assert_allclose(out, m.mesh(ch), atol=1e-12)  # = deformed_vertices


def test_vertex_mode_is_equation_5(ch, models):
    sphere = ViewSphere(models, character=ch)
    d = np.array([0.3, 0.4, 0.8])
    idx, w = sphere.weights(d)
    ref = sum(wi * models[i].mesh(ch) for i, wi in zip(idx, w, strict=True))
    np.testing.assert_allclose(sphere.deform(d, "vertex"), ref, atol=1e-12)


@pytest.mark.parametrize("mode", ["vertex", "layered"])
def test_continuity_along_a_fine_orbit(ch, models, mode):
    """The largest vertex jump between neighbouring frames shrinks with the step."""
    sphere = ViewSphere(models, character=ch)
    out = np.empty((ch.n_vertices, 3))
    jumps = []
    for n in (24, 96):
        t = np.linspace(0.0, 2 * np.pi, n + 1)
        prev, big = None, 0.0
        for a in t:
            d = np.array([np.sin(a), 0.35, np.cos(a)])
            mesh = sphere.deform(d, mode, out=out).copy()
            if prev is not None:
                big = max(big, float(np.abs(mesh - prev).max()))
            prev = mesh
        jumps.append(big)
    assert jumps[1] < 0.4 * jumps[0]


def test_layered_blend_keeps_the_limb_length_vertex_blend_shrinks_it(ch):
    """Arm up and arm down seen from two sides: halfway, Eq. 5 averages the hand toward the
    shoulder; the layered blend rotates the arm, keeping the shoulder–hand distance."""
    sk = ch.skeleton
    up, down = _arm_pose(ch, 1.4), _arm_pose(ch, -1.4)
    models = [ViewDependentModel([0, 0, 1.0], up), ViewDependentModel([1.0, 0, 0], down)]
    sphere = ViewSphere(models, character=ch)
    hand = np.linalg.norm(ch.vertices - sk.rest_positions[sk.index("L_Hand")], axis=1) < 0.05
    assert hand.sum() > 10
    shoulder = sk.rest_positions[sk.index("L_Shoulder")]
    rest_len = np.linalg.norm(ch.vertices[hand].mean(0) - shoulder)
    mid = np.array([1.0, 0.0, 1.0])
    lv = np.linalg.norm(sphere.deform(mid, "vertex")[hand].mean(0) - shoulder)
    ll = np.linalg.norm(sphere.deform(mid, "layered")[hand].mean(0) - shoulder)
    assert abs(ll - rest_len) < 0.02 * rest_len
    assert lv < 0.5 * rest_len


def test_base_fills_uncovered_directions(ch):
    """One-sided keys: opposite them the mesh is the base pose, undeformed."""
    base = _arm_pose(ch, 0.3)
    models = [ViewDependentModel(d, _arm_pose(ch, a), _bump(ch, i))
              for i, (d, a) in enumerate(zip(DIRS[:3], [-1.0, 0.0, 1.0], strict=True))]
    sphere = ViewSphere(models, character=ch, base=base)
    assert sphere.kind == "great_circle"
    for mode in ("vertex", "layered"):
        np.testing.assert_allclose(sphere.deform(np.array([-1.0, 0, 0]), mode),
                                   ch.posed_vertices(base), atol=1e-12)


@pytest.mark.parametrize("mode", ["vertex", "layered"])
def test_float32_and_out(ch, models, mode):
    s64 = ViewSphere(models, character=ch)
    s32 = ViewSphere(models, character=ch, dtype=np.float32)
    d = np.array([0.2, -0.3, 0.9])
    out = np.empty((ch.n_vertices, 3), np.float32)
    r = s32.deform(d, mode, out=out)
    assert r is out and r.dtype == np.float32
    np.testing.assert_allclose(r, s64.deform(d, mode), atol=1e-5)
    with pytest.raises(InputError, match="out must be"):
        s32.deform(d, mode, out=np.empty((ch.n_vertices, 3)))


def test_blend_vertices_in_place():
    rng = np.random.default_rng(0)
    meshes = [rng.normal(size=(1000, 3)) for _ in range(3)]
    out = np.empty((1000, 3))
    w = [0.2, 0.5, 0.3]
    blend_vertices(meshes, w, out, block=97)  # blocks that do not divide the size
    np.testing.assert_allclose(out, sum(a * b for a, b in zip(w, meshes, strict=True)),
                               atol=1e-15)
    blend_vertices(meshes, [0.0, 1.0, 0.0], out)
    np.testing.assert_array_equal(out, meshes[1])
    with pytest.raises(InputError, match="one weight per mesh"):
        blend_vertices(meshes, [1.0], out)
    with pytest.raises(InputError, match="dtype"):
        blend_vertices([m.astype(np.float32) for m in meshes], w, out)


def test_key_meshes_need_a_base_for_rest_weight():
    km = KeyMeshes(np.zeros((2, 5, 3)))
    with pytest.raises(InputError, match="base"):
        km.blend([0], [0.5], 0.5)


def test_deform_errors(ch, models):
    with pytest.raises(InputError, match="character"):
        ViewSphere(models).deform(np.array([0, 0, 1.0]))
    with pytest.raises(InputError, match="blend mode"):
        ViewSphere(models, character=ch).deform(np.array([0, 0, 1.0]), "mesh")
    with pytest.raises(InputError, match=r"\.pose"):
        ViewSphere.from_viewpoints(DIRS, character=ch).deform(np.array([0, 0, 1.0]))
    with pytest.raises(InputError, match="dtype"):
        ViewSphere(models, dtype=np.int32)
