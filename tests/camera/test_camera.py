"""Camera recovery (paper §4.2): ``vdanim.camera.recover`` against cameras chosen by hand and
seeded synthetic scenes, its accuracy against the ML bound, robustness, and its errors."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.camera import CAMERA_MODELS, DOF, MIN_POINTS, MODELS, Camera, recover
from vdanim.camera.fit import ml_residual
from vdanim.camera.synthetic import make_scene, mannequin_joints
from vdanim.errors import DegenerateInputError, InputError, VdanimError


def _angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(u @ v, -1.0, 1.0))))


def _scale_of(cam: Camera) -> float:
    return float(np.linalg.norm(cam.P[0, :3]))


def _recover_like(truth: Camera, x, X, model: str, **kw) -> Camera:
    """``recover`` with the true scale when the model is orthographic."""
    if model == "orthographic":
        kw["scale"] = _scale_of(truth)
    return recover(x, X, model, **kw)


def _scene(rng: np.random.Generator, n: int, model: str, sigma: float):
    """Projective data from close-ups; affine data from general affine cameras; weak
    perspective and orthographic data from scaled orthographic cameras."""
    return make_scene(rng, n, model, sigma)


# ----------------------------------------------------------------------------- hand-placed views
_NAMES, _JOINTS = mannequin_joints()
_ROOT = _JOINTS[0]
_VIEWS = {  # name: (viewpoint = direction from the root toward the camera, image up)
    "front": ((0, 0, 1), (0, 1, 0)),
    "back": ((0, 0, -1), (0, 1, 0)),
    "top": ((0, 1, 0), (0, 0, -1)),
    "bottom": ((0, -1, 0), (0, 0, 1)),
    "left": ((1, 0, 0), (0, 1, 0)),  # the character's left: it faces +Z, so its left is +X
    "right": ((-1, 0, 0), (0, 1, 0)),
}


def _hand_placed(view: str, model: str) -> Camera:
    direction, up = (np.array(v, dtype=float) for v in _VIEWS[view])
    if model == "projective":
        return Camera.look_at(_ROOT + 3.0 * direction, _ROOT, up, 1000.0, (1024, 1024))
    cam = Camera.affine_look_at(direction, _ROOT, up, 350.0, (1024, 1024), model)
    if model == "affine":  # a general affine camera: unequal axes and some skew
        P = cam.P.copy()
        P[0] = 1.08 * P[0] + 0.05 * P[1]
        cam = Camera(P, "affine", (1024, 1024))
    return cam


@pytest.mark.parametrize("model", CAMERA_MODELS)
@pytest.mark.parametrize("view", list(_VIEWS))
def test_viewpoint_of_hand_placed_cameras(view: str, model: str) -> None:
    truth = _hand_placed(view, model)
    expected = np.array(_VIEWS[view][0], dtype=float)
    np.testing.assert_allclose(truth.viewpoint(_ROOT), expected, atol=1e-12)
    rng = np.random.default_rng(7)
    marks = truth.project(_JOINTS) + rng.normal(0.0, 0.5, size=(len(_JOINTS), 2))
    cam = _recover_like(truth, marks, _JOINTS, model)
    assert cam.model == model
    assert _angle_deg(cam.viewpoint(_ROOT), expected) < 1.0
    assert cam.fit.rms < 1.5


# ----------------------------------------------------------------------------- exact recovery
def _same_camera(P: np.ndarray, Q: np.ndarray) -> bool:
    """P ≃ Q up to scale (sign included)."""
    p, q = P.ravel() / np.linalg.norm(P), Q.ravel() / np.linalg.norm(Q)
    return min(np.abs(p - q).max(), np.abs(p + q).max()) < 1e-8


@pytest.mark.parametrize(
    "model,n",
    [("projective", 6), ("projective", 7), ("projective", 40), ("affine", 4), ("affine", 30),
     ("weak_perspective", 4), ("weak_perspective", 30), ("orthographic", 4),
     ("orthographic", 30)],
)
def test_noise_free_marks_give_the_true_camera(model: str, n: int) -> None:
    rng = np.random.default_rng(n)
    for _ in range(5):
        sc = _scene(rng, n, model, 0.0)
        cam = _recover_like(sc.camera, sc.marks, sc.points3d, model)
        assert _same_camera(cam.P, sc.camera.P)
        assert cam.fit.rms < 1e-6 and cam.fit.converged
        np.testing.assert_allclose(cam.project(sc.points3d), sc.pixels, atol=1e-6)
        assert _angle_deg(cam.viewpoint(sc.target), sc.camera.viewpoint(sc.target)) < 1e-5


def test_weak_perspective_from_three_marks_reports_the_necker_twin() -> None:
    """Three marks fit two mirror-image weak perspective cameras exactly; one is returned,
    the other is ``fit.alternative``, and one of the two is the truth."""
    rng = np.random.default_rng(11)
    for _ in range(5):
        sc = _scene(rng, 3, "weak_perspective", 0.0)
        cam = recover(sc.marks, sc.points3d, "weak_perspective")
        assert cam.fit.ambiguous and cam.fit.alternative is not None
        twin = Camera(cam.fit.alternative, "weak_perspective")
        np.testing.assert_allclose(twin.project(sc.points3d), sc.pixels, atol=1e-6)
        assert cam.fit.rms < 1e-6
        assert _same_camera(cam.P, sc.camera.P) or _same_camera(twin.P, sc.camera.P)
        assert _angle_deg(cam.viewpoint(), twin.viewpoint()) > 1.0


def test_coplanar_marks_weak_perspective_is_ambiguous_but_exact() -> None:
    rng = np.random.default_rng(12)
    truth = Camera.affine_look_at((0.3, 0.5, 0.8), (0, 0, 0), (0, 1, 0), 250.0, (800, 800),
                                  "weak_perspective")
    X = np.column_stack([rng.uniform(-1, 1, (10, 2)), np.zeros(10)])
    cam = recover(truth.project(X), X, "weak_perspective")
    assert cam.fit.ambiguous
    assert _same_camera(cam.P, truth.P) or _same_camera(cam.fit.alternative, truth.P)


def test_non_coplanar_weak_perspective_is_not_ambiguous() -> None:
    sc = _scene(np.random.default_rng(13), 12, "weak_perspective", 1.0)
    cam = recover(sc.marks, sc.points3d, "weak_perspective")
    assert not cam.fit.ambiguous and cam.fit.alternative is None


def test_scaled_orthographic_structure() -> None:
    """weak_perspective returns [s·R₂ | t]; orthographic keeps the caller's scale exactly."""
    sc = _scene(np.random.default_rng(14), 15, "weak_perspective", 1.0)
    wp = recover(sc.marks, sc.points3d, "weak_perspective")
    m1, m2 = wp.P[0, :3], wp.P[1, :3]
    assert abs(m1 @ m2) < 1e-9 * (m1 @ m1)
    assert np.linalg.norm(m1) == pytest.approx(np.linalg.norm(m2), rel=1e-12)
    assert np.linalg.norm(m1) == pytest.approx(_scale_of(sc.camera), rel=0.02)
    ortho = recover(sc.marks, sc.points3d, "orthographic", scale=123.0)
    assert _scale_of(ortho) == pytest.approx(123.0, rel=1e-12)
    K, R, t = ortho.decompose()
    assert K[0, 0] == pytest.approx(123.0) and K[1, 1] == pytest.approx(123.0)
    assert K[0, 1] == pytest.approx(0.0, abs=1e-9)


