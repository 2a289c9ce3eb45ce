"""Mesh blending over the view sphere: both modes exact at keys, continuous, layered keeps limbs."""

import numpy as np
import pytest

from vdanim.blending import BLOCK, KeyMeshes, blend_vertices
from vdanim.deform import KeyDeformation
from vdanim.errors import InputError
from vdanim.io import load_character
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
    lat = ch.default_rig.lattice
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


@pytest.mark.parametrize("sharpness", [1.0, 3.0])
def test_vertex_mode_is_equation_5(ch, models, rig, sharpness):
    """v = Σ wᵢ vⁱ with the sphere's weights, over directions all round the sphere; at α = 1
    the weights are the barycentric coordinates of the view in its hull triangle."""
    sphere = ViewSphere(models, sharpness, character=ch, blender=rig)
    keys = [m.mesh(ch) for m in models]
    rng = np.random.default_rng(5)
    for d in rng.normal(size=(12, 3)):
        idx, w = sphere.weights(d)
        assert 1 <= len(idx) <= 3 and abs(w.sum() - 1) < 1e-12
        ref = sum(wi * keys[i] for i, wi in zip(idx, w, strict=True))
        np.testing.assert_allclose(sphere.deform(d, "vertex"), ref, atol=1e-12)
        if sharpness == 1.0:  # the six axis keys: the weights are |d| / Σ|d| on the octant
            a = np.abs(d) / np.abs(d).sum()
            for i, wi in zip(idx, w, strict=True):
                axis = int(np.argmax(np.abs(DIRS[i])))
                assert abs(wi - a[axis]) < 1e-12 and np.sign(d[axis]) == DIRS[i][axis]


def _orbit_jumps(sphere, mode, ns, n_vertices, tilt=0.35):
    """The largest vertex jump (metres) between neighbouring frames of a full orbit at each
    frame count in ns (a tilted circle, so it crosses triangle edges at generic points)."""
    out = np.empty((n_vertices, 3))
    jumps = []
    for n in ns:
        t = np.linspace(0.0, 2 * np.pi, n + 1)
        prev, big = None, 0.0
        for a in t:
            d = np.array([np.sin(a), tilt + 0.2 * np.sin(2 * a), np.cos(a)])
            mesh = sphere.deform(d, mode, out=out).copy()
            if prev is not None:
                big = max(big, float(np.abs(mesh - prev).max()))
            prev = mesh
        jumps.append(big)
    return jumps


@pytest.fixture(scope="module")
def rig(ch):
    from vdanim.blending import MeshBlender

    return MeshBlender(ch)


@pytest.mark.parametrize("sharpness, ns", [(1.0, (24, 96, 384)), (4.0, (96, 384))])
@pytest.mark.parametrize("mode", ["vertex", "layered"])
def test_continuity_along_a_fine_orbit(ch, models, rig, mode, sharpness, ns):
    """The largest vertex jump between neighbouring frames of the mannequin's mesh (through
    the lattice) shrinks in proportion to the step: a discontinuity of size J anywhere on the
    orbit would keep every level's jump ≥ J. (Sharper blends change faster, so their
    proportional regime starts at finer steps.)"""
    sphere = ViewSphere(models, sharpness, character=ch, blender=rig)
    jumps = _orbit_jumps(sphere, mode, ns, ch.n_vertices)
    assert jumps[0] > 0.01  # the keys really differ along the orbit (centimetres)
    for coarse, fine in zip(jumps, jumps[1:], strict=False):
        assert fine < 0.4 * coarse


