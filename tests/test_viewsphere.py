"""View-sphere weights: exactness at keys, partition of unity, continuity, sharpening, fallbacks."""

import numpy as np
import pytest

from vdanim.errors import DegenerateInputError, InputError
from vdanim.viewsphere import ViewSphere, sharpen, sharpen_angular

OCTAHEDRON = np.vstack([np.eye(3), -np.eye(3)])
CUBE = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
EQUATOR4 = np.array([[1, 0, 0], [0, 0, 1], [-1, 0, 0], [0, 0, -1]], float)  # y is up
FRONT_LEFT_RIGHT = np.array([[1, 0, 0], [0, 0, 1], [-1, 0, 0]], float)
THREE = np.array([[1, 0.2, 0.1], [0.1, 0.3, 1], [-0.5, 0.4, 0.6]], float)
CAP = np.array([[0, 1, 0], [0.3, 1, 0], [0, 1, 0.3], [-0.3, 1, -0.1]], float)
# four keys on a great circle and one off it: the hull has a face through the centre
PYRAMID = np.array([[1, 0, 0], [0, 0, -1], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], float)


def _random_keys(k, seed):
    return np.random.default_rng(seed).normal(size=(k, 3))


KEY_SETS = {
    "one": np.array([[0.0, 0.0, 1.0]]),
    "pair": np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),
    "antipodal_pair": np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]),
    "three": THREE,
    "front_left_right": FRONT_LEFT_RIGHT,
    "equator4": EQUATOR4,
    "cap": CAP,
    "pyramid": PYRAMID,
    "octahedron": OCTAHEDRON,
    "cube": CUBE,
    "random12": _random_keys(12, 1),
    "random40": _random_keys(40, 2),
}
EXPECTED_KIND = {
    "one": "single", "pair": "pair", "antipodal_pair": "pair", "three": "one_sided",
    "front_left_right": "great_circle", "equator4": "great_circle", "cap": "one_sided",
    "pyramid": "one_sided",
    "octahedron": "hull", "cube": "hull", "random12": "hull", "random40": "hull",
}


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _dirs(n, seed=0):
    return _unit(np.random.default_rng(seed).normal(size=(n, 3)))


@pytest.mark.parametrize("name", KEY_SETS)
def test_kind_of_each_key_set(name):
    assert ViewSphere.from_viewpoints(KEY_SETS[name]).kind == EXPECTED_KIND[name]


@pytest.mark.parametrize("rule", ["angular", "power"])
@pytest.mark.parametrize("sharpness", [0.5, 1.0, 3.0])
@pytest.mark.parametrize("name", KEY_SETS)
def test_exact_at_every_key_viewpoint(name, sharpness, rule):
    keys = KEY_SETS[name]
    sphere = ViewSphere.from_viewpoints(keys * 3.7, sharpness, sharpening=rule)  # any length
    W = sphere.weight_matrix(keys)
    assert np.array_equal(W, np.eye(len(keys)))  # exactly one-hot, to the last bit
    for i, k in enumerate(keys):
        idx, w = sphere.weights(k)
        assert w[list(idx).index(i)] == 1.0
        assert sphere.rest_weight(k) == 0.0


@pytest.mark.parametrize("rule", ["angular", "power"])
@pytest.mark.parametrize("sharpness", [1.0, 4.0])
@pytest.mark.parametrize("name", KEY_SETS)
def test_partition_of_unity_and_nonnegative(name, sharpness, rule):
    sphere = ViewSphere.from_viewpoints(KEY_SETS[name], sharpness, sharpening=rule)
    sw = sphere.weights_batch(_dirs(5000))
    assert np.all(sw.w >= 0) and np.all(sw.rest >= 0)
    np.testing.assert_allclose(sw.w.sum(axis=1) + sw.rest, 1.0, atol=1e-12)
    assert np.all((sw.idx >= -1) & (sw.idx < len(KEY_SETS[name])))
    assert np.all(sw.w[sw.idx < 0] == 0)
    # the single-direction API agrees with the batch
    idx, w = sphere.weights(_dirs(1, 7)[0])
    assert len(idx) <= 3 and np.all(w >= 0)
    dense = sphere.weight_matrix(_dirs(1, 7))[0]
    np.testing.assert_allclose(dense[idx], w)
    assert np.isclose(dense.sum(), w.sum())