def test_refinement_lowers_the_reprojection_error() -> None:
    rng = np.random.default_rng(15)
    for _ in range(10):
        sc = _scene(rng, 12, "projective", 2.0)
        gold = recover(sc.marks, sc.points3d, "projective")
        dlt = recover(sc.marks, sc.points3d, "projective", refine=False)
        assert dlt.fit.iterations == 0 and dlt.fit.rms == pytest.approx(dlt.fit.initial_rms)
        assert gold.fit.iterations > 0 and gold.fit.converged
        assert gold.fit.rms <= dlt.fit.rms + 1e-12
        assert gold.fit.initial_rms == pytest.approx(dlt.fit.rms)


def test_affine_gold_standard_is_already_ml() -> None:
    sc = _scene(np.random.default_rng(16), 12, "affine", 1.0)
    a = recover(sc.marks, sc.points3d, "affine")
    b = recover(sc.marks, sc.points3d, "affine", refine=False)
    np.testing.assert_array_equal(a.P, b.P)
    assert a.fit.iterations == 0 and a.fit.converged


def test_fit_reports_residuals_in_pixels() -> None:
    sc = _scene(np.random.default_rng(17), 20, "projective", 1.0)
    cam = recover(sc.marks, sc.points3d, image_size=(1024, 1024))
    r = np.linalg.norm(cam.project(sc.points3d) - sc.marks, axis=1)
    np.testing.assert_allclose(cam.fit.residuals, r, rtol=1e-12)
    assert cam.fit.rms == pytest.approx(np.sqrt(np.mean(r**2)))
    assert cam.fit.rms_per_coordinate == pytest.approx(np.sqrt(np.sum(r**2) / (2 * len(r))))
    assert cam.fit.inliers.all() and cam.fit.rejected.size == 0 and cam.fit.dof == 11
    assert cam.image_size == (1024, 1024)


