"""View-dependent posing (Algorithm 1, vdanim.posing.algorithm1) on seeded ground truth: pose
the mannequin, project its joints with a known camera plus pixel noise, and pose from the
marks; explicit chains, pose_chain, tweak_joint, joint limits and input errors."""

from __future__ import annotations

import numpy as np
import pytest

from _scenes import CLOSE_LIMBS, CLOSE_RIGID, close_projective_scene
from _skeletons import humanoid
from vdanim.camera import Camera
from vdanim.errors import InputError
from vdanim.pose import Pose
from vdanim.posing import (
    chain_groups,
    pose_chain,
    pose_to_sketch,
    recover_camera_from_rigid_marks,
    tweak_joint,
)

from .helpers import (
    MARGIN_DEG,
    MARKS,
    MODELS,
    POSED,
    RIGID,
    SEEDS,
    SIGMA,
    cameras,
    depth_margin,
    ground_truth,
    mesh_points,
    pose_errors,
    seeded_sketch,
)


def alone_on_their_rays(ch, result) -> None:
    """Every chain solved alone lands its effector on its ray, unless the ray passes out of
    its reach (chains solved together under the chest share 3 dofs among 6 constraints)."""
    groups = chain_groups(ch, result.chains)
    alone = {result.chains[g[0]][-1] for g in groups if len(g) == 1}
    for n in alone - set(result.unreachable):
        assert result.residuals[n] < 0.02, (n, result.residuals[n])


@pytest.mark.parametrize("model", MODELS)
def test_pose_recovered_through_the_true_camera(mannequin, model):
    """Algorithm 1 on its own: marks of a seeded pose by a known camera (σ = 0.3 px), posed
    through that camera from rest. On every seed the marks are fitted within the noise (an
    effector whose ray noise puts out of reach, or whose chain root was, lands a few σ off),
    every joint is within a few mm of the truth across the line of sight, and in full 3D
    within 5 cm (2 cm on average) wherever its depth is not ambiguous (MARGIN_DEG) — most
    joints. (Bounds set from 400 seeds: max residual ≤ 7σ, rms ≤ 2.1σ, across ≤ 4 mm, 3D ≤
    3.6 cm, mean ≤ 1.1 cm.)"""
    sk = mannequin.skeleton
    cam = cameras()[model]
    checked = []
    for seed in SEEDS:
        truth, X, marks = seeded_sketch(mannequin, cam, POSED, 0.12, seed)
        result = pose_to_sketch(mannequin, cam, marks)
        alone_on_their_rays(mannequin, result)
        assert result.max_residual < 8 * SIGMA, (seed, result.residuals)
        assert result.rms < 2.5 * SIGMA, (seed, result.residuals)
        err3d, across = pose_errors(sk, cam, X, result.pose)
        assert across.max() < 0.006 and across.mean() < 0.002, (seed, across)
        clear = depth_margin(sk, X, cam, MARKS, POSED) >= MARGIN_DEG
        assert err3d[clear].max() < 0.05 and err3d[clear].mean() < 0.02, (seed, err3d, clear)
        checked.append(clear.mean())
    assert np.mean(checked) > 0.5  # the 3D check covers most joints


