"""The deformation stage of a ``silhouette`` sketch (issue 14 in the stage engine): the same
fit as vdanim.silhouette, reached through Sketch(silhouette=True, outline=...)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vdanim.errors import InputError
from vdanim.silhouette import model_silhouette
from vdanim.sketch import Sketch
from vdanim.stages import deformation_stage

from .helpers import arms_down_pose, front_camera, smooth_offsets

MARKED = ["Pelvis", "Neck", "Head", "L_Elbow", "R_Elbow", "L_Wrist", "R_Wrist", "L_Knee",
          "R_Knee", "L_Ankle", "R_Ankle"]


def _scene(rig):
    cam = front_camera()
    pose = arms_down_pose(rig.skeleton)
    d = smooth_offsets(rig, pose, 0.12, seed=3)
    W, H = cam.image_size
    truth = model_silhouette(rig.binding.apply(rig.posed_lattice(pose) + d), rig.faces, cam,
                             (H, W)).mask
    P = rig.skeleton.joint_positions(pose)
    marks = {n: tuple(cam.project(P[rig.skeleton.index(n)])) for n in MARKED}
    return cam, pose, truth, marks


def test_a_silhouette_sketch_is_fitted_to_its_figure(mannequin_rig):
    rig = mannequin_rig
    cam, pose, truth, marks = _scene(rig)
    sk = Sketch(cam.image_size, joint_marks=marks, silhouette=True, outline=truth)
    res = deformation_stage(rig, sk, cam, pose)
    i = res.info
    assert i["iou_before"] <= 0.75 and i["iou"] >= 0.9 and res.warnings == ()
    assert i["contour_px"] < i["contour_px_before"]
    # its key deformation is relative to the skeleton and reproduces the fitted mesh
    np.testing.assert_allclose(rig.deformed_vertices(pose, res.value), res.detail.vertices,
                               atol=1e-9)
    json.dumps(i)                                  # the report is JSON-safe (cached as is)
    assert len(json.dumps(i)) < 20_000             # … and small: no boundary polylines
    # without the flag the same sketch is the posed mesh (no point marks): no deformation
    plain = deformation_stage(rig, sk.with_options(silhouette=False), cam, pose)
    assert plain.value is None


def test_a_point_mark_is_reported_and_held(mannequin_rig):
    rig = mannequin_rig
    cam, pose, truth, marks = _scene(rig)
    posed = rig.posed_vertices(pose)
    v = int(np.argmax(posed[:, 0]))
    target = tuple(cam.project(posed[v]) + [5.0, -3.0])
    sk = Sketch(cam.image_size, joint_marks=marks, point_marks=[(v, target)],
                silhouette=True, outline=truth)
    res = deformation_stage(rig, sk, cam, pose)
    assert list(res.residuals) == [f"vertex {v}"] and res.residuals[f"vertex {v}"] < 0.5


def test_a_silhouette_sketch_without_its_figure_says_what_to_give(mannequin_rig):
    rig = mannequin_rig
    cam, pose, _, marks = _scene(rig)
    with pytest.raises(InputError, match="outline"):
        deformation_stage(rig, Sketch(cam.image_size, joint_marks=marks, silhouette=True),
                          cam, pose)
    with pytest.raises(InputError, match="silhouette"):
        Sketch(cam.image_size, silhouette="yes")
