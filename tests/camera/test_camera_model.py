"""vdanim.camera.model and .decompose: constructors, structure checks, K R t decomposition and
JSON serialisation of Camera."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

import vdanim.camera
from vdanim.camera import CAMERA_MODELS, FIT_MODELS, MODELS, Camera, recover
from vdanim.camera.decompose import compose_affine, rq
from vdanim.camera.synthetic import make_scene
from vdanim.errors import DegenerateInputError, InputError


def test_look_at_centres_the_target_and_keeps_up_up() -> None:
    cam = Camera.look_at((3.0, 2.0, -1.0), (0.0, 1.0, 0.0), (0, 1, 0), 700.0, (640, 480))
    np.testing.assert_allclose(cam.project([0.0, 1.0, 0.0]), [320.0, 240.0], atol=1e-9)
    assert cam.project([0.0, 1.5, 0.0])[1] < 240.0
    K, R, t = cam.decompose()
    np.testing.assert_allclose(K, [[700, 0, 320], [0, 700, 240], [0, 0, 1]], atol=1e-9)
    np.testing.assert_allclose(-R.T @ t, [3.0, 2.0, -1.0], atol=1e-12)
    assert cam.image_size == (640, 480) and cam.model == "projective"


def test_look_at_errors() -> None:
    with pytest.raises(DegenerateInputError, match="parallel"):
        Camera.look_at((0, 5, 0), (0, 0, 0), (0, 1, 0))
    with pytest.raises(DegenerateInputError, match="eye == target"):
        Camera.look_at((1, 1, 1), (1, 1, 1))
    with pytest.raises(InputError, match="focal_px must be positive"):
        Camera.look_at((0, 0, 5), focal_px=-1.0)
    with pytest.raises(InputError, match="image_size"):
        Camera.look_at((0, 0, 5), image_size=(0, 10))
    with pytest.raises(InputError, match="focal_px must be a number"):
        Camera.look_at((0, 0, 5), focal_px="wide")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="focal_px must be finite"):
        Camera.look_at((0, 0, 5), focal_px=np.nan)


@pytest.mark.parametrize("model", ["orthographic", "weak_perspective", "affine"])
def test_affine_look_at(model: str) -> None:
    cam = Camera.affine_look_at((0, 0, 1), (0.0, 1.0, 0.0), (0, 1, 0), 250.0, (500, 400), model)
    assert cam.model == model and cam.is_affine
    np.testing.assert_allclose(cam.project([0.0, 1.0, 0.0]), [250.0, 200.0], atol=1e-12)
    np.testing.assert_allclose(cam.project([0.0, 2.0, 0.0]), [250.0, -50.0], atol=1e-12)
    np.testing.assert_allclose(cam.project([0.0, 1.0, 7.0]), [250.0, 200.0], atol=1e-12)
    with pytest.raises(InputError, match="makes affine cameras"):
        Camera.affine_look_at((0, 0, 1), model="projective")
    with pytest.raises(InputError, match="scale must be positive"):
        Camera.affine_look_at((0, 0, 1), scale=0.0)


def test_from_KRt_round_trip() -> None:
    rng = np.random.default_rng(3)
    for _ in range(10):
        truth = make_scene(rng, 6, "projective", 0.0).camera
        K, R, t = truth.decompose()
        again = Camera.from_KRt(K, R, t)
        np.testing.assert_allclose(again.P / np.linalg.norm(again.P),
                                   truth.P / np.linalg.norm(truth.P), atol=1e-12)
        K2, R2, t2 = again.decompose()
        np.testing.assert_allclose(K2, K, rtol=1e-10)
        np.testing.assert_allclose(R2, R, atol=1e-12)
        np.testing.assert_allclose(t2, t, atol=1e-10)


def test_from_KRt_checks() -> None:
    K = np.diag([500.0, 500.0, 1.0])
    with pytest.raises(InputError, match="rotation"):
        Camera.from_KRt(K, np.diag([1.0, 1.0, -1.0]), np.zeros(3))
    with pytest.raises(InputError, match="upper triangular"):
        Camera.from_KRt(np.diag([500.0, -500.0, 1.0]), np.eye(3), np.zeros(3))


def test_rq() -> None:
    rng = np.random.default_rng(4)
    for _ in range(20):
        M = rng.normal(size=(3, 3))
        K, Q = rq(M)
        np.testing.assert_allclose(K @ Q, M, atol=1e-12)
        np.testing.assert_allclose(Q @ Q.T, np.eye(3), atol=1e-12)
        assert np.allclose(np.tril(K, -1), 0.0) and np.all(np.diag(K) >= 0)


@pytest.mark.parametrize("model", ["affine", "weak_perspective"])
def test_decompose_affine_round_trip(model: str) -> None:
    rng = np.random.default_rng(5)
    for _ in range(10):
        cam = make_scene(rng, 6, model, 0.0).camera
        K, R, t = cam.decompose()
        np.testing.assert_allclose(compose_affine(K, R, t), cam.P, atol=1e-10)
        assert K[0, 0] > 0 and K[1, 1] > 0 and t[2] == 0.0
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R[2], cam.forward(), atol=1e-12)
        if model == "weak_perspective":
            assert K[0, 0] == pytest.approx(K[1, 1]) and K[0, 1] == pytest.approx(0, abs=1e-9)


def test_camera_structure_checks() -> None:
    P = Camera.look_at((0, 0, 5)).P
    with pytest.raises(InputError, match=r"shape \(3, 4\)"):
        Camera(np.eye(3))
    with pytest.raises(InputError, match="unknown camera model"):
        Camera(P, "fisheye")
    with pytest.raises(DegenerateInputError, match="centre at infinity"):
        Camera(np.array([[1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1]]))
    general = np.array([[200.0, 10, 0, 5], [0, 180, 20, 3], [0, 0, 0, 1]])
    assert Camera(general, "affine").model == "affine"
    with pytest.raises(InputError, match="orthogonal"):
        Camera(general, "weak_perspective")
    with pytest.raises(InputError, match="all zeros"):
        Camera(np.zeros((3, 4)))
    # an affine P scaled by a constant is normalised to last row (0, 0, 0, 1)
    np.testing.assert_allclose(Camera(2.0 * general, "affine").P, general)
    cam = Camera(general, "affine")
    with pytest.raises(ValueError):
        cam.P[0, 0] = 1.0  # read-only


@pytest.mark.parametrize("model", ["projective", "affine", "weak_perspective", "orthographic"])
def test_json_round_trip(model: str) -> None:
    sc = make_scene(np.random.default_rng(6), 14, "projective" if model == "projective"
                    else "weak_perspective", 1.0)
    marks = sc.marks.copy()
    marks[2] += 100.0
    kw = {"scale": np.linalg.norm(sc.camera.P[0, :3])} if model == "orthographic" else {}
    cam = recover(marks, sc.points3d, model, robust=True, image_size=(1024, 1024), **kw)
    text = json.dumps(cam.to_dict())
    back = Camera.from_dict(json.loads(text))
    np.testing.assert_array_equal(back.P, cam.P)
    assert back.model == model and back.image_size == (1024, 1024)
    np.testing.assert_array_equal(back.fit.residuals, cam.fit.residuals)
    np.testing.assert_array_equal(back.fit.inliers, cam.fit.inliers)
    assert back.fit.rejected.tolist() == [2]
    for field in ("rms", "iterations", "converged", "dof", "initial_rms", "threshold", "trials"):
        assert getattr(back.fit, field) == getattr(cam.fit, field)
    bare = Camera.look_at((0, 0, 5))
    assert Camera.from_dict(json.loads(json.dumps(bare.to_dict()))).fit is None


def test_from_dict_errors_name_the_field() -> None:
    good = Camera.look_at((0, 0, 5)).to_dict()
    with pytest.raises(InputError, match="camera.P is missing"):
        Camera.from_dict({k: v for k, v in good.items() if k != "P"})
    with pytest.raises(InputError, match=r"camera.P must have shape \(3, 4\)"):
        Camera.from_dict({**good, "P": [[1, 2, 3]]})
    with pytest.raises(InputError, match="camera.version"):
        Camera.from_dict({**good, "version": 99})
    with pytest.raises(InputError, match="camera.fit.rms is missing"):
        Camera.from_dict({**good, "fit": {"residuals": [0.0], "inliers": [True]}})
    with pytest.raises(InputError, match="JSON object"):
        Camera.from_dict([1, 2])  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- model names
def test_model_names() -> None:
    """recover() takes the four camera models, 'perspective' and 'auto'; a Camera's model is
    one of the four (a perspective fit is a projective camera)."""
    assert MODELS[:4] == CAMERA_MODELS == ("projective", "affine", "weak_perspective",
                                           "orthographic")
    assert set(MODELS) == set(CAMERA_MODELS) | {"perspective", "auto"}
    assert set(FIT_MODELS) == set(CAMERA_MODELS) | {"perspective"}
    P = Camera.look_at((0, 1, 3), (0, 1, 0)).P
    for name in ("perspective", "auto"):
        with pytest.raises(InputError, match="a perspective camera is a 'projective' camera"):
            Camera(P, name)


def test_camera_submodules_do_not_import_their_package() -> None:
    """No import cycle: a submodule of vdanim.camera imports its siblings directly, never
    from the package (whose __init__ only re-exports)."""
    folder = Path(vdanim.camera.__file__).parent
    offenders = []
    for path in sorted(folder.glob("*.py")):
        if path.name == "__init__.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module == "vdanim.camera":
                offenders.append(f"{path.name}:{node.lineno}")
            if isinstance(node, ast.Import) and any(a.name == "vdanim.camera"
                                                     for a in node.names):
                offenders.append(f"{path.name}:{node.lineno}")
    assert offenders == []
