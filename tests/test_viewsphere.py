"""View-sphere weights: exactness at keys, partition of unity, continuity, sharpening, fallbacks."""

import numpy as np
import pytest

from vdanim.errors import DegenerateInputError, InputError
from vdanim.viewsphere import ViewSphere, sharpen

OCTAHEDRON = np.vstack([np.eye(3), -np.eye(3)])
CUBE = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
EQUATOR4 = np.array([[1, 0, 0], [0, 0, 1], [-1, 0, 0], [0, 0, -1]], float)  # y is up
FRONT_LEFT_RIGHT = np.array([[1, 0, 0], [0, 0, 1], [-1, 0, 0]], float)
THREE = np.array([[1, 0.2, 0.1], [0.1, 0.3, 1], [-0.5, 0.4, 0.6]], float)
CAP = np.array([[0, 1, 0], [0.3, 1, 0], [0, 1, 0.3], [-0.3, 1, -0.1]], float)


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
    "octahedron": OCTAHEDRON,
    "cube": CUBE,
    "random12": _random_keys(12, 1),
    "random40": _random_keys(40, 2),
}
EXPECTED_KIND = {
    "one": "single", "pair": "pair", "antipodal_pair": "pair", "three": "one_sided",
    "front_left_right": "great_circle", "equator4": "great_circle", "cap": "one_sided",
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


@pytest.mark.parametrize("sharpness", [1.0, 3.0])
@pytest.mark.parametrize("name", KEY_SETS)
def test_exact_at_every_key_viewpoint(name, sharpness):
    keys = KEY_SETS[name]
    sphere = ViewSphere.from_viewpoints(keys * 3.7, sharpness)  # lengths do not matter
    W = sphere.weight_matrix(keys)
    assert np.array_equal(W, np.eye(len(keys)))  # exactly one-hot, to the last bit
    for i, k in enumerate(keys):
        idx, w = sphere.weights(k)
        assert w[list(idx).index(i)] == 1.0
        assert sphere.rest_weight(k) == 0.0


@pytest.mark.parametrize("sharpness", [1.0, 4.0])
@pytest.mark.parametrize("name", KEY_SETS)
def test_partition_of_unity_and_nonnegative(name, sharpness):
    sphere = ViewSphere.from_viewpoints(KEY_SETS[name], sharpness)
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


@pytest.mark.parametrize("sharpness", [1.0, 3.0])
@pytest.mark.parametrize("name", KEY_SETS)
def test_continuous_everywhere(name, sharpness):
    """Nearby directions anywhere on the sphere get nearby weights (a Lipschitz bound)."""
    sphere = ViewSphere.from_viewpoints(KEY_SETS[name], sharpness)
    d = _dirs(20000, 3)
    eps = 1e-7
    d2 = _unit(d + eps * np.random.default_rng(4).normal(size=d.shape))
    step = np.linalg.norm(d2 - d, axis=1)
    a, b = sphere.weights_batch(d), sphere.weights_batch(d2)
    jump = np.abs(sphere.weight_matrix(d) - sphere.weight_matrix(d2)).sum(axis=1)
    jump += np.abs(a.rest - b.rest)
    assert np.max(jump / step) < 1e3  # a discontinuity would give ~1/eps = 1e7


@pytest.mark.parametrize("name", ["random12", "equator4", "three", "pair", "cap"])
def test_jump_along_fine_orbit_shrinks_with_step(name):
    sphere = ViewSphere.from_viewpoints(KEY_SETS[name])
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
    for alpha in (np.inf, 1e4):
        W = ViewSphere.from_viewpoints(OCTAHEDRON, alpha).weight_matrix(d)
        picked = np.argmax(W, axis=1)
        assert np.all(picked == nearest)
        assert np.mean(W.max(axis=1) > 1 - 1e-6) > 0.99  # all but near-ties are one-hot
    # and sharpening concentrates the weight monotonically
    peaks = [ViewSphere.from_viewpoints(OCTAHEDRON, a).weight_matrix(d).max(axis=1).mean()
             for a in (1, 2, 8)]
    assert peaks[0] < peaks[1] < peaks[2]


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


@pytest.mark.parametrize("alpha", [0.0, -1.0, "sharp", np.nan])
def test_bad_sharpness(alpha):
    with pytest.raises(InputError, match="sharpness"):
        ViewSphere.from_viewpoints(OCTAHEDRON, alpha)


def test_models_need_a_viewpoint():
    with pytest.raises(InputError, match="viewpoint"):
        ViewSphere([object()])


def test_bad_direction():
    sphere = ViewSphere.from_viewpoints(OCTAHEDRON)
    with pytest.raises(InputError, match="zero vector"):
        sphere.weights(np.zeros(3))
    with pytest.raises(InputError, match="shape"):
        sphere.weights(np.ones(4))
