"""View-dependent posing (Algorithm 1) and the camera from rigid marks, on seeded ground
truth: pose the mannequin, project its joints with a known camera plus pixel noise, recover
the camera from the rigid marks and the pose from all the marks."""

from __future__ import annotations

import numpy as np
import pytest

from _scenes import CLOSE_LIMBS, CLOSE_RIGID, close_projective_scene
from _skeletons import humanoid
from vdanim.camera import DOF, Camera
from vdanim.character import load_character
from vdanim.errors import DegenerateInputError, InputError
from vdanim.pose import Pose
from vdanim.posing import (
    chain_groups,
    decompose_chains,
    fit_camera_and_pose,
    pose_chain,
    pose_to_sketch,
    recover_camera_from_rigid_marks,
    tweak_joint,
)

MARKS = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "Spine3", "Neck", "Head", "L_Collar",
         "R_Collar", "L_Shoulder", "R_Shoulder", "L_Elbow", "R_Elbow", "L_Wrist", "R_Wrist",
         "L_Knee", "R_Knee", "L_Ankle", "R_Ankle", "L_Foot", "R_Foot"]
# the torso is left at rest in the ground truth, so these marks are rigid
RIGID = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "Spine3", "Neck", "Head", "L_Collar", "R_Collar",
         "L_Shoulder", "R_Shoulder"]
POSED = ["L_Hip", "R_Hip", "L_Knee", "R_Knee", "L_Ankle", "R_Ankle", "L_Shoulder", "R_Shoulder",
         "L_Elbow", "R_Elbow"]
SIGMA = 0.3  # pixel noise per coordinate
POSED_MARKS = [n for n in MARKS if n not in RIGID]  # the limb marks


@pytest.fixture(scope="module")
def mannequin():
    return load_character("mannequin")


def _cameras():
    target = (0.0, 1.0, 0.0)
    return {
        "projective": Camera.look_at(eye=(1.5, 1.6, 3.0), target=target, focal_px=1200),
        "affine": Camera.affine_look_at((0.4, 0.3, 1.0), target, scale=400, model="affine"),
        "weak_perspective": Camera.affine_look_at((-0.6, 0.2, 1.0), target, scale=400,
                                                  model="weak_perspective"),
        "orthographic": Camera.affine_look_at((0.3, -0.1, 1.0), target, scale=400,
                                              model="orthographic"),
    }


def _mesh_points(ch) -> dict[str, np.ndarray]:
    """Rigid mesh points off the joints' near-plane: the front and back of the chest, the face."""
    V = ch.vertices
    torso = np.flatnonzero((V[:, 1] > 1.0) & (V[:, 1] < 1.45) & (np.abs(V[:, 0]) < 0.12))
    head = np.flatnonzero(V[:, 1] > 1.5)
    return {"chest": V[torso[np.argmax(V[torso, 2])]], "back": V[torso[np.argmin(V[torso, 2])]],
            "face": V[head[np.argmax(V[head, 2])]]}


def _ground_truth(sk, posed, scale, seed):
    rng = np.random.default_rng(seed)
    truth = Pose.rest(sk)
    truth.rotations[sk.indices(posed)] = rng.normal(scale=scale, size=(len(posed), 3))
    return truth, rng


# -- ground truth ----------------------------------------------------------------------------
# Every seed of SEEDS is used; none is picked. A bone seen side-on (nearly in the image plane)
# projects the same whether it leans toward or away from the camera: the depth of its far end
# is genuinely ambiguous, and posing from the rest pose (a T-pose) finds the branch on the rest
# pose's side. _depth_margin says, per marked joint, how far every posed bone above it is from
# that ambiguity; the full-3D checks apply to the joints where it is at least MARGIN_DEG. (At
# 10° a 0.27 m upper arm projects 4 mm shorter than its length, a few σ of pixel noise; at 5°
# only 1 mm, and noise can then make its ray unreachable and flip it.)
SEEDS = range(16)
MARGIN_DEG = 10.0
MODELS = ["projective", "affine", "weak_perspective", "orthographic"]


