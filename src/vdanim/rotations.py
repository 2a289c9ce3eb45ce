"""Rotations: exponential maps ``(..., 3)``, unit quaternions ``(..., 4)`` in (w, x, y, z)
order, and rotation matrices ``(..., 3, 3)`` acting on column vectors (``x' = R @ x``).

All functions are vectorised over leading axes and work in radians. Exponential maps follow
Grassia, *Practical parameterization of rotations using the exponential map* (JGT 1998):
Taylor series near 0, reparametrisation near |v| = π. Interpolation follows Shoemake,
*Animating rotation with quaternion curves* (SIGGRAPH 1985).

Every conversion accepts any exponential map, also |v| > π; those that return one return
|v| ≤ π (the short way round).
"""

from __future__ import annotations

import math

import numpy as np

from vdanim.errors import InputError
from vdanim.tolerances import tol

__all__ = [
    "SKEW_BASIS",
    "expmap_and_left_jacobian_unchecked",
    "skew",
    "expmap_to_quat",
    "expmap_to_matrix",
    "expmap_to_matrix_unchecked",
    "quat_to_matrix",
    "matrix_to_quat",
    "quat_to_expmap",
    "matrix_to_expmap",
    "reparametrize",
    "left_jacobian",
    "expmap_and_left_jacobian",
    "quat_multiply",
    "quat_conjugate",
    "quat_normalize",
    "quat_angle",
    "quat_slerp",
    "quat_blend",
    "cross3",
    "expmap_one",
    "matrix_to_expmap_one",
]

_SMALL = tol.small_angle ** 0.5  # below this |v| the Taylor series are exact to rounding

# skew(v).reshape(9) = v @ SKEW_BASIS: the cross-product matrix as one product
SKEW_BASIS = np.array([
    [0, 0, 0, 0, 0, -1, 0, 1, 0],
    [0, 0, 1, 0, 0, 0, -1, 0, 0],
    [0, -1, 0, 1, 0, 0, 0, 0, 0],
], dtype=np.float64)
_EYE9 = np.eye(3).reshape(9)


def _checked(name: str, value: object, tail: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float64 array whose trailing axes are ``tail`` (e.g. (3,) for exponential
    maps, (4,) for quaternions, (3, 3) for matrices), finite; else :class:`InputError`."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a numeric array of shape (..., "
                         f"{', '.join(map(str, tail))}), got {value!r}") from None
    if arr.shape[arr.ndim - len(tail):] != tail or arr.ndim < len(tail):
        raise InputError(f"{name} must have shape (..., {', '.join(map(str, tail))}), "
                         f"got {arr.shape}")
    if not np.isfinite(arr).all():
        raise InputError(f"{name} contains NaN or inf; every entry must be finite")
    return arr


def _unit_quats(name: str, q: object) -> np.ndarray:
    """Quaternions (..., 4) normalised; :class:`InputError` for a (near-)zero one."""
    q = _checked(name, q, (4,))
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n < tol.zero):
        raise InputError(f"{name}: a quaternion has zero length; it does not describe a rotation")
    return q / n


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix ``[v]×`` (..., 3, 3) of vectors ``v`` (..., 3): [v]× x = v × x."""
    v = _checked("v", v, (3,))
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _half_angle_terms(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos(θ/2) and sin(θ/2)/θ (Grassia 1998, §3). sin(t/2)/t has no cancellation, so it is
    accurate for every θ > 0 (→ ½, the Taylor limit, as θ → 0); θ = 0 is evaluated at 1e-100.
    """
    t = np.maximum(theta, 1e-100)
    return np.cos(0.5 * theta), np.sin(0.5 * t) / t


