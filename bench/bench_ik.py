"""IK and view-dependent posing: vdanim.ik beside ikpy on the same chains and goals,
full-body ``pose_to_sketch`` on the mannequin, and the joint camera-and-pose fit
(``fit_camera_and_pose``) of the full-body mannequin for the four camera models.

Baseline: ``ikpy.chain.Chain.inverse_kinematics`` (ikpy 4, its SciPy-optimiser IK, default
``least_squares`` optimiser and tolerances), on an ikpy chain built from the same mannequin
joints: each ball joint becomes three revolute links about x, y, z (ikpy has no ball joints),
the first carrying the joint's rest offset, then a fixed link to the effector. Both start
from the rest pose and reach for the same seeded goals, made reachable by posing the chain at
random (σ = 0.4 rad per exp-map component). vdanim's tolerance (1e-7 m) is set to match ikpy's
accuracy; the errors of both are reported beside the times.
"""

from __future__ import annotations

import warnings

import numpy as np

from _common import row, time_call
from vdanim.camera import Camera
from vdanim.ik import ChainSet
from vdanim.io import load_character
from vdanim.pose import Pose
from vdanim.posing import fit_camera_and_pose, pose_to_sketch

N_GOALS = 30
TOL = 1e-7
CHAINS = {
    "arm, 3 ball joints (9 dof)": ["L_Collar", "L_Shoulder", "L_Elbow", "L_Wrist"],
    "arm, 2 ball joints (6 dof)": ["L_Shoulder", "L_Elbow", "L_Wrist"],
    "leg, 3 ball joints (9 dof)": ["L_Hip", "L_Knee", "L_Ankle", "L_Foot"],
}
MARKS = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "Spine3", "Neck", "Head", "L_Collar",
         "R_Collar", "L_Shoulder", "R_Shoulder", "L_Elbow", "R_Elbow", "L_Wrist", "R_Wrist",
         "L_Knee", "R_Knee", "L_Ankle", "R_Ankle", "L_Foot", "R_Foot"]


def _ikpy():
    try:
        from ikpy.chain import Chain
        from ikpy.link import OriginLink, URDFLink
    except ImportError as exc:  # the bench extra: pip install -e '.[bench]'
        raise RuntimeError("ikpy is the baseline of this benchmark: pip install -e '.[bench]'"
                           ) from exc
    return Chain, OriginLink, URDFLink


