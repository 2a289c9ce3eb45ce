"""vdanim.camera.perspective through ``recover(model='perspective')``: a pinhole with square
pixels, no skew and a known principal point, from the six nearly planar torso marks of a
drawing, where the 11-dof DLT is ill-posed."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.camera import DOF, Camera, recover
from vdanim.camera.branches import rotation
from vdanim.camera.perspective import PerspectiveProblem, _upright
from vdanim.camera.scaled_orthographic import ScaledOrthographicProblem
from vdanim.camera.synthetic import pinhole_camera, random_points, torso_joints
from vdanim.errors import DegenerateInputError, InputError, VdanimError

NAMES, TORSO = torso_joints()
ROOT = TORSO[0]
SIZE = (1024, 1024)


def _angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(u @ v, -1.0, 1.0))))


def _direction(az_deg: float, el_deg: float) -> np.ndarray:
    az, el = np.radians(az_deg), np.radians(el_deg)
    return np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])


def _torso_camera(az: float, el: float, distance: float, focal: float) -> Camera:
    """A chosen pinhole looking at the chest (0.3 m above the root), image 1024²."""
    return pinhole_camera(_direction(az, el), ROOT, distance, focal, SIZE, aim=(0, 0.3, 0))


def _roll_deg(R: np.ndarray) -> float:
    """The camera x axis's angle (degrees) out of the horizontal plane (0 = no roll)."""
    return float(np.degrees(np.arcsin(abs(R[0, 1]))))


# ----------------------------------------------------------------------------- recovery
@pytest.mark.parametrize("az,el,distance,focal", [
    (35.0, 15.0, 2.5, 900.0), (-50.0, -20.0, 2.0, 700.0), (20.0, 30.0, 3.0, 1200.0),
    (120.0, 10.0, 2.5, 800.0),
])
def test_noise_free_torso_marks_give_the_true_pinhole(az, el, distance, focal) -> None:
    """From six nearly planar torso marks (2 % thick) the perspective model recovers f, R
    and t of the pinhole that drew them, exactly."""
    truth = _torso_camera(az, el, distance, focal)
    cam = recover(truth.project(TORSO), TORSO, "perspective", image_size=SIZE)
    assert cam.model == "projective" and cam.fit.model == "perspective" and cam.fit.dof == 7
    K, R, t = cam.decompose()
    K0, R0, t0 = truth.decompose()
    assert K[0, 0] == pytest.approx(focal, rel=1e-6)
    np.testing.assert_allclose(K, K0, atol=1e-6 * focal)
    np.testing.assert_allclose(R, R0, atol=1e-8)
    np.testing.assert_allclose(t, t0, atol=1e-8)
    assert cam.fit.rms < 1e-6 and cam.fit.converged
    assert cam.fit.warnings == ()  # 6 marks check a 7-dof camera with 5 numbers


def test_noisy_torso_marks_give_the_viewpoint_within_a_few_degrees() -> None:
    """1–2 px noise on the six torso marks: the perspective viewpoint is within a few
    degrees (median over seeded views), where the projective model from the same marks is
    off by many more (or cannot be fitted at all). Nearly half of those projective fits would
    put some torso points behind the camera; recover returns the best pinhole camera in
    front instead (cheirality), so each camera returned sees the torso."""
    rng = np.random.default_rng(2)
    for sigma in (1.0, 2.0):
        persp, proj = [], []
        for _ in range(25):
            truth = _torso_camera(rng.uniform(-50, 50), rng.uniform(-30, 30),
                                  rng.uniform(2.0, 4.0), rng.uniform(700, 1200))
            x = truth.project(TORSO) + rng.normal(0.0, sigma, (6, 2))
            true_v = truth.viewpoint(ROOT)
            cam = recover(x, TORSO, "perspective", image_size=SIZE)
            persp.append(_angle_deg(cam.viewpoint(ROOT), true_v))
            try:
                p = recover(x, TORSO)
                assert p.in_front(TORSO).all()
                proj.append(_angle_deg(p.viewpoint(ROOT), true_v))
            except VdanimError:
                proj.append(180.0)
        assert np.median(persp) < 2.5 * sigma, (sigma, np.median(persp))
        assert np.median(proj) > 5.0 * sigma, (sigma, np.median(proj))
        assert np.median(proj) > 4 * np.median(persp)


