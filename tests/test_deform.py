"""Algorithm 2 (view-dependent mesh deformation) and key deformations relative to the skeleton."""

from __future__ import annotations

import numpy as np
import pytest

from lattice_helpers import make_arm
from vdanim.camera import Camera
from vdanim.deform import KeyDeformation, deform_to_sketch, deformed_vertices
from vdanim.dffd import SurfacePoint
from vdanim.errors import InputError
from vdanim.lattice import build_lattice
from vdanim.pose import Pose
from vdanim.rig import Rig


@pytest.fixture(scope="module")
def arm():
    """The arm's rig, on a resolution-24 lattice."""
    return Rig.build(make_arm(), resolution=24)


def _coarse_arm() -> Rig:
    arm = make_arm()
    return Rig.from_lattice(arm, build_lattice(arm.vertices, arm.skeleton, faces=arm.faces,
                                               resolution=3, dilation=0))


def mannequin_pose(ch):
    pose = Pose.rest(ch.skeleton)
    pose.rotations[ch.skeleton.index("L_Elbow")] = [0.0, 0.9, 0.0]
    pose.rotations[ch.skeleton.index("R_Knee")] = [0.6, 0.0, 0.0]
    pose.rotations[0] = [0.0, 0.4, 0.0]
    return pose


CAMERAS = {
    "projective": lambda: Camera.look_at([0.8, 1.2, 3.0], [0.0, 0.9, 0.0], focal_px=1200),
    "affine": lambda: Camera.affine_look_at([0.3, 0.2, 1.0], [0.0, 0.9, 0.0], scale=500,
                                            model="affine"),
}


@pytest.mark.parametrize("kind", sorted(CAMERAS))
def test_input_points_project_onto_their_marks(mannequin, kind):
    ch = mannequin
    cam = CAMERAS[kind]()
    pose = mannequin_pose(ch)
    posed = ch.posed_vertices(pose)
    rng = np.random.default_rng(3)
    idx = rng.choice(ch.n_vertices, 12, replace=False)
    marks = cam.project(posed[idx]) + rng.uniform(-6, 6, (12, 2))
    res = deform_to_sketch(ch, pose, cam, list(zip(idx.tolist(), marks, strict=True)))
    assert res.converged and res.max_residual < 1e-3
    np.testing.assert_allclose(cam.project(res.vertices[idx]), marks, atol=1e-6)
    # the targets lie on the marks' rays, nearest the input points (Eq. 4)
    np.testing.assert_allclose(res.targets, cam.closest_on_ray(marks, posed[idx]), atol=1e-9)
    assert res.vertices.shape == ch.vertices.shape and res.offsets.shape == (
        ch.default_rig.lattice.n_vertices, 3)


def test_marks_on_surface_points_and_by_name(mannequin):
    # a new character (its surface point added) on the mannequin's lattice
    ch = mannequin.add_surface_point("nose", near=[0.0, 1.6, 0.2])
    rig = Rig.from_lattice(ch, mannequin.default_rig.lattice)
    cam = CAMERAS["projective"]()
    pose = mannequin_pose(ch)
    posed = rig.posed_vertices(pose)
    nose = ch.surface_point_positions(posed)[0]
    target_px = cam.project(nose) + [4.0, -3.0]
    sp_ = SurfacePoint(int(ch.surface_points.faces[0]), tuple(ch.surface_points.barycentric[0]))
    for point in ("nose", sp_):
        res = deform_to_sketch(rig, pose, cam,
                               [(point, target_px), (10, cam.project(posed[10]))])
        assert res.converged
        np.testing.assert_allclose(cam.project(ch.surface_point_positions(res.vertices)[0]),
                                   target_px, atol=1e-6)
    with pytest.raises(InputError, match="no surface point"):
        deform_to_sketch(rig, pose, cam, [("chin", target_px)])