# ----------------------------------------------------------------------------- accuracy
@pytest.mark.parametrize(
    "model,n", [("projective", 20), ("affine", 12), ("weak_perspective", 12),
                ("orthographic", 12)],
)
def test_residual_reaches_the_ml_bound(model: str, n: int) -> None:
    """HZ Result 5.2: the ML fit leaves an RMS residual per coordinate of σ·√(1 − d/2n).
    Over 200 seeded trials both the mean of the per-trial ratios and the pooled RMS ratio
    are within ±5 % of 1."""
    rng = np.random.default_rng(2024)
    sigma = 1.0
    expected = ml_residual(sigma, n, DOF[model])
    eps = []
    for _ in range(200):
        sc = _scene(rng, n, model, sigma)
        cam = _recover_like(sc.camera, sc.marks, sc.points3d, model)
        assert cam.fit.converged
        eps.append(cam.fit.rms_per_coordinate)
    eps = np.array(eps)
    assert np.mean(eps / expected) == pytest.approx(1.0, abs=0.05)
    assert np.sqrt(np.mean(eps**2)) / expected == pytest.approx(1.0, abs=0.05)


@pytest.mark.parametrize("model", CAMERA_MODELS)
def test_viewpoint_error_shrinks_with_more_marks(model: str) -> None:
    """The median viewpoint error over 60 seeded scenes (σ = 1 px) falls at every doubling
    of n = 8 … 64 and by more than half overall (≈ 1/√n; checked on 20 other seeds too)."""
    rng = np.random.default_rng(99)
    medians = []
    for n in (8, 16, 32, 64):
        errs = []
        for _ in range(60):
            sc = _scene(rng, n, model, 1.0)
            cam = _recover_like(sc.camera, sc.marks, sc.points3d, model)
            errs.append(_angle_deg(cam.viewpoint(sc.target), sc.camera.viewpoint(sc.target)))
        medians.append(np.median(errs))
    assert all(a > b for a, b in zip(medians, medians[1:], strict=False)), medians
    assert medians[-1] < 0.5 * medians[0], medians


# ----------------------------------------------------------------------------- robust
@pytest.mark.parametrize("model", CAMERA_MODELS)
def test_robust_rejects_misclicked_marks(model: str) -> None:
    rng = np.random.default_rng(21)
    sc = _scene(rng, 16, model, 0.5)
    marks = sc.marks.copy()
    bad = [3, 9]
    marks[3] += (80.0, -60.0)
    marks[9] += (-50.0, 90.0)
    cam = _recover_like(sc.camera, marks, sc.points3d, model, robust=True)
    assert cam.fit.rejected.tolist() == bad
    assert cam.fit.inliers.sum() == 14 and cam.fit.trials > 0
    assert cam.fit.rms < 1.5  # over the inliers only
    assert cam.fit.residuals[bad].min() > 50.0  # the rejected marks are far off
    true_v = sc.camera.viewpoint(sc.target)
    assert _angle_deg(cam.viewpoint(sc.target), true_v) < 1.0
    plain = _recover_like(sc.camera, marks, sc.points3d, model)
    assert plain.fit.rms > 10 * cam.fit.rms  # without RANSAC the mis-clicks spoil the fit
    again = _recover_like(sc.camera, marks, sc.points3d, model, robust=True)
    np.testing.assert_array_equal(again.P, cam.P)  # seeded: deterministic


def test_robust_threshold_is_in_pixels() -> None:
    sc = _scene(np.random.default_rng(22), 14, "projective", 0.3)
    marks = sc.marks.copy()
    marks[5] += (6.0, 0.0)  # a 6 px slip
    loose = recover(marks, sc.points3d, robust=True, threshold=20.0)
    tight = recover(marks, sc.points3d, robust=True, threshold=3.0)
    assert loose.fit.rejected.size == 0 and loose.fit.threshold == 20.0
    assert tight.fit.rejected.tolist() == [5] and tight.fit.threshold == 3.0
    default = recover(marks, sc.points3d, robust=True)
    diag = np.linalg.norm(marks.max(axis=0) - marks.min(axis=0))
    assert default.fit.threshold == pytest.approx(max(2.0, 0.03 * diag))


