"""The convention sheet (DESIGN.md, ``vdanim.__doc__``), one ``test_convention_*`` per item.

Organised by topic; each section pins the conventions of one part of the package. Add new
topics as new sections.
"""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.camera import Camera, recover
from vdanim.io import save_character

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


# ---------------------------------------------------------------------------------------------
# Rotations: joint state as exponential maps, reparametrised to |v| ≤ π.
# (Quaternion order, column vectors and handedness: tests/test_rotations.py.)
# ---------------------------------------------------------------------------------------------

def test_convention_expmap_joint_state_reparametrised_near_pi() -> None:
    """Joint rotations are exponential maps; a vector longer than π is replaced by the
    shorter one of the same rotation, v (1 − 2π/θ), and every conversion that returns an
    exponential map returns |v| ≤ π."""
    from vdanim.pose import Pose
    from vdanim.rotations import (
        expmap_to_matrix,
        expmap_to_quat,
        matrix_to_expmap,
        quat_to_expmap,
        reparametrize,
    )

    axis = np.array([0.6, 0.0, 0.8])
    for theta in (np.pi - 1e-9, np.pi + 1e-3, 3.5, 2 * np.pi - 0.1, 7.0):
        v = theta * axis
        short = reparametrize(v)
        assert np.linalg.norm(short) <= np.pi + 1e-12
        np.testing.assert_allclose(expmap_to_matrix(short), expmap_to_matrix(v), atol=1e-12)
        for back in (matrix_to_expmap(expmap_to_matrix(v)), quat_to_expmap(expmap_to_quat(v))):
            assert np.linalg.norm(back) <= np.pi + 1e-12
            np.testing.assert_allclose(expmap_to_matrix(back), expmap_to_matrix(v), atol=1e-9)
    np.testing.assert_allclose(reparametrize(3.5 * axis), (3.5 - 2 * np.pi) * axis, atol=1e-15)
    p = Pose(np.zeros(3), np.array([3.5 * axis, 0.2 * axis]))
    assert np.all(np.linalg.norm(p.normalized().rotations, axis=1) <= np.pi)


# ---------------------------------------------------------------------------------------------
# Skeleton: W[i] = W[parents[i]] @ rest_local[i] @ Rot(v[i]); the root's translation is the
# pose's root position. (Topological order: tests/test_skeleton.py.)
# ---------------------------------------------------------------------------------------------

def _naive_world(sk, pose) -> np.ndarray:
    """The convention written out joint by joint, as the docstring states it."""
    from vdanim.rotations import expmap_to_matrix

    W = np.zeros((sk.n_joints, 4, 4))
    for i in range(sk.n_joints):
        rot = np.eye(4)
        rot[:3, :3] = expmap_to_matrix(pose.rotations[i])
        local = sk.rest_local[i] @ rot
        if sk.parents[i] < 0:
            local[:3, 3] = pose.root
            W[i] = local
        else:
            W[i] = W[sk.parents[i]] @ local
    return W


def test_convention_skeleton_world_transform() -> None:
    """Forward kinematics (batched by tree depth) is the per-joint formula of the convention
    sheet, for rest frames with real rotations; the rest pose is the zero pose with the root
    at its rest position."""
    from _skeletons import humanoid
    from vdanim.pose import Pose

    sk = humanoid(random_frames=True, seed=4)
    rng = np.random.default_rng(5)
    for _ in range(5):
        pose = Pose(rng.normal(size=3), rng.normal(scale=0.8, size=(sk.n_joints, 3)))
        W = sk.world_transforms(pose)
        np.testing.assert_allclose(W, _naive_world(sk, pose), atol=1e-12)
        np.testing.assert_allclose(sk.joint_positions(pose)[0], pose.root, atol=0)
    rest = Pose.rest(sk)
    np.testing.assert_array_equal(rest.rotations, 0.0)
    np.testing.assert_allclose(sk.world_transforms(rest), sk.rest_world, atol=1e-15)
    np.testing.assert_allclose(rest.root, sk.rest_positions[0], atol=0)


# ---------------------------------------------------------------------------------------------
# Arrays: (N, 3) float64 points, (F, 3) int triangles, (T, 4) int tetrahedra, (N, 4)
# barycentric coordinates — whatever dtype the caller passed in.
# ---------------------------------------------------------------------------------------------


def test_convention_arrays_float64_points_int_cells(tmp_path, mannequin) -> None:
    from vdanim.io.tetgen import read_tetgen, write_tetgen
    from vdanim.lattice.binding import barycentric
    from vdanim.pose import Pose

    ch = mannequin
    assert ch.vertices.dtype == np.float64 and ch.vertices.shape[1] == 3
    assert ch.faces.dtype.kind == "i" and ch.faces.shape[1] == 3
    assert ch.skin_joints.dtype.kind == "i" and ch.skin_weights.dtype == np.float64
    sk = ch.skeleton
    assert sk.parents.dtype.kind == "i" and sk.rest_positions.dtype == np.float64
    assert sk.joint_positions(Pose.rest(sk)).dtype == np.float64
    # integer and float32 input still gives float64 points
    X = np.array([[0, 1, 0], [1, 2, 0], [0, 2, 1], [1, 1, 1], [2, 0, 1], [0, 0, 2]],
                 dtype=np.int32)
    cam = Camera.look_at((0.5, 1.0, 6.0), (0.5, 1.0, 0.5), (0, 1, 0), 800.0, (640, 480))
    px = cam.project(X)
    assert px.dtype == np.float64 and px.shape == (6, 2)
    rec = recover(px.astype(np.float32), X, "projective")
    assert rec.P.dtype == np.float64 and rec.fit.residuals.dtype == np.float64
    origins, dirs = rec.ray(px)
    assert origins.dtype == dirs.dtype == np.float64 and dirs.shape == (6, 3)
    # tetrahedra (T, 4) int, barycentric coordinates (N, 4) float64
    nodes = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32)
    tets = np.array([[0, 1, 2, 3]], dtype=np.int16)
    write_tetgen(tmp_path / "t", nodes, tets)
    n2, t2, _ = read_tetgen(tmp_path / "t")
    assert n2.dtype == np.float64 and t2.dtype.kind == "i" and t2.shape == (1, 4)
    bc = barycentric(np.array([[0.25, 0.25, 0.25]]), n2[t2])
    assert bc.dtype == np.float64 and bc.shape == (1, 4)
    np.testing.assert_allclose(bc, [[0.25, 0.25, 0.25, 0.25]], atol=1e-15)


