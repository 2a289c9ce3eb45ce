"""The VDD pipeline: sketch → camera → pose → deformation, each stage replaceable."""

import numpy as np
import pytest

from _common import RIGID_TORSO
from _scenes import close_projective_scene
from vdanim.camera import Camera
from vdanim.deform import KeyDeformation
from vdanim.errors import InputError
from vdanim.io import load_character
from vdanim.pose import Pose
from vdanim.vdd import Sketch, ViewDependentModel, build_model, model_from_pose

RIGID = RIGID_TORSO


@pytest.fixture(scope="module")
def ch():
    return load_character("mannequin")


def _scene(ch, eye=(0.8, 0.4, 3.0), noise=0.0, seed=0):
    root = ch.skeleton.rest_positions[0]
    cam = Camera.look_at(root + np.asarray(eye), root, focal_px=1200, image_size=(800, 800))
    x = cam.project(ch.marker_positions(RIGID))
    x = x + np.random.default_rng(seed).normal(scale=noise, size=x.shape)
    return cam, dict(zip(RIGID, x, strict=True))


def test_camera_stage_recovers_the_key_viewpoint(ch):
    cam, rigid = _scene(ch)
    sketch = Sketch((800, 800), rigid, image="sketches/front.png")
    m = build_model(ch, sketch)
    root = ch.skeleton.rest_positions[0]
    np.testing.assert_allclose(m.viewpoint, cam.viewpoint(root), atol=1e-6)
    assert abs(np.linalg.norm(m.viewpoint) - 1) < 1e-12
    assert m.results["camera"].rms < 1e-6
    assert m.deformation is None  # no point marks: the posed mesh is the key deformation
    np.testing.assert_array_equal(m.pose.rotations, 0)
    # the model keeps the sketch it came from and the recovered camera
    assert m.sketch is sketch and m.camera.fit is m.results["camera"]
    np.testing.assert_allclose(m.camera.project(ch.marker_positions(RIGID)),
                               np.array(list(rigid.values())), atol=1e-6)


def _affine_scene(ch, model, direction=(0.5, 0.3, 1.0), scale=250.0):
    """An affine camera of ``model`` ('affine' gets a skew, so it is not weak perspective)."""
    root = ch.skeleton.rest_positions[0]
    cam = Camera.affine_look_at(direction, root, scale=scale, image_size=(800, 800),
                                model=model)
    if model == "affine":
        P = cam.P.copy()
        P[0, :3] += 0.15 * P[1, :3]
        P[1, :3] *= 0.9
        cam = Camera(P, "affine", (800, 800))
    return cam, dict(zip(RIGID, cam.project(ch.marker_positions(RIGID)), strict=True))


@pytest.mark.parametrize("model", ["projective", "affine", "weak_perspective", "orthographic"])
def test_every_camera_model_through_build_model(ch, model):
    """Each camera model recovers the key viewpoint from the sketch's rigid marks; the
    orthographic one with the sketch's scale, the others estimate theirs."""
    root = ch.skeleton.rest_positions[0]
    if model == "projective":
        cam, rigid = _scene(ch)
    else:
        cam, rigid = _affine_scene(ch, model)
    scale = 250.0 if model == "orthographic" else None
    m = build_model(ch, Sketch((800, 800), rigid, camera_model=model, scale=scale))
    assert m.camera.model == model and m.camera.is_affine == (model != "projective")
    np.testing.assert_allclose(m.viewpoint, cam.viewpoint(root), atol=1e-6)
    assert m.results["camera"].rms < 1e-6
    # a wrong known scale is not silently replaced: the fit shows it
    if model == "orthographic":
        off = build_model(ch, Sketch((800, 800), rigid, camera_model=model, scale=200.0))
        assert off.results["camera"].rms > 1.0


@pytest.mark.parametrize("model", ["projective", "affine", "weak_perspective"])
def test_a_scale_is_only_for_the_orthographic_model(ch, model):
    with pytest.raises(InputError, match="only for camera_model='orthographic'"):
        Sketch((800, 800), camera_model=model, scale=250.0)


def test_orthographic_needs_a_scale(ch):
    cam, rigid = _affine_scene(ch, "orthographic")
    with pytest.raises(InputError, match="Sketch.scale"):
        build_model(ch, Sketch((800, 800), rigid, camera_model="orthographic"))
    # given as a camera option instead, it is used
    m = build_model(ch, Sketch((800, 800), rigid, camera_model="orthographic"),
                    camera_options={"scale": 250.0})
    assert m.results["camera"].rms < 1e-6
    for bad in (-1.0, 0.0, np.nan, "big"):
        with pytest.raises(InputError, match="scale"):
            Sketch((800, 800), camera_model="orthographic", scale=bad)