@pytest.mark.parametrize("model", MODELS)
def test_pose_through_the_rigid_marks_camera(mannequin, model):
    """Algorithm 1 alone through the camera of the rigid marks (what ``pose_to_sketch`` with
    that camera gives, every mark posed, the torso's too), on every seed. It explains the
    marks better than the true pose does through that camera; for the projective camera its
    bounds are that camera's (see test_mannequin_ground_truth): through it the true pose
    itself lands up to ~8 px off its marks, and the posed limbs, unable to reach rays it
    puts wrong, up to 8 px too over 200 seeds — fit_camera_and_pose refines the camera
    with the pose."""
    sk = mannequin.skeleton
    cam_true = cameras()[model]
    pts = mesh_points(mannequin)
    kw = {"scale": 400.0} if model == "orthographic" else {}
    idx = sk.indices(MARKS)
    for seed in SEEDS:
        truth, X, marks = seeded_sketch(mannequin, cam_true, POSED, 0.12, seed, pts)
        rc = recover_camera_from_rigid_marks(mannequin, marks, model=model,
                                             rigid=RIGID + list(pts), points=pts, **kw)
        assert rc.used == tuple(RIGID + list(pts)) and rc.used[0] == "Pelvis"
        assert rc.rms < 3 * SIGMA
        assert set(rc.residuals) == set(rc.used)

        result = pose_to_sketch(mannequin, rc.camera, {n: marks[n] for n in MARKS})
        assert set(result.residuals) == set(MARKS)
        alone_on_their_rays(mannequin, result)
        # the pose explains the marks better than the true pose does through this camera,
        # and no mark much worse than the true pose's worst
        m = np.array([marks[n] for n in MARKS])
        truth_res = np.linalg.norm(rc.camera.project(X[idx]) - m, axis=1)
        assert result.rms < np.sqrt(np.mean(truth_res**2)), seed
        assert result.max_residual < truth_res.max() + 2 * SIGMA, seed
        # seen through the true camera, the recovered joints sit on the true ones, up to the
        # recovered camera's own disagreement with the true one at those joints
        Xr = sk.joint_positions(result.pose)[idx]
        px = np.linalg.norm(cam_true.project(Xr) - cam_true.project(X[idx]), axis=1)
        cam_err = np.linalg.norm(rc.camera.project(X[idx]) - cam_true.project(X[idx]), axis=1)
        assert np.all(px < cam_err + 8 * SIGMA), (seed, px, cam_err)
        err3d, across = pose_errors(sk, cam_true, X, result.pose)
        clear = depth_margin(sk, X, cam_true, MARKS, POSED) >= MARGIN_DEG
        if model == "projective":
            assert across.max() < 0.04 and across.mean() < 0.008, (seed, across)
            assert err3d[clear].max() < 0.10 and err3d[clear].mean() < 0.025, (seed, err3d)
        else:
            assert result.rms < 2 * SIGMA, seed
            assert across.max() < 0.02 and across.mean() < 0.005, (seed, across)
            assert err3d[clear].max() < 0.05 and err3d[clear].mean() < 0.02, (seed, err3d)


@pytest.mark.parametrize("model", MODELS)
def test_larger_poses_across_the_line_of_sight(mannequin, model):
    """Limbs posed at σ = 0.3 rad per axis, far from rest, where bones often cross the image
    plane and the depth of their ends flips. Every chain solved alone lands on its ray when
    the ray is within reach, and across the line of sight every joint stays within a
    centimetre of the truth on every seed — for a projective camera, every joint below bones
    whose depth is not ambiguous: its rays diverge, so a joint below a flipped bone is off
    across the line of sight by the flip's depth error times the angle between the rays
    (a few cm for a 20° flip of a thigh seen from 3.4 m), and only that bound holds there."""
    sk = mannequin.skeleton
    cam = cameras()[model]
    for seed in SEEDS:
        _, X, marks = seeded_sketch(mannequin, cam, POSED, 0.3, seed)
        result = pose_to_sketch(mannequin, cam, marks)
        alone_on_their_rays(mannequin, result)
        _, across = pose_errors(sk, cam, X, result.pose)
        if model == "projective":
            clear = depth_margin(sk, X, cam, MARKS, POSED) >= MARGIN_DEG
            assert across[clear].max() < 0.01 and across.max() < 0.06, (seed, across, clear)
            assert across.mean() < 0.005, (seed, across)
        else:  # parallel rays: a depth error above a joint does not move it across them
            assert across.max() < 0.01 and across.mean() < 0.002, (seed, across)


