"""Rotations: conventions, round trips, closed-form corner cases, slerp and blending."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from vdanim.errors import InputError
from vdanim.rotations import (
    cross3,
    expmap_and_left_jacobian,
    expmap_one,
    expmap_to_matrix,
    expmap_to_quat,
    left_jacobian,
    matrix_to_expmap,
    matrix_to_expmap_one,
    matrix_to_quat,
    quat_angle,
    quat_blend,
    quat_conjugate,
    quat_multiply,
    quat_slerp,
    quat_to_expmap,
    quat_to_matrix,
    reparametrize,
    skew,
)

RNG = np.random.default_rng(12345)


def _random_expmaps(n: int, max_angle: float = np.pi) -> np.ndarray:
    axis = RNG.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return axis * RNG.uniform(0.0, max_angle, size=(n, 1))


def _axes26() -> np.ndarray:
    axes = np.array([a for a in itertools.product((-1, 0, 1), repeat=3) if any(a)], float)
    return axes / np.linalg.norm(axes, axis=1, keepdims=True)


def _same_rotation_quat(q1: np.ndarray, q2: np.ndarray, atol: float = 1e-12) -> bool:
    return bool(np.all(np.minimum(np.abs(q1 - q2).max(-1), np.abs(q1 + q2).max(-1)) < atol))


# -- conventions ---------------------------------------------------------------------------

def test_convention_quaternion_order_wxyz():
    theta = 0.7
    q = expmap_to_quat([0.0, 0.0, theta])
    np.testing.assert_allclose(q, [np.cos(theta / 2), 0, 0, np.sin(theta / 2)], atol=1e-15)
    np.testing.assert_allclose(quat_to_matrix([1.0, 0, 0, 0]), np.eye(3), atol=0)
    np.testing.assert_allclose(expmap_to_quat(np.zeros(3)), [1.0, 0, 0, 0], atol=0)


def test_convention_rotation_column_vectors():
    # a positive rotation about +z takes +x to +y when it acts on column vectors: x' = R @ x
    R = expmap_to_matrix([0.0, 0.0, np.pi / 2])
    np.testing.assert_allclose(R @ [1.0, 0, 0], [0, 1.0, 0], atol=1e-15)
    np.testing.assert_allclose(R @ [0, 1.0, 0], [-1.0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(quat_to_matrix(expmap_to_quat([0.0, 0.0, np.pi / 2])), R,
                               atol=1e-15)


def test_convention_rotation_right_handed():
    # about +x: +y → +z; about +y: +z → +x (right-hand rule)
    np.testing.assert_allclose(expmap_to_matrix([np.pi / 2, 0, 0]) @ [0, 1.0, 0], [0, 0, 1.0],
                               atol=1e-15)
    np.testing.assert_allclose(expmap_to_matrix([0, np.pi / 2, 0]) @ [0, 0, 1.0], [1.0, 0, 0],
                               atol=1e-15)


def test_convention_quaternion_product_order():
    v1, v2 = _random_expmaps(2)
    q1, q2 = expmap_to_quat(v1), expmap_to_quat(v2)
    np.testing.assert_allclose(quat_to_matrix(quat_multiply(q1, q2)),
                               expmap_to_matrix(v1) @ expmap_to_matrix(v2), atol=1e-14)
    np.testing.assert_allclose(quat_multiply(q1, quat_conjugate(q1)), [1.0, 0, 0, 0],
                               atol=1e-15)


def test_convention_skew_is_cross_product():
    a, b = RNG.normal(size=(2, 3))
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-15)


# -- round trips ---------------------------------------------------------------------------

def test_round_trip_expmap_quat_matrix():
    v = _random_expmaps(500, np.pi * 0.999)
    q = expmap_to_quat(v)
    R = expmap_to_matrix(v)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(quat_to_expmap(q), v, atol=1e-12)
    np.testing.assert_allclose(matrix_to_expmap(R), v, atol=1e-9)
    np.testing.assert_allclose(quat_to_matrix(q), R, atol=1e-14)
    assert _same_rotation_quat(matrix_to_quat(R), q, atol=1e-12)
    # R is a proper rotation
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-13)


def test_vectorised_over_leading_axes():
    v = _random_expmaps(12).reshape(3, 4, 3)
    assert expmap_to_quat(v).shape == (3, 4, 4)
    assert expmap_to_matrix(v).shape == (3, 4, 3, 3)
    assert quat_to_expmap(expmap_to_quat(v)).shape == (3, 4, 3)
    assert matrix_to_quat(expmap_to_matrix(v)).shape == (3, 4, 4)
    np.testing.assert_allclose(expmap_to_matrix(v)[1, 2], expmap_to_matrix(v[1, 2]), atol=0)


# -- closed-form corner cases --------------------------------------------------------------

def test_rotation_by_pi_about_26_axes():
    n = _axes26()
    expected = 2 * n[:, :, None] * n[:, None, :] - np.eye(3)     # 2 n nᵀ − I
    np.testing.assert_allclose(expmap_to_matrix(np.pi * n), expected, atol=1e-15)
    np.testing.assert_allclose(quat_to_matrix(expmap_to_quat(np.pi * n)), expected, atol=1e-15)
    # back from the matrix: ±π n (both are the same rotation), |v| = π exactly
    v = matrix_to_expmap(expected)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), np.pi, atol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(v * n, axis=1)), np.pi, atol=1e-12)
    np.testing.assert_allclose(expmap_to_matrix(v), expected, atol=1e-14)
    q = matrix_to_quat(expected)
    np.testing.assert_allclose(q[:, 0], 0.0, atol=1e-15)
    np.testing.assert_allclose(np.abs(np.sum(q[:, 1:] * n, axis=1)), 1.0, atol=1e-15)


@pytest.mark.parametrize("angle", [1e-9, 1e-12, 1e-300, 0.0])
def test_tiny_angles_stable(angle):
    n = _axes26()
    v = angle * n
    R = expmap_to_matrix(v)
    assert np.all(np.isfinite(R))
    np.testing.assert_allclose(R, np.eye(3) + skew(v), atol=1e-18)
    q = expmap_to_quat(v)
    np.testing.assert_allclose(q[:, 0], 1.0, atol=1e-18)
    np.testing.assert_allclose(q[:, 1:], v / 2, atol=1e-25, rtol=1e-12)
    back = quat_to_expmap(q)
    np.testing.assert_allclose(back, v, atol=1e-300, rtol=1e-12)
    np.testing.assert_allclose(matrix_to_expmap(R), v, atol=1e-15)
    Jl = left_jacobian(v)
    np.testing.assert_allclose(Jl, np.eye(3) + 0.5 * skew(v), atol=1e-18)


def test_series_and_closed_form_agree_across_the_switch():
    # just below and above the 1e-3 rad switch of the (θ − sinθ)/θ³ series
    for theta in (0.999e-3, 1.001e-3, 1e-4, 1e-2):
        v = np.array([theta, 0.0, 0.0])
        R, Jl = expmap_and_left_jacobian(v)
        np.testing.assert_allclose(R, expmap_to_matrix(v), atol=1e-16)
        c = (theta - np.sin(theta)) / theta**3 if theta > 1e-3 else 1 / 6 - theta**2 / 120
        expected = np.eye(3) + (1 - np.cos(theta)) / theta**2 * skew(v) + c * skew(v) @ skew(v)
        np.testing.assert_allclose(Jl, expected, atol=1e-13)


def test_reparametrize_beyond_pi():
    n = _axes26()
    for theta in (np.pi + 0.3, 2 * np.pi - 1e-6, 2 * np.pi + 0.1, 5 * np.pi + 0.2):
        v = theta * n
        w = reparametrize(v)
        assert np.all(np.linalg.norm(w, axis=1) <= np.pi + 1e-12)
        np.testing.assert_allclose(expmap_to_matrix(w), expmap_to_matrix(v), atol=1e-12)
    # the closed form: (1 − 2π/θ) v, i.e. the complementary angle about the opposite axis
    v = (np.pi + 0.3) * n
    np.testing.assert_allclose(reparametrize(v), -(np.pi - 0.3) * n, atol=1e-14)
    # |v| ≤ π is left alone
    small = _random_expmaps(20)
    np.testing.assert_allclose(reparametrize(small), small, atol=0)
    # conversions back from quaternions pick |v| ≤ π as well
    back = quat_to_expmap(expmap_to_quat(v))
    np.testing.assert_allclose(back, reparametrize(v), atol=1e-12)


def test_left_jacobian_matches_finite_differences():
    # exp(v + dv) ≈ exp([J_l(v) dv]×) exp(v): J_l maps dv to the world angular velocity
    for v in _random_expmaps(10, 3.0):
        R = expmap_to_matrix(v)
        Jl = left_jacobian(v)
        h = 1e-6
        for k in range(3):
            dv = np.zeros(3)
            dv[k] = h
            dR = (expmap_to_matrix(v + dv) - expmap_to_matrix(v - dv)) / (2 * h)
            W = dR @ R.T      # = [ω]× for ω = J_l e_k
            omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
            np.testing.assert_allclose(omega, Jl[:, k], atol=1e-8)


# -- slerp -----------------------------------------------------------------------------------

def test_slerp_endpoints_and_midpoint_angle():
    v0, v1 = _random_expmaps(2, 2.5)
    q0, q1 = expmap_to_quat(v0), expmap_to_quat(v1)
    np.testing.assert_allclose(quat_slerp(q0, q1, 0.0), q0, atol=1e-15)
    assert _same_rotation_quat(quat_slerp(q0, q1, 1.0), q1, atol=1e-14)
    full = quat_angle(q0, q1)
    mid = quat_slerp(q0, q1, 0.5)
    np.testing.assert_allclose(quat_angle(q0, mid), full / 2, atol=1e-13)
    np.testing.assert_allclose(quat_angle(mid, q1), full / 2, atol=1e-13)


def test_slerp_closed_form_about_one_axis():
    # between rotations about one axis, slerp is the rotation by the interpolated angle
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    a0, a1 = 0.3, 2.1
    q0, q1 = expmap_to_quat(a0 * axis), expmap_to_quat(a1 * axis)
    t = np.linspace(0, 1, 11)
    q = quat_slerp(q0[None], q1[None], t)
    expected = expmap_to_quat(((1 - t) * a0 + t * a1)[:, None] * axis)
    np.testing.assert_allclose(q, expected, atol=1e-14)


def test_slerp_constant_angular_velocity():
    q0, q1 = expmap_to_quat(_random_expmaps(2, 3.0))
    full = quat_angle(q0, q1)
    t = np.linspace(0, 1, 21)
    q = quat_slerp(np.broadcast_to(q0, (21, 4)), np.broadcast_to(q1, (21, 4)), t)
    np.testing.assert_allclose(quat_angle(np.broadcast_to(q0, (21, 4)), q), t * full,
                               atol=1e-12)
    # equal steps: the angle between successive samples is constant
    steps = quat_angle(q[:-1], q[1:])
    np.testing.assert_allclose(steps, full / 20, atol=1e-12)


def test_slerp_takes_the_short_way_round():
    # 170° and −170° about z are 20° apart the short way; slerp must not sweep 340°
    q0 = expmap_to_quat([0, 0, np.radians(170)])
    q1 = expmap_to_quat([0, 0, np.radians(-170)])
    np.testing.assert_allclose(np.degrees(quat_angle(q0, q1)), 20.0, atol=1e-10)
    mid = quat_slerp(q0, q1, 0.5)
    R = quat_to_matrix(mid)
    np.testing.assert_allclose(R, expmap_to_matrix([0, 0, np.pi]), atol=1e-14)
    # flipping the sign of q1 (the same rotation) changes nothing
    assert _same_rotation_quat(quat_slerp(q0, -q1, 0.3), quat_slerp(q0, q1, 0.3), 1e-14)


def test_slerp_tiny_angle_is_smooth():
    q0 = expmap_to_quat([0.2, 0.1, 0.0])
    q1 = expmap_to_quat([0.2, 0.1, 1e-9])
    q = quat_slerp(q0, q1, 0.5)
    assert np.all(np.isfinite(q))
    np.testing.assert_allclose(np.linalg.norm(q), 1.0, atol=1e-15)
    full = quat_angle(q0, q1)
    assert 0.9e-9 < full < 1.1e-9
    np.testing.assert_allclose(quat_angle(q0, q), full / 2, rtol=1e-5)


# -- blending --------------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["hemisphere", "eigen"])
def test_blend_exact_at_vertices_and_sign_invariant(method):
    q = expmap_to_quat(_random_expmaps(3, 1.0))
    for k in range(3):
        w = np.zeros(3)
        w[k] = 1.0
        assert _same_rotation_quat(quat_blend(q, w, method=method), q[k], atol=1e-12)
    w = np.array([0.2, 0.5, 0.3])
    flipped = q * np.array([1.0, -1.0, 1.0])[:, None]
    assert _same_rotation_quat(quat_blend(q, w, method=method),
                               quat_blend(flipped, w, method=method), atol=1e-12)


def test_blend_two_equal_weights_is_the_slerp_midpoint():
    q0, q1 = expmap_to_quat(_random_expmaps(2, 2.0))
    for method in ("hemisphere", "eigen"):
        b = quat_blend(np.stack([q0, q1]), [0.5, 0.5], method=method)
        assert _same_rotation_quat(b, quat_slerp(q0, q1, 0.5), atol=1e-12)


def test_blend_methods_agree_for_nearby_rotations():
    base = _random_expmaps(1, 2.0)[0]
    q = expmap_to_quat(base + 0.05 * RNG.normal(size=(3, 3)))
    w = np.array([0.2, 0.3, 0.5])
    h = quat_blend(q, w)
    e = quat_blend(q, w, method="eigen")
    assert quat_angle(h, e) < 1e-4


def test_blend_rejects_bad_input():
    q = expmap_to_quat(_random_expmaps(2))
    with pytest.raises(InputError, match="unknown quat_blend method"):
        quat_blend(q, [0.5, 0.5], method="linear")
    with pytest.raises(InputError, match="non-negative"):
        quat_blend(q, [1.5, -0.5])
    with pytest.raises(InputError, match="2 quaternions but 3 weights"):
        quat_blend(q, [0.2, 0.3, 0.5])
    with pytest.raises(InputError, match="zero length"):
        quat_slerp(np.zeros(4), q[0], 0.5)


@pytest.mark.parametrize("fn, arg, match", [
    (expmap_to_matrix, np.zeros(4), r"v must have shape \(\.\.\., 3\)"),
    (expmap_to_quat, np.zeros((2, 4)), r"v must have shape \(\.\.\., 3\)"),
    (expmap_to_matrix, [np.nan, 0.0, 0.0], "NaN or inf"),
    (quat_to_matrix, np.zeros(4), "zero length"),
    (quat_to_expmap, np.zeros((3, 4)), "zero length"),
    (matrix_to_quat, np.zeros((3, 4)), r"R must have shape \(\.\.\., 3, 3\)"),
    (reparametrize, "abc", "numeric array"),
])
def test_conversions_reject_bad_input(fn, arg, match):
    with pytest.raises(InputError, match=match):
        fn(arg)


def test_cross3_is_the_cross_product():
    rng = np.random.default_rng(7)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(cross3(a, b), np.cross(a, b), rtol=0, atol=1e-15)
    assert cross3([1, 0, 0], [0, 1, 0]).tolist() == [0.0, 0.0, 1.0]     # x × y = z, lists too


def test_one_rotation_helpers_agree_with_the_vectorised_ones():
    """expmap_one / matrix_to_expmap_one (the inner loops' scalar versions) against
    expmap_to_matrix / matrix_to_expmap: random angles, tiny ones, and half turns (where
    Shepperd's method switches formula and ±π n are the same rotation)."""
    n = _axes26()
    vs = np.concatenate([_random_expmaps(300), 1e-9 * n, (np.pi - 1e-7) * n, np.pi * n,
                         np.zeros((1, 3))])
    for v in vs:
        R = expmap_to_matrix(v)
        np.testing.assert_allclose(expmap_one(v), R, atol=1e-15)
        w = matrix_to_expmap_one(R)
        assert np.linalg.norm(w) <= np.pi + 1e-12
        np.testing.assert_allclose(expmap_to_matrix(w), R, atol=1e-13)
        if np.linalg.norm(v) < np.pi - 1e-6:            # not a half turn: the same vector
            np.testing.assert_allclose(w, matrix_to_expmap(R), atol=1e-12)
            np.testing.assert_allclose(w, v, atol=1e-12)