# ---------------------------------------------------------------------------------------------
# Errors: bad input raises a ValueError subclass from vdanim.errors saying what is wrong; no
# LinAlgError (or IndexError, KeyError, TypeError) escapes the public API.
# ---------------------------------------------------------------------------------------------

def test_convention_errors_are_value_error_subclasses() -> None:
    from vdanim import errors

    for cls in (errors.VdanimError, errors.InputError, errors.DegenerateInputError,
                errors.AssetError):
        assert issubclass(cls, ValueError) and issubclass(cls, errors.VdanimError)
    assert not issubclass(np.linalg.LinAlgError, errors.VdanimError)


def test_convention_errors_scalar_nan_is_an_input_error() -> None:
    from vdanim.errors import InputError, as_points

    with pytest.raises(InputError, match="must be finite"):
        as_points("radius", np.float64("nan"), ())


def test_convention_bad_input_raises_vdanim_errors(tmp_path, mannequin) -> None:
    """A sample of bad inputs across the public API: each raises a VdanimError (so a
    ValueError), never a numpy or Python error from inside."""
    from vdanim import errors
    from vdanim.ik import solve_chain
    from vdanim.io import load_character
    from vdanim.pose import Pose
    from vdanim.posing import pose_to_sketch
    from vdanim.rotations import expmap_to_matrix
    from vdanim.skeleton import Skeleton

    ch = mannequin
    sk = ch.skeleton
    cam = Camera.affine_look_at((0, 0, 1), (0, 1, 0), (0, 1, 0), 300.0)
    X = np.random.default_rng(0).uniform(-1, 1, (8, 3))
    cases = [
        lambda: recover(np.zeros((8, 2)), np.zeros((8, 3))),  # all at one point
        lambda: recover(cam.project(X), X, "projective", refine="yes"),
        lambda: recover(cam.project(X), X * [1, 1, 0], "projective"),  # coplanar
        lambda: recover(cam.project(X), X, "Projective"),  # a typo
        lambda: cam.ray([[1.0, 2.0, 3.0]]),
        lambda: expmap_to_matrix(np.zeros(4)),
        lambda: Pose(np.zeros(3), np.zeros((3, 4))),
        lambda: sk.index("Nose"),
        lambda: sk.index([1]),
        lambda: sk.joint_positions(Pose(np.zeros(3), np.zeros((3, 3)))),
        lambda: solve_chain(sk, None, ["L_Shoulder", "L_Wrist"], [0, 1, 0]),
        lambda: solve_chain(sk, None, ["L_Elbow", "L_Wrist"], [0, 1, 0], max_iter="x"),
        lambda: pose_to_sketch(ch, cam, {}),
        lambda: pose_to_sketch(ch, cam, {"Pelvis": (1.0, 2.0), "Nose": (3.0, 4.0)}),
        lambda: pose_to_sketch(ch, cam, {"Pelvis": (np.nan, 2.0)}),
        lambda: Skeleton(["a", "b"], [-1, 3], np.tile(np.eye(4), (2, 1, 1))),
        lambda: load_character(tmp_path / "missing.glb"),
        lambda: load_character(None),  # type: ignore[arg-type]
        lambda: save_character(ch, tmp_path / "no" / "such" / "folder.npz"),
    ]
    for k, case in enumerate(cases):
        with pytest.raises(errors.VdanimError):
            case()
        try:
            case()
        except errors.VdanimError as exc:
            assert str(exc), k  # says what is wrong


# ---------------------------------------------------------------------------------------------
# Image: marks are pixels of the original sketch, kept with its size.
# ---------------------------------------------------------------------------------------------

def test_convention_marks_in_pixels_with_the_image_size() -> None:
    """A camera recovered from marks keeps the sketch's (width, height); it survives the
    JSON round trip; and a camera made for an image puts its centre at (w/2, h/2) pixels."""
    import json

    cam = Camera.look_at(_FRONT_EYE, _TARGET, (0, 1, 0), 800.0, (640, 480))
    np.testing.assert_allclose(cam.project(_TARGET), [320.0, 240.0], atol=1e-9)
    X = _TARGET + np.random.default_rng(3).uniform(-0.5, 0.5, size=(10, 3))
    rec = recover(cam.project(X), X, "projective", image_size=(640, 480))
    assert rec.image_size == (640, 480)
    back = Camera.from_dict(json.loads(json.dumps(rec.to_dict())))
    assert back.image_size == (640, 480)
    np.testing.assert_allclose(back.project(X), cam.project(X), atol=1e-6)