@pytest.mark.parametrize("random_frames", [False, True])
def test_humanoid_exact_marks_pose_recovered(random_frames):
    """No noise, true camera, every joint but the hands marked and nearly all posed: the
    effectors land on their marks (median < 1e-3 px; the worst, up to ~1.4 px, are the three
    chest marks, made slightly inconsistent for the joint they share when a chain root above
    them took the other depth branch), and wherever depth is not ambiguous the pose is exact
    (< 0.1 mm; 100 seeds gave < 1e-6 m). A bare Skeleton is accepted."""
    sk = humanoid(random_frames=random_frames, seed=2)
    marks_names = [n for n in sk.names if n not in ("L_Hand", "R_Hand")]
    posed = [n for n in sk.names if n not in ("Pelvis", "L_Foot", "R_Foot", "Head", "L_Hand",
                                              "R_Hand", "L_Wrist", "R_Wrist")]
    cam = Camera.look_at(eye=(1.0, 1.8, 3.5), target=(0.0, 1.0, 0.0), focal_px=1500)
    idx = sk.indices(marks_names)
    checked = []
    for seed in SEEDS:
        truth, _ = ground_truth(sk, posed, 0.08, seed)
        X = sk.joint_positions(truth)
        marks = {n: cam.project(X[sk.index(n)]) for n in marks_names}
        result = pose_to_sketch(sk, cam, marks)
        assert result.max_residual < 2.0, (seed, result.residuals)
        assert np.median(list(result.residuals.values())) < 1e-3, seed
        clear = depth_margin(sk, X, cam, marks_names, posed) >= MARGIN_DEG
        err = np.abs(sk.joint_positions(result.pose)[idx] - X[idx]).max(axis=1)
        assert np.all(err[clear] < 1e-4), (seed, err, clear)
        checked.append(clear.mean())
    assert np.mean(checked) > 0.3


def test_simultaneous_mode(mannequin):
    """simultaneous=True: after the sequential solve, every chain in one stacked solve
    ([BMW87]) toward the rays' nearest points. On every seed it meets the same bounds as the
    sequential solve — the marks within the noise, no joint 6 cm off where depth is not
    ambiguous (from rest, the stacked solve put one there on 11 of 100 seeds) — and its
    largest residual is never worse, usually better (the misfit of effectors whose rays are
    out of reach spread over the chains above them; 100 seeds: max 3.4σ against 4.8σ)."""
    sk = mannequin.skeleton
    cam = cameras()["projective"]
    idx = sk.indices(MARKS)
    for seed in SEEDS:
        _, X, marks = seeded_sketch(mannequin, cam, POSED, 0.1, seed)
        clear = depth_margin(sk, X, cam, MARKS, POSED) >= MARGIN_DEG
        seq = pose_to_sketch(mannequin, cam, marks)
        sim = pose_to_sketch(mannequin, cam, marks, simultaneous=True)
        assert sim.chains == seq.chains
        assert sim.max_residual <= seq.max_residual + 1e-9, seed
        for res in (seq, sim):
            assert res.max_residual < 5 * SIGMA and res.rms < 2 * SIGMA, (seed, res.residuals)
            err = np.linalg.norm(sk.joint_positions(res.pose)[idx] - X[idx], axis=1)
            assert err[clear].max() < 0.05 and err[clear].mean() < 0.02, (seed, err, clear)


def test_paper_nearest_point_goals_agree_with_ray_goals():
    # goal="nearest" is Eq. 4 once per IK solve, re-chosen every round. Where a bone lies in
    # the image plane its ray grazes the sphere the effector can reach, and those rounds
    # converge slowly (the knee here); goal="ray" solves the same problem in one IK solve.
    sk = humanoid()
    names = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "L_Shoulder", "L_Elbow", "L_Wrist", "L_Knee",
             "L_Ankle"]
    truth, _ = ground_truth(sk, ["L_Shoulder", "L_Elbow", "L_Hip", "L_Knee"], 0.1, seed=5)
    cam = Camera.affine_look_at((0.3, 0.2, 1.0), (0.0, 1.0, 0.0), scale=500, model="affine")
    X = sk.joint_positions(truth)
    marks = {n: cam.project(X[sk.index(n)]) for n in names}
    near = pose_to_sketch(sk, cam, marks, goal="nearest", pixel_tol=0.05)
    ray = pose_to_sketch(sk, cam, marks, goal="ray")
    assert near.rounds > 10 * ray.rounds
    for n in ("L_Elbow", "L_Wrist", "L_Knee", "L_Ankle"):
        assert near.residuals[n] < 0.3
        assert ray.residuals[n] < 0.01
    np.testing.assert_allclose(sk.joint_positions(near.pose), sk.joint_positions(ray.pose),
                               atol=1e-2)


