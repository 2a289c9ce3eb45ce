"""Squash and stretch in the joint fit (issue 10 item 4): ``fit_camera_and_pose(stretch=True,
view=...)`` on sketches with known truth — the mannequin's skeleton with exaggerated
proportions (wide shoulders and hips, short legs: known bone scales), posed, seen from a known
near-front camera — fitted with the plain mannequin."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.camera import Camera
from vdanim.camera.decompose import decompose_projective
from vdanim.errors import InputError
from vdanim.pose import Pose
from vdanim.posing import JointProblem, fit_camera_and_pose
from vdanim.posing.stretch import Priors, mirror_name, scale_groups
from vdanim.rig import Rig

from .helpers import MARKS, POSED, RIGID

#: the exaggerated proportions: bone scales of the truth
WIDE_SHORT = {"L_Shoulder": 1.35, "R_Shoulder": 1.35, "L_Collar": 1.3, "R_Collar": 1.3,
              "L_Hip": 1.3, "R_Hip": 1.3, "L_Knee": 0.8, "R_Knee": 0.8, "L_Ankle": 0.8,
              "R_Ankle": 0.8}
LIMBS = [("L_Hip", "L_Knee"), ("R_Hip", "R_Knee"), ("L_Knee", "L_Ankle"), ("R_Knee", "R_Ankle"),
         ("L_Shoulder", "L_Elbow"), ("R_Shoulder", "R_Elbow"), ("L_Elbow", "L_Wrist"),
         ("R_Elbow", "R_Wrist")]
SEEDS = range(6)


def sketch(sk, seed: int, scales: dict, model: str = "weak_perspective", az: float = 8.0,
           el: float = -5.0):
    """(truth pose, viewpoint (3,), marks): limbs turned mostly in the picture plane (a
    front drawing's gestures: about the view axis σ 0.5 rad, out of it σ 0.12 rad), the
    torso at rest, seen from azimuth ``az`` and elevation ``el`` (degrees), 0.3 px noise."""
    rng = np.random.default_rng(seed)
    truth = Pose.rest(sk)
    truth.rotations[sk.indices(POSED)] = rng.normal(scale=[0.12, 0.12, 0.5],
                                                    size=(len(POSED), 3))
    s = np.ones(sk.n_joints)
    for n, v in scales.items():
        s[sk.index(n)] = v
    truth = truth.with_scales(s)
    a, e = np.radians(az), np.radians(el)
    d = np.array([np.cos(e) * np.sin(a), np.sin(e), np.cos(e) * np.cos(a)])
    target = sk.rest_positions[0]
    if model == "perspective":
        cam = Camera.look_at(eye=target + 4.0 * d, target=target, focal_px=1600,
                             image_size=(1000, 1000))
    else:
        cam = Camera.affine_look_at(d, target, scale=400, model=model)
    x = np.asarray(cam.project(sk.joint_positions(truth)[sk.indices(MARKS)]))
    x = x + rng.normal(scale=0.3, size=x.shape)
    return truth, d, dict(zip(MARKS, x, strict=True))


def errors(sk, res, truth, d):
    """(viewpoint error °, median limb direction error °)."""
    v = res.camera.viewpoint(sk.rest_positions[0])
    view = float(np.degrees(np.arccos(np.clip(v @ d, -1.0, 1.0))))
    Xt, Xf = sk.joint_positions(truth), sk.joint_positions(res.pose)
    limb = []
    for a, b in LIMBS:
        u = Xt[sk.index(b)] - Xt[sk.index(a)]
        w = Xf[sk.index(b)] - Xf[sk.index(a)]
        limb.append(np.degrees(np.arccos(np.clip(u @ w / np.linalg.norm(u) / np.linalg.norm(w),
                                                 -1.0, 1.0))))
    return view, float(np.median(limb))


def test_mirror_names_and_scale_groups(mannequin):
    names = ["L_Knee", "R_Knee", "left_arm", "right_arm", "hand.L", "hand.R", "Spine",
             "thigh_l", "thigh_r", "LeftFoot", "RightFoot"]
    assert mirror_name("L_Knee", names) == "R_Knee"
    assert mirror_name("right_arm", names) == "left_arm"
    assert mirror_name("hand.L", names) == "hand.R"
    assert mirror_name("thigh_r", names) == "thigh_l"
    assert mirror_name("LeftFoot", names) == "RightFoot"
    assert mirror_name("Spine", names) is None
    assert mirror_name("L_Elbow", names) is None             # its mirror is not there
    sk = mannequin.skeleton
    heads, groups, pairs = scale_groups(sk, sk.indices(["Pelvis", "Neck", "L_Knee", "R_Knee",
                                                        "L_Hip", "R_Hip"]))
    named = {sk.names[h]: [sk.names[j] for j in g] for h, g in zip(heads, groups, strict=True)}
    assert named["Neck"] == ["Neck", "Spine3", "Spine2", "Spine1"]   # up to the pelvis
    assert named["L_Knee"] == ["L_Knee"]
    assert sorted((sk.names[heads[a]], sk.names[heads[b]]) for a, b in pairs) == [
        ("L_Hip", "R_Hip"), ("L_Knee", "R_Knee")]


@pytest.mark.parametrize("model", ["perspective", "weak_perspective", "projective"])
def test_stretch_problem_jacobian(mannequin, model):
    """The refinement's Jacobian with bone scales and every prior row (scales, left = right,
    least movement, view) against central differences of its own steps."""
    sk = mannequin.skeleton
    truth, _, marks = sketch(sk, 0, WIDE_SHORT, "perspective" if model != "weak_perspective"
                             else model)
    names = tuple(MARKS)
    joints = sk.indices(MARKS)
    dofs = sk.indices(["Spine1", "L_Hip", "L_Knee", "L_Shoulder", "R_Elbow"])
    _, groups, pairs = scale_groups(sk, joints)
    priors = Priors(3.0, tuple(groups), tuple(pairs), pose_start=np.zeros((len(dofs), 3)),
                    view=np.array([0.0, 0.0, 1.0]), view_sigma=0.5,
                    origin=sk.rest_positions[0])
    problem = JointProblem(sk, names, np.array([marks[n] for n in names]),
                           np.ones(len(names), dtype=bool), joints, np.zeros((0, 3)), dofs,
                           priors=priors,
                           camera_model="perspective" if model == "perspective" else None)
    rng = np.random.default_rng(1)
    pose = truth.with_scales(np.exp(rng.normal(scale=0.1, size=sk.n_joints)))
    if model == "weak_perspective":
        cam = Camera.affine_look_at((0.1, -0.1, 1.0), sk.rest_positions[0], scale=390,
                                    model=model)
    else:
        cam = Camera.look_at(eye=(0.3, 1.2, 4.0), target=(0.0, 1.0, 0.0), focal_px=1500)
    lsq = problem.least_squares(cam, pose)
    r, J = lsq.fun(lsq.start)
    nc = {"perspective": 7, "weak_perspective": 6, "projective": 12}[model]
    assert J.shape[1] == nc + 3 * len(dofs) + len(groups)
    assert len(r) > 2 * len(names)                      # the prior rows
    h = 1e-6
    for i in range(J.shape[1]):
        e = np.zeros(J.shape[1])
        e[i] = h
        fd = (lsq.fun(lsq.step(lsq.start, e))[0] - lsq.fun(lsq.step(lsq.start, -e))[0]) / (2 * h)
        np.testing.assert_allclose(J[:, i], fd, atol=2e-6)


def _fits(mannequin, scales, model, seeds=SEEDS):
    sk = mannequin.skeleton
    rows = []
    for seed in seeds:
        truth, d, marks = sketch(sk, seed, scales, model)
        plain = fit_camera_and_pose(mannequin, marks, model, RIGID, view="front")
        st = fit_camera_and_pose(mannequin, marks, model, RIGID, view="front", stretch=True)
        rows.append((*errors(sk, plain, truth, d), *errors(sk, st, truth, d), st, truth))
    return rows


@pytest.mark.parametrize("model", ["weak_perspective", "perspective"])
def test_stretch_recovers_exaggerated_proportions(mannequin, model):
    """Wide shoulders and hips, short legs, seen 9° from the front: without stretch the fit
    turns the proportions into a tilt (24–47° off) and the short legs into depth; with
    stretch the camera is within a few degrees, the limbs follow, and the scales are
    recovered (up to the common factor a camera's scale cannot tell from the body's size)."""
    sk = mannequin.skeleton
    rows = _fits(mannequin, WIDE_SHORT, model)
    v0, l0, v1, l1 = (np.median([r[k] for r in rows]) for k in range(4))
    assert v0 > 20.0 and l0 > 15.0                      # the plain fit is wrong
    assert v1 < 3.0 and max(r[2] for r in rows) < 5.0   # the stretch fit sees the front
    assert l1 < 12.0 and l1 < 0.5 * l0
    seen = sk.indices(list(WIDE_SHORT) + ["Neck", "L_Elbow", "R_Wrist"])
    ref = sk.index("Neck")
    for *_, st, truth in rows:
        assert st.stage == "stretch" and st.rms < 1.0
        assert st.bone_scales[0] == 1.0
        got = np.log(st.bone_scales[seen] / st.bone_scales[ref])
        want = np.log(truth.scale_factors[seen] / truth.scale_factors[ref])
        assert np.abs(got - want).max() < 0.15
        # left = right: the mirror bones keep equal scales
        for a in ("Knee", "Ankle", "Shoulder", "Hip"):
            assert st.bone_scales[sk.index("L_" + a)] == pytest.approx(
                st.bone_scales[sk.index("R_" + a)], rel=0.03)


def test_stretch_keeps_exact_proportions(mannequin):
    """Sketches in the character's own proportions: the scales do not pay for themselves
    (Akaike's rule against the plain fit), so the stretch fit is the plain one — scales 1,
    the same view and limbs."""
    rows = _fits(mannequin, {}, "weak_perspective")
    for v0, l0, v1, l1, st, _ in rows:
        assert st.stage != "stretch" and st.pose.scales is None
        assert st.bone_scales == pytest.approx(np.ones(len(st.bone_scales)))
        assert v1 == pytest.approx(v0, abs=0.5) and l1 == pytest.approx(l0, abs=1.0)
    assert np.median([r[2] for r in rows]) < 2.0 and np.median([r[3] for r in rows]) < 3.0


def test_stretch_result_mesh_and_defaults(mannequin):
    sk = mannequin.skeleton
    _, _, marks = sketch(sk, 2, WIDE_SHORT)
    plain = fit_camera_and_pose(mannequin, marks, "weak_perspective", RIGID)
    assert plain.pose.scales is None and plain.bone_scales == pytest.approx(np.ones(sk.n_joints))
    assert plain.stage in ("rigid", "joint") and plain.objective is None
    st = fit_camera_and_pose(mannequin, marks, "weak_perspective", RIGID, stretch=True,
                             view=(0.0, 0.0, 1.0), view_tolerance_deg=20)
    assert st.pose.scales == pytest.approx(st.bone_scales)
    V = st.vertices
    assert V.shape == mannequin.vertices.shape
    assert V == pytest.approx(Rig.of(mannequin).posed_vertices(st.pose))
    # the short legs: the stretched mesh's legs are shorter than the plain mesh's
    ankle = sk.index("L_Ankle")
    Xs, Xp = sk.joint_positions(st.pose), sk.joint_positions(plain.pose)
    hip = sk.index("L_Hip")
    assert np.linalg.norm(Xs[ankle] - Xs[hip]) < 0.9 * np.linalg.norm(Xp[ankle] - Xp[hip])
    with pytest.raises(InputError, match="view_tolerance_deg needs a view"):
        fit_camera_and_pose(mannequin, marks, "weak_perspective", RIGID, view_tolerance_deg=20)
    with pytest.raises(InputError, match="unknown view"):
        fit_camera_and_pose(mannequin, marks, "weak_perspective", RIGID, view="frontal")
    with pytest.raises(InputError, match="stretch"):
        fit_camera_and_pose(mannequin, marks, "weak_perspective", RIGID, stretch="yes")


def test_joint_refinement_keeps_a_perspective_camera(mannequin):
    """model="perspective": the joint refinement keeps the pinhole's priors (square pixels,
    no skew, the principal point; the focal length too when given) instead of freeing an
    11-dof projective camera, and finds the true view of an exact-proportion sketch."""
    sk = mannequin.skeleton
    truth, d, marks = sketch(sk, 3, {}, "perspective")
    opts = {"image_size": (1000, 1000)}
    res = fit_camera_and_pose(mannequin, marks, "perspective", RIGID, camera_options=opts)
    assert res.camera.model == "projective" and res.stage == "joint"
    assert res.camera.fit.model == "perspective" and res.camera.fit.dof == 7
    K, _, _ = decompose_projective(res.camera.P)
    assert K[0, 1] == pytest.approx(0.0, abs=1e-6 * K[0, 0])
    assert K[0, 0] == pytest.approx(K[1, 1], rel=1e-9)
    assert K[:2, 2] == pytest.approx([500.0, 500.0], abs=1e-6)
    assert errors(sk, res, truth, d)[0] < 1.0 and res.rms < 0.5
    fixed = fit_camera_and_pose(mannequin, marks, "perspective", RIGID,
                                camera_options={**opts, "focal_px": 1600.0})
    Kf, _, _ = decompose_projective(fixed.camera.P)
    assert fixed.camera.fit.dof == 6 and Kf[0, 0] == pytest.approx(1600.0, rel=1e-9)


@pytest.mark.parametrize("model", ["weak_perspective", "perspective"])
def test_geodesic_acceleration_shortens_the_stretch_refinement(mannequin, model, monkeypatch):
    """The stretch refinement with the geodesic acceleration against without it, on the
    exaggerated sketches: the same minima (the objectives within 2 % in all) from far fewer
    Jacobians (the costly part of an evaluation: an accelerated step asks one residual more,
    no Jacobian); through a perspective camera, whose valleys curve most, fewer residuals
    too."""
    import vdanim.posing.joint_problem as jp
    solver = jp.levenberg_marquardt
    sk = mannequin.skeleton
    totals = {}
    for geodesic in (False, True):
        count = {"r": 0, "J": 0}

        def counted(fun, state, step, *, geodesic_flag=geodesic, count=count, **kw):
            def f(s):
                count["r"] += 1
                r, J = fun(s)

                def jac():
                    count["J"] += 1
                    return J() if callable(J) else J
                return r, jac
            if kw.pop("geodesic", False):           # the stretch refinement's calls
                return solver(f, state, step, geodesic=geodesic_flag, **kw)
            return solver(fun, state, step, **kw)
        monkeypatch.setattr(jp, "levenberg_marquardt", counted)
        objective = 0.0
        for seed in SEEDS:
            _, _, marks = sketch(sk, seed, WIDE_SHORT, model)
            st = fit_camera_and_pose(mannequin, marks, model, RIGID, view="front",
                                     stretch=True)
            assert st.stage == "stretch"
            objective += st.objective
        totals[geodesic] = count["r"], count["J"], objective
    (r0, J0, o0), (r1, J1, o1) = totals[False], totals[True]
    assert J1 < 0.7 * J0
    assert o1 == pytest.approx(o0, rel=0.02)
    if model == "perspective":      # 341 → 286 here (595 → 366 with an additive t step)
        assert r1 < 0.9 * r0