@pytest.mark.parametrize("sharpness, rule", [(1.0, "angular"), (3.0, "angular"),
                                             (3.0, "power")])
@pytest.mark.parametrize("name", KEY_SETS)
def test_continuous_everywhere(name, sharpness, rule):
    """Nearby directions anywhere on the sphere get nearby weights (a Lipschitz bound)."""
    sphere = ViewSphere.from_viewpoints(KEY_SETS[name], sharpness, sharpening=rule)
    d = _dirs(20000, 3)
    eps = 1e-7
    d2 = _unit(d + eps * np.random.default_rng(4).normal(size=d.shape))
    step = np.linalg.norm(d2 - d, axis=1)
    a, b = sphere.weights_batch(d), sphere.weights_batch(d2)
    jump = np.abs(sphere.weight_matrix(d) - sphere.weight_matrix(d2)).sum(axis=1)
    jump += np.abs(a.rest - b.rest)
    assert np.max(jump / step) < 1e3  # a discontinuity would give ~1/eps = 1e7


@pytest.mark.parametrize("sharpness", [1.0, 4.0])
@pytest.mark.parametrize("name", ["random12", "equator4", "three", "pair", "cap"])
def test_jump_along_fine_orbit_shrinks_with_step(name, sharpness):
    sphere = ViewSphere.from_viewpoints(KEY_SETS[name], sharpness)
    # a tilted orbit that passes over covered and (for fallbacks) uncovered directions
    axis = _unit([0.3, 1.0, 0.2])
    e1 = _unit(np.cross(axis, [1.0, 0, 0]))
    e2 = np.cross(axis, e1)
    jumps = []
    for n in (500, 2000, 8000):
        t = np.linspace(0, 2 * np.pi, n)
        d = np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2 + 0.4 * axis
        W = sphere.weight_matrix(d)
        jumps.append(np.abs(np.diff(W, axis=0)).max())
    assert jumps[1] < 0.5 * jumps[0] and jumps[2] < 0.5 * jumps[1]


def test_closed_form_on_the_octahedron():
    """With keys ±x, ±y, ±z the barycentric weights in the +++ octant are d / Σd."""
    sphere = ViewSphere.from_viewpoints(OCTAHEDRON)
    d = np.abs(_dirs(100, 5))
    W = sphere.weight_matrix(d)
    np.testing.assert_allclose(W[:, :3], d / d.sum(axis=1, keepdims=True), atol=1e-12)
    assert np.all(W[:, 3:] == 0)


def test_rotation_equivariance():
    keys = KEY_SETS["random12"]
    Q, _ = np.linalg.qr(np.random.default_rng(9).normal(size=(3, 3)))
    d = _dirs(500, 6)
    W = ViewSphere.from_viewpoints(keys).weight_matrix(d)
    Wr = ViewSphere.from_viewpoints(keys @ Q.T).weight_matrix(d @ Q.T)
    np.testing.assert_allclose(W, Wr, atol=1e-9)


def test_sharpen_formula_and_limits():
    w = np.array([[0.5, 0.3, 0.2], [0.1, 0.1, 0.8]])
    a = 2.5
    ref = w**a / np.sum(w**a, axis=1, keepdims=True)
    np.testing.assert_allclose(sharpen(w, a), ref)
    np.testing.assert_array_equal(sharpen(w, np.inf), [[1, 0, 0], [0, 0, 1]])
    assert np.allclose(sharpen(w, 400.0), sharpen(w, np.inf), atol=1e-12)
    # α = 1 is the paper's blend, α < 1 flattens towards the uniform weights
    np.testing.assert_allclose(sharpen(w, 1.0), w)
    assert np.ptp(sharpen(w, 0.1)[0]) < np.ptp(w[0])