def test_posing_respects_joint_limits(mannequin):
    sk = mannequin.skeleton
    cam = cameras()["affine"]
    truth, _ = ground_truth(sk, ["L_Shoulder", "L_Elbow"], 0.3, seed=7)
    X = sk.joint_positions(truth)
    marks = {n: cam.project(X[sk.index(n)]) for n in ["Pelvis", "L_Elbow", "L_Wrist"]}
    limits = {"L_Elbow": {"max_angle": 0.05}, "L_Shoulder": {"lower": [-0.1, -0.1, -0.1],
                                                            "upper": [0.1, 0.1, 0.1]}}
    r = pose_to_sketch(mannequin, cam, marks, limits=limits)
    v = r.pose.rotations
    assert np.linalg.norm(v[sk.index("L_Elbow")]) <= 0.05 + 1e-12
    assert np.abs(v[sk.index("L_Shoulder")]).max() <= 0.1 + 1e-12
    free = pose_to_sketch(mannequin, cam, marks)
    assert free.residuals["L_Wrist"] < r.residuals["L_Wrist"]


def test_explicit_chains_and_pose_chain(mannequin):
    sk = mannequin.skeleton
    cam = cameras()["affine"]
    truth, _ = ground_truth(sk, ["L_Shoulder", "L_Elbow"], 0.15, seed=6)
    X = sk.joint_positions(truth)
    marks = {n: cam.project(X[sk.index(n)]) for n in ["Pelvis", "L_Elbow", "L_Wrist"]}
    r = pose_to_sketch(mannequin, cam, marks,
                       chains=[["L_Shoulder", "L_Elbow"], ["L_Elbow", "L_Wrist"]])
    assert r.chains == (("L_Shoulder", "L_Elbow"), ("L_Elbow", "L_Wrist"))
    assert r.residuals["L_Elbow"] < 0.02 and r.residuals["L_Wrist"] < 0.02
    # re-run one chain after moving its mark
    marks2 = dict(marks)
    towards = marks["L_Elbow"] - marks["L_Wrist"]
    marks2["L_Wrist"] = marks["L_Wrist"] + 0.1 * towards + 0.1 * towards[::-1] * [1, -1]
    again = pose_chain(mannequin, cam, marks2, ["L_Elbow", "L_Wrist"], pose=r.pose)
    assert again.residuals["L_Wrist"] < 0.02
    np.testing.assert_allclose(sk.joint_positions(again.pose)[sk.index("L_Elbow")],
                               sk.joint_positions(r.pose)[sk.index("L_Elbow")], atol=1e-12)


def test_tweak_joint(mannequin):
    sk = mannequin.skeleton
    pose = Pose.rest(sk)
    wrist = sk.index("L_Wrist")
    target = sk.rest_positions[wrist] + [-0.05, 0.1, 0.08]
    r = tweak_joint(mannequin, pose, "L_Wrist", target)
    assert r.converged
    np.testing.assert_allclose(sk.joint_positions(r.pose)[wrist], target, atol=1e-6)
    # by pixel, through a camera: the joint lands on the ray of that pixel
    cam = cameras()["projective"]
    w, e = cam.project(sk.rest_positions[[wrist, sk.index("L_Elbow")]])
    px = w + 0.2 * (e - w) + [0.0, -10.0]           # within the forearm's reach
    r2 = tweak_joint(mannequin, pose, "L_Wrist", px, camera=cam, chain=["L_Elbow", "L_Wrist"])
    assert r2.converged and r2.reachable[0]
    np.testing.assert_allclose(cam.project(sk.joint_positions(r2.pose)[wrist]), px, atol=0.01)
    with pytest.raises(InputError, match="needs camera"):
        tweak_joint(mannequin, pose, "L_Wrist", px)
    with pytest.raises(InputError, match="must end at the tweaked joint"):
        tweak_joint(mannequin, pose, "L_Wrist", target, chain=["L_Shoulder", "L_Elbow"])