def _ikpy_chain(sk, idx):
    """An ikpy chain for our chain ``idx``: 3 revolute links per ball joint, in the frame of
    the chain root's parent (returned as its world transform)."""
    from scipy.spatial.transform import Rotation

    Chain, OriginLink, URDFLink = _ikpy()
    links, mask = [OriginLink()], [False]
    for j in idx[:-1]:
        R, t = sk.rest_local[j, :3, :3], sk.rest_local[j, :3, 3]
        rpy = Rotation.from_matrix(R).as_euler("xyz")  # URDF rpy: extrinsic x, y, z
        for a, axis in enumerate(np.eye(3)):
            links.append(URDFLink(name=f"{sk.names[j]}_{'xyz'[a]}",
                                  origin_translation=t if a == 0 else np.zeros(3),
                                  origin_orientation=rpy if a == 0 else np.zeros(3),
                                  rotation=axis))
            mask.append(True)
    links.append(URDFLink(name=sk.names[idx[-1]], origin_translation=sk.rest_local[idx[-1], :3, 3],
                          origin_orientation=np.zeros(3), joint_type="fixed"))
    mask.append(False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chain = Chain(links, active_links_mask=mask)
    base = sk.rest_world[sk.parents[idx[0]]] if sk.parents[idx[0]] >= 0 else np.eye(4)
    return chain, base


def _cycle(fn, items):
    """A no-argument callable that applies ``fn`` to the next of ``items`` on each call."""
    state = {"k": 0}

    def call():
        fn(items[state["k"] % len(items)])
        state["k"] += 1

    return call


def _goals(sk, cs, rng):
    rest = Pose.rest(sk)
    out = []
    for _ in range(N_GOALS):
        p = rest.copy()
        p.rotations[cs.dofs] = rng.normal(scale=0.4, size=(len(cs.dofs), 3))
        out.append(cs.effector_positions(p))
    return out


def _chain_rows(sk) -> list[dict]:
    rows = []
    rest = Pose.rest(sk)
    for label, chain in CHAINS.items():
        rng = np.random.default_rng(11)
        cs = ChainSet.build(sk, [chain])
        goals = _goals(sk, cs, rng)
        ik_chain, base = _ikpy_chain(sk, cs.chains[0])
        inv = np.linalg.inv(base)
        local = [(inv @ np.append(g[0], 1.0))[:3] for g in goals]
        q0 = np.zeros(len(ik_chain.links))

        ours = [cs.solve(rest, g, tol=TOL) for g in goals]
        err_ours = np.array([r.error for r in ours])
        its = np.array([r.iterations for r in ours])
        err_ikpy = np.array([np.linalg.norm(ik_chain.forward_kinematics(
            ik_chain.inverse_kinematics(t, initial_position=q0))[:3, 3] - t) for t in local])

        t_ours = time_call(_cycle(lambda g, cs=cs: cs.solve(rest, g, tol=TOL), goals),
                           repeat=N_GOALS * 3)
        t_ikpy = time_call(_cycle(lambda t, c=ik_chain, q0=q0: c.inverse_kinematics(
            t, initial_position=q0), local), repeat=N_GOALS)
        rows.append(row(f"ik: {label}, time per solve", t_ours.median_ms, "ms", t_ikpy.median_ms,
                        note=f"baseline ikpy least_squares; min {t_ours.min_ms:.3f} vs "
                             f"{t_ikpy.min_ms:.2f} ms; speed-up "
                             f"{t_ikpy.median / t_ours.median:.1f}x; iterations median "
                             f"{np.median(its):.0f}, max {its.max()}"))
        rows.append(row(f"ik: {label}, max error", float(err_ours.max()), "m",
                        float(err_ikpy.max()),
                        note=f"median {np.median(err_ours):.1e} vs ikpy {np.median(err_ikpy):.1e}"
                             f"; {N_GOALS} seeded reachable goals from rest"))
    return rows


def _posing_rows(ch) -> list[dict]:
    sk = ch.skeleton
    rng = np.random.default_rng(5)
    truth = Pose.rest(sk)
    posed = sk.indices(["Spine1", "Spine2", "Spine3", "Neck", "L_Collar", "R_Collar",
                        "L_Shoulder", "R_Shoulder", "L_Elbow", "R_Elbow", "L_Hip", "R_Hip",
                        "L_Knee", "R_Knee", "L_Ankle", "R_Ankle"])
    truth.rotations[posed] = rng.normal(scale=0.2, size=(len(posed), 3))
    X = sk.joint_positions(truth)
    rows = []
    cams = {"perspective": Camera.look_at(eye=(1.5, 1.6, 3.0), target=(0, 1.0, 0),
                                          focal_px=1200),
            "affine": Camera.affine_look_at((0.4, 0.3, 1.0), (0, 1.0, 0), scale=400,
                                            model="affine")}
    for cam_name, cam in cams.items():
        marks = {n: cam.project(X[sk.index(n)]) + rng.normal(scale=0.5, size=2) for n in MARKS}
        for mode, kw in (("sequential", {}), ("simultaneous", {"simultaneous": True})):
            res = pose_to_sketch(ch, cam, marks, **kw)
            t = time_call(lambda kw=kw, marks=marks, cam=cam: pose_to_sketch(ch, cam, marks,
                                                                               **kw), repeat=15)
            rows.append(row(f"posing: full-body pose_to_sketch, {cam_name}, {mode}",
                            t.median_ms, "ms",
                            note=f"mannequin, {len(MARKS)} marks (σ 0.5 px), "
                                 f"{len(res.chains)} chains; min {t.min_ms:.1f} ms; residual "
                                 f"rms {res.rms:.2f} px, max {res.max_residual:.2f} px; "
                                 f"{res.iterations} IK iterations; target < 50 ms"))
    marks = {n: cams["affine"].project(X[sk.index(n)]) for n in MARKS}
    t = time_call(lambda: pose_to_sketch(ch, cams["affine"], marks, goal="nearest"), repeat=3,
                  warmup=1)
    res = pose_to_sketch(ch, cams["affine"], marks, goal="nearest")
    rows.append(row("posing: full-body pose_to_sketch, affine, goal='nearest' (paper rounds)",
                    t.median_ms, "ms",
                    note=f"exact marks; {res.rounds} back-project-and-reach rounds; residual "
                         f"max {res.max_residual:.2f} px (goal='ray' does it in one solve)"))
    return rows


def _stacked_row(sk) -> list[dict]:
    chains = [["Spine2", "Spine3", "L_Collar", "L_Shoulder"], ["Spine2", "Spine3", "R_Collar",
              "R_Shoulder"], ["Spine2", "Spine3", "Neck", "Head"],
              ["L_Shoulder", "L_Elbow", "L_Wrist"], ["R_Shoulder", "R_Elbow", "R_Wrist"],
              ["L_Hip", "L_Knee", "L_Ankle"], ["R_Hip", "R_Knee", "R_Ankle"]]
    cs = ChainSet.build(sk, chains)
    rng = np.random.default_rng(3)
    goals = _goals(sk, cs, rng)
    rest = Pose.rest(sk)
    res = [cs.solve(rest, g, tol=TOL) for g in goals]
    t = time_call(_cycle(lambda g: cs.solve(rest, g, tol=TOL), goals), repeat=N_GOALS)
    return [row("ik: stacked solve, 7 chains / 7 goals (42 dof)", t.median_ms, "ms",
                note=f"min {t.min_ms:.2f} ms; converged {sum(r.converged for r in res)}/"
                     f"{len(res)}; iterations median "
                     f"{np.median([r.iterations for r in res]):.0f}")]


#: the torso joints, left at rest in the joint-fit sketches (rigid marks with 3 mesh points)
RIGID = ["Pelvis", "L_Hip", "R_Hip", "Spine1", "Spine3", "Neck", "Head", "L_Collar", "R_Collar",
         "L_Shoulder", "R_Shoulder"]
LIMBS = ["L_Hip", "R_Hip", "L_Knee", "R_Knee", "L_Ankle", "R_Ankle", "L_Shoulder", "R_Shoulder",
         "L_Elbow", "R_Elbow"]
N_SKETCHES = 12


def _mesh_points(ch) -> dict[str, np.ndarray]:
    """Rigid mesh points off the joints' near-plane: the front and back of the chest, the face."""
    V = ch.vertices
    torso = np.flatnonzero((V[:, 1] > 1.0) & (V[:, 1] < 1.45) & (np.abs(V[:, 0]) < 0.12))
    head = np.flatnonzero(V[:, 1] > 1.5)
    return {"chest": V[torso[np.argmax(V[torso, 2])]], "back": V[torso[np.argmin(V[torso, 2])]],
            "face": V[head[np.argmax(V[head, 2])]]}


def _joint_fit_rows(ch) -> list[dict]:
    """fit_camera_and_pose on N_SKETCHES seeded sketches per camera model: the limbs posed at
    σ = 0.12 rad per axis, the torso at rest, 21 joint marks and 3 mesh points by a known
    camera with σ = 0.5 px noise; the camera from the 14 rigid marks, the 10 limb marks
    posed. Beside it (baseline) the same without the joint refinement (refine=False: the
    rigid-marks camera and Algorithm 1 through it)."""
    sk = ch.skeleton
    pts = _mesh_points(ch)
    target = (0.0, 1.0, 0.0)
    cams = {
        "projective": Camera.look_at(eye=(1.5, 1.6, 3.0), target=target, focal_px=1200),
        "affine": Camera.affine_look_at((0.4, 0.3, 1.0), target, scale=400, model="affine"),
        "weak_perspective": Camera.affine_look_at((-0.6, 0.2, 1.0), target, scale=400,
                                                  model="weak_perspective"),
        "orthographic": Camera.affine_look_at((0.3, -0.1, 1.0), target, scale=400,
                                              model="orthographic"),
    }
    rigid = RIGID + list(pts)
    rows = []
    for model, cam in cams.items():
        rng = np.random.default_rng(17)
        sketches = []
        for _ in range(N_SKETCHES):
            truth = Pose.rest(sk)
            truth.rotations[sk.indices(LIMBS)] = rng.normal(scale=0.12, size=(len(LIMBS), 3))
            X = sk.joint_positions(truth)
            marks = {n: cam.project(X[sk.index(n)]) + rng.normal(scale=0.5, size=2)
                     for n in MARKS}
            marks.update({k: cam.project(p) + rng.normal(scale=0.5, size=2)
                          for k, p in pts.items()})
            sketches.append(marks)
        kw = {"camera_options": {"scale": 400.0}} if model == "orthographic" else {}

        def fit(marks, refine=True, kw=kw, model=model):
            return fit_camera_and_pose(ch, marks, model, rigid, points=pts, refine=refine,
                                       **kw)

        joint = [fit(m) for m in sketches]
        first = [fit(m, refine=False) for m in sketches]
        t = time_call(_cycle(fit, sketches), repeat=3 * N_SKETCHES)
        t0 = time_call(_cycle(lambda m: fit(m, refine=False), sketches), repeat=3 * N_SKETCHES)
        rows.append(row(
            f"posing: fit_camera_and_pose, full body, {model}", t.median_ms, "ms",
            t0.median_ms,
            note=f"mannequin, 24 marks (21 joints + 3 mesh points, σ 0.5 px), 14 rigid, "
                 f"10 chains; baseline refine=False (round 0); min {t.min_ms:.1f} ms; "
                 f"worst of {N_SKETCHES} sketches: rms {max(r.rms for r in first):.2f} → "
                 f"{max(r.rms for r in joint):.2f} px, max residual "
                 f"{max(r.max_residual for r in first):.2f} → "
                 f"{max(r.max_residual for r in joint):.2f} px; LM iterations max "
                 f"{max(r.iterations for r in joint)}; {sum(r.rounds > 0 for r in joint)}/"
                 f"{N_SKETCHES} re-posed; target < 50 ms"))
    return rows


def run() -> list[dict]:
    ch = load_character("mannequin")
    sk = ch.skeleton
    return _chain_rows(sk) + _stacked_row(sk) + _posing_rows(ch) + _joint_fit_rows(ch)


if __name__ == "__main__":
    from _common import format_table

    print(format_table(run()))