def test_projective_from_six_torso_marks_fits_exactly_and_warns() -> None:
    """The 11-dof DLT fits six marks almost exactly whatever they are: the fit says so."""
    truth = _torso_camera(30.0, 10.0, 2.5, 900.0)
    x = truth.project(TORSO) + np.random.default_rng(3).normal(0.0, 1.0, (6, 2))
    cam = recover(x, TORSO)
    assert cam.fit.rms < 0.5  # 12 numbers, 11 unknowns
    assert any("6 marks fix the 11 dof of a projective camera exactly: nothing checks this camera"
               in w for w in cam.fit.warnings)
    assert any("nearly coplanar" in w for w in cam.fit.warnings)


def test_coplanar_points_are_fine_for_perspective() -> None:
    """Exactly coplanar points (a fronto-tilted board): projective refuses them, the
    perspective model recovers the pinhole."""
    rng = np.random.default_rng(4)
    X = np.column_stack([rng.uniform(-0.5, 0.5, 8), rng.uniform(0.5, 1.5, 8), np.zeros(8)])
    truth = pinhole_camera(_direction(40.0, 25.0), (0.0, 1.0, 0.0), 2.0, 800.0, SIZE)
    with pytest.raises(DegenerateInputError, match="coplanar"):
        recover(truth.project(X), X)
    cam = recover(truth.project(X), X, "perspective", image_size=SIZE)
    assert _angle_deg(cam.viewpoint((0, 1, 0)), truth.viewpoint((0, 1, 0))) < 1e-6
    assert cam.decompose()[0][0, 0] == pytest.approx(800.0, rel=1e-6)


def test_perspective_from_many_points_matches_the_projective_accuracy() -> None:
    """With 20 non-coplanar points and a prior-satisfying pinhole, perspective is at least
    as accurate as the 11-dof projective fit (median viewpoint error over seeds)."""
    rng = np.random.default_rng(5)
    ep, eq = [], []
    for _ in range(20):
        X = random_points(rng, 20)
        c = X.mean(axis=0)
        truth = pinhole_camera(_direction(rng.uniform(-180, 180), rng.uniform(-30, 40)), c,
                               rng.uniform(1.5, 3.0), rng.uniform(600, 1000), SIZE)
        x = truth.project(X) + rng.normal(0.0, 1.0, (20, 2))
        ep.append(_angle_deg(recover(x, X, "perspective", image_size=SIZE).viewpoint(c),
                             truth.viewpoint(c)))
        eq.append(_angle_deg(recover(x, X).viewpoint(c), truth.viewpoint(c)))
    assert np.median(ep) <= np.median(eq)


# ----------------------------------------------------------------------------- priors
def test_given_focal_and_principal_point_are_kept_exactly() -> None:
    truth = _torso_camera(25.0, -10.0, 3.0, 1000.0)
    x = truth.project(TORSO) + np.random.default_rng(6).normal(0.0, 1.0, (6, 2))
    cam = recover(x, TORSO, "perspective", image_size=SIZE, focal_px=987.5,
                  principal_point=(500.25, 530.5))
    K, _, _ = cam.decompose()
    assert K[0, 0] == pytest.approx(987.5, rel=1e-12)
    assert K[1, 1] == pytest.approx(987.5, rel=1e-12)
    assert K[0, 1] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(K[:2, 2], [500.25, 530.5], atol=1e-9)
    assert cam.fit.dof == 6
    # without image_size the principal point is the given one; focal fitted: 7 dof
    free = recover(x, TORSO, "perspective", principal_point=(512, 512))
    np.testing.assert_allclose(free.decompose()[0][:2, 2], [512, 512], atol=1e-9)
    assert free.fit.dof == DOF["perspective"] == 7 and free.image_size is None