def _depth_margin(sk, X_true, cam, joints, posed) -> np.ndarray:
    """(len(joints),) degrees: for each joint, the smallest over the posed bones between it
    and the rigid torso of the angle by which the bone leans out of the image plane (the plane
    across the line of sight at the bone's far end) — the smaller of that angle in the true
    pose and in the rest pose, negative when the two lean opposite ways (one toward the
    camera, one away). 90 for a joint no posed bone moves."""
    posed = set(sk.indices(posed).tolist())
    R = sk.rest_positions
    out = np.full(len(joints), 90.0)
    for k, name in enumerate(joints):
        j = sk.index(name)
        while sk.parents[j] >= 0:
            a = int(sk.parents[j])
            if a in posed:
                _, f = cam.ray(cam.project(X_true[j])[None])
                bt = (X_true[j] - X_true[a]) / np.linalg.norm(X_true[j] - X_true[a])
                br = (R[j] - R[a]) / np.linalg.norm(R[j] - R[a])
                st, sr = float(bt @ f[0]), float(br @ f[0])
                m = np.degrees(np.arcsin(min(abs(st), abs(sr))))
                out[k] = min(out[k], m if st * sr > 0 else -m)
            j = a
    return out


def _sketch(ch, cam, posed, pose_scale, seed, points=None):
    """A seeded ground truth: the pose (posed joints ~ N(0, pose_scale) rad per axis), its
    joints (J, 3), and marks of MARKS (and of ``points``) by ``cam`` with σ = SIGMA px noise."""
    sk = ch.skeleton
    truth, rng = _ground_truth(sk, posed, pose_scale, seed)
    X = sk.joint_positions(truth)
    marks = {n: cam.project(X[sk.index(n)]) + rng.normal(scale=SIGMA, size=2) for n in MARKS}
    marks.update({k: cam.project(p) + rng.normal(scale=SIGMA, size=2)
                  for k, p in (points or {}).items()})
    return truth, X, marks


def _errors(sk, cam_true, X_true, pose):
    """(3D error, error across the true line of sight) (len(MARKS),) metres, per mark."""
    idx = sk.indices(MARKS)
    Xr = sk.joint_positions(pose)[idx]
    _, f = cam_true.ray(cam_true.project(X_true[idx]))
    d = Xr - X_true[idx]
    across = np.linalg.norm(d - np.sum(d * f, axis=1, keepdims=True) * f, axis=1)
    return np.linalg.norm(d, axis=1), across


def _alone_on_their_rays(ch, result) -> None:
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
    cam = _cameras()[model]
    checked = []
    for seed in SEEDS:
        truth, X, marks = _sketch(mannequin, cam, POSED, 0.12, seed)
        result = pose_to_sketch(mannequin, cam, marks)
        _alone_on_their_rays(mannequin, result)
        assert result.max_residual < 8 * SIGMA, (seed, result.residuals)
        assert result.rms < 2.5 * SIGMA, (seed, result.residuals)
        err3d, across = _errors(sk, cam, X, result.pose)
        assert across.max() < 0.006 and across.mean() < 0.002, (seed, across)
        clear = _depth_margin(sk, X, cam, MARKS, POSED) >= MARGIN_DEG
        assert err3d[clear].max() < 0.05 and err3d[clear].mean() < 0.02, (seed, err3d, clear)
        checked.append(clear.mean())
    assert np.mean(checked) > 0.5  # the 3D check covers most joints


# The joint fit on seeded ground truth. GT_SEEDS are all used; none is picked.
GT_SEEDS = range(40)


def _ml_rms(model: str, n_marks: int, n_chains: int) -> float:
    """Expected RMS residual per mark, pixels, of the maximum-likelihood fit of the camera
    and the pose: HZ Result 5.2, σ·√(1 − d/2n) per coordinate (√2 that per mark), d the
    parameters the marks actually determine — the camera's DOF plus 2 per one-bone chain
    (its effector moves on a sphere; the twist about the bone moves no mark)."""
    return float(np.sqrt(2) * SIGMA * np.sqrt(1 - (DOF[model] + 2 * n_chains) / (2 * n_marks)))