def test_sharpening_to_infinity_picks_the_nearest_key():
    """On the octahedron (orthonormal corners) the largest barycentric weight is the nearest key."""
    d = _dirs(3000, 8)
    nearest = np.argmax(d @ OCTAHEDRON.T, axis=1)
    for rule in ("angular", "power"):
        for alpha in (np.inf, 1e4):
            W = ViewSphere.from_viewpoints(OCTAHEDRON, alpha, sharpening=rule).weight_matrix(d)
            picked = np.argmax(W, axis=1)
            assert np.all(picked == nearest)
            assert np.mean(W.max(axis=1) > 1 - 1e-6) > 0.99  # all but near-ties are one-hot
        # and sharpening concentrates the weight monotonically
        peaks = [ViewSphere.from_viewpoints(OCTAHEDRON, a, sharpening=rule).weight_matrix(d)
                 .max(axis=1).mean() for a in (1, 2, 8)]
        assert peaks[0] < peaks[1] < peaks[2]


def _corners(sphere, d):
    """For each direction (N, 3): the corners (N, 3) of its hull triangle (point indices, keys
    first, then virtual viewpoints), their barycentric weights (α = 1) and angles to d."""
    from vdanim.viewsphere import _locate

    tri = sphere.triangulation
    f, bary = _locate(tri.inverse, d)
    bary = np.maximum(bary, 0)
    bary /= bary.sum(axis=1, keepdims=True)
    corners = tri.simplices[f]
    pts = tri.points[corners]
    theta = np.arctan2(np.linalg.norm(np.cross(d[:, None], pts), axis=2),
                       np.einsum("nj,nkj->nk", d, pts))
    return corners, bary, theta


@pytest.mark.parametrize("name", ["random12", "random40", "cap", "three", "equator4"])
def test_angular_sharpening_to_infinity_picks_the_nearest_corner(name):
    """The default ("angular") limit is the corner of the view's triangle nearest the view;
    Rademacher's plain wᵢ^α ("power") picks the largest barycentric weight instead, which on
    skewed triangles is often another corner."""
    d = _dirs(6000, 11)
    lim = ViewSphere.from_viewpoints(KEY_SETS[name], np.inf)
    corners, bary, theta = _corners(lim, d)
    nearest = corners[np.arange(len(d)), np.argmin(theta, axis=1)]
    largest = corners[np.arange(len(d)), np.argmax(bary, axis=1)]
    K = lim.n_keys
    for alpha in (np.inf, 1e4):
        sw = ViewSphere.from_viewpoints(KEY_SETS[name], alpha).weights_batch(d)
        # the picked corner: a key (its index) or the base (virtual corner, rest weight)
        picked = np.where(sw.rest > 0.5, -1, sw.idx[np.arange(len(d)), np.argmax(sw.w, 1)])
        want = np.where(nearest >= K, -1, nearest)
        clear = np.sort(theta, axis=1)[:, 1] - theta.min(axis=1) > 1e-3  # no near-ties
        assert np.all(picked[clear] == want[clear])
        if alpha == np.inf:
            assert np.all(np.max(np.c_[sw.w, sw.rest], axis=1) == 1.0)
    power = ViewSphere.from_viewpoints(KEY_SETS[name], np.inf, sharpening="power")
    sw = power.weights_batch(d)
    picked = np.where(sw.rest > 0.5, -1, sw.idx[np.arange(len(d)), np.argmax(sw.w, 1)])
    assert np.all(picked == np.where(largest >= K, -1, largest))
    if name in ("random12", "random40"):  # the rules really differ on these triangulations
        assert np.mean(nearest != largest) > 0.03


def test_the_nearest_corner_is_the_nearest_key_on_regular_sets():
    """Where the hull is regular (octahedron, cube) the limit is the globally nearest key; on
    random key sets it is the nearest corner of the containing triangle, which is the nearest
    key for most but not all directions (the spherical Delaunay property does not promise it)."""
    d = _dirs(4000, 12)
    for name in ("octahedron", "cube"):
        keys = _unit(KEY_SETS[name])
        W = ViewSphere.from_viewpoints(keys, np.inf).weight_matrix(d)
        assert np.all(np.argmax(W, axis=1) == np.argmax(d @ keys.T, axis=1))
    keys = _unit(KEY_SETS["random40"])
    W = ViewSphere.from_viewpoints(keys, np.inf).weight_matrix(d)
    agree = np.mean(np.argmax(W, axis=1) == np.argmax(d @ keys.T, axis=1))
    assert 0.9 < agree < 1.0


