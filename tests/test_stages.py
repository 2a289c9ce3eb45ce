"""The stage engine: each stage a pure function callable alone, the same results as
build_model, hand-set values reported, errors that keep their type."""

import numpy as np
import pytest

from _common import RIGID_TORSO
from vdanim.camera import Camera
from vdanim.deform import KeyDeformation
from vdanim.errors import InputError, add_context, check_options
from vdanim.io import load_character
from vdanim.lattice.binding import OutsideLatticeError
from vdanim.pose import Pose
from vdanim.sketch import Sketch
from vdanim.stages import (
    StageResult,
    build_model,
    camera_stage,
    check_mark_names,
    deformation_stage,
    key_model,
    pose_stage,
)

RIGID = RIGID_TORSO
LIMBS = ["L_Elbow", "L_Wrist", "R_Knee", "R_Ankle"]


@pytest.fixture(scope="module")
def ch():
    return load_character("mannequin")


@pytest.fixture(scope="module")
def scene(ch):
    """A posed mannequin drawn by a camera we chose: its joints as marks, a vertex as a
    point mark moved 6 px off the posed mesh."""
    sk = ch.skeleton
    truth = Pose.rest(sk)
    truth.rotations[sk.index("L_Shoulder")] = [0.0, 0.2, 1.0]
    truth.rotations[sk.index("R_Knee")] = [0.6, 0.0, 0.0]
    root = sk.rest_positions[0]
    cam = Camera.look_at(root + np.array([0.7, 0.4, 3.2]), root, focal_px=1300,
                         image_size=(800, 800))
    x = cam.project(ch.marker_positions(RIGID + LIMBS, truth))
    marks = dict(zip(RIGID + LIMBS, x, strict=True))
    v = 1234
    px = cam.project(ch.posed_vertices(truth)[v][None])[0] + [6.0, 0.0]
    sketch = Sketch((800, 800), {n: marks[n] for n in RIGID}, {n: marks[n] for n in LIMBS},
                    [(v, px)])
    return sketch, cam, truth


def test_each_stage_alone_gives_what_build_model_gives(ch, scene):
    sketch, cam, truth = scene
    c = camera_stage(ch, sketch)
    assert isinstance(c, StageResult) and c.stage == "camera" and c.camera is c.value
    root = ch.skeleton.rest_positions[0]
    np.testing.assert_allclose(c.value.viewpoint(root), cam.viewpoint(root), atol=1e-6)
    assert set(c.residuals) == set(RIGID) and c.rms_px < 1e-6
    p = pose_stage(ch, sketch, c.value)
    assert set(p.residuals) >= set(LIMBS) and p.rms_px < 0.05
    d = deformation_stage(ch, sketch, p.camera, p.value)
    assert isinstance(d.value, KeyDeformation) and d.max_px < 0.01
    m = key_model(sketch, p.camera, p.value, d.value, {"camera": c, "pose": p,
                                                       "deformation": d})
    built = build_model(ch, sketch)
    np.testing.assert_allclose(built.viewpoint, m.viewpoint, atol=1e-12)
    np.testing.assert_allclose(built.pose.rotations, m.pose.rotations, atol=1e-12)
    np.testing.assert_allclose(built.deformation.offsets, m.deformation.offsets, atol=1e-12)
    # the model carries both the stage results and the solvers' own
    assert set(built.stages) == {"camera", "pose", "deformation"}
    assert built.results["camera"] is built.camera.fit
    assert built.stages["pose"].residuals == built.results["pose"].residuals
    # JSON-safe reports
    rep = built.stages["deformation"].to_dict()
    assert rep["stage"] == "deformation" and rep["max_px"] == pytest.approx(d.max_px)


def test_hand_set_values_are_used_and_their_residuals_reported(ch, scene):
    sketch, cam, truth = scene
    c = camera_stage(ch, sketch, camera=cam)
    assert c.value is cam and c.info["hand_corrected"] and c.rms_px < 1e-6
    p = pose_stage(ch, sketch, cam, pose=truth)
    assert p.value is truth and p.info["hand_corrected"] and p.max_px < 1e-6
    # the rest pose by hand: the limbs are off by what the drawing moved them
    rest = pose_stage(ch, sketch, cam, pose=Pose.rest(ch.skeleton))
    assert rest.residuals["L_Wrist"] > 50
    # a hand-set deformation: zero offsets leave the point mark 6 px off
    zero = KeyDeformation.zero(ch.default_rig.lattice)
    d = deformation_stage(ch, sketch, cam, truth, deformation=zero)
    assert d.info["hand_corrected"] and d.max_px == pytest.approx(6.0, abs=1e-6)
    skipped = deformation_stage(ch, sketch, cam, truth, deformation=False)
    assert skipped.value is None and skipped.residuals == {}


def test_a_hand_set_camera_is_not_refined(ch, scene):
    sketch, cam, _ = scene
    off = Camera.look_at(ch.skeleton.rest_positions[0] + np.array([0.9, 0.4, 3.0]),
                         ch.skeleton.rest_positions[0], focal_px=1300, image_size=(800, 800))
    s = sketch.with_options(refine_camera=True)
    refined = pose_stage(ch, s, off)
    assert refined.camera is not off and "refined_camera" in refined.info
    kept = pose_stage(ch, s, off, hand_camera=True)
    assert kept.camera is off and "refined_camera" not in kept.info