@pytest.mark.parametrize("model", MODELS)
def test_mannequin_ground_truth(mannequin, model):
    """The whole of §4 by fit_camera_and_pose: the camera from the rigid marks (11 torso
    joints and 3 mesh points), Algorithm 1 through it for the 10 limb marks, the camera and
    the pose refined together — on every seed of GT_SEEDS, for the four camera models.

    Residuals: the fit has d = DOF + 20 parameters (10 one-bone chains) for 2n = 48
    coordinates, so an ML fit leaves σ·√(1 − d/2n) per coordinate (HZ Result 5.2): 0.25 px
    per mark for the projective camera (d = 31), 0.29 px orthographic (d = 25). The pooled
    RMS over the seeds must be that within 10 % (40 seeds × ~20 residual degrees of freedom:
    its own spread is ~2.5 %), every seed's RMS ≤ 2σ, every mark ≤ 5σ (200 seeds: ≤ 1.4σ
    and ≤ 4.3σ). The rigid-marks camera alone fails this for the projective model (round
    0's RMS up to 2.3σ here; marks up to 27σ off over 200 seeds, limbs unable to reach rays
    that the camera puts a few pixels wrong).

    Pose: across the true line of sight every joint within 3 cm (projective) or 1 cm (the
    affine models; their rays are parallel, so a depth error above a joint does not move it
    across them); in 3D, where depth is not ambiguous (MARGIN_DEG), within 8 cm (projective)
    or 3 cm, and within 2 cm / 1 cm on average per seed. (200 seeds: projective across
    ≤ 2.5 cm, 3D ≤ 7.2 cm; the others ≤ 0.8 cm and ≤ 2.5 cm.) The projective 3D bound is the
    camera's, not the posing's: the 11-dof camera of a shallow torso keeps its focal length
    ill-determined (f = 915–1617 px for the true 1200 over 200 seeds; a limb that reaches its
    ray says nothing about it), and its rays are off the true ones by up to ~1.5 cm at the
    hands and feet, which a bone leaning 10–15° out of the image plane turns into several
    times that in depth (cot 12° ≈ 4.7). Through the true camera posing alone is within
    3.6 cm (test_pose_recovered_through_the_true_camera).
    """
    sk = mannequin.skeleton
    cam_true = _cameras()[model]
    pts = _mesh_points(mannequin)
    kw = {"scale": 400.0} if model == "orthographic" else {}
    names = MARKS + list(pts)
    squares, round0 = [], []
    for seed in GT_SEEDS:
        _, X, marks = _sketch(mannequin, cam_true, POSED, 0.12, seed, pts)
        res = fit_camera_and_pose(mannequin, marks, model, RIGID + list(pts), points=pts,
                                  camera_options=kw)
        assert res.rigid == tuple(RIGID + list(pts)) and res.rigid_camera.used == res.rigid
        assert set(res.residuals) == set(names) and not res.rejected
        assert set(res.posed) == set(MARKS) - set(RIGID)
        assert len(res.chains) == 10 and all(len(c) == 2 for c in res.chains)
        assert res.camera.model == model
        if model == "orthographic":  # the scale stays fixed
            assert res.camera.decompose()[0][0, 0] == pytest.approx(400.0, rel=1e-9)
        # the reported residuals are the camera's and the pose's
        Xr = sk.joint_positions(res.pose)
        P3 = np.array([Xr[sk.index(n)] if n in MARKS else pts[n] for n in names])
        r = np.linalg.norm(res.camera.project(P3) - np.array([marks[n] for n in names]), axis=1)
        np.testing.assert_allclose(r, [res.residuals[n] for n in names], atol=1e-9)
        assert res.rms <= res.history[0] + 1e-12 and res.rms == pytest.approx(min(res.history))
        assert res.rms <= 2 * SIGMA and res.max_residual <= 5 * SIGMA, (seed, res.residuals)
        squares.append(res.rms ** 2)
        round0.append(res.history[0])
        err3d, across = _errors(sk, cam_true, X, res.pose)
        clear = _depth_margin(sk, X, cam_true, MARKS, POSED) >= MARGIN_DEG
        if model == "projective":
            assert across.max() < 0.03 and across.mean() < 0.008, (seed, across)
            assert err3d[clear].max() < 0.08 and err3d[clear].mean() < 0.02, (seed, err3d)
        else:
            assert across.max() < 0.01 and across.mean() < 0.002, (seed, across)
            assert err3d[clear].max() < 0.03 and err3d[clear].mean() < 0.01, (seed, err3d)
    expected = _ml_rms(model, len(names), 10)
    assert np.sqrt(np.mean(squares)) == pytest.approx(expected, rel=0.10)
    if model == "projective":
        assert max(round0) > 2 * SIGMA  # what the joint refinement is for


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
    cam_true = _cameras()[model]
    pts = _mesh_points(mannequin)
    kw = {"scale": 400.0} if model == "orthographic" else {}
    idx = sk.indices(MARKS)
    for seed in SEEDS:
        truth, X, marks = _sketch(mannequin, cam_true, POSED, 0.12, seed, pts)
        rc = recover_camera_from_rigid_marks(mannequin, marks, model=model,
                                             rigid=RIGID + list(pts), points=pts, **kw)
        assert rc.used == tuple(RIGID + list(pts)) and rc.used[0] == "Pelvis"
        assert rc.rms < 3 * SIGMA
        assert set(rc.residuals) == set(rc.used)

        result = pose_to_sketch(mannequin, rc.camera, {n: marks[n] for n in MARKS})
        assert set(result.residuals) == set(MARKS)
        _alone_on_their_rays(mannequin, result)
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
        err3d, across = _errors(sk, cam_true, X, result.pose)
        clear = _depth_margin(sk, X, cam_true, MARKS, POSED) >= MARGIN_DEG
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
    cam = _cameras()[model]
    for seed in SEEDS:
        _, X, marks = _sketch(mannequin, cam, POSED, 0.3, seed)
        result = pose_to_sketch(mannequin, cam, marks)
        _alone_on_their_rays(mannequin, result)
        _, across = _errors(sk, cam, X, result.pose)
        if model == "projective":
            clear = _depth_margin(sk, X, cam, MARKS, POSED) >= MARGIN_DEG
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
        truth, _ = _ground_truth(sk, posed, 0.08, seed)
        X = sk.joint_positions(truth)
        marks = {n: cam.project(X[sk.index(n)]) for n in marks_names}
        result = pose_to_sketch(sk, cam, marks)
        assert result.max_residual < 2.0, (seed, result.residuals)
        assert np.median(list(result.residuals.values())) < 1e-3, seed
        clear = _depth_margin(sk, X, cam, marks_names, posed) >= MARGIN_DEG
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
    cam = _cameras()["projective"]
    idx = sk.indices(MARKS)
    for seed in SEEDS:
        _, X, marks = _sketch(mannequin, cam, POSED, 0.1, seed)
        clear = _depth_margin(sk, X, cam, MARKS, POSED) >= MARGIN_DEG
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
    truth, _ = _ground_truth(sk, ["L_Shoulder", "L_Elbow", "L_Hip", "L_Knee"], 0.1, seed=5)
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
    cam = _cameras()["affine"]
    truth, _ = _ground_truth(sk, ["L_Shoulder", "L_Elbow"], 0.3, seed=7)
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