@pytest.mark.parametrize("name", ["random12", "cap", "three", "equator4"])
def test_alpha_one_is_the_papers_blend_for_both_rules(name):
    d = _dirs(2000, 13)
    plain = ViewSphere.from_viewpoints(KEY_SETS[name]).weights_batch(d)
    corners, bary, _ = _corners(ViewSphere.from_viewpoints(KEY_SETS[name]), d)
    K = len(KEY_SETS[name])
    np.testing.assert_allclose(plain.w, np.where(corners < K, bary, 0), atol=1e-12)
    for rule in ("angular", "power"):
        sw = ViewSphere.from_viewpoints(KEY_SETS[name], 1.0, sharpening=rule).weights_batch(d)
        np.testing.assert_array_equal(sw.w, plain.w)
        np.testing.assert_array_equal(sw.rest, plain.rest)


def test_angular_sharpening_formula():
    w = np.array([[0.5, 0.3, 0.2], [0.1, 0.1, 0.8], [0.0, 0.6, 0.4], [1.0, 0.0, 0.0]])
    th = np.array([[0.2, 0.5, 0.3], [0.9, 0.2, 0.1], [0.05, 0.3, 0.4], [0.0, 0.7, 0.9]])
    for a in (0.5, 2.5, 40.0):
        with np.errstate(divide="ignore"):
            ref = w * th ** (1 - a)
        ref[3] = [1, 0, 0]  # on a key: that key
        ref[2, 0] = 0.0     # a zero weight stays zero, however near its corner
        np.testing.assert_allclose(sharpen_angular(w, th, a), ref / ref.sum(1, keepdims=True),
                                   rtol=1e-12, atol=1e-300)
    # the limit: the nearest corner with a positive weight (row 2: corner 1, not the nearer
    # corner 0, which has no weight there)
    np.testing.assert_array_equal(sharpen_angular(w, th, np.inf),
                                  [[1, 0, 0], [0, 0, 1], [0, 1, 0], [1, 0, 0]])
    np.testing.assert_allclose(sharpen_angular(w, th, 1e6), sharpen_angular(w, th, np.inf),
                               atol=1e-12)
    np.testing.assert_array_equal(sharpen_angular(w, th, 1.0), w)


def test_two_keys_sharpen_the_same_either_way():
    """On the pair's arc the weights are inverse to the angles, so both rules give
    θ_b^α / (θ_a^α + θ_b^α)."""
    a, b = np.array([0.0, 0.0, 1.0]), _unit([1.0, 0.0, 1.0])
    theta = np.linspace(0.01, np.pi / 4 - 0.01, 9)
    d = np.stack([np.sin(theta), 0 * theta, np.cos(theta)], axis=1)
    ta, tb = theta, np.pi / 4 - theta
    for rule in ("angular", "power"):
        W = ViewSphere.from_viewpoints([a, b], 3.0, sharpening=rule).weight_matrix(d)
        np.testing.assert_allclose(W[:, 0], tb**3 / (ta**3 + tb**3), atol=1e-12)


def test_huge_and_tiny_direction_lengths():
    sphere = ViewSphere.from_viewpoints(OCTAHEDRON)
    d = _unit([0.3, 0.5, 0.8])
    ref = sphere.weight_matrix(d[None])
    for s in (1e300, 1e-300):
        np.testing.assert_allclose(sphere.weight_matrix((s * d)[None]), ref, atol=1e-12)
    big = ViewSphere.from_viewpoints(OCTAHEDRON * 1e300)
    np.testing.assert_allclose(big.weight_matrix(d[None]), ref, atol=1e-12)


def test_one_key_is_constant():
    sphere = ViewSphere.from_viewpoints([[0.2, 0.1, 1.0]])
    W = sphere.weight_matrix(_dirs(200))
    assert np.all(W == 1.0)
    idx, w = sphere.weights(np.array([0.0, 0.0, -1.0]))
    assert idx.tolist() == [0] and w.tolist() == [1.0]