def test_posing_errors(mannequin):
    cam = cameras()["affine"]
    marks = {"Pelvis": (1.0, 2.0), "L_Wrist": (3.0, 4.0)}
    with pytest.raises(InputError, match="do(es)? not have: 'Nose'"):
        pose_to_sketch(mannequin, cam, {"Nose": (1.0, 2.0)})
    with pytest.raises(InputError, match="unknown goal"):
        pose_to_sketch(mannequin, cam, marks, goal="closest")
    with pytest.raises(InputError, match="camera must be a vdanim.camera.Camera"):
        pose_to_sketch(mannequin, np.eye(3, 4), marks)
    with pytest.raises(InputError, match="has no mark"):
        pose_to_sketch(mannequin, cam, marks, chains=[["L_Shoulder", "L_Elbow"]])
    with pytest.raises(InputError, match="is not the parent of"):
        pose_to_sketch(mannequin, cam, marks, chains=[["L_Shoulder", "L_Wrist"]])
    with pytest.raises(InputError, match="no marks"):
        pose_to_sketch(mannequin, cam, {})
    with pytest.raises(InputError, match="NaN"):
        pose_to_sketch(mannequin, cam, {"Pelvis": (np.nan, 1.0)})
    with pytest.raises(InputError, match="character .*or a Skeleton"):
        pose_to_sketch(object(), cam, marks)


@pytest.mark.parametrize("kw, match", [
    ({"pixel_tol": -1.0}, "pixel_tol must be positive"),
    ({"pixel_tol": np.nan}, "pixel_tol must be finite"),
    ({"max_rounds": 0}, "max_rounds must be ≥ 1"),
    ({"max_passes": 0}, "max_passes must be ≥ 1"),
    ({"max_segments": "3"}, "max_segments must be an integer"),
    ({"simultaneous": "yes"}, "simultaneous must be True or False"),
    ({"ik_options": {"tolerance": 1e-3}}, r"unknown IK option\(s\) \['tolerance'\]"),
    ({"ik_options": {"limits": None}}, r"unknown IK option\(s\) \['limits'\]"),
    ({"limits": [1, 2]}, "limits must be a JointLimits"),
    ({"chains": []}, r"chains=\[\] poses nothing"),
    ({"chains": "L_Wrist"}, "chains must be a list of chains"),
    ({"pose": np.zeros((54, 3))}, "pose must be a vdanim.pose.Pose"),
])
def test_posing_rejects_bad_options(mannequin, kw, match):
    cam = cameras()["affine"]
    sk = mannequin.skeleton
    marks = {n: cam.project(sk.rest_positions[sk.index(n)]) + 3.0
             for n in ["Pelvis", "L_Elbow", "L_Wrist"]}
    with pytest.raises(InputError, match=match):
        pose_to_sketch(mannequin, cam, marks, **kw)


def test_tweak_joint_rejects_bad_input(mannequin):
    sk = mannequin.skeleton
    pose = Pose.rest(sk)
    with pytest.raises(InputError, match="target must be a 3D point"):
        tweak_joint(mannequin, pose, "L_Wrist", "up")
    with pytest.raises(InputError, match="pose must be a vdanim.pose.Pose"):
        tweak_joint(mannequin, None, "L_Wrist", [0.0, 1.0, 0.0])
    with pytest.raises(InputError, match=r"unknown IK option\(s\) \['tolerance'\]"):
        tweak_joint(mannequin, pose, "L_Wrist", [0.6, 1.4, 0.0], tolerance=1e-3)


