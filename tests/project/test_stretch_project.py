"""Squash and stretch through the project (issue 10 item 4): a drawing in other proportions
than the mannequin (wide shoulders and hips, short legs), marked in a project with the default
camera model and a front view hint, gets its bones' lengths and a front camera; the scales
are cached with the pose and the key model's mesh follows them."""

from __future__ import annotations

import numpy as np
import pytest

from posing.helpers import RIGID
from posing.test_stretch_fit import WIDE_SHORT, errors, sketch
from project_helpers import write_png
from vdanim.project import create_project, load_project
from vdanim.project.marks import MarksUpdate


def _project(tmp_path, stretch):
    proj = create_project(tmp_path / "p")
    sk = proj.character().skeleton
    truth, d, marks = sketch(sk, seed=1, scales=WIDE_SHORT)
    img = write_png(tmp_path / "drawing.png", (1024, 1024))
    proj.add_sketch(img, "wide", view="front", stretch=stretch)
    marks = {n: (float(a), float(b)) for n, (a, b) in marks.items()}
    proj.set_marks("wide", MarksUpdate({n: marks[n] for n in RIGID},
                                       {n: v for n, v in marks.items() if n not in RIGID}))
    proj.save()
    return load_project(tmp_path / "p"), truth, d


def test_a_wide_drawing_gets_wide_bones_seen_from_the_front(tmp_path):
    proj, truth, d = _project(tmp_path, stretch=None)        # default: on for "auto"
    assert proj.sketch("wide").camera_model == "auto" and proj.sketch("wide").sketch().fits_stretch
    sk = proj.character().skeleton
    model, reports = proj.model("wide")
    pose_rep = next(r for r in reports if r.stage == "pose")
    view_err, limb_err = errors(sk, model, truth, d)
    assert view_err < 5.0 and limb_err < 15.0, (view_err, limb_err)
    scales = pose_rep.info["bone_scales"]
    # the proportions, up to the figure's overall size: knees short against the shoulders
    ratio = scales.get("L_Knee", 1.0) / scales["L_Shoulder"]
    assert ratio == pytest.approx(0.8 / 1.35, rel=0.15), scales
    # left and right kept (nearly) equal: a weak asymmetric term only
    assert scales["L_Shoulder"] == pytest.approx(scales["R_Shoulder"], rel=0.02)
    # the key pose carries the scales: the key model's shin is shorter than the mannequin's
    P, P0 = sk.joint_positions(model.pose), sk.rest_positions
    shin = np.linalg.norm(P[sk.index("L_Ankle")] - P[sk.index("L_Knee")])
    shin0 = np.linalg.norm(P0[sk.index("L_Ankle")] - P0[sk.index("L_Knee")])
    thigh_scale = model.pose.scale_factors[sk.index("L_Knee")]
    assert shin == pytest.approx(shin0 * model.pose.scale_factors[sk.index("L_Ankle")],
                                 rel=1e-6) and thigh_scale < 1.0
    mesh = model.mesh(proj.rig())
    np.testing.assert_allclose(mesh, proj.rig().posed_vertices(model.pose), atol=1e-9)
    # cached: reloaded, the same stretched pose comes back from the cache
    again, reports2 = load_project(tmp_path / "p").model("wide")
    assert all(r.cached for r in reports2)
    np.testing.assert_allclose(again.pose.scale_factors, model.pose.scale_factors)


def test_without_stretch_the_same_drawing_is_seen_tilted(tmp_path):
    proj, truth, d = _project(tmp_path, stretch=False)
    model, reports = proj.model("wide")
    assert "bone_scales" not in next(r for r in reports if r.stage == "pose").info
    view_err, limb_err = errors(proj.character().skeleton, model, truth, d)
    assert limb_err > 15.0, limb_err                   # the limbs pointing into depth