def test_two_keys_blend_linearly_in_arc_length_along_their_great_circle():
    a, b = np.array([0.0, 0.0, 1.0]), _unit([1.0, 0.0, 1.0])  # 45° apart
    sphere = ViewSphere.from_viewpoints([a, b])
    s = np.linspace(0, 1, 11)
    theta = s * np.pi / 4
    d = np.stack([np.sin(theta), 0 * theta, np.cos(theta)], axis=1)  # slerp from a to b
    np.testing.assert_allclose(sphere.weight_matrix(d)[:, 1], s, atol=1e-12)
    # beyond b on the same great circle b keeps the larger share, decaying continuously
    far = sphere.weight_matrix(np.array([[1.0, 0.0, 0.0]]))[0]
    np.testing.assert_allclose(far, [1 / 3, 2 / 3])  # θa = 90°, θb = 45°


def test_antipodal_pair_is_defined_everywhere():
    sphere = ViewSphere.from_viewpoints([[0, 0, 1.0], [0, 0, -1.0]])
    W = sphere.weight_matrix(np.array([[1.0, 0, 0], [0, 1.0, 0]]))
    np.testing.assert_allclose(W, 0.5)


def test_three_keys_fill_the_back_with_the_base():
    sphere = ViewSphere.from_viewpoints(THREE)
    keys = _unit(THREE)
    # inside the spherical triangle: the paper's barycentric weights, no base
    inside = _unit(keys.T @ np.array([0.2, 0.5, 0.3]))
    w = sphere.weight_matrix(inside[None])[0]
    np.testing.assert_allclose(w, np.linalg.solve(keys.T, inside) / np.linalg.solve(
        keys.T, inside).sum(), atol=1e-12)
    assert sphere.rest_weight(inside) == 0.0
    # opposite the keys' mean direction the base has everything
    back = -_unit(keys.mean(axis=0))
    assert sphere.rest_weight(back) == 1.0
    np.testing.assert_allclose(sphere.triangulation.virtual, back[None])


def test_four_keys_on_the_equator():
    """Coplanar keys make a flat hull: the poles become virtual (base) viewpoints."""
    sphere = ViewSphere.from_viewpoints(EQUATOR4)
    assert sphere.rest_weight(np.array([0.0, 1.0, 0.0])) == 1.0
    assert sphere.rest_weight(np.array([0.0, -1.0, 0.0])) == 1.0
    # on the equator the keys alone: halfway between two keys, half each
    w = sphere.weight_matrix(_unit([[1.0, 0, 1.0]]))[0]
    np.testing.assert_allclose(w, [0.5, 0.5, 0, 0], atol=1e-12)
    eq = np.stack([np.cos(t := np.linspace(0, 2 * np.pi, 97)), 0 * t, np.sin(t)], axis=1)
    assert np.all(sphere.weights_batch(eq).rest < 1e-12)
    # the base fades in with elevation
    rest = [sphere.rest_weight(_unit([1.0, np.tan(np.radians(e)), 0.3])) for e in (10, 40, 80)]
    assert 0 < rest[0] < rest[1] < rest[2] < 1


def test_front_left_right_leave_the_back_to_the_base():
    """Three keys on a half circle: poles and the back are virtual."""
    sphere = ViewSphere.from_viewpoints(FRONT_LEFT_RIGHT)
    assert len(sphere.triangulation.virtual) == 3
    assert sphere.rest_weight(np.array([0.0, 0.0, -1.0])) == 1.0
    assert sphere.rest_weight(_unit([1.0, 0.0, 1.0])) == 0.0


def test_one_sided_cap_keeps_the_papers_rule_inside_the_keys():
    sphere = ViewSphere.from_viewpoints(CAP)
    keys = _unit(CAP)
    inside = _unit(keys.mean(axis=0))
    assert sphere.rest_weight(inside) == 0.0
    assert sphere.rest_weight(-inside) == 1.0
    assert 0 < sphere.rest_weight(np.array([1.0, 0.0, 0.0])) < 1


def test_a_hull_face_through_the_centre_is_one_sided():
    """±x, ±y, −z: the hull's square face passes through the centre, so the +z half has no
    key triangle; the base fills it (weights stay defined, no NaN)."""
    sphere = ViewSphere.from_viewpoints(PYRAMID, 3.0)
    assert sphere.kind == "one_sided"
    assert sphere.rest_weight(np.array([0.0, 0.0, 1.0])) == 1.0
    d = _dirs(4000, 14)
    sw = sphere.weights_batch(d)
    assert np.all(np.isfinite(sw.w)) and np.all(np.isfinite(sw.rest))
    assert np.all(sw.rest[d[:, 2] < -1e-9] == 0)  # the keys' side: the keys alone