def test_robust_without_outliers_keeps_every_mark() -> None:
    sc = _scene(np.random.default_rng(23), 12, "affine", 1.0)
    cam = recover(sc.marks, sc.points3d, "affine", robust=True)
    assert cam.fit.inliers.all()
    np.testing.assert_allclose(cam.P, recover(sc.marks, sc.points3d, "affine").P, atol=1e-9)


# ----------------------------------------------------------------------------- errors
def _good(n: int = 12):
    sc = _scene(np.random.default_rng(31), n, "projective", 0.5)
    return sc.marks, sc.points3d


@pytest.mark.parametrize("model", CAMERA_MODELS)
def test_too_few_marks(model: str) -> None:
    x, X = _good()
    k = MIN_POINTS[model] - 1
    kw = {"scale": 100.0} if model == "orthographic" else {}
    with pytest.raises(DegenerateInputError, match=f"needs at least {MIN_POINTS[model]} marks"):
        recover(x[:k], X[:k], model, **kw)
    with pytest.raises(DegenerateInputError, match="projective 6, affine 4"):
        recover(x[:k], X[:k], model, **kw)


def test_mismatched_lengths() -> None:
    x, X = _good()
    with pytest.raises(InputError, match="same length"):
        recover(x[:10], X)


@pytest.mark.parametrize("which,value", [(0, np.nan), (0, np.inf), (1, np.nan), (1, -np.inf)])
def test_nan_and_inf(which: int, value: float) -> None:
    arrays = list(_good())
    arrays[which] = arrays[which].copy()
    arrays[which][4, 1] = value
    with pytest.raises(InputError, match="NaN or inf"):
        recover(*arrays)


def test_wrong_shapes() -> None:
    x, X = _good()
    with pytest.raises(InputError, match=r"points2d must have shape \(N, 2\)"):
        recover(X, X)
    with pytest.raises(InputError, match=r"points3d must have shape \(N, 3\)"):
        recover(x, x)
    with pytest.raises(InputError, match="numeric array"):
        recover([["a", "b"]] * 6, X[:6])


@pytest.mark.parametrize("model", CAMERA_MODELS)
def test_duplicate_points(model: str) -> None:
    x, X = _good()
    X = X.copy()
    X[7] = X[2]
    kw = {"scale": 100.0} if model == "orthographic" else {}
    with pytest.raises(DegenerateInputError, match="rows 2 and 7 are the same point"):
        recover(x, X, model, **kw)


@pytest.mark.parametrize("model", ["projective", "affine"])
def test_coplanar_points_rejected(model: str) -> None:
    x, X = _good()
    X = X.copy()
    X[:, 2] = 0.3
    with pytest.raises(DegenerateInputError, match="coplanar"):
        recover(x, X, model)


@pytest.mark.parametrize("model", CAMERA_MODELS)
def test_collinear_points_rejected(model: str) -> None:
    x, _ = _good()
    X = np.outer(np.linspace(-1, 1, len(x)), [0.2, 1.0, 0.3]) + [0.0, 1.0, 0.0]
    kw = {"scale": 100.0} if model == "orthographic" else {}
    with pytest.raises(DegenerateInputError, match="collinear"):
        recover(x, X, model, **kw)


@pytest.mark.parametrize("model", ["Perspective", "Projective", "pinhole", "", None, 3])
def test_unknown_model(model: object) -> None:
    x, X = _good()
    with pytest.raises(InputError, match="unknown camera model"):
        recover(x, X, model)  # type: ignore[arg-type]


@pytest.mark.parametrize("scale", [None, 0.0, -5.0, np.nan, np.inf, "big"])
def test_orthographic_needs_a_positive_scale(scale: object) -> None:
    x, X = _good()
    with pytest.raises(InputError, match="scale"):
        recover(x, X, "orthographic", scale=scale)  # type: ignore[arg-type]


def test_scale_is_only_for_orthographic() -> None:
    x, X = _good()
    with pytest.raises(InputError, match="only for model='orthographic'"):
        recover(x, X, "weak_perspective", scale=100.0)