def test_unknown_mark_names_are_named_with_a_suggestion(ch, scene):
    sketch, _, _ = scene
    bad = sketch.with_options(rigid_marks={**sketch.rigid_marks, "Pelvs": (1.0, 1.0)})
    with pytest.raises(InputError, match=r"rigid mark 'Pelvs' .* \(did you mean 'Pelvis'"):
        camera_stage(ch, bad)
    many = {f"joint{i}": (0.0, 0.0) for i in range(1000)}
    with pytest.raises(InputError) as err:
        check_mark_names(ch, many, "joint mark", joints_only=True)
    assert len(str(err.value)) < 200 and "999 more" in str(err.value)


def test_errors_keep_their_type_when_context_is_added():
    """The old wrapping, ``raise type(exc)(msg)``, raised a TypeError for errors whose
    constructor takes other arguments (OutsideLatticeError takes the points)."""
    exc = OutsideLatticeError(np.array([3]), np.array([[1.0, 2.0, 3.0]]), 10)
    out = add_context(exc, "sketch 'front', deformation: ")
    assert out is exc and type(out) is OutsideLatticeError
    assert str(out).startswith("sketch 'front', deformation: 1 of 10 points")
    assert out.indices.tolist() == [3]


def test_build_model_names_the_stage_an_error_came_from(ch, scene, monkeypatch):
    import vdanim.stages as stages

    sketch, _, _ = scene

    def outside(*a, **k):
        raise OutsideLatticeError(np.array([0]), np.zeros((1, 3)), 1)

    monkeypatch.setattr(stages, "deform_to_sketch", outside)
    with pytest.raises(OutsideLatticeError, match="^deformation stage: 1 of 1 points"):
        build_model(ch, sketch)


def test_check_options_names_the_unknown_one_and_the_known():
    assert check_options("opts", None, ("a",), "f") == {}
    assert check_options("opts", {"a": 1}, ("a", "b"), "f") == {"a": 1}
    with pytest.raises(InputError, match=r"opts: unknown option 'c' \(and 1 more\) for f; "
                                         r"the options are a, b"):
        check_options("opts", {"c": 1, "d": 2}, ("a", "b"), "f")
    with pytest.raises(InputError, match="opts must map"):
        check_options("opts", [("a", 1)], ("a",), "f")


def test_sketch_options_are_checked_when_made():
    with pytest.raises(InputError, match="chains"):
        Sketch((10, 10), chains=[["Pelvis"]])
    with pytest.raises(InputError, match="decay"):
        Sketch((10, 10), decay=-1.0)
    with pytest.raises(InputError, match="threshold"):
        Sketch((10, 10), threshold=0.0)
    with pytest.raises(InputError, match="robust"):
        Sketch((10, 10), robust="yes")
    with pytest.raises(InputError, match="no field 'colour'"):
        Sketch((10, 10)).with_options(colour="red")
    s = Sketch((10, 10), {"Pelvis": (1, 2)}, chains=[["L_Shoulder", "L_Elbow"]], decay=0.1)
    back = Sketch.from_dict(s.to_dict())
    assert back == s


def test_an_auto_sketch_with_stretch_chooses_among_rotation_cameras(mannequin):
    """The stretch fit explains proportions, so 'auto' may not: no affine or projective
    candidate; without stretch they compete again."""
    sk = mannequin.skeleton
    root = sk.rest_positions[0]
    cam = Camera.look_at(root + np.array([0.4, 0.3, 3.0]), root, focal_px=800,
                         image_size=(600, 600))
    names = RIGID + ["L_Elbow", "L_Wrist", "L_Knee"]
    x = cam.project(sk.joint_positions(Pose.rest(sk))[sk.indices(names)])
    marks = dict(zip(names, map(tuple, x), strict=True))
    rigid = {n: marks[n] for n in RIGID}
    joints = {n: marks[n] for n in ("L_Elbow", "L_Wrist", "L_Knee")}
    s = Sketch((600, 600), rigid, joints, camera_model="auto")
    assert s.fits_stretch
    def considered(result):   # fitted or skipped (e.g. for coplanar marks)
        sel = result.info["selection"]
        return {c["model"] for c in sel["candidates"]} | {m for m, _ in sel["skipped"]}

    assert considered(camera_stage(mannequin, s)) <= {"perspective", "weak_perspective"}
    plain = camera_stage(mannequin, s.with_options(stretch=False))
    assert {"affine", "projective"} <= considered(plain)


def test_a_mark_behind_the_camera_is_named_not_a_nan(ch, scene):
    """A hand-set pose that swings a limb behind a close perspective camera: its marks have
    no pixel; the stage leaves them out of the residuals, names them, and stays JSON-safe
    (a NaN residual made the project's cache refuse the sketch)."""
    import json

    sketch, cam, truth = scene
    sk = ch.skeleton
    wrist = sk.joint_positions(truth)[sk.index("L_Wrist")]
    # the camera 8 cm before the left wrist, looking back (−z) through it at the body: the
    # marks nearer the viewer than the camera are behind it
    eye = wrist + np.array([0.0, 0.0, 0.08])
    close = Camera.look_at(eye, eye - np.array([0.0, 0.0, 1.0]), focal_px=800,
                           image_size=(800, 800))
    X = sk.joint_positions(truth)
    seen = close.in_front(X[sk.indices(list(sketch.joint_marks))])
    assert not seen.all() and seen.any()                 # the set-up: some marks behind
    p = pose_stage(ch, sketch, close, pose=truth)
    behind = sorted(n for n, ok in zip(sketch.joint_marks, seen, strict=True) if not ok)
    assert p.info["behind_camera"] == behind
    assert set(p.residuals) == set(sketch.joint_marks) - set(behind)
    assert np.isfinite(p.rms_px) and any("behind the camera" in w for w in p.warnings)
    json.dumps(p.to_dict(), allow_nan=False)             # what the cache writes