@pytest.mark.parametrize("seed", range(6))
def test_rigid_marks_stop_the_chains_and_never_move(mannequin, seed):
    """With ``rigid=`` the decomposition treats the camera's marks as marked joints: the
    arms' chains stop at the collars instead of turning the spine, so the torso stays exactly
    where the camera fit put it (without it the spine turns and the torso leaves its marks by
    up to tens of pixels). Limb marks an unreachable ray leaves off are the camera's
    focal-length/distance ambiguity, which fit_camera_and_pose addresses."""
    sk = mannequin.skeleton
    scene = close_projective_scene(sk, seed)
    rigid, limbs, x, sigma, marks = CLOSE_RIGID, CLOSE_LIMBS, scene.x, scene.sigma, scene.marks
    cam0 = recover_camera_from_rigid_marks(mannequin, {n: marks[n] for n in rigid},
                                           rigid=rigid).camera
    res = pose_to_sketch(mannequin, cam0, {n: marks[n] for n in limbs}, rigid=rigid)
    moved = sk.joint_positions(res.pose)[sk.indices(rigid)] - sk.rest_positions[sk.indices(rigid)]
    assert np.abs(moved).max() < 1e-12                      # rigid joints stay at rest
    assert all("Spine3" not in c[:-1] for c in res.chains)  # no chain turns the spine
    fit = recover_camera_from_rigid_marks(mannequin, {n: marks[n] for n in rigid},
                                          rigid=rigid).camera.fit
    torso = np.linalg.norm(cam0.project(sk.joint_positions(res.pose)[sk.indices(rigid)])
                           - x[: len(rigid)], axis=1)
    np.testing.assert_allclose(torso, fit.residuals, atol=1e-9)   # the camera fit's own
    assert np.sqrt(np.mean(torso**2)) < 2 * sigma
    free = pose_to_sketch(mannequin, cam0, {n: marks[n] for n in limbs})
    if any("Spine3" in c[:-1] for c in free.chains):   # the unconstrained plan turns the spine
        loose = np.linalg.norm(cam0.project(sk.joint_positions(free.pose)[
            sk.indices(rigid)]) - x[: len(rigid)], axis=1)
        assert loose.max() > torso.max()
    with pytest.raises(InputError, match="rigid must be a list"):
        pose_to_sketch(mannequin, cam0, {n: marks[n] for n in limbs}, rigid="Pelvis")


@pytest.mark.parametrize("model", MODELS)
def test_one_bone_chains_in_closed_form_pose_as_the_iterations_do(mannequin, model):
    """Every joint marked, so every chain is one bone: pose_to_sketch poses them in one
    closed-form pass (vdanim.ik.point_bone, the world frames carried from chain to chain).
    The same sketches posed through the iterations (an inactive joint limit keeps every
    chain on the damped least squares path) give the same marked joints, to the IK's
    tolerance, also where a ray passes out of reach (the twist about a bone, which no mark
    sees, is the least rotation's here, the iterations' path there)."""
    sk = mannequin.skeleton
    cam = cameras()[model]
    wide = {n: {"max_angle": 3.14} for n in POSED}
    # the limbs' chains as the joint fit poses them: parent first, one bone each
    limbs = [[a, b] for side in "LR" for a, b in (("Hip", "Knee"), ("Knee", "Ankle"),
                                                  ("Ankle", "Foot"), ("Shoulder", "Elbow"),
                                                  ("Elbow", "Wrist"))
             for a, b in [(f"{side}_{a}", f"{side}_{b}")]]
    for seed in SEEDS[:6]:
        _, _, marks = seeded_sketch(mannequin, cam, POSED, 0.3, seed)
        fast = pose_to_sketch(mannequin, cam, marks, chains=limbs)
        slow = pose_to_sketch(mannequin, cam, marks, chains=limbs, limits=wide)
        assert fast.iterations <= len(fast.chains) < slow.iterations
        # the marked joints to 10 µm: toward an unreachable ray the iterations stop when the
        # error stops decreasing, a few µm short; the twist about a bone (the hands'
        # fingers) is free
        idx = sk.indices(MARKS)
        np.testing.assert_allclose(sk.joint_positions(fast.pose)[idx],
                                   sk.joint_positions(slow.pose)[idx], atol=1e-5)
        assert fast.unreachable == slow.unreachable
        for n, r in fast.residuals.items():
            assert r == pytest.approx(slow.residuals[n], abs=1e-3), (seed, n)
