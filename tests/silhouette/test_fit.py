"""The silhouette fit (vdanim.silhouette.fit, issue 14) on the mannequin: a known deformation
recovered, the marks held, bone scales applied first, a loose drawing followed, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

import vdanim.deform
from vdanim.camera import Camera
from vdanim.errors import DegenerateInputError, InputError
from vdanim.posing import pose_to_sketch
from vdanim.silhouette import fit_silhouette, iou, model_silhouette
from vdanim.silhouette.segment import mask_boundary_points
from vdanim.silhouette.stretch import bone_scale_offsets, stretched_joint_positions

from .helpers import arms_down_pose, front_camera, load_drawing, smooth_offsets

MARKED = ["Pelvis", "Spine2", "Neck", "Head", "L_Shoulder", "R_Shoulder", "L_Elbow", "R_Elbow",
          "L_Wrist", "R_Wrist", "L_Hip", "R_Hip", "L_Knee", "R_Knee", "L_Ankle", "R_Ankle"]


def _truth(rig, pose, cam, size, seed=0):
    d = smooth_offsets(rig, pose, size, seed)
    V = rig.binding.apply(rig.posed_lattice(pose) + d)
    W, H = cam.image_size
    return V, model_silhouette(V, rig.faces, cam, (H, W)).mask


def _marks(rig, pose, cam):
    P = rig.skeleton.joint_positions(pose)
    return {n: cam.project(P[rig.skeleton.index(n)]) for n in MARKED}


CAMERAS = {
    "weak_perspective": lambda: front_camera(),
    "projective": lambda: Camera.look_at([0.6, 1.2, 3.4], [0.0, 0.88, 0.0], focal_px=1050,
                                         image_size=(640, 800)),
}


@pytest.mark.parametrize("kind", sorted(CAMERAS))
def test_a_known_deformation_is_recovered(mannequin_rig, kind):
    rig = mannequin_rig
    cam = CAMERAS[kind]()
    pose = arms_down_pose(rig.skeleton)
    V_true, truth = _truth(rig, pose, cam, 0.12, seed=3)   # 12 cm at most
    marks = _marks(rig, pose, cam)
    res = fit_silhouette(rig, pose, cam, truth, joint_marks=marks)
    assert res.iou_before <= 0.75                    # a deformation worth recovering …
    assert res.iou >= 0.9                             # … recovered (the goals)
    assert res.contour_distance <= 2.0 < res.contour_distance_before
    assert res.mean_residual < 1.5
    # the marks stay where they are drawn
    assert res.mark_residuals.shape == (len(MARKED),) and res.mark_residuals.max() < 0.5
    # a key deformation like any other: relative to the skeleton, it gives the vertices back
    np.testing.assert_allclose(rig.deformed_vertices(pose, res.key), res.vertices, atol=1e-9)
    assert res.iterations >= 1 and len(res.history) == res.iterations + 1
    assert res.history[res.best_iteration] == pytest.approx(res.iou)
    assert res.pairs.shape == (res.residuals.size, 2, 2)
    json.dumps(res.summary())


def test_point_marks_win_where_the_outline_pulls_elsewhere(mannequin_rig):
    rig = mannequin_rig
    cam = front_camera()
    pose = arms_down_pose(rig.skeleton)
    _, truth = _truth(rig, pose, cam, 0.05, seed=1)
    posed = rig.posed_vertices(pose)
    v = int(np.argmax(posed[:, 0]))                  # the left hand's outermost vertex
    target = cam.project(posed[v]) + [6.0, -4.0]
    res = fit_silhouette(rig, pose, cam, truth, point_marks=[(v, target)],
                         joint_marks={"Pelvis": cam.project(rig.skeleton.joint_positions(
                             pose)[0])})
    assert res.mark_residuals.max() < 0.5
    np.testing.assert_allclose(cam.project(res.vertices[v]), target, atol=0.5)


def test_bone_scales_are_applied_first(mannequin_rig):
    rig = mannequin_rig
    sk = rig.skeleton
    cam = front_camera()
    pose = arms_down_pose(sk)
    s = np.ones(sk.n_joints)
    s[sk.index("L_Wrist")] = 1.25                    # a longer left forearm
    s[sk.index("R_Knee")] = 1.15                     # and right thigh
    # the outline is the stretched model itself: the stretch alone explains it
    d = bone_scale_offsets(rig, pose, s)
    V_str = rig.posed_vertices(pose) + rig.binding.apply(d)
    outline = model_silhouette(V_str, rig.faces, cam, (800, 640)).mask
    P = stretched_joint_positions(sk, pose, s)
    marks = {n: cam.project(P[sk.index(n)]) for n in MARKED}
    res = fit_silhouette(rig, pose, cam, outline, bone_scales=s, joint_marks=marks)
    assert res.iou_before > 0.995 and res.iou > 0.99
    np.testing.assert_allclose(res.scale_offsets, d)
    # the left hand moved with the forearm's stretch: 0.25 × the posed forearm
    P0 = sk.joint_positions(pose)
    fore = P0[sk.index("L_Wrist")] - P0[sk.index("L_Elbow")]
    hand = rig.character.skin_joints[:, 0] == sk.index("L_Wrist")
    moved = (res.vertices - rig.posed_vertices(pose))[hand].mean(axis=0)
    np.testing.assert_allclose(moved, 0.25 * fore, atol=0.01)
    assert res.mark_residuals.max() < 0.5


@pytest.mark.parametrize("name", ["crossed_arm", "perspective"])
def test_a_loose_drawing_is_followed(mannequin_rig, name):
    # wider bodies, thicker limbs, a rounder head; gaps in the lines, interior lines
    img, truth, cam, marks = load_drawing(name)
    pose = pose_to_sketch(mannequin_rig, cam, marks).pose
    res = fit_silhouette(mannequin_rig, pose, cam, img, joint_marks=marks)
    before = model_silhouette(mannequin_rig.posed_vertices(pose), mannequin_rig.faces, cam,
                              truth.shape).mask
    assert iou(before, truth) < 0.8
    assert iou(res.mask, truth) >= 0.85             # the goal on loose drawings
    assert res.figure.source == "image" and iou(res.figure.mask, truth) > 0.93
    assert res.mark_residuals.max() < 0.5
    # the true outline's mean distance to the fitted model's (and the figure followed)
    d, _ = cKDTree(mask_boundary_points(res.mask)).query(mask_boundary_points(truth))
    assert d.mean() <= 2.0 and res.contour_distance <= 2.0


def test_the_deform_module_re_exports_it():
    assert vdanim.deform.fit_silhouette is fit_silhouette


def test_bad_inputs(mannequin_rig):
    rig = mannequin_rig
    cam = front_camera()
    pose = arms_down_pose(rig.skeleton)
    mask = model_silhouette(rig.posed_vertices(pose), rig.faces, cam, (800, 640)).mask
    with pytest.raises(InputError, match="Camera"):
        fit_silhouette(rig, pose, cam.P, mask)
    with pytest.raises(InputError, match="the sketch"):
        fit_silhouette(rig, pose, cam, mask[:, :600])
    for kw, match in [({"copies": "some"}, "copies"), ({"blend": "cubic"}, "blend"),
                      ({"search": "closest"}, "search"), ({"smoothness": -1}, "smoothness"),
                      ({"damping": 0}, "damping"), ({"max_iterations": 1.5}, "max_iterations"),
                      ({"smoothness_decay": 2}, "smoothness_decay"),
                      ({"joint_marks": {"Nose": (1, 2)}}, "Nose"),
                      ({"joint_marks": [("Head",)]}, "joint mark 0"),
                      ({"point_marks": [(10**7, (1, 2))]}, "out of range"),
                      ({"point_marks": [("nose", (1, 2))]}, "nose"),
                      ({"bone_scales": np.ones(3)}, "bone_scales")]:
        with pytest.raises(InputError, match=match):
            fit_silhouette(rig, pose, cam, mask, **kw)
    no_size = Camera(cam.P, cam.model)
    with pytest.raises(InputError, match="image_size"):
        fit_silhouette(rig, pose, no_size, np.array([[1.0, 1.0], [50.0, 1.0], [9.0, 40.0]]))
    # a camera that puts the model away from the drawn figure
    away = np.zeros_like(mask)
    away[10:60, 10:60] = True
    with pytest.raises(DegenerateInputError, match="outline"):
        fit_silhouette(rig, pose, cam, away, seeds=[[30.0, 30.0]])
