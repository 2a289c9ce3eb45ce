"""View-dependent posing (Algorithm 1) and the camera from rigid marks, on seeded ground
truth: pose the mannequin, project its joints with a known camera plus pixel noise, recover
the camera from the rigid marks and the pose from all the marks."""

from __future__ import annotations

import numpy as np
import pytest

from _skeletons import humanoid
from vdanim.camera import Camera
from vdanim.character import load_character
from vdanim.errors import DegenerateInputError, InputError
from vdanim.pose import Pose
from vdanim.posing import (
    chain_groups,
    decompose_chains,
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


@pytest.mark.parametrize("model", MODELS)
def test_mannequin_ground_truth(mannequin, model):
    """The whole of §4: the camera recovered from the rigid marks (11 torso joints and 3
    mesh points), then the pose through it, on every seed."""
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
            # an 11-dof camera fitted to the shallow torso trades focal length against
            # distance (f = 1090–1340 px for the true 1200 over 12 seeds), and its rays
            # drift from the true ones toward the hands and feet: through it the true pose
            # itself lands up to ~8 px off its marks. The bounds here are that camera's;
            # test_pose_recovered_through_the_true_camera holds the posing alone to the
            # affine models' accuracy.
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
    """simultaneous=True: the same chains in one stacked solve ([BMW87]). On every seed it
    fits the marks within the noise. In depth it is less dependable than the sequential solve:
    moving every chain at once from rest, it lands some effectors on the far branch even of
    bones well out of the image plane (11 of 100 seeds put a joint > 6 cm off there; the
    sequential solve, none), so its depth is checked as a rate."""
    sk = mannequin.skeleton
    cam = _cameras()["projective"]
    idx = sk.indices(MARKS)
    far = {"sequential": 0, "simultaneous": 0}
    for seed in SEEDS:
        _, X, marks = _sketch(mannequin, cam, POSED, 0.1, seed)
        clear = _depth_margin(sk, X, cam, MARKS, POSED) >= MARGIN_DEG
        seq = pose_to_sketch(mannequin, cam, marks)
        sim = pose_to_sketch(mannequin, cam, marks, simultaneous=True)
        assert sim.chains == seq.chains
        assert sim.max_residual < 5 * SIGMA and sim.rms < 2 * SIGMA, (seed, sim.residuals)
        for mode, res in (("sequential", seq), ("simultaneous", sim)):
            err = np.abs(sk.joint_positions(res.pose)[idx] - X[idx]).max(axis=1)
            far[mode] += bool(err[clear].max() >= 0.06)
    assert far["sequential"] == 0 and far["simultaneous"] <= len(SEEDS) // 4, far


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