def test_robust_needs_spare_marks_and_a_positive_threshold() -> None:
    x, X = _good()
    with pytest.raises(DegenerateInputError, match="robust=True needs more than 6 marks"):
        recover(x[:6], X[:6], robust=True)
    with pytest.raises(InputError, match="threshold"):
        recover(x, X, robust=True, threshold=-1.0)
    with pytest.raises(InputError, match="pass robust=True"):
        recover(x, X, threshold=5.0)


def test_robust_without_consensus() -> None:
    rng = np.random.default_rng(32)
    X = rng.uniform(-1, 1, (10, 3))
    x = rng.uniform(0, 1000, (10, 2))  # marks unrelated to the points
    with pytest.raises(DegenerateInputError, match="no camera agrees"):
        recover(x, X, robust=True, threshold=1.0)


@pytest.mark.parametrize("kw, match", [
    ({"refine": "no"}, "refine must be True or False"),
    ({"robust": 1}, "robust must be True or False"),
    ({"robust": True, "seed": "a"}, "seed must be an integer"),
    ({"robust": True, "seed": -1}, "seed must be ≥ 0"),
    ({"robust": True, "max_trials": 0}, "max_trials must be ≥ 1"),
    ({"max_iterations": 0}, "max_iterations must be ≥ 1"),
    ({"max_iterations": 2.5}, "max_iterations must be an integer"),
    ({"image_size": (640.5, 480)}, "whole numbers of pixels"),
    ({"image_size": (640, 480, 3)}, "image_size must be"),
])
def test_bad_options_are_rejected(kw: dict, match: str) -> None:
    """Options of the wrong type are an InputError, not a silent truthy string or a
    TypeError from deep inside numpy."""
    x, X = _good()
    with pytest.raises(InputError, match=match):
        recover(x, X, **kw)


def test_complex_marks_are_rejected() -> None:
    x, X = _good()
    with pytest.raises(InputError, match="complex"):
        recover(x + 1j, X)


def test_errors_are_value_errors() -> None:
    assert issubclass(InputError, ValueError) and issubclass(DegenerateInputError, ValueError)


@pytest.mark.parametrize("model", CAMERA_MODELS)
def test_no_linalg_error_escapes(model: str) -> None:
    """Degenerate and extreme inputs raise a vdanim error (or succeed), never LinAlgError."""
    rng = np.random.default_rng(33)
    X = rng.uniform(-1, 1, (8, 3))
    kw = {"scale": 100.0} if model == "orthographic" else {}
    cases = [
        (np.full((8, 2), 500.0), X),  # every mark at one pixel
        (np.vstack([np.full((7, 2), 10.0), [[20.0, 30.0]]]), X),  # all but one at one pixel
        (rng.uniform(0, 1000, (8, 2)), X * 1e150),  # huge coordinates
        (rng.uniform(0, 1000, (8, 2)), X * 1e-150),  # tiny coordinates
        (rng.uniform(0, 1000, (8, 2)) * 1e200, X),
        (np.column_stack([np.linspace(0, 100, 8), np.zeros(8)]), X),  # collinear marks
        (np.full((8, 2), 1e308), X),
    ]
    for x, Xc in cases:
        for robust in (False, True):
            try:
                cam = recover(x, Xc, model, robust=robust, **kw)
            except VdanimError:
                continue
            assert np.all(np.isfinite(cam.P))


# ----------------------------------------------------------------------------- demo
# `vdanim demo --camera-only` (the first demo): camera recovery on a synthetic mannequin
def test_demo_recovers_the_view_and_rejects_the_misclick(capsys: pytest.CaptureFixture) -> None:
    import json

    from vdanim.demo import MISCLICK, run_demo

    assert run_demo(json_output=True, camera_only=True) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report["models"]) == set(MODELS)
    assert report["models"]["projective"]["viewpoint_error_deg"] < 1.0
    assert report["models"]["projective"]["rms_px"] < 1.5
    for model in MODELS:  # 4 m away: every model finds the view within a few degrees
        assert report["models"][model]["viewpoint_error_deg"] < 5.0
    assert report["misclicked_robust"]["rejected"] == [MISCLICK[0]]
    assert (report["misclicked_robust"]["viewpoint_error_deg"]
            < report["misclicked_plain"]["viewpoint_error_deg"])
    assert run_demo(camera_only=True) == 0
    assert "robust=True" in capsys.readouterr().out
