"""The camera from rigid marks (vdanim.posing.rigid_camera): defaults, errors, and the
rest positions of marks (rest_points)."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.errors import DegenerateInputError, InputError
from vdanim.posing import recover_camera_from_rigid_marks, rest_points

from .helpers import MARKS, cameras


def test_rigid_marks_defaults_and_errors(mannequin):
    sk = mannequin.skeleton
    cam = cameras()["affine"]
    X = sk.rest_positions
    marks = {n: cam.project(X[sk.index(n)]) for n in MARKS}
    # default: the root and the marks fixed to it (too few for a projective camera) …
    with pytest.raises(DegenerateInputError, match="only 4 rigid mark.*Pelvis, L_Hip, R_Hip, "
                                                   "Spine1.*needs at least 6"):
        recover_camera_from_rigid_marks(mannequin, marks, model="projective")
    # … "all" uses every mark (the rest pose is rigid throughout)
    rc = recover_camera_from_rigid_marks(mannequin, marks, model="affine", rigid="all")
    assert rc.used[0] == "Pelvis" and len(rc.used) == len(MARKS)
    assert rc.rms < 1e-6
    np.testing.assert_allclose(rc.camera.P / rc.camera.P[2, 3], cam.P / cam.P[2, 3], atol=1e-6)
    no_root = {k: v for k, v in marks.items() if k != "Pelvis"}
    with pytest.raises(InputError, match="root joint 'Pelvis' is not marked"):
        recover_camera_from_rigid_marks(mannequin, no_root, model="affine", rigid="all")
    with pytest.raises(InputError, match="must include the root"):
        recover_camera_from_rigid_marks(mannequin, marks, model="affine", rigid=MARKS[1:])
    with pytest.raises(InputError, match="not given"):
        recover_camera_from_rigid_marks(mannequin, marks, model="affine",
                                        rigid=["Pelvis", "Nose"])
    bad = dict(marks, Nose=(1.0, 2.0))
    with pytest.raises(InputError, match="neither a joint"):
        recover_camera_from_rigid_marks(mannequin, bad, model="affine", rigid="all")


def test_rigid_marks_reject_bad_input(mannequin):
    sk = mannequin.skeleton
    cam = cameras()["affine"]
    marks = {n: cam.project(sk.rest_positions[sk.index(n)]) for n in MARKS}
    with pytest.raises(InputError, match="points must be a dict"):
        recover_camera_from_rigid_marks(mannequin, marks, "affine", "all", points=[1, 2])
    with pytest.raises(InputError, match=r"unknown camera option\(s\) \['robustly'\]"):
        recover_camera_from_rigid_marks(mannequin, marks, "affine", "all", robustly=True)
    with pytest.raises(InputError, match=r"rigid names \['Neck'\] more than once"):
        recover_camera_from_rigid_marks(mannequin, marks, "affine",
                                        ["Pelvis", "Neck", "Neck", "L_Hip", "R_Hip"])
    with pytest.raises(InputError, match="unknown camera model 'affin'"):
        recover_camera_from_rigid_marks(mannequin, marks, "affin", "all")


def test_rest_points_of_joints_artificial_joints_and_surface_points(mannequin):
    """rest_points: joints at their rest positions, an artificial joint where it was placed, a
    surface point at its barycentric combination of its rest-mesh triangle, a key of points=
    at the point given (it wins over a joint of the same name); the same positions as
    Character.marker_positions at the rest pose, the lookup vdd's camera stage uses."""
    face, bary = 100, np.array([0.2, 0.5, 0.3])
    ch = (mannequin.add_artificial_joint("L_Thumb", "L_Wrist", (0.8, 1.4, 0.05))
          .add_surface_point("navel", face, bary))
    sk = ch.skeleton
    names = ["Pelvis", "L_Wrist", "L_Thumb", "navel", "Head"]
    X = rest_points(ch, names)
    assert X.shape == (5, 3) and X.dtype == np.float64
    np.testing.assert_allclose(X[[0, 1, 4]], sk.rest_positions[sk.indices(["Pelvis", "L_Wrist",
                                                                           "Head"])], atol=1e-12)
    np.testing.assert_allclose(X[2], [0.8, 1.4, 0.05], atol=1e-12)
    np.testing.assert_allclose(X[3], bary @ ch.vertices[ch.faces[face]], atol=1e-12)
    np.testing.assert_allclose(X, ch.marker_positions(names), atol=1e-15)
    given = rest_points(ch, ["Head", "chest"], {"chest": (0.0, 1.3, 0.1), "Head": (1, 2, 3)})
    np.testing.assert_allclose(given, [[1.0, 2.0, 3.0], [0.0, 1.3, 0.1]], atol=1e-12)
    # a bare Skeleton: joints only
    np.testing.assert_allclose(rest_points(sk, ["L_Thumb", "Pelvis"]), X[[2, 0]], atol=1e-15)
    assert rest_points(ch, []).shape == (0, 3)
    with pytest.raises(InputError, match="'navel' is neither a joint"):
        rest_points(sk, ["navel"])
    with pytest.raises(InputError, match="'Nose' is neither a joint, a key of points="):
        rest_points(ch, ["Pelvis", "Nose"])
    with pytest.raises(InputError, match="names must be a list of mark names"):
        rest_points(ch, "Pelvis")
    with pytest.raises(InputError, match="points must be a dict"):
        rest_points(ch, ["Pelvis"], points=[(0.0, 0.0, 0.0)])


def test_camera_from_artificial_joints_and_surface_points(mannequin):
    """Rigid marks that are not skeleton joints — an artificial joint and surface points of
    the character — projected at rest by a known affine camera: the camera is recovered
    exactly, with the root and the fixed joints of the decomposition."""
    ch = mannequin.add_artificial_joint("Chin", "Head", (0.0, 1.62, 0.09))
    for k, (face, bary) in enumerate([(40, (0.3, 0.3, 0.4)), (900, (0.6, 0.2, 0.2)),
                                      (1500, (0.1, 0.8, 0.1)), (2300, (0.5, 0.25, 0.25))]):
        ch = ch.add_surface_point(f"p{k}", face, bary)
    cam = cameras()["affine"]
    names = ["Pelvis", "L_Hip", "R_Hip", "Chin", "p0", "p1", "p2", "p3"]
    marks = dict(zip(names, cam.project(ch.marker_positions(names)), strict=True))
    rc = recover_camera_from_rigid_marks(ch, marks, model="affine",
                                         rigid=["Pelvis", "L_Hip", "R_Hip", "Chin", "p0",
                                                "p1", "p2", "p3"])
    assert rc.used[0] == "Pelvis" and set(rc.used) == set(names)
    assert max(rc.residuals.values()) < 1e-6
    np.testing.assert_allclose(rc.camera.P / rc.camera.P[2, 3], cam.P / cam.P[2, 3], atol=1e-6)