def expmap_to_quat(v: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) (w, x, y, z) of exponential maps ``v`` (..., 3), radians.

    q = (cos θ/2, sin(θ/2)/θ · v) with θ = |v| (Grassia 1998, Eq. 2); w < 0 when θ > π.
    """
    v = _checked("v", v, (3,))
    theta = np.linalg.norm(v, axis=-1)
    c, s = _half_angle_terms(theta)
    return np.concatenate([c[..., None], s[..., None] * v], axis=-1)


def _quat_outer_basis() -> np.ndarray:
    """C (16, 9): R.flat = I.flat + (q qᵀ).flat @ C for a unit quaternion q = (w, x, y, z)."""
    C = np.zeros((4, 4, 3, 3))
    w, x, y, z = range(4)
    # R = I + 2 [[−yy−zz, xy−wz, xz+wy], [xy+wz, −xx−zz, yz−wx], [xz−wy, yz+wx, −xx−yy]]
    terms = {
        (0, 0): [(y, y, -2), (z, z, -2)], (0, 1): [(x, y, 2), (w, z, -2)],
        (0, 2): [(x, z, 2), (w, y, 2)], (1, 0): [(x, y, 2), (w, z, 2)],
        (1, 1): [(x, x, -2), (z, z, -2)], (1, 2): [(y, z, 2), (w, x, -2)],
        (2, 0): [(x, z, 2), (w, y, -2)], (2, 1): [(y, z, 2), (w, x, 2)],
        (2, 2): [(x, x, -2), (y, y, -2)],
    }
    for (r, c), lst in terms.items():
        for i, j, k in lst:
            C[i, j, r, c] += k
    return C.reshape(16, 9)


_QUAT_BASIS = _quat_outer_basis()


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions ``q`` (..., 4) (w, x, y, z); normalises.

    R = I + 2 [[−y²−z², xy−wz, xz+wy], [xy+wz, −x²−z², yz−wx], [xz−wy, yz+wx, −x²−y²]],
    evaluated as one product of the outer products q qᵀ with a constant (16, 9) basis.
    """
    q = _unit_quats("q", q)
    lead = q.shape[:-1]
    q = q.reshape(-1, 4)
    Q = (q[:, :, None] * q[:, None, :]).reshape(-1, 16)
    return (_EYE9 + Q @ _QUAT_BASIS).reshape(lead + (3, 3))