@pytest.mark.parametrize("mode", ["vertex", "layered"])
def test_continuity_where_the_base_fills_in(ch, rig, mode):
    """One-sided keys (the back is the base pose's): the orbit crosses from covered to
    uncovered directions without a jump."""
    base = _arm_pose(ch, 0.3)
    ms = [ViewDependentModel(d, _arm_pose(ch, a), _bump(ch, i))
          for i, (d, a) in enumerate(zip([[0, 0, 1], [0.8, 0.3, 0.6], [-0.7, 0.5, 0.5]],
                                         [-1.0, 0.0, 1.0], strict=True))]
    sphere = ViewSphere(ms, character=ch, base=base, blender=rig)
    assert sphere.kind == "one_sided"
    rest = [sphere.rest_weight(np.array([np.sin(a), 0.0, np.cos(a)]))
            for a in np.linspace(0, 2 * np.pi, 50)]
    assert min(rest) == 0.0 and max(rest) > 0.5  # the orbit does cross into the base
    jumps = _orbit_jumps(sphere, mode, (96, 384), ch.n_vertices, tilt=0.0)
    assert jumps[0] > 0.01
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


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("n", [1000, 31000])
def test_blend_vertices_in_place(dtype, n):
    rng = np.random.default_rng(0)
    meshes = [rng.normal(size=(n, 3)).astype(dtype) for _ in range(3)]
    out = np.empty((n, 3), dtype)
    w = [0.2, 0.5, 0.3]
    ref = sum(a * b.astype(np.float64) for a, b in zip(w, meshes, strict=True))
    tol = 1e-15 * 8 if dtype == np.float64 else 1e-6
    # blocks that do not divide the size, blocks of several axpy chunks, one block, the default
    for block in (97, 25000, 3 * n, BLOCK):
        out[...] = np.nan
        assert blend_vertices(meshes, w, out, block=block) is out
        np.testing.assert_allclose(out, ref, atol=tol)
    blend_vertices(meshes, [0.0, 1.0, 0.0], out)
    np.testing.assert_array_equal(out, meshes[1])  # a plain copy, bit for bit
    blend_vertices(meshes, [0.0, 0.0, 0.0], out)
    assert not out.any()
    blend_vertices(meshes[:2], [0.0, 0.25], out)  # one weight ≠ 1: scaled, not copied
    np.testing.assert_array_equal(out, meshes[1] * dtype(0.25))


def test_blend_vertices_errors():
    rng = np.random.default_rng(0)
    meshes = [rng.normal(size=(100, 3)) for _ in range(3)]
    out = np.empty((100, 3))
    w = [0.2, 0.5, 0.3]
    with pytest.raises(InputError, match="one weight per mesh"):
        blend_vertices(meshes, [1.0], out)
    with pytest.raises(InputError, match="one weight per mesh"):
        blend_vertices([], [], out)
    with pytest.raises(InputError, match="dtype"):
        blend_vertices([m.astype(np.float32) for m in meshes], w, out)
    with pytest.raises(InputError, match="C-contiguous"):
        blend_vertices([m.tolist() for m in meshes], w, out)
    with pytest.raises(InputError, match="C-contiguous"):
        blend_vertices([np.asfortranarray(m) for m in meshes], w, out)
    with pytest.raises(InputError, match="out must be"):
        blend_vertices(meshes, w, out.tolist())
    with pytest.raises(InputError, match="out must be"):
        blend_vertices(meshes, w, np.zeros(out.shape, dtype=np.int64))
    with pytest.raises(InputError, match="overlaps"):
        blend_vertices(meshes, w, meshes[1])
    with pytest.raises(InputError, match="finite"):
        blend_vertices(meshes, [0.2, np.nan, 0.8], out)
    with pytest.raises(InputError, match="numbers"):
        blend_vertices(meshes, ["a", "b", "c"], out)
    for block in (0, -5, 2.5, True):
        with pytest.raises(InputError, match="block"):
            blend_vertices(meshes, w, out, block=block)


def test_key_meshes_check_the_blend():
    km = KeyMeshes(np.random.default_rng(1).normal(size=(3, 5, 3)), np.zeros((5, 3)))
    np.testing.assert_allclose(km.blend([0, 2], [0.25, 0.5], 0.25),
                               0.25 * km.meshes[0] + 0.5 * km.meshes[2], atol=1e-15)
    with pytest.raises(InputError, match="out of range"):
        km.blend([3], [1.0])
    with pytest.raises(InputError, match="out of range"):
        km.blend([-1], [1.0])
    with pytest.raises(InputError, match="≥ 0"):
        km.blend([0, 1], [-0.5, 1.5])
    with pytest.raises(InputError, match="sum to 1"):
        km.blend([0, 1], [0.5, 0.2])
    with pytest.raises(InputError, match="finite"):
        km.blend([0, 1], [np.nan, 0.5])
    with pytest.raises(InputError, match="one weight per key"):
        km.blend([0, 1], [1.0])
    with pytest.raises(InputError, match="out must be"):
        km.blend([0], [1.0], out=[[0.0] * 3] * 5)
    with pytest.raises(InputError, match="NaN"):
        KeyMeshes(np.full((1, 5, 3), np.nan))
    with pytest.raises(InputError, match="shape"):
        KeyMeshes(np.zeros((5, 3)))
    with pytest.raises(InputError, match="at least one"):
        KeyMeshes(np.zeros((0, 5, 3)))
    with pytest.raises(InputError, match="shape"):
        KeyMeshes(np.zeros((2, 5, 3)), np.zeros((4, 3)))