def test_too_many_marks_in_one_cell_iterate_towards_the_marks():
    arm = _coarse_arm()
    cam = Camera.look_at([0.3, 0.0, 1.0], [0.3, 0.0, 0.0], focal_px=1500)
    pose = Pose.rest(arm.skeleton)
    front = np.flatnonzero((arm.vertices[:, 2] > 0.03) & (np.abs(arm.vertices[:, 0] - 0.5) < 0.05))
    marks = cam.project(arm.vertices[front]) + np.where(
        arm.vertices[front, :1] > 0.5, [6.0, 0.0], [-6.0, 4.0])
    before = np.linalg.norm(cam.project(arm.vertices[front]) - marks, axis=1)
    res = deform_to_sketch(arm, pose, cam, list(zip(front.tolist(), marks, strict=True)))
    assert res.rank < len(front)                                  # more marks than freedom
    assert not res.converged and res.iterations > 1
    once = deform_to_sketch(arm, pose, cam, list(zip(front.tolist(), marks, strict=True)),
                            max_iterations=1)
    assert res.residuals.max() < once.residuals.max() < before.max()
    assert res.residuals.mean() < 0.5 * before.mean()


def test_decay_keeps_far_vertices_still(arm):
    cam = Camera.look_at([0.3, 0.0, 1.0], [0.3, 0.0, 0.0])
    pose = Pose.rest(arm.skeleton)
    i = int(np.argmin(np.linalg.norm(arm.vertices - [0.45, 0.019, 0.046], axis=1)))
    mark = cam.project(arm.vertices[i]) + [0.0, -8.0]
    r = 0.015
    res = deform_to_sketch(arm, pose, cam, [(i, mark)], decay=r)
    assert res.converged
    far = np.linalg.norm(arm.vertices - arm.vertices[i], axis=1) >= r
    posed = deformed_vertices(arm, pose)
    np.testing.assert_array_equal(res.vertices[far], posed[far])
    plain = deform_to_sketch(arm, pose, cam, [(i, mark)])
    assert np.abs(plain.vertices[far] - posed[far]).max() > 1e-4  # the cells move without it


@pytest.mark.parametrize("blend", ["linear", "dual_quaternion"])
def test_key_deformation_is_exact_at_its_pose(mannequin, blend):
    ch = mannequin
    cam = CAMERAS["projective"]()
    pose = mannequin_pose(ch)
    posed = ch.posed_vertices(pose)
    idx = [500, 9000, 20000]
    marks = cam.project(posed[idx]) + 5.0
    res = deform_to_sketch(ch, pose, cam, list(zip(idx, marks, strict=True)), decay=True,
                           blend=blend)
    np.testing.assert_allclose(deformed_vertices(ch, pose, res.key), res.vertices, atol=1e-12)
    lat = ch.default_rig.lattice
    world = res.key.to_world(lat, ch.skeleton, pose)
    np.testing.assert_allclose(world, res.offsets, atol=1e-15)
    again = KeyDeformation.from_world(lat, ch.skeleton, pose, world)
    np.testing.assert_allclose(again.offsets, res.key.offsets, atol=1e-15)


def test_a_bump_on_the_forearm_rides_along_when_the_elbow_bends(arm):
    cam = Camera.look_at([0.3, 0.0, 1.0], [0.3, 0.0, 0.0], focal_px=1500)
    rest = Pose.rest(arm.skeleton)
    i = int(np.argmin(np.linalg.norm(arm.vertices - [0.5, 0.05, 0.0], axis=1)))
    mark = cam.project(arm.vertices[i]) + [0.0, -15.0]             # up: a bump on top
    res = deform_to_sketch(arm, rest, cam, [(i, mark)], decay=0.04)
    bump = res.vertices - arm.vertices
    assert np.linalg.norm(bump[i]) > 0.005

    bent = Pose.rest(arm.skeleton)
    bent.rotations[1] = [0.0, 0.0, np.pi / 2]                      # elbow 90°
    posed = deformed_vertices(arm, bent)
    deformed = deformed_vertices(arm, bent, res.key)
    R = arm.skeleton.bone_transforms(bent)[1, :3, :3]              # the forearm's rotation
    np.testing.assert_allclose(deformed - posed, bump @ R.T, atol=1e-12)
    # and the bump is not simply left in world space
    assert np.linalg.norm((deformed - posed)[i] - bump[i]) > 0.5 * np.linalg.norm(bump[i])