def test_true_focal_given_recovers_the_view_from_three_marks() -> None:
    truth = _torso_camera(30.0, 20.0, 2.5, 900.0)
    idx = [0, 3, 4]  # pelvis and shoulders
    cam = recover(truth.project(TORSO[idx]), TORSO[idx], "perspective", image_size=SIZE,
                  focal_px=900.0)
    found = [cam, *cam.fit.alternatives]  # 3 marks: P3P's branches
    assert min(_angle_deg(c.viewpoint(ROOT), truth.viewpoint(ROOT)) for c in found) < 1e-4
    assert any("3 marks fix the 6 dof" in w for w in cam.fit.warnings)


def test_upright_keeps_roll_zero() -> None:
    """upright=True: the camera's x axis is horizontal (⊥ world +Y) to rounding, even when
    the marks were drawn with a rolled camera; the roll-free truth is recovered exactly."""
    truth = _torso_camera(-30.0, 15.0, 2.5, 900.0)
    cam = recover(truth.project(TORSO), TORSO, "perspective", image_size=SIZE, upright=True)
    _, R, _ = cam.decompose()
    assert _roll_deg(R) < 1e-9 and cam.fit.dof == 6 and cam.fit.rms < 1e-6
    K, R0, t0 = truth.decompose()
    roll = rotation(np.array([0.0, 0.0, np.radians(8.0)]))  # about the viewing axis
    rolled = Camera.from_KRt(K, roll @ R0, roll @ t0, SIZE)
    x = rolled.project(TORSO)
    free = recover(x, TORSO, "perspective", image_size=SIZE)
    up = recover(x, TORSO, "perspective", image_size=SIZE, upright=True, focal_px=900.0)
    np.testing.assert_allclose(free.decompose()[1], roll @ R0, atol=1e-8)  # the rolled truth
    assert _roll_deg(free.decompose()[1]) > 5.0
    assert _roll_deg(up.decompose()[1]) < 1e-9
    assert up.fit.rms > 1.0  # the roll is in the marks: an upright camera cannot fit it
    assert up.fit.dof == 5


def test_refine_false_returns_a_start_and_the_refinement_improves_it() -> None:
    truth = _torso_camera(20.0, 10.0, 2.5, 900.0)
    x = truth.project(TORSO) + np.random.default_rng(7).normal(0.0, 1.0, (6, 2))
    start = recover(x, TORSO, "perspective", image_size=SIZE, refine=False)
    cam = recover(x, TORSO, "perspective", image_size=SIZE)
    assert start.fit.iterations == 0 and cam.fit.iterations > 0
    assert cam.fit.rms <= start.fit.rms
    assert cam.fit.initial_rms >= cam.fit.rms


def test_robust_perspective_rejects_a_misclick() -> None:
    rng = np.random.default_rng(8)
    X = random_points(rng, 12)
    c = X.mean(axis=0)
    truth = pinhole_camera(_direction(30.0, 10.0), c, 2.5, 900.0, SIZE)
    x = truth.project(X) + rng.normal(0.0, 0.5, (12, 2))
    x[4] += (70.0, -40.0)
    cam = recover(x, X, "perspective", robust=True, image_size=SIZE)
    assert cam.fit.rejected.tolist() == [4]
    assert _angle_deg(cam.viewpoint(c), truth.viewpoint(c)) < 1.0


# ----------------------------------------------------------------------------- internals
def _fd_check(problem, state) -> tuple[float, float]:
    """Max error of the analytic residual and viewpoint Jacobians against forward
    differences through the problem's own step."""
    r, J = problem.fun(state)
    k = J.shape[1]
    Jn, Vn = np.zeros_like(J), np.zeros((3, k))
    for j in range(k):
        h = np.zeros(k)
        h[j] = 1e-7
        s2 = problem.step(state, h)
        Jn[:, j] = (problem.fun(s2)[0] - r) / 1e-7
        Vn[:, j] = (problem.viewpoint(s2) - problem.viewpoint(state)) / 1e-7
    return float(np.abs(J - Jn).max()), float(np.abs(problem.viewpoint_jacobian(state) - Vn).max())