# -- the joint fit: convergence, options -----------------------------------------------------

def _start_cameras():
    """Cameras a little off _cameras(): a few pixels at the marks."""
    return {
        "projective": Camera.look_at(eye=(1.45, 1.65, 3.1), target=(0.02, 1.0, 0.0),
                                     focal_px=1150),
        "affine": Camera.affine_look_at((0.42, 0.28, 1.0), (0.0, 1.01, 0.0), scale=390,
                                        model="affine"),
        "weak_perspective": Camera.affine_look_at((-0.58, 0.22, 1.0), (0.0, 1.01, 0.0),
                                                  scale=390, model="weak_perspective"),
        "orthographic": Camera.affine_look_at((0.32, -0.08, 1.0), (0.01, 1.0, 0.0), scale=400,
                                              model="orthographic"),
    }


@pytest.mark.parametrize("model", MODELS)
def test_joint_fit_from_a_wrong_camera_with_exact_marks(mannequin, model):
    """Exact marks, a starting camera a few pixels off (camera=): the refinement converges
    to the true camera (to 1e-9 relative) and every mark to < 1e-6 px, and, the pose being
    re-posed by Algorithm 1 through the refined camera, the true pose wherever depth is not
    ambiguous (< 1e-6 m; posed through the wrong camera alone, several limbs took the other
    depth branch, 0.1–0.5 m off)."""
    sk = mannequin.skeleton
    cam = _cameras()[model]
    pts = _mesh_points(mannequin)
    idx = sk.indices(MARKS)
    for seed in range(4):
        truth, _ = _ground_truth(sk, POSED, 0.12, seed)
        X = sk.joint_positions(truth)
        marks = {n: cam.project(X[sk.index(n)]) for n in MARKS}
        marks.update({k: cam.project(p) for k, p in pts.items()})
        res = fit_camera_and_pose(mannequin, marks, rigid=RIGID + list(pts), points=pts,
                                  camera=_start_cameras()[model], max_iterations=100)
        assert res.rigid_camera is None and res.stage == "joint"
        assert res.history[0] > 2.0 and res.max_residual < 1e-6, (seed, res.history)
        P, Q = res.camera.P, cam.P
        np.testing.assert_allclose(P / np.linalg.norm(P), Q / np.linalg.norm(Q), atol=1e-9)
        assert res.camera.fit.rms < 1e-6 and res.camera.fit.initial_rms > 2.0
        clear = _depth_margin(sk, X, cam, MARKS, POSED) >= MARGIN_DEG
        err = np.linalg.norm(sk.joint_positions(res.pose)[idx] - X[idx], axis=1)
        assert err[clear].max() < 1e-6, (seed, err, clear)