def test_zero_key_is_the_posed_mesh(arm):
    pose = Pose.rest(arm.skeleton)
    pose.rotations[1] = [0.3, 0.0, 0.5]
    np.testing.assert_allclose(
        deformed_vertices(arm, pose, KeyDeformation.zero(arm.lattice)),
        deformed_vertices(arm, pose), atol=1e-15)


def test_bad_calls_are_rejected(arm):
    cam = Camera.look_at([0.3, 0.0, 1.0], [0.3, 0.0, 0.0])
    pose = Pose.rest(arm.skeleton)
    with pytest.raises(InputError, match="at least one"):
        deform_to_sketch(arm, pose, cam, [])
    with pytest.raises(InputError, match="blend"):
        deform_to_sketch(arm, pose, cam, [(0, (1.0, 2.0))], blend="cubic")
    with pytest.raises(InputError, match="mark 0"):
        deform_to_sketch(arm, pose, cam, [0])
    with pytest.raises(InputError, match="another lattice"):
        deformed_vertices(arm, pose, KeyDeformation(np.zeros((3, 3))))


def test_residuals_are_the_pixel_distances_of_the_deformed_mesh():
    arm = _coarse_arm()
    cam = Camera.look_at([0.3, 0.0, 1.0], [0.3, 0.0, 0.0], focal_px=1500)
    pose = Pose.rest(arm.skeleton)
    front = np.flatnonzero((arm.vertices[:, 2] > 0.03) & (np.abs(arm.vertices[:, 0] - 0.5) < 0.05))
    marks = cam.project(arm.vertices[front]) + np.where(
        arm.vertices[front, :1] > 0.5, [6.0, 0.0], [-6.0, 4.0])
    for decay in (None, 0.05):
        res = deform_to_sketch(arm, pose, cam, list(zip(front.tolist(), marks, strict=True)),
                               decay=decay)
        assert not res.converged                                   # residuals are not ~0
        np.testing.assert_allclose(
            res.residuals, np.linalg.norm(cam.project(res.vertices[front]) - marks, axis=1),
            atol=1e-9)
        assert res.residuals.max() > 0.1


@pytest.mark.parametrize("blend", ["linear", "dual_quaternion"])
def test_a_key_rides_rigidly_with_a_rigid_motion_of_the_whole_skeleton(mannequin, blend):
    """On the default (copied, fitted, refined) lattice: a deformation made at pose p,
    evaluated at q = (a rigid motion G of the whole skeleton) ∘ p, is G of the deformed mesh
    at p."""
    from vdanim.rotations import expmap_to_matrix, matrix_to_expmap

    ch = mannequin
    cam = CAMERAS["projective"]()
    p = mannequin_pose(ch)
    posed = ch.posed_vertices(p)
    idx = [800, 7000, 15000, 21000]
    res = deform_to_sketch(ch, p, cam, list(zip(idx, cam.project(posed[idx]) + [6.0, -4.0],
                                                strict=True)), decay=True, blend=blend)
    assert np.abs(res.vertices - posed).max() > 1e-3
    R = expmap_to_matrix([0.3, -1.1, 2.0])
    t = np.array([0.4, -0.2, 1.5])
    q = Pose(p.root @ R.T + t, p.rotations.copy())
    q.rotations[0] = matrix_to_expmap(R @ expmap_to_matrix(p.rotations[0]))
    G = np.eye(4)
    G[:3, :3], G[:3, 3] = R, t
    np.testing.assert_allclose(ch.skeleton.world_transforms(q),
                               G @ ch.skeleton.world_transforms(p), atol=1e-12)
    np.testing.assert_allclose(deformed_vertices(ch, q, res.key), res.vertices @ R.T + t,
                               atol=1e-12)


