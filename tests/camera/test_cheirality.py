"""Issue 11, item 7 (camera and marks API): cheirality — a projective camera sees the points
it projects in front of it. ``recover`` never returns a camera with points behind it (a
projective P fits such marks exactly, rms ≈ 0, because π maps a point behind to the pixel of
its mirror image); ``Camera.project`` of a point behind a projective camera is NaN (documented
on the method); a mark beyond ±1e6 px is refused by the posing API."""

from __future__ import annotations

import numpy as np
import pytest

from _common import RIGID_TORSO, load_mannequin
from vdanim.camera import Camera, recover
from vdanim.camera.geometry import depths, project
from vdanim.errors import DegenerateInputError, InputError
from vdanim.posing import fit_camera_and_pose, pose_to_sketch

SIZE = (400, 300)


def _straddling():
    """A camera at z = 0.3 looking down −z at points spread around it: some in front,
    some behind. The marks are the raw formula π(P X) for all of them."""
    X = np.random.default_rng(0).normal(size=(12, 3))
    cam = Camera.look_at([0.0, 0.0, 0.3], [0.0, 0.0, -1.0], focal_px=500, image_size=SIZE)
    return cam, X, project(cam.P, X)


def test_the_scene_really_has_points_on_both_sides():
    cam, X, _ = _straddling()
    d = depths(cam.P, X)
    assert (d > 0).any() and (d < 0).any()
    np.testing.assert_allclose(d, 0.3 - X[:, 2], atol=1e-12)   # looking down −z from z = 0.3
    np.testing.assert_array_equal(depths(-3.0 * cam.P, X) > 0, d > 0)   # scale and sign free


def test_a_projective_fit_with_points_behind_the_camera_is_never_returned():
    """The marks are fitted exactly (rms ≈ 1e-11 px) by a projective camera with 4 of the
    12 points behind it; recover returns instead the best pinhole camera with every point in
    front — a bad fit, which the warning explains and the stage checks refuse."""
    cam, X, x = _straddling()
    behind = np.flatnonzero(~cam.in_front(X))
    got = recover(x, X, model="projective", image_size=SIZE)
    assert got.in_front(X).all() and got.fit.rms > 10.0
    assert np.isfinite(got.project(X)).all()
    note = got.fit.warnings[0]
    assert f"puts {len(behind)} of 12 points behind the camera" in note
    assert f"(marks {', '.join(map(str, behind))})" in note and "every point in front" in note


def test_without_a_pinhole_camera_in_front_it_is_an_error(monkeypatch):
    """When the pinhole fallback finds nothing either (forced here: its solver refuses),
    the error names the points the best projective fit put behind the camera."""
    from vdanim.camera import resection

    def refuse(*a, **kw):
        raise DegenerateInputError("no pinhole camera")

    monkeypatch.setattr(resection, "resect_perspective", refuse)
    cam, X, x = _straddling()
    behind = np.flatnonzero(~cam.in_front(X))
    with pytest.raises(DegenerateInputError, match=rf"no projective camera sees all the marked "
                       rf"points in front of it: .* puts {len(behind)} of 12 points behind "
                       rf"the camera \(marks {', '.join(map(str, behind))}\)"):
        recover(x, X, model="projective", image_size=SIZE)


@pytest.mark.parametrize("model", ["auto", "perspective"])
def test_other_models_return_a_camera_that_sees_every_point(model):
    """'auto' and 'perspective' keep the points in front: the fit is bad (a large rms,
    which the stage checks refuse) instead of a perfect-looking one with points behind."""
    _, X, x = _straddling()
    cam = recover(x, X, model=model, image_size=SIZE)
    assert cam.in_front(X).all() and cam.fit.rms > 10.0
    assert np.isfinite(cam.project(X)).all()


def test_points_all_in_front_are_recovered_exactly_as_before():
    X = np.random.default_rng(1).normal(size=(12, 3))
    truth = Camera.look_at([0.5, 0.4, 6.0], [0.0, 0.0, 0.0], focal_px=500, image_size=SIZE)
    cam = recover(truth.project(X), X, model="projective", image_size=SIZE)
    assert cam.fit.rms < 1e-6 and cam.in_front(X).all()


def test_project_of_a_point_behind_a_projective_camera_is_nan():
    cam = Camera.look_at([0.0, 0.0, 5.0], [0.0, 0.0, 0.0], focal_px=500, image_size=SIZE)
    X = np.array([[0.1, 0.2, 0.0],      # 5 m in front
                  [0.1, 0.2, 7.0],      # 2 m behind: π(P X) would give a mirrored pixel
                  [0.1, 0.2, 5.0]])     # on the camera's plane
    x = cam.project(X)
    assert np.isfinite(x[0]).all() and np.isnan(x[1:]).all()
    assert np.isfinite(project(cam.P, X[1:2])).all()              # the raw formula: finite
    assert np.isnan(cam.project(X[1])).all()                       # one (3,) point too
    assert cam.in_front(X).tolist() == [True, False, False]


def test_an_affine_camera_sees_every_point():
    cam = Camera.affine_look_at((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0, 1, 0), 100.0, SIZE,
                                "affine")
    X = np.array([[0.0, 0.0, -50.0], [0.0, 0.0, 50.0]])
    assert cam.in_front(X).all() and np.isfinite(cam.project(X)).all()


@pytest.mark.parametrize("xy", [(1e12, 5.0), (5.0, -2e6)])
def test_a_joint_mark_far_outside_any_sketch_is_refused(xy):
    ch = load_mannequin()
    cam = Camera.look_at([0.0, 1.0, 4.0], [0.0, 1.0, 0.0], focal_px=500, image_size=SIZE)
    with pytest.raises(InputError, match=r"marks\['L_Wrist'\] is at .* beyond ±1e\+06 px"):
        pose_to_sketch(ch, cam, {"L_Wrist": xy})
    marks = dict(zip(RIGID_TORSO, cam.project(ch.marker_positions(RIGID_TORSO)).tolist(),
                     strict=True))
    with pytest.raises(InputError, match=r"beyond ±1e\+06 px"):
        fit_camera_and_pose(ch, {**marks, "L_Wrist": xy}, rigid=RIGID_TORSO)