@pytest.mark.parametrize("model", MODELS)
def test_joint_problem_jacobian(mannequin, model):
    """The refinement's analytic Jacobian (camera parameters and exp-maps together, in
    normalised coordinates) against central finite differences of its own steps."""
    from vdanim.posing.joint_problem import JointProblem

    sk = mannequin.skeleton
    pts = _mesh_points(mannequin)
    _, _, marks = _sketch(mannequin, _cameras()[model], POSED, 0.3, 1, pts)
    names = MARKS + list(pts)
    dofs = sk.indices(["Spine1", "L_Hip", "L_Knee", "L_Shoulder", "R_Elbow"])
    pose = Pose.rest(sk)
    pose.rotations[dofs] = np.random.default_rng(0).normal(scale=0.5, size=(len(dofs), 3))
    problem = JointProblem(
        sk, tuple(names), np.array([marks[n] for n in names]),
        np.array([n in MARKS for n in names]), sk.indices(MARKS), np.array(list(pts.values())),
        dofs)
    lsq = problem.least_squares(_start_cameras()[model], pose)
    fun, step, state = lsq.fun, lsq.step, lsq.start
    _, J = fun(state)
    assert J.shape == (2 * len(names), DOF[model] + (model == "projective") + 3 * len(dofs))
    h = 1e-6
    for i in range(J.shape[1]):
        e = np.zeros(J.shape[1])
        e[i] = h
        fd = (fun(step(state, e))[0] - fun(step(state, -e))[0]) / (2 * h)
        np.testing.assert_allclose(J[:, i], fd, atol=1e-8)


def test_joint_fit_options(mannequin):
    sk = mannequin.skeleton
    cam = _cameras()["projective"]
    pts = _mesh_points(mannequin)
    _, X, marks = _sketch(mannequin, cam, POSED, 0.12, 9, pts)  # a seed round 0 leaves > 5σ
    rigid = RIGID + list(pts)
    # refine=False is round 0: the rigid-marks camera and Algorithm 1 through it
    r0 = fit_camera_and_pose(mannequin, marks, rigid=rigid, points=pts, refine=False)
    alone = pose_to_sketch(mannequin, r0.rigid_camera.camera,
                           {n: marks[n] for n in MARKS}, chains=r0.chains)
    assert r0.stage == "rigid" and r0.iterations == 0 and r0.camera is r0.rigid_camera.camera
    assert r0.camera_marks == tuple(rigid) and len(r0.history) == 1
    np.testing.assert_allclose(sk.joint_positions(r0.pose), sk.joint_positions(alone.pose))
    assert r0.max_residual > 5 * SIGMA
    full = fit_camera_and_pose(mannequin, marks, rigid=rigid, points=pts)
    assert full.stage == "joint" and full.camera_marks == tuple(rigid) + full.posed
    assert full.max_residual < 5 * SIGMA and full.rms < r0.rms / 2
    assert full.camera.fit.initial_rms == pytest.approx(r0.rms)
    assert full.history[0] == pytest.approx(r0.rms) and len(full.history) in (2, 4)
    # rounds=0: one refinement, no re-posing
    once = fit_camera_and_pose(mannequin, marks, rigid=rigid, points=pts, rounds=0)
    assert once.rounds == 0 and len(once.history) == 2 and once.rms <= r0.rms
    # joint limits hold in the refinement too
    lim = {"L_Elbow": {"max_angle": 0.02}, "R_Knee": {"lower": [-0.05] * 3,
                                                       "upper": [0.05] * 3}}
    lr = fit_camera_and_pose(mannequin, marks, rigid=rigid, points=pts,
                             pose_options={"limits": lim})
    from vdanim.ik import JointLimits

    assert JointLimits.from_dict(sk, lim).violation(lr.pose.rotations) <= 1e-12
    # a robust first fit rejects a mis-clicked rigid mark; the fit goes on without it
    bad = dict(marks, Head=marks["Head"] + [25.0, -15.0])
    rb = fit_camera_and_pose(mannequin, bad, rigid=rigid, points=pts,
                             camera_options={"robust": True})
    assert rb.rejected == ("Head",) and "Head" not in rb.camera_marks
    assert rb.residuals["Head"] > 20 and rb.max_residual < 5 * SIGMA
    # explicit chains: the marks they move are posed; the limb marks they leave out are
    # reported but left out of the fits (at rest they would pull the camera off)
    ex = fit_camera_and_pose(mannequin, marks, rigid=rigid, points=pts,
                             chains=[["L_Shoulder", "L_Elbow", "L_Wrist"]])
    assert ex.posed == ("L_Elbow", "L_Wrist") and set(ex.unused) == set(POSED_MARKS) - {
        "L_Elbow", "L_Wrist"}
    assert set(ex.residuals) == set(rigid) | set(POSED_MARKS)
    assert ex.max_residual < 5 * SIGMA and max(ex.residuals[n] for n in ex.unused) > 10
    assert ex.camera_marks == tuple(rigid) + ex.posed
    # the default rigid marks: the root and the joints no chain moves (every other posed)
    rd = fit_camera_and_pose(mannequin, {n: marks[n] for n in MARKS}, model="affine")
    assert rd.rigid == ("Pelvis", "L_Hip", "R_Hip", "Spine1")
    assert set(rd.posed) == set(MARKS) - set(rd.rigid) and rd.rms < 2 * SIGMA