def test_a_mark_on_the_thigh_drags_the_knee_ball_but_not_the_other_leg(mannequin):
    """Algorithm 2 moves the copies of one limb together by default (copies="limbs"): the
    mannequin's knee ball, a separate shell inside the thigh's cells, follows a mark on the
    thigh just above the knee; the other leg does not. copies="apart" moves the thigh alone."""
    ch = mannequin
    sk = ch.skeleton
    dom = ch.skin_joints[np.arange(ch.n_vertices), np.argmax(ch.skin_weights, axis=1)]
    knee, hip = sk.rest_positions[sk.index("L_Knee")], sk.rest_positions[sk.index("L_Hip")]
    thigh = dom == sk.index("L_Hip")
    above = knee + 0.03 * (hip - knee) / np.linalg.norm(hip - knee)
    i = np.flatnonzero(thigh)[np.argmin(np.linalg.norm(ch.vertices[thigh] - above, axis=1))]
    near = np.linalg.norm(ch.vertices - ch.vertices[i], axis=1) < 0.12
    others = near & ~thigh
    right = np.isin(dom, [sk.index(n) for n in sk.names if n.startswith("R_")])
    cam = Camera.look_at([0.0, 0.9, 3.0], [0.0, 0.9, 0.0], focal_px=1200)
    pose = Pose.rest(sk)
    posed = ch.posed_vertices(pose)
    mark = cam.project(posed[i]) + [12.0, 0.0]                      # ~3 cm sideways
    moved = {}
    for copies in (None, "apart"):
        kw = {} if copies is None else {"copies": copies}
        res = deform_to_sketch(ch, pose, cam, [(i, mark)], **kw)
        assert res.converged
        moved[copies] = np.linalg.norm(res.vertices - posed, axis=1)
    assert moved[None][i] > 0.02
    assert moved[None][others].mean() > 0.01 and moved["apart"][others].max() == 0.0
    assert moved[None][right].max() == 0.0


def test_bad_arguments_are_clear_errors(arm):
    from vdanim.errors import DegenerateInputError

    cam = Camera.look_at([0.3, 0.0, 1.0], [0.3, 0.0, 0.0])
    pose = Pose.rest(arm.skeleton)
    mark = [(3, (320.0, 240.0))]
    for kw, match in [(dict(max_iterations=2.5), "max_iterations"),
                      (dict(max_iterations="a"), "max_iterations"),
                      (dict(tolerance=-1.0), "tolerance"),
                      (dict(tolerance=float("nan")), "tolerance"),
                      (dict(damping="a"), "damping"),
                      (dict(copies="merged"), "unknown copies"),
                      (dict(decay=0.0), "decay radius"),
                      (dict(decay=-0.1), "decay radius")]:
        with pytest.raises(InputError, match=match):
            deform_to_sketch(arm, pose, cam, mark, **kw)
    for bad_cam in (None, object(), np.eye(3, 4)):
        with pytest.raises(InputError, match="Camera"):
            deform_to_sketch(arm, pose, bad_cam, mark)
    with pytest.raises(InputError, match="NaN"):
        deform_to_sketch(arm, pose, cam, [(3, (np.nan, 2.0))])
    with pytest.raises(InputError, match="out of range"):
        deform_to_sketch(arm, pose, cam, [(10**6, (1.0, 2.0))])
    with pytest.raises(InputError, match="face must be an integer"):
        deform_to_sketch(arm, pose, cam, [((1.5, (1.0, 0.0, 0.0)), (1.0, 2.0))])
    behind = Camera.look_at([0.3, 0.0, -1.0], [0.3, 0.0, -2.0])      # looks away from the arm
    with pytest.raises(DegenerateInputError, match="behind the camera"):
        deform_to_sketch(arm, pose, behind, mark)
    from vdanim.skeleton import Skeleton

    other = Skeleton(["a", "b"], np.array([-1, 0]), np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(InputError, match="skeleton"):
        deform_to_sketch(arm, Pose.rest(other), cam, mark)
    with pytest.raises(InputError, match="KeyDeformation"):
        deformed_vertices(arm, pose, "key")
