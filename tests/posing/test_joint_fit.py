"""The camera and the pose fitted together (vdanim.posing.joint_fit, joint_problem) on seeded
ground truth: the whole of §4 for the four camera models, convergence from a wrong camera,
the refinement's Jacobian, options and input errors."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.camera import DOF
from vdanim.errors import DegenerateInputError, InputError
from vdanim.ik import JointLimits
from vdanim.pose import Pose
from vdanim.posing import JointProblem, fit_camera_and_pose, pose_to_sketch

from .helpers import (
    MARGIN_DEG,
    MARKS,
    MODELS,
    POSED,
    POSED_MARKS,
    RIGID,
    SIGMA,
    cameras,
    depth_margin,
    ground_truth,
    mesh_points,
    pose_errors,
    seeded_sketch,
    start_cameras,
)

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
    cam_true = cameras()[model]
    pts = mesh_points(mannequin)
    kw = {"scale": 400.0} if model == "orthographic" else {}
    names = MARKS + list(pts)
    squares, round0 = [], []
    for seed in GT_SEEDS:
        _, X, marks = seeded_sketch(mannequin, cam_true, POSED, 0.12, seed, pts)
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
        err3d, across = pose_errors(sk, cam_true, X, res.pose)
        clear = depth_margin(sk, X, cam_true, MARKS, POSED) >= MARGIN_DEG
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
def test_joint_fit_from_a_wrong_camera_with_exact_marks(mannequin, model):
    """Exact marks, a starting camera a few pixels off (camera=): the refinement converges
    to the true camera (to 1e-9 relative) and every mark to < 1e-6 px, and, the pose being
    re-posed by Algorithm 1 through the refined camera, the true pose wherever depth is not
    ambiguous (< 1e-6 m; posed through the wrong camera alone, several limbs took the other
    depth branch, 0.1–0.5 m off)."""
    sk = mannequin.skeleton
    cam = cameras()[model]
    pts = mesh_points(mannequin)
    idx = sk.indices(MARKS)
    for seed in range(4):
        truth, _ = ground_truth(sk, POSED, 0.12, seed)
        X = sk.joint_positions(truth)
        marks = {n: cam.project(X[sk.index(n)]) for n in MARKS}
        marks.update({k: cam.project(p) for k, p in pts.items()})
        res = fit_camera_and_pose(mannequin, marks, rigid=RIGID + list(pts), points=pts,
                                  camera=start_cameras()[model], max_iterations=100)
        assert res.rigid_camera is None and res.stage == "joint"
        assert res.history[0] > 2.0 and res.max_residual < 1e-6, (seed, res.history)
        P, Q = res.camera.P, cam.P
        np.testing.assert_allclose(P / np.linalg.norm(P), Q / np.linalg.norm(Q), atol=1e-9)
        assert res.camera.fit.rms < 1e-6 and res.camera.fit.initial_rms > 2.0
        clear = depth_margin(sk, X, cam, MARKS, POSED) >= MARGIN_DEG
        err = np.linalg.norm(sk.joint_positions(res.pose)[idx] - X[idx], axis=1)
        assert err[clear].max() < 1e-6, (seed, err, clear)


@pytest.mark.parametrize("model", MODELS)
def test_joint_problem_jacobian(mannequin, model):
    """The refinement's analytic Jacobian (camera parameters and exp-maps together, in
    normalised coordinates) against central finite differences of its own steps."""
    sk = mannequin.skeleton
    pts = mesh_points(mannequin)
    _, _, marks = seeded_sketch(mannequin, cameras()[model], POSED, 0.3, 1, pts)
    names = MARKS + list(pts)
    dofs = sk.indices(["Spine1", "L_Hip", "L_Knee", "L_Shoulder", "R_Elbow"])
    pose = Pose.rest(sk)
    pose.rotations[dofs] = np.random.default_rng(0).normal(scale=0.5, size=(len(dofs), 3))
    problem = JointProblem(
        sk, tuple(names), np.array([marks[n] for n in names]),
        np.array([n in MARKS for n in names]), sk.indices(MARKS), np.array(list(pts.values())),
        dofs)
    lsq = problem.least_squares(start_cameras()[model], pose)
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
    cam = cameras()["projective"]
    pts = mesh_points(mannequin)
    _, X, marks = seeded_sketch(mannequin, cam, POSED, 0.12, 9, pts)  # a seed round 0 leaves > 5σ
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
    cam = cameras()["affine"]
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


@pytest.mark.parametrize("model", MODELS)
def test_joint_problem_refines_camera_and_pose_alone(mannequin, model):
    """JointProblem on its own: exact marks of a seeded pose by a known camera; its points
    and residuals are those of the truth (0 px), and refine() from a camera a few pixels off
    and the limb dofs perturbed by 0.05 rad brings every mark back to < 1e-6 px, the camera
    to the true one and the marked joints to the true pose (no depth flip so close to it)."""
    sk = mannequin.skeleton
    cam = cameras()[model]
    pts = mesh_points(mannequin)
    names = RIGID + POSED_MARKS + list(pts)
    truth, _ = ground_truth(sk, POSED, 0.12, 3)
    X = np.array([*sk.joint_positions(truth)[sk.indices(RIGID + POSED_MARKS)], *pts.values()])
    joint_rows = np.array([n not in pts for n in names])
    dofs = sk.indices(POSED)
    problem = JointProblem(sk, tuple(names), cam.project(X), joint_rows,
                           sk.indices(RIGID + POSED_MARKS), np.array(list(pts.values())), dofs)
    np.testing.assert_allclose(problem.points(truth), X, atol=1e-12)
    assert problem.residuals(cam, truth).max() < 1e-9
    assert set(problem.joint_marks()) == set(RIGID + POSED_MARKS)
    start = truth.copy()
    start.rotations[dofs] += np.random.default_rng(0).normal(scale=0.05, size=(len(dofs), 3))
    assert problem.residuals(start_cameras()[model], start).max() > 1.0
    cam_r, pose_r, iterations, converged = problem.refine(start_cameras()[model], start, 100)
    assert converged and iterations > 0 and cam_r.model == model
    assert problem.residuals(cam_r, pose_r).max() < 1e-6
    np.testing.assert_allclose(cam_r.P / np.linalg.norm(cam_r.P), cam.P / np.linalg.norm(cam.P),
                               atol=1e-8)
    marked = sk.indices(RIGID + POSED_MARKS)   # (a bone's twist moves no mark, nor is fixed)
    np.testing.assert_allclose(sk.joint_positions(pose_r)[marked],
                               sk.joint_positions(truth)[marked], atol=1e-6)


def test_joint_problem_rejects_mismatched_arrays(mannequin):
    sk = mannequin.skeleton
    x, is_joint = np.zeros((3, 2)), np.array([True, True, False])
    joints, static, dofs = sk.indices(["Pelvis", "L_Hip"]), np.zeros((1, 3)), sk.indices(["L_Hip"])
    JointProblem(sk, ("Pelvis", "L_Hip", "chest"), x, is_joint, joints, static, dofs)  # fine
    for kw, match in [
        ({"x": np.zeros((2, 2))}, r"x must have shape \(3, 2\) for 3 marks \(2 joints\)"),
        ({"joints": sk.indices(["Pelvis"])}, r"joints must have shape \(2,\)"),
        ({"static": np.zeros((2, 3))}, r"static must have shape \(1, 3\)"),
        ({"is_joint": np.array([1, 1, 0])}, "is_joint must be bool"),
    ]:
        args = {"x": x, "is_joint": is_joint, "joints": joints, "static": static, **kw}
        with pytest.raises(InputError, match=match):
            JointProblem(sk, ("Pelvis", "L_Hip", "chest"), args["x"], args["is_joint"],
                         args["joints"], args["static"], dofs)