def test_joint_fit_rejects_bad_input(mannequin):
    cam = _cameras()["affine"]
    sk = mannequin.skeleton
    marks = {n: cam.project(sk.rest_positions[sk.index(n)]) for n in MARKS}
    for kw, match in [
        ({"rounds": -1}, "rounds must be ≥ 0"),
        ({"max_iterations": 0}, "max_iterations must be ≥ 1"),
        ({"refine": "yes"}, "refine must be True or False"),
        ({"camera_options": {"robustly": True}}, r"unknown camera option\(s\) \['robustly'\]"),
        ({"pose_options": {"chains": []}}, r"unknown posing option\(s\) \['chains'\]"),
        ({"pose_options": [1]}, "pose_options must be a dict"),
        ({"model": "affin"}, "unknown camera model 'affin'"),
        ({"camera": cam, "model": "projective"}, "the starting camera is 'affine'"),
        ({"camera": np.eye(3, 4)}, "camera must be a vdanim.camera.Camera"),
        ({"points": [1, 2]}, "points must be a dict"),
    ]:
        with pytest.raises(InputError, match=match):
            fit_camera_and_pose(mannequin, marks, **kw)
    with pytest.raises(InputError, match="marks must be a dict"):
        fit_camera_and_pose(mannequin, [(1.0, 2.0)])
    with pytest.raises(DegenerateInputError, match="only 4 rigid mark"):
        fit_camera_and_pose(mannequin, marks)  # projective from the default 4 rigid marks


# -- decomposition ---------------------------------------------------------------------------

def test_decomposition_of_the_mannequin(mannequin):
    plan = decompose_chains(mannequin, MARKS)
    assert plan.fixed == ("L_Hip", "R_Hip", "Spine1")  # rigid with the root
    assert plan.chains == (
        ("L_Hip", "L_Knee"), ("R_Hip", "R_Knee"), ("Spine1", "Spine2", "Spine3"),
        ("L_Knee", "L_Ankle"), ("R_Knee", "R_Ankle"), ("L_Ankle", "L_Foot"),
        ("R_Ankle", "R_Foot"), ("Spine3", "Neck"), ("Spine3", "L_Collar"),
        ("Spine3", "R_Collar"), ("Neck", "Head"), ("L_Collar", "L_Shoulder"),
        ("R_Collar", "R_Shoulder"), ("L_Shoulder", "L_Elbow"), ("R_Shoulder", "R_Elbow"),
        ("L_Elbow", "L_Wrist"), ("R_Elbow", "R_Wrist"))
    groups = chain_groups(mannequin, plan.chains)
    # the three chains under the chest share Spine3 and are solved together
    assert [7, 8, 9] in groups
    assert sum(len(g) for g in groups) == len(plan.chains)