def expmap_to_matrix(v: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of exponential maps ``v`` (..., 3), any |v|.

    Rodrigues: R = I + (sinθ/θ) [v]× + ((1 − cosθ)/θ²) [v]×², with 1 − cosθ = 2 sin²(θ/2)
    (no cancellation) and Taylor series near 0 — exact to rounding at every angle.
    """
    return expmap_to_matrix_unchecked(_checked("v", v, (3,)))


def expmap_to_matrix_unchecked(v: np.ndarray) -> np.ndarray:
    """:func:`expmap_to_matrix` without the input check: ``v`` (..., 3) float64, finite —
    for inner loops on arrays their caller has checked."""
    lead = v.shape[:-1]
    v2 = v.reshape(-1, 3)
    t2 = np.einsum("ij,ij->i", v2, v2)
    a, b = _series_ab(np.sqrt(t2))
    K = v2 @ SKEW_BASIS
    K2 = (v2[:, :, None] * v2[:, None, :]).reshape(-1, 9) - t2[:, None] * _EYE9
    return (_EYE9 + a[:, None] * K + b[:, None] * K2).reshape(lead + (3, 3))


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4), w ≥ 0, of rotation matrices ``R`` (..., 3, 3).

    Shepperd's method: of the four candidate formulas, each dividing by one component found
    from the diagonal, use the one whose divisor is largest (numerically safest).
    """
    R = _checked("R", R, (3, 3))
    r = lambda i, j: R[..., i, j]  # noqa: E731
    d = np.stack([r(0, 0) + r(1, 1) + r(2, 2), r(0, 0), r(1, 1), r(2, 2)], axis=-1)
    tr = d[..., 0]
    # 4·q_k² for each choice k (w, x, y, z)
    four_sq = np.stack([1 + tr, 1 + 2 * d[..., 1] - tr, 1 + 2 * d[..., 2] - tr,
                        1 + 2 * d[..., 3] - tr], axis=-1)
    a = r(2, 1) - r(1, 2)
    b = r(0, 2) - r(2, 0)
    c = r(1, 0) - r(0, 1)
    xy = r(0, 1) + r(1, 0)
    xz = r(0, 2) + r(2, 0)
    yz = r(1, 2) + r(2, 1)
    # 4·q_k·q (unnormalised) for each choice k
    cands = np.stack([
        np.stack([four_sq[..., 0], a, b, c], -1),
        np.stack([a, four_sq[..., 1], xy, xz], -1),
        np.stack([b, xy, four_sq[..., 2], yz], -1),
        np.stack([c, xz, yz, four_sq[..., 3]], -1),
    ], axis=-2)
    k = np.argmax(four_sq, axis=-1)
    q = np.take_along_axis(cands, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def quat_to_expmap(q: np.ndarray) -> np.ndarray:
    """Exponential maps (..., 3), |v| ≤ π, of quaternions ``q`` (..., 4) (w, x, y, z).

    θ = 2·atan2(|q_xyz|, w), accurate at every angle; θ/sin(θ/2) by Taylor series near 0.
    """
    q = _unit_quats("q", q)
    q = np.where(q[..., :1] < 0, -q, q)  # the short way round: θ ∈ [0, π]
    s = np.linalg.norm(q[..., 1:], axis=-1)
    theta = 2.0 * np.arctan2(s, q[..., 0])
    small = s < tol.small_angle
    # θ / sin(θ/2) → 2 + θ²/12 as θ → 0
    factor = np.where(small, 2.0 + theta**2 / 12.0, theta / np.where(small, 1.0, s))
    return factor[..., None] * q[..., 1:]


def matrix_to_expmap(R: np.ndarray) -> np.ndarray:
    """Exponential maps (..., 3), |v| ≤ π, of rotation matrices ``R`` (..., 3, 3)."""
    return quat_to_expmap(matrix_to_quat(R))


def reparametrize(v: np.ndarray) -> np.ndarray:
    """The same rotations with |v| ≤ π: v ← (1 − 2π/θ) v where θ = |v| > π (Grassia 1998, §4).

    Vectors several turns long are reduced modulo 2π first. Grassia reparametrises a joint
    whenever an update leaves |v| > π, which keeps the map away from its singular shell at
    |v| = 2π; the IK solvers here do so after every step.
    """
    v = _checked("v", v, (3,))
    theta = np.linalg.norm(v, axis=-1, keepdims=True)
    turns = np.floor((theta + np.pi) / (2 * np.pi))
    scale = np.where(theta > np.pi, 1.0 - 2 * np.pi * turns / np.where(theta == 0, 1, theta), 1.0)
    return v * scale


def _series_ab(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """a = sinθ/θ and b = (1 − cosθ)/θ² = 2 sin²(θ/2)/θ² (θ ≥ 0).

    The half-angle form has no cancellation, so both are accurate to rounding for every
    θ > 0, however small (sin t / t = 1 and 2 sin²(t/2)/t² = ½ in floating point once t is
    tiny — their Taylor limits); θ = 0 is evaluated at 1e-100 instead, giving those limits.
    """
    t = np.maximum(theta, 1e-100)
    h = np.sin(0.5 * t)
    return np.sin(t) / t, 2.0 * h * h / (t * t)


def _series_abc(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """a, b as in :func:`_series_ab` and c = (θ − sinθ)/θ³, by its Taylor series
    1/6 − θ²/120 below 1e-3 rad (truncation error < θ⁴/5040 ≈ 2e-16), where θ − sinθ would
    cancel."""
    t = np.maximum(theta, 1e-100)
    s, h = np.sin(t), np.sin(0.5 * t)
    t2 = t * t
    c = (t - s) / (t2 * t)
    if t.min() < _SMALL:
        c = np.where(t < _SMALL, 1.0 / 6.0 - t2 / 120.0, c)
    return s / t, 2.0 * h * h / t2, c


def left_jacobian(v: np.ndarray) -> np.ndarray:
    """The SO(3) left Jacobian J_l(v) (..., 3, 3) of exponential maps ``v`` (..., 3).

    J_l(v) = I + ((1 − cosθ)/θ²) [v]× + ((θ − sinθ)/θ³) [v]×²  (e.g. Barfoot, *State
    Estimation for Robotics*, Eq. 7.77). For R = exp(v), d(exp(v)) = [J_l(v) dv]× R: a change
    dv turns the rotated frame at angular velocity ω = J_l(v) dv in the frame R is expressed in.
    """
    return expmap_and_left_jacobian(v)[1]


def expmap_and_left_jacobian(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation matrices exp(v) and left Jacobians J_l(v), both (..., 3, 3), in one pass.

    Rodrigues: R = I + (sinθ/θ) [v]× + ((1 − cosθ)/θ²) [v]×²; J_l as in :func:`left_jacobian`.
    The two share [v]× and [v]×² = v vᵀ − θ² I, which is why the IK solvers ask for both
    (written with few numpy calls: it runs once per IK iteration). Valid for any |v|.
    """
    return expmap_and_left_jacobian_unchecked(_checked("v", v, (3,)))


def expmap_and_left_jacobian_unchecked(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`expmap_and_left_jacobian` without the input check: ``v`` (..., 3) float64,
    finite — the IK solvers' per-iteration path, on arrays they have checked."""
    lead = v.shape[:-1]
    v2 = v.reshape(-1, 3)
    t2 = np.einsum("ij,ij->i", v2, v2)
    a, b, c = _series_abc(np.sqrt(t2))
    K = v2 @ SKEW_BASIS                                           # (n, 9)
    K2 = (v2[:, :, None] * v2[:, None, :]).reshape(-1, 9) - t2[:, None] * _EYE9
    R = _EYE9 + a[:, None] * K + b[:, None] * K2
    Jl = _EYE9 + b[:, None] * K + c[:, None] * K2
    return R.reshape(lead + (3, 3)), Jl.reshape(lead + (3, 3))


# -- quaternion algebra ------------------------------------------------------------------

def quat_multiply(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Hamilton products q1 ⊗ q2 (..., 4), (w, x, y, z): the rotation q2 first, then q1,
    so that ``quat_to_matrix(q1 ⊗ q2) == quat_to_matrix(q1) @ quat_to_matrix(q2)``."""
    q1 = _checked("q1", q1, (4,))
    q2 = _checked("q2", q2, (4,))
    w1, x1, y1, z1 = np.moveaxis(q1, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(q2, -1, 0)
    return np.stack([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugates (w, −x, −y, −z) (..., 4): the inverse rotation of a unit quaternion."""
    q = _checked("q", q, (4,))
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4); raises :class:`InputError` for (near-)zero ones."""
    return _unit_quats("q", q)


def quat_angle(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Rotation angles (...,) in [0, π] between unit quaternions, the short way round.

    Uses 2·atan2(|q1 − q0|, |q1 + q0|) after flipping q1 into q0's hemisphere, accurate for tiny
    angles where arccos(q0·q1) is not.
    """
    q0 = _checked("q0", q0, (4,))
    q1 = _checked("q1", q1, (4,))
    q1 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)
    return 4.0 * np.arctan2(np.linalg.norm(q1 - q0, axis=-1), np.linalg.norm(q1 + q0, axis=-1))


def quat_slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Spherical linear interpolation (Shoemake 1985), the short way round.

    q0, q1: (..., 4) unit quaternions (w, x, y, z); t: scalar or array broadcasting against
    the leading axes (t = 0 gives q0, t = 1 gives ±q1). Returns (..., 4) unit quaternions.

    slerp(q0, q1; t) = sin((1−t)Ω)/sinΩ · q0 + sin(tΩ)/sinΩ · q1 with cosΩ = q0·q1, q1 flipped
    first when q0·q1 < 0; normalised lerp when Ω < 1e-6 (where the two agree to ~Ω²).
    The angular velocity is constant: the angle from q0 is t times the full angle.
    """
    q0 = _unit_quats("q0", q0)
    q1 = _unit_quats("q1", q1)
    t = _checked("t", t, ())[..., None]
    q1 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)
    # Ω (half the rotation angle between them), accurate also when tiny
    omega = 2.0 * np.arctan2(np.linalg.norm(q1 - q0, axis=-1, keepdims=True),
                             np.linalg.norm(q1 + q0, axis=-1, keepdims=True))
    small = omega < tol.small_angle
    so = np.sin(np.where(small, 1.0, omega))
    w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * omega) / so)
    w1 = np.where(small, t, np.sin(t * omega) / so)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_blend(q: np.ndarray, weights: np.ndarray, *, method: str = "hemisphere") -> np.ndarray:
    """Weighted average of K unit quaternions (typically 2–3), ``q`` (K, ..., 4), weights (K,)
    or (K, ...), non-negative and not all zero. Returns (..., 4), w ≥ 0 not guaranteed.

    method="hemisphere": flip every qᵢ into q₀'s hemisphere, sum wᵢ qᵢ and normalise
    (exact at the vertices, smooth inside, good for nearby rotations).
    method="eigen": the eigenvector of M = Σ wᵢ qᵢ qᵢᵀ with the largest eigenvalue, the
    rotation minimising the weighted chordal distance (Markley et al., *Averaging quaternions*,
    JGCD 2007); sign-free, returned with w ≥ 0.
    """
    q = _unit_quats("q", q)
    if q.ndim < 2:
        raise InputError(f"quat_blend needs q of shape (K, ..., 4), got {q.shape}")
    w = _checked("weights", weights, ())
    w = w.reshape(w.shape + (1,) * (q.ndim - w.ndim))
    if w.shape[0] != q.shape[0]:
        raise InputError(f"quat_blend: {q.shape[0]} quaternions but {w.shape[0]} weights")
    if np.any(w < 0) or np.any(np.sum(w, axis=0) <= 0):
        raise InputError("quat_blend weights must be non-negative and not all zero")
    if method == "hemisphere":
        sign = np.where(np.sum(q * q[:1], axis=-1, keepdims=True) < 0, -1.0, 1.0)
        s = np.sum(w * sign * q, axis=0)
        return s / np.linalg.norm(s, axis=-1, keepdims=True)
    if method == "eigen":
        M = np.einsum("k...i,k...j->...ij", w * q, q)
        _, vecs = np.linalg.eigh(M)
        out = vecs[..., :, -1]
        return np.where(out[..., :1] < 0, -out, out)
    raise InputError(f"unknown quat_blend method {method!r}; use 'hemisphere' or 'eigen'")


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b (3,) of two 3-vectors, without ``np.cross``'s axis handling (which costs ten
    times the products for one pair: the camera fits call it in their inner loops)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


# -- one rotation at a time, in scalars: the inner loops' (no input checks) -----------------

def expmap_one(w: np.ndarray) -> np.ndarray:
    """exp([w]×) (3, 3) of one exponential map ``w`` (3,) — Rodrigues, Taylor near 0 — in
    scalar arithmetic: :func:`expmap_to_matrix` without its input checks and vectorisation,
    which cost more than a whole solver step for one rotation."""
    x, y, z = (float(c) for c in w)
    t2 = x * x + y * y + z * z
    if t2 < 1e-12:
        a, b = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    else:
        th = math.sqrt(t2)
        a, b = math.sin(th) / th, 2.0 * math.sin(0.5 * th) ** 2 / t2
    # I + a [w]× + b [w]×², with [w]×² = w wᵀ − |w|² I
    return np.array([[1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y],
                     [b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x],
                     [b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y)]])


def matrix_to_expmap_one(R: np.ndarray) -> np.ndarray:
    """The exponential map (3,), |v| ≤ π, of one rotation matrix ``R`` (3, 3), in scalars:
    :func:`matrix_to_expmap` (Shepperd's quaternion, then θ = 2 atan2(|q_xyz|, w)) for one."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    tr = r00 + r11 + r22
    k = max(range(4), key=(tr, r00, r11, r22).__getitem__)
    if k == 0:
        q = (1.0 + tr, r21 - r12, r02 - r20, r10 - r01)
    elif k == 1:
        q = (r21 - r12, 1.0 + 2.0 * r00 - tr, r01 + r10, r02 + r20)
    elif k == 2:
        q = (r02 - r20, r01 + r10, 1.0 + 2.0 * r11 - tr, r12 + r21)
    else:
        q = (r10 - r01, r02 + r20, r12 + r21, 1.0 + 2.0 * r22 - tr)
    w, x, y, z = q
    if w < 0.0:            # the short way round: w ≥ 0
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    n = math.sqrt(w * w + s * s)
    if s < tol.small_angle * n:  # θ/sin(θ/2) → 2 + θ²/12
        theta = 2.0 * math.atan2(s, w)
        f = (2.0 + theta * theta / 12.0) / n
    else:
        f = 2.0 * math.atan2(s, w) / s
    return np.array([f * x, f * y, f * z])
