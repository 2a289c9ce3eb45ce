"""The convention sheet (DESIGN.md, ``vdanim.__doc__``), one ``test_convention_*`` per item.

Organised by topic; each section pins the conventions of one part of the package. Add new
topics as new sections.
"""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.camera import Camera, recover

# ---------------------------------------------------------------------------------------------
# Camera: image y down, camera +z forward, viewpoint toward the camera, affine last row,
# decomposition with positive focal lengths and a proper rotation.
# ---------------------------------------------------------------------------------------------

_FRONT_EYE = np.array([0.0, 1.0, 5.0])  # in front of a character at the origin facing +Z
_TARGET = np.array([0.0, 1.0, 0.0])


def _front_cameras() -> list[Camera]:
    """A projective and an orthographic camera, both in front of the character, image up = +Y."""
    return [
        Camera.look_at(_FRONT_EYE, _TARGET, (0, 1, 0), 800.0, (640, 480)),
        Camera.affine_look_at((0, 0, 1), _TARGET, (0, 1, 0), 200.0, (640, 480)),
    ]


@pytest.mark.parametrize("cam", _front_cameras(), ids=["projective", "orthographic"])
def test_convention_image_y_down(cam: Camera) -> None:
    """Pixels: origin top-left, x right, y down. World +Y (up) goes up the image (smaller y);
    seen from the front, world +X (the character's left) is on the image's right."""
    centre = cam.project(_TARGET)
    np.testing.assert_allclose(centre, [320.0, 240.0], atol=1e-9)
    above = cam.project(_TARGET + [0.0, 0.5, 0.0])
    right = cam.project(_TARGET + [0.5, 0.0, 0.0])
    assert above[1] < centre[1] - 10 and abs(above[0] - centre[0]) < 1e-9
    assert right[0] > centre[0] + 10 and abs(right[1] - centre[1]) < 1e-9


@pytest.mark.parametrize("cam", _front_cameras(), ids=["projective", "orthographic"])
def test_convention_camera_z_forward(cam: Camera) -> None:
    """The camera looks along its +z axis: R's third row is the viewing direction, and points
    in front of a projective camera have positive depth (R X + t)_z."""
    K, R, t = cam.decompose()
    np.testing.assert_allclose(R[2], [0.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(cam.forward(), [0.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(R[0], [1.0, 0.0, 0.0], atol=1e-12)  # camera x = image right
    np.testing.assert_allclose(R[1], [0.0, -1.0, 0.0], atol=1e-12)  # camera y = image down
    if not cam.is_affine:
        assert (R @ _TARGET + t)[2] == pytest.approx(5.0)


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("cam", _front_cameras(), ids=["projective", "orthographic"])
def test_convention_viewpoint_toward_camera(cam: Camera, sign: float) -> None:
    """The viewpoint is the unit vector from the target toward the camera: a camera in front
    of a character facing +Z has viewpoint (0, 0, 1), whatever the sign of P."""
    flipped = Camera(sign * cam.P, cam.model) if not cam.is_affine else cam
    np.testing.assert_allclose(flipped.viewpoint(_TARGET), [0.0, 0.0, 1.0], atol=1e-12)
    # ... and so does the camera recovered from marks of it
    rng = np.random.default_rng(0)
    X = _TARGET + rng.uniform(-0.5, 0.5, size=(10, 3))
    model = "projective" if not cam.is_affine else "weak_perspective"
    rec = recover(cam.project(X), X, model)
    np.testing.assert_allclose(rec.viewpoint(_TARGET), [0.0, 0.0, 1.0], atol=1e-8)


@pytest.mark.parametrize("model", ["affine", "weak_perspective", "orthographic"])
def test_convention_affine_last_row(model: str) -> None:
    """Affine cameras have last row (0, 0, 0, 1), exactly, and their centre is at infinity."""
    rng = np.random.default_rng(1)
    X = rng.uniform(-1.0, 1.0, size=(8, 3))
    truth = Camera.affine_look_at((1, 1, 1), (0, 0, 0), (0, 1, 0), 150.0, (512, 512), model)
    cam = recover(truth.project(X), X, model, scale=150.0 if model == "orthographic" else None)
    assert cam.P[2].tolist() == [0.0, 0.0, 0.0, 1.0]
    assert cam.center()[3] == 0.0
    # a general 3×4 matrix is not accepted as an affine camera
    with pytest.raises(ValueError, match=r"last row must be \(0, 0, 0, 1\)"):
        Camera(Camera.look_at(_FRONT_EYE, _TARGET).P, model)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_convention_decompose_positive_focal_det_r(sign: float) -> None:
    """decompose(): K upper triangular with diag(K) > 0 and K[2, 2] = 1, det R = +1, and
    P = λ K [R | t] with λ > 0 after flipping P's sign to make det M > 0."""
    K0 = np.array([[900.0, 1.5, 300.0], [0.0, 880.0, 260.0], [0.0, 0.0, 1.0]])
    base = Camera.look_at((2.0, 1.5, 3.0), _TARGET, (0, 1, 0))
    _, R0, t0 = base.decompose()
    cam = Camera(sign * (K0 @ np.column_stack([R0, t0])) * 0.01)
    K, R, t = cam.decompose()
    assert np.all(np.diag(K) > 0) and K[2, 2] == pytest.approx(1.0)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(K, K0, rtol=1e-9)
    np.testing.assert_allclose(R, R0, atol=1e-12)
    np.testing.assert_allclose(t, t0, atol=1e-10)