def test_camera_options_reach_recover(ch):
    cam, rigid = _scene(ch)
    rigid = dict(rigid)
    rigid["Head"] = (rigid["Head"][0] + 60.0, rigid["Head"][1])  # a mis-click
    sketch = Sketch((800, 800), rigid)
    with pytest.raises(InputError, match="robust=True"):
        build_model(ch, sketch, camera_options={"threshold": 2.0})
    m = build_model(ch, sketch, camera_options={"robust": True, "threshold": 2.0})
    assert list(m.results["camera"].rejected) == [RIGID.index("Head")]
    np.testing.assert_allclose(m.viewpoint, cam.viewpoint(ch.skeleton.rest_positions[0]),
                               atol=1e-6)
    with pytest.raises(InputError, match="unknown option 'iters'"):
        build_model(ch, sketch, camera_options={"iters": 3})
    with pytest.raises(InputError, match="unknown option 'model'"):
        build_model(ch, sketch, camera_options={"model": "affine"})  # the sketch says that


def test_noisy_marks_give_a_nearby_viewpoint(ch):
    cam, rigid = _scene(ch, noise=0.5, seed=3)
    m = build_model(ch, Sketch((800, 800), rigid))
    ang = np.degrees(np.arccos(np.clip(m.viewpoint @ cam.viewpoint(
        ch.skeleton.rest_positions[0]), -1, 1)))
    assert ang < 3.0
    assert 0.1 < m.results["camera"].rms < 1.0


def test_deformation_stage_meets_the_point_marks(ch):
    cam, rigid = _scene(ch)
    vi = [200, 6000, 15000]
    px = cam.project(ch.vertices[vi]) + np.array([[4.0, 0], [0, 5.0], [-3.0, 2.0]])
    m = build_model(ch, Sketch((800, 800), rigid, point_marks=list(zip(vi, px, strict=True))))
    assert isinstance(m.deformation, KeyDeformation)
    assert m.results["deformation"].max_residual < 1e-3
    mesh = m.mesh(ch)
    np.testing.assert_allclose(m.camera.project(mesh[vi]), px, atol=1e-3)
    # skipping the stage on purpose keeps the posed mesh
    m0 = build_model(ch, Sketch((800, 800), rigid, point_marks=list(zip(vi, px, strict=True))),
                     deformation=False)
    assert m0.deformation is None


def test_every_stage_can_be_replaced_by_a_hand_corrected_result(ch):
    cam, rigid = _scene(ch)
    hand_cam = Camera.look_at(ch.skeleton.rest_positions[0] + [3.0, 0.0, 0.0],
                              ch.skeleton.rest_positions[0])
    pose = Pose.rest(ch.skeleton)
    pose.rotations[ch.skeleton.index("R_Elbow")] = [0.5, 0, 0]
    key = KeyDeformation.zero(ch.default_rig.lattice)
    m = build_model(ch, Sketch((800, 800), rigid, {"R_Wrist": (1.0, 2.0)}, [(5, (1.0, 1.0))]),
                    camera=hand_cam, pose=pose, deformation=key)
    assert m.camera is hand_cam and m.deformation is key and m.results == {}
    np.testing.assert_allclose(m.viewpoint, [1.0, 0, 0], atol=1e-12)
    np.testing.assert_array_equal(m.pose.rotations, pose.rotations)


def test_model_from_pose(ch):
    pose = Pose.rest(ch.skeleton)
    cam = Camera.look_at(pose.root + [0, 0, 4.0], pose.root)
    m = model_from_pose(pose, camera=cam)
    np.testing.assert_allclose(m.viewpoint, [0, 0, 1.0], atol=1e-12)
    m2 = model_from_pose(pose, [0, 0, 2.0])
    np.testing.assert_allclose(m2.viewpoint, [0, 0, 1.0])
    with pytest.raises(InputError, match="viewpoint or a camera"):
        model_from_pose(pose)