@pytest.mark.parametrize("upright", [False, True])
@pytest.mark.parametrize("focal", [None, 2.0])
def test_perspective_jacobians_match_finite_differences(upright, focal) -> None:
    rng = np.random.default_rng(9)
    Xn, u = rng.normal(size=(7, 3)), rng.normal(size=(7, 2))
    problem = PerspectiveProblem(u, Xn, focal, upright, np.array([0.1, 0.2, 0.3]))
    R = rotation(rng.normal(size=3))
    R = _upright(R) if upright else R
    state = (R, np.array([0.1, -0.2, 6.0]), 3.0 if focal is None else focal)
    ej, ev = _fd_check(problem, state)
    assert ej < 1e-5 and ev < 1e-5
    if upright:  # a step keeps the x axis exactly horizontal
        assert abs(problem.step(state, np.full(problem.n_params, 0.3))[0][0, 1]) < 1e-15


@pytest.mark.parametrize("fixed", [False, True])
def test_scaled_orthographic_jacobians_match_finite_differences(fixed) -> None:
    rng = np.random.default_rng(10)
    Xn, xn = rng.normal(size=(6, 3)), rng.normal(size=(6, 2))
    problem = ScaledOrthographicProblem(xn, Xn, fixed)
    ej, ev = _fd_check(problem, (rotation(rng.normal(size=3)), 1.7))
    assert ej < 1e-5 and ev < 1e-5


# ----------------------------------------------------------------------------- errors
@pytest.mark.parametrize("focal", [0.0, -100.0, np.nan, np.inf, "long", [900, 900]])
def test_focal_must_be_positive(focal) -> None:
    with pytest.raises(InputError, match="focal_px must be"):
        recover(_torso_camera(0, 0, 3, 900).project(TORSO), TORSO, "perspective",
                image_size=SIZE, focal_px=focal)


@pytest.mark.parametrize("pp", [(512,), (1, 2, 3), "centre", (np.nan, 3.0), [[1, 2]]])
def test_principal_point_must_be_two_numbers(pp) -> None:
    with pytest.raises(InputError, match=r"principal_point must be \(cx, cy\), 2 finite"):
        recover(_torso_camera(0, 0, 3, 900).project(TORSO), TORSO, "perspective",
                image_size=SIZE, principal_point=pp)


@pytest.mark.parametrize("kw", [{"focal_px": 900.0}, {"principal_point": (1, 2)},
                                {"upright": True}])
def test_pinhole_options_belong_to_perspective(kw) -> None:
    x = _torso_camera(0, 0, 3, 900).project(TORSO)
    with pytest.raises(InputError, match="is an option of model='perspective'"):
        recover(x, TORSO, "weak_perspective", **kw)


def test_upright_must_be_a_bool() -> None:
    x = _torso_camera(0, 0, 3, 900).project(TORSO)
    with pytest.raises(InputError, match="upright must be True or False"):
        recover(x, TORSO, "perspective", image_size=SIZE, upright="yes")


def test_perspective_needs_four_marks_or_a_focal_length() -> None:
    x = _torso_camera(10, 0, 3, 900).project(TORSO)
    with pytest.raises(DegenerateInputError, match="needs at least 4 marks"):
        recover(x[:3], TORSO[:3], "perspective", image_size=SIZE)
    with pytest.raises(DegenerateInputError, match="collinear"):
        line = np.outer(np.linspace(0, 1, 5), [0.1, 1.0, 0.0])
        recover(x[:5], line, "perspective", image_size=SIZE)


def test_without_image_size_the_principal_point_is_a_guess_with_a_warning() -> None:
    truth = _torso_camera(20, 5, 3, 900)
    x = truth.project(TORSO)
    cam = recover(x, TORSO, "perspective")
    box = 0.5 * (x.min(axis=0) + x.max(axis=0))
    np.testing.assert_allclose(cam.decompose()[0][:2, 2], box, atol=1e-6)
    assert any("the principal point was taken at the centre of the marks' bounding box" in w
               for w in cam.fit.warnings)
