"""vdanim.camera.views and view hints: the named views, viewpoints in words, the mirror views
nearly planar marks cannot tell apart (``fit.alternatives``), and ``recover(view=...)``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vdanim.camera import (
    VIEWS,
    Camera,
    azimuth_elevation,
    describe_viewpoint,
    recover,
    view_direction,
)
from vdanim.camera.resection import ALTERNATIVE_FACTOR, ALTERNATIVE_FLOOR_PX
from vdanim.camera.synthetic import pinhole_camera, random_points, torso_joints
from vdanim.errors import InputError

SIZE = (1024, 1024)


def _angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(u @ v, -1.0, 1.0))))


def _direction(az_deg: float, el_deg: float) -> np.ndarray:
    az, el = np.radians(az_deg), np.radians(el_deg)
    return np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])


# ----------------------------------------------------------------------------- named views
def test_named_views_follow_the_character_convention() -> None:
    """The character faces +Z with +Y up (DESIGN.md): from 'front' the camera sees its face,
    from 'left' its left hand (at +X) is the nearer one, from 'top' its head."""
    assert view_direction("front")[1].tolist() == [0.0, 0.0, 1.0]
    assert view_direction("left")[1].tolist() == [1.0, 0.0, 0.0]
    assert view_direction("top")[1].tolist() == [0.0, 1.0, 0.0]
    for name, (label, d) in {n: view_direction(n) for n in VIEWS}.items():
        assert label == name
        assert view_direction(tuple(-d))[1] @ d == pytest.approx(-1.0)
    left_hand, right_hand = np.array([0.6, 1.0, 0.0]), np.array([-0.6, 1.0, 0.0])
    cam = Camera.look_at(3.0 * view_direction("left")[1] + [0, 1, 0], (0, 1, 0))
    depth = lambda p: float(cam.P[2] @ np.append(p, 1.0))  # noqa: E731
    assert depth(left_hand) < depth(right_hand)
    front = Camera.look_at((0, 1, 3), (0, 1, 0))
    assert front.viewpoint((0, 1, 0)) @ view_direction("front")[1] == pytest.approx(1.0)


def test_view_vectors_are_normalised_and_labelled() -> None:
    label, d = view_direction((0.0, 0.0, 5.0))
    assert label == "(0.000, 0.000, 1.000)" and d.tolist() == [0.0, 0.0, 1.0]


@pytest.mark.parametrize("view, match", [
    ("Front", "unknown view 'Front'"), ("side", "unknown view 'side'"),
    ((0.0, 0.0, 0.0), r"view \(0, 0, 0\) has no direction"),
    ((1.0, 0.0), "view must be one of"), ((np.nan, 0.0, 1.0), "view must be one of"),
    (3, "view must be one of"),
])
def test_bad_views_are_rejected(view, match) -> None:
    with pytest.raises(InputError, match=match):
        view_direction(view)
    x, X = _good()
    with pytest.raises(InputError, match=match):
        recover(x, X, "weak_perspective", view=view)


@pytest.mark.parametrize("tolerance", [-5.0, 0.0, 181.0, np.nan, "wide"])
def test_bad_view_tolerances_are_rejected(tolerance) -> None:
    x, X = _good()
    with pytest.raises(InputError, match="view_tolerance_deg must"):
        recover(x, X, "weak_perspective", view="front", view_tolerance_deg=tolerance)


def test_tolerance_without_a_view_is_rejected() -> None:
    x, X = _good()
    with pytest.raises(InputError, match="pass view= with it"):
        recover(x, X, "weak_perspective", view_tolerance_deg=20.0)


def test_bad_view_origin_is_rejected() -> None:
    x, X = _good()
    with pytest.raises(InputError, match=r"view_origin must have shape \(3,\)"):
        recover(x, X, "weak_perspective", view="front", view_origin=(0.0, 1.0))


def _good():
    rng = np.random.default_rng(31)
    X = random_points(rng, 10)
    cam = Camera.affine_look_at(_direction(10, 5), X.mean(axis=0), (0, 1, 0), 300.0, SIZE,
                                "weak_perspective")
    return cam.project(X), X


# ----------------------------------------------------------------------------- in words
@pytest.mark.parametrize("v, words", [
    ((0, 0, 1), "front"), ((0, 0, -1), "back"), ((1, 0, 0), "left"), ((-1, 0, 0), "right"),
    ((0, 1, 0), "top"), ((0, -1, 0), "bottom"),
    (_direction(5, -12), "front, 12° from below, 5° to the character's left"),
    (_direction(-30, 20), "front, 20° from above, 30° to the character's right"),
    (_direction(170, 10), "back, 10° from above, 10° to the character's left"),
    (_direction(-165, 0), "back, 15° to the character's right"),
    (_direction(80, 0), "left, 10° toward the front"),
    (_direction(-100, -5), "right, 5° from below, 10° toward the back"),
    (_direction(0, 70), "top, 20° toward the front"),
    (_direction(45, 80), "top, 10° toward the character's front-left"),
    (_direction(180, -60), "bottom, 30° toward the back"),
    (_direction(-90, -75), "bottom, 15° toward the character's right"),
    (_direction(0.2, 0.3), "front"),  # offsets under 0.5° are not worth a word
])
def test_describe_viewpoint(v, words: str) -> None:
    assert describe_viewpoint(v) == words
    assert describe_viewpoint(3.0 * np.asarray(v, dtype=float)) == words  # any length


def test_azimuth_elevation() -> None:
    az, el = azimuth_elevation(_direction(-120.0, 35.0))
    assert az == pytest.approx(-120.0) and el == pytest.approx(35.0)
    assert azimuth_elevation((1, 0, 0)) == pytest.approx((90.0, 0.0))
    with pytest.raises(InputError, match="has no direction"):
        describe_viewpoint((0, 0, 0))
    with pytest.raises(InputError, match=r"viewpoint must have shape \(3,\)"):
        describe_viewpoint((1, 0))


def test_camera_describe_uses_the_viewpoint_from_the_target() -> None:
    root = np.array([0.0, 1.0, 0.0])
    cam = Camera.look_at(root + 3.0 * _direction(-20.0, -10.0), root)
    assert cam.describe(root) == "front, 10° from below, 20° to the character's right"


# ----------------------------------------------------------------------------- mirror views
def _slab_scene(model: str, sigma: float = 0.3):
    """Eight marks on a nearly horizontal slab (±3 mm over 1 m): seen from front-above, the
    Necker twin looks from back-above — the depth axis reflected through the slab."""
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.uniform(-0.5, 0.5, 8), rng.uniform(-0.003, 0.003, 8),
                         rng.uniform(-0.5, 0.5, 8)]) + [0.0, 0.5, 0.0]
    c = X.mean(axis=0)
    v = _direction(15.0, 20.0)  # 25° from the front
    if model == "perspective":
        truth = pinhole_camera(v, c, 25.0, 9000.0, SIZE)  # far away: nearly affine
    else:
        truth = Camera.affine_look_at(v, c, (0, 1, 0), 300.0, SIZE, model)
    x = truth.project(X) + rng.normal(0.0, sigma, (8, 2))
    twin = np.array([-v[0], v[1], -v[2]])  # turned 180° about the slab's normal (+Y)
    return X, x, c, v, twin


@pytest.mark.parametrize("model", ["weak_perspective", "perspective", "affine"])
def test_mirror_views_are_returned_as_alternatives(model: str) -> None:
    X, x, c, truth_v, twin = _slab_scene(model)
    kw = {"image_size": SIZE} if model == "perspective" else {}
    if model == "affine":  # the affine model needs points off a plane: lift two of them
        X = X.copy()
        X[[1, 5], 1] += (0.008, -0.008)
        truth = Camera.affine_look_at(truth_v, c, (0, 1, 0), 300.0, SIZE, "affine")
        x = truth.project(X) + np.random.default_rng(4).normal(0.0, 0.3, (8, 2))
    cam = recover(x, X, model, **kw)
    found = [cam, *cam.fit.alternatives]
    errors = [_angle_deg(f.viewpoint(c), truth_v) for f in found]
    assert min(errors) < 3.0  # the truth is the best or among the alternatives
    assert cam.fit.ambiguous and cam.fit.alternatives
    assert min(_angle_deg(a.viewpoint(c), twin) for a in found) < 5.0  # and so is its twin
    for alt in cam.fit.alternatives:  # each a valid camera of the same model, ranked
        assert alt.model == cam.model and alt.fit.model == model
        np.testing.assert_allclose(alt.fit.residuals,
                                   np.linalg.norm(alt.project(X) - x, axis=1), rtol=1e-9)
        assert alt.fit.rms <= ALTERNATIVE_FACTOR * max(cam.fit.rms, ALTERNATIVE_FLOOR_PX)
    assert [a.fit.rms for a in cam.fit.alternatives] == sorted(a.fit.rms
                                                               for a in cam.fit.alternatives)
    np.testing.assert_array_equal(cam.fit.alternative, cam.fit.alternatives[0].P)
    assert any("mirror views about as well" in w and "pass view= to choose" in w
               for w in cam.fit.warnings)


@pytest.mark.parametrize("model", ["weak_perspective", "perspective"])
def test_a_view_hint_chooses_between_mirror_views(model: str) -> None:
    X, x, c, truth_v, twin = _slab_scene(model)
    kw = {"image_size": SIZE} if model == "perspective" else {}
    free = recover(x, X, model, **kw)
    saved = Camera.from_dict(json.loads(json.dumps(free.to_dict())))  # alternatives included
    assert len(saved.fit.alternatives) == len(free.fit.alternatives) >= 1
    np.testing.assert_allclose(saved.fit.alternatives[0].P, free.fit.alternatives[0].P)
    assert saved.fit.alternatives[0].fit.rms == pytest.approx(free.fit.alternatives[0].fit.rms)
    front = recover(x, X, model, view="front", **kw)
    assert _angle_deg(front.viewpoint(c), truth_v) < 3.0
    assert front.fit.view is not None and front.fit.view.met and not front.fit.view.constrained
    assert front.fit.view.hint == "front"
    assert front.fit.view.angle_deg == pytest.approx(_angle_deg(front.viewpoint(c), (0, 0, 1)))
    np.testing.assert_allclose(front.fit.view.origin, c)  # the centroid by default
    assert not any("mirror views" in w for w in front.fit.warnings)  # the hint decided
    back = recover(x, X, model, view="back", **kw)
    assert _angle_deg(back.viewpoint(c), twin) < 5.0
    assert back.fit.view.met


def test_a_hint_the_marks_disagree_with_constrains_the_fit_and_warns() -> None:
    """Marks drawn from the front, hint 'left' (90° away): the fit is held on the 30° cone
    around the hint and the warning gives the angle of the free fit."""
    names, X = torso_joints()
    root = X[0]
    truth = pinhole_camera(_direction(5.0, 5.0), root, 3.0, 1000.0, SIZE, aim=(0, 0.3, 0))
    x = truth.project(X) + np.random.default_rng(5).normal(0.0, 1.0, (6, 2))
    for model in ("perspective", "weak_perspective"):
        cam = recover(x, X, model, image_size=SIZE, view="left", view_origin=root) \
            if model == "perspective" else recover(x, X, model, view="left", view_origin=root)
        check = cam.fit.view
        assert check.constrained and check.met
        assert check.angle_deg == pytest.approx(30.0, abs=0.5)
        assert check.free_angle_deg > 60.0
        assert cam.fit.rms > check.free_rms
        assert any(f"view='left': their best fit is {check.free_angle_deg:.0f}° from it" in w
                   for w in cam.fit.warnings)
        wide = recover(x, X, "weak_perspective", view="left", view_tolerance_deg=120.0)
        assert wide.fit.view.met and not wide.fit.view.constrained


def test_models_that_cannot_be_held_to_a_view_say_so() -> None:
    rng = np.random.default_rng(6)
    X = random_points(rng, 12)
    c = X.mean(axis=0)
    truth = Camera.affine_look_at((0, 0, 1), c, (0, 1, 0), 300.0, SIZE, "affine")
    x = truth.project(X) + rng.normal(0.0, 0.5, (12, 2))
    cam = recover(x, X, "affine", view="top")
    assert cam.fit.view is not None and not cam.fit.view.met
    assert _angle_deg(cam.viewpoint(c), (0, 0, 1)) < 2.0  # kept the fit
    assert any("the hint could not be applied" in w for w in cam.fit.warnings)


def test_a_view_vector_and_origin() -> None:
    names, X = torso_joints()
    root = X[0]
    v = _direction(-40.0, 15.0)
    truth = pinhole_camera(v, root, 2.5, 900.0, SIZE)
    cam = recover(truth.project(X), X, "perspective", image_size=SIZE, view=tuple(2 * v),
                  view_tolerance_deg=10.0, view_origin=root)
    assert cam.fit.view.angle_deg < 1e-6 and cam.fit.view.met
    np.testing.assert_allclose(cam.fit.view.origin, root)
    back = Camera.from_dict(cam.to_dict())
    assert back.fit.view.hint == cam.fit.view.hint
    assert back.fit.view.angle_deg == pytest.approx(cam.fit.view.angle_deg)