def test_sketch_round_trip():
    s = Sketch((640, 480), {"Pelvis": (1, 2)}, {"L_Wrist": (3.5, 4)}, [(7, (5, 6)),
                                                                      ("nose", (1, 1))],
               "affine", image="sketches/a.png")
    t = Sketch.from_dict(s.to_dict())
    assert t == s
    assert t.rigid_marks["Pelvis"] == (1.0, 2.0)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: Sketch((0, 10)), "positive"),
        (lambda: Sketch("big"), "width, height"),
        (lambda: Sketch((10, 10), camera_model="fisheye"), "camera model"),
        (lambda: Sketch((10, 10), {"Pelvis": (1, 2, 3)}), "shape"),
        (lambda: Sketch((10, 10), [("Pelvis", (1, 2))]), "map"),
        (lambda: Sketch((10, 10), point_marks=[5]), "point_marks"),
        (lambda: Sketch.from_dict({}), "size"),
        (lambda: ViewDependentModel([0, 0, 0], Pose(np.zeros(3), np.zeros((2, 3)))), "non-zero"),
        (lambda: ViewDependentModel([0, 0, 1], "pose"), "Pose"),
        (lambda: Sketch((10.5, 10)), "whole pixels"),
        (lambda: Sketch((10, 10), image=3), "path"),
        (lambda: Sketch((10, 10), camera_model=None), "camera model"),
        (lambda: Sketch.from_dict("size"), "mapping"),
    ],
)
def test_bad_inputs(make, match):
    with pytest.raises(InputError, match=match):
        make()


def test_build_model_needs_rigid_marks_or_a_camera(ch):
    with pytest.raises(InputError, match="rigid marks"):
        build_model(ch, Sketch((800, 800)))
    with pytest.raises(InputError, match="Sketch"):
        build_model(ch, {"size": (1, 1)})


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"camera": "front"}, "camera must be a Camera"),
        ({"pose": np.zeros((54, 3))}, "pose must be a Pose"),
        ({"pose": Pose(np.zeros(3), np.zeros((3, 3)))}, "joint rotations"),
        ({"deformation": "bump"}, "deformation must be a KeyDeformation"),
        ({"camera_options": [("robust", True)]}, "camera_options must map"),
        ({"pose_options": {"speed": 1}}, "pose_options: unknown option 'speed'"),
        ({"deform_options": {"radius": 1}}, "deform_options: unknown option 'radius'"),
    ],
)
def test_build_model_rejects_bad_stage_inputs(ch, kwargs, match):
    _, rigid = _scene(ch)
    with pytest.raises(InputError, match=match):
        build_model(ch, Sketch((800, 800), rigid, {"L_Wrist": (400.0, 300.0)},
                               [(5, (1.0, 1.0))]), **kwargs)


def test_build_model_needs_a_character(ch):
    _, rigid = _scene(ch)
    with pytest.raises(InputError, match="Character"):
        build_model(ch.skeleton, Sketch((800, 800), rigid))


def test_pose_stage_reaches_the_joint_marks(ch):
    cam, rigid = _scene(ch)
    sk = ch.skeleton
    target = Pose.rest(sk)
    target.rotations[sk.index("L_Elbow")] = [0.0, 0.6, 0.0]
    marks = {"L_Wrist": cam.project(sk.joint_positions(target)[sk.index("L_Wrist")])}
    m = build_model(ch, Sketch((800, 800), rigid, marks))
    res = m.results["pose"]
    assert max(res.residuals.values()) < 0.05  # pixels
    wrist = sk.joint_positions(m.pose)[sk.index("L_Wrist")]
    np.testing.assert_allclose(cam.project(wrist), marks["L_Wrist"], atol=0.05)
    assert np.abs(m.pose.rotations).max() > 0.05  # it did move the arm


def test_refine_camera_fits_camera_and_pose_together(ch):
    """A close projective camera from torso marks alone trades focal length against
    distance; refining camera and pose together brings every mark to within the noise, and
    never does worse than the two stages one after the other."""
    sk = ch.skeleton
    scene = close_projective_scene(sk, seed=3)
    sigma, names, x, marks = scene.sigma, scene.names, scene.x, scene.marks
    sketch = Sketch((800, 800), scene.rigid_marks, scene.limb_marks)
    plain = build_model(ch, sketch)
    joint = build_model(ch, sketch, refine_camera=True)
    res = joint.results["pose"].residuals
    assert set(res) == set(names)
    err = np.array([res[n] for n in names])
    assert np.sqrt(np.mean(err**2)) < 2 * sigma and err.max() < 5 * sigma
    # the model's camera is the refined one, and it reprojects its own pose onto the marks
    got = joint.camera.project(sk.joint_positions(joint.pose)[sk.indices(names)])
    np.testing.assert_allclose(np.linalg.norm(got - x, axis=1), err, atol=1e-6)
    before = np.array([np.linalg.norm(plain.camera.project(sk.joint_positions(plain.pose)[
        sk.index(n)]) - marks[n]) for n in names])
    assert np.sqrt(np.mean(err**2)) <= np.sqrt(np.mean(before**2)) + 1e-9
    np.testing.assert_allclose(joint.viewpoint, joint.camera.viewpoint(joint.pose.root))
    with pytest.raises(InputError, match="refine_camera"):
        build_model(ch, sketch, refine_camera="yes")