def test_decomposition_rules(mannequin):
    # sparse marks: chains grow to max_segments, stop at marked joints and below the root
    plan = decompose_chains(mannequin, ["Pelvis", "L_Wrist", "Head", "L_Foot"])
    assert ("L_Collar", "L_Shoulder", "L_Elbow", "L_Wrist") in plan.chains
    assert ("Spine2", "Spine3", "Neck", "Head") in plan.chains
    assert ("L_Knee", "L_Ankle", "L_Foot") not in plan.chains
    assert ("L_Hip", "L_Knee", "L_Ankle", "L_Foot") in plan.chains
    plan2 = decompose_chains(mannequin, ["Pelvis", "L_Wrist"], max_segments=1)
    assert plan2.chains == (("L_Elbow", "L_Wrist"),)
    # a chain alone in the skeleton may turn the root
    plan3 = decompose_chains(mannequin, ["Spine1"])
    assert plan3.chains == (("Pelvis", "Spine1"),)
    # order: chain roots from the root outward
    sk = mannequin.skeleton
    full = decompose_chains(mannequin, MARKS)
    from vdanim.kinematics import depths

    root_depths = [depths(sk.parents)[sk.index(c[0])] for c in full.chains]
    assert root_depths == sorted(root_depths)
    with pytest.raises(InputError, match="max_segments"):
        decompose_chains(mannequin, MARKS, max_segments=0)


# -- explicit chains, re-running a chain, tweaking -------------------------------------------

def test_explicit_chains_and_pose_chain(mannequin):
    sk = mannequin.skeleton
    cam = _cameras()["affine"]
    truth, _ = _ground_truth(sk, ["L_Shoulder", "L_Elbow"], 0.15, seed=6)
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
    cam = _cameras()["projective"]
    w, e = cam.project(sk.rest_positions[[wrist, sk.index("L_Elbow")]])
    px = w + 0.2 * (e - w) + [0.0, -10.0]           # within the forearm's reach
    r2 = tweak_joint(mannequin, pose, "L_Wrist", px, camera=cam, chain=["L_Elbow", "L_Wrist"])
    assert r2.converged and r2.reachable[0]
    np.testing.assert_allclose(cam.project(sk.joint_positions(r2.pose)[wrist]), px, atol=0.01)
    with pytest.raises(InputError, match="needs camera"):
        tweak_joint(mannequin, pose, "L_Wrist", px)
    with pytest.raises(InputError, match="must end at the tweaked joint"):
        tweak_joint(mannequin, pose, "L_Wrist", target, chain=["L_Shoulder", "L_Elbow"])


# -- camera from rigid marks -----------------------------------------------------------------

def test_rigid_marks_defaults_and_errors(mannequin):
    sk = mannequin.skeleton
    cam = _cameras()["affine"]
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


# -- errors ----------------------------------------------------------------------------------

def test_posing_errors(mannequin):
    cam = _cameras()["affine"]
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
    cam = _cameras()["affine"]
    sk = mannequin.skeleton
    marks = {n: cam.project(sk.rest_positions[sk.index(n)]) + 3.0
             for n in ["Pelvis", "L_Elbow", "L_Wrist"]}
    with pytest.raises(InputError, match=match):
        pose_to_sketch(mannequin, cam, marks, **kw)


def test_tweak_and_rigid_marks_reject_bad_input(mannequin):
    sk = mannequin.skeleton
    cam = _cameras()["affine"]
    pose = Pose.rest(sk)
    with pytest.raises(InputError, match="target must be a 3D point"):
        tweak_joint(mannequin, pose, "L_Wrist", "up")
    with pytest.raises(InputError, match="pose must be a vdanim.pose.Pose"):
        tweak_joint(mannequin, None, "L_Wrist", [0.0, 1.0, 0.0])
    with pytest.raises(InputError, match=r"unknown IK option\(s\) \['tolerance'\]"):
        tweak_joint(mannequin, pose, "L_Wrist", [0.6, 1.4, 0.0], tolerance=1e-3)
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
    with pytest.raises(InputError, match="marked must be a list of joint names"):
        decompose_chains(mannequin, "Pelvis")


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