def test_slightly_perturbed_equator_is_still_a_great_circle():
    keys = EQUATOR4 + np.array([[0, 1e-3, 0], [0, -2e-3, 0], [0, 5e-4, 0], [0, 0, 0]])
    sphere = ViewSphere.from_viewpoints(keys)
    assert sphere.kind == "great_circle"
    np.testing.assert_array_equal(sphere.weight_matrix(keys), np.eye(4))


def test_near_duplicate_viewpoints_are_an_error():
    keys = np.vstack([OCTAHEDRON, _unit([1.0, 1e-3, 0.0])])
    with pytest.raises(DegenerateInputError, match="0 and 6"):
        ViewSphere.from_viewpoints(keys)
    with pytest.raises(DegenerateInputError, match="apart"):
        ViewSphere.from_viewpoints([[0, 0, 1.0], [0, 0, 1.0]])
    # a custom, smaller separation accepts them
    ViewSphere.from_viewpoints(keys, min_separation_deg=0.01)


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((0, 3)), "at least one"),
        (np.array([[0.0, 0.0, 0.0], [1.0, 0, 0]]), "zero vector"),
        (np.array([[np.nan, 0.0, 1.0]]), "NaN"),
        (np.ones((3, 2)), "shape"),
    ],
)
def test_bad_viewpoints(bad, match):
    with pytest.raises(InputError, match=match):
        ViewSphere.from_viewpoints(bad)


@pytest.mark.parametrize("alpha", [0.0, -1.0, -np.inf, "sharp", np.nan, None, True])
def test_bad_sharpness(alpha):
    with pytest.raises(InputError, match="sharpness"):
        ViewSphere.from_viewpoints(OCTAHEDRON, alpha)
    with pytest.raises(InputError, match="sharpness"):
        sharpen(np.array([0.5, 0.5]), alpha)
    with pytest.raises(InputError, match="sharpness"):
        sharpen_angular(np.array([0.5, 0.5]), np.array([0.1, 0.1]), alpha)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"sharpening": "cubic"}, "unknown sharpening"),
        ({"sharpening": None}, "unknown sharpening"),
        ({"min_separation_deg": -1.0}, "min_separation_deg"),
        ({"min_separation_deg": 0.0}, "min_separation_deg"),
        ({"min_separation_deg": np.nan}, "min_separation_deg"),
        ({"min_separation_deg": "wide"}, "min_separation_deg"),
        ({"dtype": "quad"}, "dtype"),
        ({"dtype": np.int32}, "dtype"),
        ({"base": "rest"}, "base must be a Pose"),
        ({"character": "mannequin"}, "character must be a Rig or a Character"),
        ({"blender": object()}, "blender must be a MeshBlender"),
    ],
)
def test_bad_options(kwargs, match):
    with pytest.raises(InputError, match=match):
        ViewSphere.from_viewpoints(OCTAHEDRON, **kwargs)


@pytest.mark.parametrize("models", [None, 5, "front"])
def test_models_must_be_a_sequence(models):
    with pytest.raises(InputError, match="sequence of view-dependent models"):
        ViewSphere(models)


def test_models_need_a_viewpoint():
    with pytest.raises(InputError, match="viewpoint"):
        ViewSphere([object()])


def test_bad_direction():
    sphere = ViewSphere.from_viewpoints(OCTAHEDRON)
    with pytest.raises(InputError, match="zero vector"):
        sphere.weights(np.zeros(3))
    with pytest.raises(InputError, match="shape"):
        sphere.weights(np.ones(4))
    with pytest.raises(InputError, match="shape"):
        sphere.weights(np.ones((2, 3)))
    with pytest.raises(InputError, match="NaN"):
        sphere.weights([np.nan, 0.0, 1.0])
    with pytest.raises(InputError, match="NaN"):
        sphere.weights_batch([[0.0, 1.0, 0.0], [np.inf, 0.0, 0.0]])
    with pytest.raises(InputError, match="numeric"):
        sphere.rest_weight("up")