def test_key_meshes_need_a_base_for_rest_weight():
    km = KeyMeshes(np.zeros((2, 5, 3)))
    with pytest.raises(InputError, match="base"):
        km.blend([0], [0.5], 0.5)


def test_dual_quaternion_keys_are_blended_with_their_blend(ch):
    """Key deformations made with the dual-quaternion lattice blend are evaluated with it
    (at a key the mesh is the model's own), and a rig with another blend is refused."""
    from vdanim.blending import MeshBlender

    ms = [ViewDependentModel(d, _arm_pose(ch, a), KeyDeformation(_bump(ch, i).offsets,
                                                                 blend="dual_quaternion"))
          for i, (d, a) in enumerate(zip(DIRS, [-1.2, -0.4, 0.4, 1.2, 0.0, 0.8], strict=True))]
    sphere = ViewSphere(ms, character=ch)
    for mode in ("vertex", "layered"):
        np.testing.assert_allclose(sphere.deform(ms[3].viewpoint, mode), ms[3].mesh(ch),
                                   atol=1e-12)
    with pytest.raises(InputError, match="dual_quaternion"):
        ViewSphere(ms, character=ch, blender=MeshBlender(ch)).deform(ms[0].viewpoint)
    mixed = [ms[0], ViewDependentModel(DIRS[1], _arm_pose(ch, 0.2), _bump(ch, 9))]
    with pytest.raises(InputError, match="mix lattice blends"):
        ViewSphere(mixed, character=ch).deform(DIRS[0])


def test_deform_errors(ch, models):
    with pytest.raises(InputError, match="character"):
        ViewSphere(models).deform(np.array([0, 0, 1.0]))
    with pytest.raises(InputError, match="blend mode"):
        ViewSphere(models, character=ch).deform(np.array([0, 0, 1.0]), "mesh")
    with pytest.raises(InputError, match=r"\.pose"):
        ViewSphere.from_viewpoints(DIRS, character=ch).deform(np.array([0, 0, 1.0]))
    with pytest.raises(InputError, match="dtype"):
        ViewSphere(models, dtype=np.int32)
    sphere = ViewSphere(models, character=ch)
    with pytest.raises(InputError, match="out must be"):
        sphere.deform(np.array([0, 0, 1.0]), out=[0.0] * 3)
    with pytest.raises(InputError, match="out must be"):
        sphere.deform(np.array([0, 1, 1.0]), "layered", out=np.empty((ch.n_vertices, 6))[:, :3])
    with pytest.raises(InputError, match="blend mode"):
        sphere.deform(np.array([0, 0, 1.0]), None)
    with pytest.raises(InputError, match="zero vector"):
        sphere.deform(np.zeros(3))
    bad = [ViewDependentModel([0, 0, 1.0], Pose.rest(ch.skeleton), "bump")]
    with pytest.raises(InputError, match="deformation must be a KeyDeformation"):
        ViewSphere(bad, character=ch).deform(np.array([0, 0, 1.0]))
    few = [ViewDependentModel([0, 0, 1.0], Pose(np.zeros(3), np.zeros((3, 3))))]
    with pytest.raises(InputError, match="joint rotations"):
        ViewSphere(few, character=ch).deform(np.array([0, 0, 1.0]))
    short = [ViewDependentModel([0, 0, 1.0], Pose.rest(ch.skeleton),
                                KeyDeformation(np.zeros((7, 3))))]
    for mode in ("vertex", "layered"):
        with pytest.raises(InputError, match="lattice vertices"):
            ViewSphere(short, character=ch).deform(np.array([0, 0, 1.0]), mode)
