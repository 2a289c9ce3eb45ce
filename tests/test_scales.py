"""Bone length scales (squash and stretch, issue 10 item 4) in the model layer: the pose's
``scales``, forward kinematics, the bones' stretches, the IK Jacobians, and the mesh through
the lattice, the blends and the skin. Ground truth from geometry: skeletons built by hand,
finite differences, and poses whose effect is known."""

from __future__ import annotations

import io

import numpy as np
import pytest

from _skeletons import humanoid, skeleton_from_world
from vdanim.atomic import atomic_write_bytes
from vdanim.blending import KeyLayers, MeshBlender
from vdanim.errors import InputError
from vdanim.ik import ChainSet, PositionJacobian, position_jacobian
from vdanim.io import load_character
from vdanim.io.npzfile import read_npz
from vdanim.pose import Pose, blend_poses, interpolate_poses
from vdanim.rig import KeyDeformation, Rig
from vdanim.skeleton import Skeleton


@pytest.fixture(scope="module")
def mannequin():
    return load_character("mannequin")


def _line(n: int = 4) -> Skeleton:
    """Joints at (0,0,0), (1,0,0), (2,0,0), … each the parent of the next."""
    return skeleton_from_world([f"j{i}" for i in range(n)], np.arange(n) - 1,
                               np.array([[float(i), 0.0, 0.0] for i in range(n)]))


# -- the pose ------------------------------------------------------------------------------

def test_pose_scales_are_checked_copied_and_saved():
    sk = humanoid()
    J = sk.n_joints
    assert Pose.rest(sk).scales is None
    s = np.linspace(0.8, 1.3, J)
    p = Pose(np.zeros(3), np.zeros((J, 3)), s)
    s[0] = 5.0
    assert p.scales[0] == pytest.approx(0.8)          # copied at the boundary
    q = p.copy()
    q.scales[1] = 9.0
    assert p.scales[1] != 9.0
    assert p.normalized().scales == pytest.approx(p.scales)
    d = p.to_dict()
    assert d["scales"] == pytest.approx(p.scales.tolist())
    back = Pose.from_dict(d)
    assert back.scales == pytest.approx(p.scales)
    old = Pose.rest(sk).to_dict()
    assert "scales" not in old and Pose.from_dict(old).scales is None
    for bad in ([1.0] * (J - 1), [0.0] + [1.0] * (J - 1), [np.nan] * J, [-1.0] * J):
        with pytest.raises(InputError, match="scales"):
            Pose(np.zeros(3), np.zeros((J, 3)), bad)
    with pytest.raises(InputError, match="scales"):
        Pose.from_dict({**old, "scales": [2.0, -1.0]})
    p.scales = np.ones(J + 1)                          # set behind the boundary's back
    with pytest.raises(InputError, match="bone scales"):
        p.check_matches(sk)


def test_scales_interpolate_and_blend_in_log_space():
    J = 3
    a = Pose(np.zeros(3), np.zeros((J, 3)))                       # no scales: ones
    b = Pose(np.ones(3), np.zeros((J, 3)), [1.0, 4.0, 0.25])
    mid = interpolate_poses(a, b, 0.5)
    assert mid.scales == pytest.approx([1.0, 2.0, 0.5])           # geometric mean
    assert interpolate_poses(a, b, 1.0).scales == pytest.approx(b.scales)
    assert interpolate_poses(a, a, 0.3).scales is None
    c = Pose(np.zeros(3), np.zeros((J, 3)), [1.0, 8.0, 1.0])
    blend = blend_poses([a, b, c], np.array([1.0, 1.0, 1.0]))
    assert blend.scales == pytest.approx(np.exp(np.log([1.0, 32.0, 0.25]) / 3))


# -- forward kinematics and the bones' stretches --------------------------------------------

def test_forward_kinematics_scales_each_bone_from_its_parent():
    sk = _line(3)
    v = np.zeros((3, 3))
    v[1] = (0.0, 0.0, np.pi / 2)       # j1 turns 90° about +z: j2's offset points along +y
    p = Pose(np.zeros(3), v, [7.0, 2.0, 3.0])          # the root's scale moves nothing
    X = sk.joint_positions(p)
    assert X == pytest.approx(np.array([[0, 0, 0], [2, 0, 0], [2, 3, 0]]), abs=1e-12)
    W = sk.world_transforms(p)
    R = W[:, :3, :3]
    assert np.einsum("jki,jkl->jil", R, R) == pytest.approx(np.broadcast_to(np.eye(3),
                                                                             (3, 3, 3)))


def test_bone_stretches_follow_the_children():
    sk = humanoid()
    J = sk.n_joints
    P = sk.rest_positions
    assert sk.bone_stretches(np.ones(J)) == pytest.approx(np.broadcast_to(np.eye(4),
                                                                           (J, 4, 4)), abs=0)
    s = np.ones(J)
    knee, ankle, hip, foot = (sk.index(n) for n in ("L_Knee", "L_Ankle", "L_Hip", "L_Foot"))
    s[ankle] = 1.5                     # the shin (knee → ankle) 50 % longer
    s[foot] = 0.8                      # the foot: a leaf
    S = sk.bone_stretches(s)
    h = lambda x: np.append(x, 1.0)  # noqa: E731
    # one child: the child's offset scaled, directions across the bone kept, the joint fixed
    d = P[ankle] - P[knee]
    assert (S[knee] @ h(P[knee]))[:3] == pytest.approx(P[knee])
    assert (S[knee] @ h(P[ankle]))[:3] == pytest.approx(P[knee] + 1.5 * d)
    across = np.cross(d, [0.0, 0.0, 1.0])
    assert (S[knee] @ h(P[knee] + across))[:3] == pytest.approx(P[knee] + across)
    # a leaf grows with the bone that ends at it; a bone whose child keeps its scale is I
    assert S[foot][:3, :3] == pytest.approx(0.8 * np.eye(3))
    assert (S[foot] @ h(P[foot]))[:3] == pytest.approx(P[foot])
    assert S[hip] == pytest.approx(np.eye(4))
    # several children: the least-squares map nearly meets every child's scaled offset
    s2 = np.ones(J)
    pelvis = 0
    kids = sk.children(pelvis)
    s2[kids] = 1.3
    S2 = sk.bone_stretches(s2)
    for c in kids:
        got = (S2[pelvis] @ h(P[c]))[:3] - P[pelvis]
        assert got == pytest.approx(1.3 * (P[c] - P[pelvis]), rel=0.02, abs=2e-3)
    with pytest.raises(InputError, match="one entry per joint"):
        sk.bone_stretches(np.ones(J + 2))


def test_bone_transforms_carry_rest_children_to_their_posed_places():
    sk = humanoid(random_frames=True, seed=3)
    rng = np.random.default_rng(1)
    J = sk.n_joints
    pose = Pose(rng.normal(size=3), rng.normal(scale=0.4, size=(J, 3)),
                np.exp(rng.normal(scale=0.2, size=J)))
    M = sk.bone_transforms(pose)
    Mr = sk.bone_transforms(pose, stretch=False)
    X = sk.joint_positions(pose)
    P = sk.rest_positions
    for j in range(J):
        kids = sk.children(j)
        R = Mr[j][:3, :3]
        assert R.T @ R == pytest.approx(np.eye(3))                     # the rigid part
        assert (Mr[j] @ np.append(P[j], 1.0))[:3] == pytest.approx(X[j])
        if len(kids) == 1:                                             # exact for one child
            c = kids[0]
            assert (M[j] @ np.append(P[c], 1.0))[:3] == pytest.approx(X[c])
    plain = Pose(pose.root, pose.rotations)
    assert sk.bone_transforms(plain) == pytest.approx(sk.bone_transforms(plain, stretch=False))


# -- IK with scales ----------------------------------------------------------------------------

def _fd(f, x, h=1e-7):
    cols = []
    for k in range(x.size):
        e = np.zeros_like(x)
        e.flat[k] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, axis=-1)


def test_ik_jacobians_with_scales_match_finite_differences():
    sk = humanoid(random_frames=True, seed=5)
    rng = np.random.default_rng(2)
    J = sk.n_joints
    chains = [["L_Shoulder", "L_Elbow", "L_Wrist"], ["Spine1", "Spine2", "Spine3", "Neck"]]
    pose = Pose(np.array([0.1, 1.0, 0.0]), rng.normal(scale=0.4, size=(J, 3)),
                np.exp(rng.normal(scale=0.25, size=J)))
    cs = ChainSet.build(sk, chains)
    Jac = cs.jacobian(pose)

    def eff(vd):
        v = pose.rotations.copy()
        v[cs.dofs] = vd.reshape(-1, 3)
        return cs.effector_positions(Pose(pose.root, v, pose.scales)).ravel()

    assert Jac == pytest.approx(_fd(eff, pose.rotations[cs.dofs].ravel()), abs=1e-6)
    assert cs.effector_positions(pose) == pytest.approx(
        sk.joint_positions(pose)[cs.effectors])
    # any joints: rotations and log scales
    joints = ["L_Wrist", "Head", "R_Foot", "L_Elbow"]
    dofs = ["Pelvis", "L_Shoulder", "Spine2", "R_Knee"]
    sdofs = ["L_Elbow", "L_Wrist", "Neck", "R_Ankle", "Spine1"]
    pj = PositionJacobian.build(sk, joints, dofs, scale_dofs=sdofs)
    p, Jr, Js = pj.evaluate_with_scales(pose.root, pose.rotations, pose.scales)
    idx = sk.indices(joints)
    assert p == pytest.approx(sk.joint_positions(pose)[idx])
    p2, J2 = position_jacobian(sk, pose, joints, dofs)
    assert p2 == pytest.approx(p) and J2 == pytest.approx(Jr)
    sidx = sk.indices(sdofs)

    def pos_of_logs(ls):
        s = pose.scales.copy()
        s[sidx] = np.exp(ls)
        return sk.joint_positions(Pose(pose.root, pose.rotations, s))[idx].ravel()

    assert Js == pytest.approx(_fd(pos_of_logs, np.log(pose.scales[sidx])), abs=1e-6)
    with pytest.raises(InputError, match="root"):
        PositionJacobian.build(sk, joints, dofs, scale_dofs=["Pelvis"])


def test_a_stretched_chain_reaches_farther():
    sk = _line(3)                       # two unit bones from the origin: reach 2
    goal = np.array([[0.0, 2.6, 0.0]])
    cs = ChainSet.build(sk, [["j0", "j1", "j2"]])
    short = cs.solve(Pose.rest(sk), goal)
    assert not short.reachable[0] and short.errors[0] == pytest.approx(0.6, abs=1e-5)
    long_pose = Pose.rest(sk).with_scales([1.0, 1.5, 1.5])
    res = cs.solve(long_pose, goal)
    assert res.reach[0] == pytest.approx(3.0)
    assert res.converged and res.errors[0] < 1e-6
    assert res.pose.scales == pytest.approx([1.0, 1.5, 1.5])        # the solve keeps them
    assert sk.joint_positions(res.pose)[2] == pytest.approx(goal[0], abs=1e-6)


# -- the mesh ------------------------------------------------------------------------------------

def _arm_pose(ch, s_forearm: float) -> Pose:
    sk = ch.skeleton
    s = np.ones(sk.n_joints)
    s[sk.index("L_Wrist")] = s_forearm
    return Pose.rest(sk).with_scales(s)


def test_the_mesh_follows_the_scales_through_the_lattice(mannequin):
    ch = mannequin
    sk = ch.skeleton
    rig = Rig.of(ch)
    rest = rig.posed_vertices(Pose.rest(sk))
    pose = _arm_pose(ch, 1.3)
    V = rig.posed_vertices(pose)
    P = sk.rest_positions
    elbow, wrist = P[sk.index("L_Elbow")], P[sk.index("L_Wrist")]
    grow = 0.3 * (wrist[0] - elbow[0])
    legs = ch.vertices[:, 1] < 0.8
    assert np.abs(V[legs] - rest[legs]).max() < 1e-9               # nothing else moves
    hand = ch.vertices[:, 0] > wrist[0] + 0.02
    assert np.median(V[hand, 0] - rest[hand, 0]) == pytest.approx(grow, rel=0.1)
    tip = np.argmax(ch.vertices[:, 0])          # the fingertip: at least the forearm's growth
    assert V[tip, 0] - rest[tip, 0] > 0.9 * grow
    # the forearm is stretched along itself, not thickened
    mid = np.abs(ch.vertices[:, 0] - 0.5 * (elbow[0] + wrist[0])) < 0.01
    r_rest = np.linalg.norm(rest[mid][:, 1:] - rest[mid][:, 1:].mean(axis=0), axis=1)
    r_new = np.linalg.norm(V[mid][:, 1:] - V[mid][:, 1:].mean(axis=0), axis=1)
    assert r_new.mean() == pytest.approx(r_rest.mean(), rel=0.05)
    # the asset's own skin follows too
    S = ch.skinned_vertices(pose)
    assert np.median(S[hand, 0] - ch.vertices[hand, 0]) == pytest.approx(grow, rel=0.1)
    # dual quaternions: the stretch blended first; with no rotation both blends agree
    Vdq = rig.posed_vertices(pose, "dual_quaternion")
    assert Vdq == pytest.approx(V, abs=1e-9)


def test_key_offsets_rotate_but_do_not_stretch(mannequin):
    ch = mannequin
    sk = ch.skeleton
    rig = Rig.of(ch)
    rng = np.random.default_rng(4)
    key = KeyDeformation(rng.normal(scale=0.01, size=(rig.lattice.n_vertices, 3)))
    v = rng.normal(scale=0.3, size=(sk.n_joints, 3))
    plain = Pose(sk.rest_positions[0], v)
    stretched = Pose(sk.rest_positions[0], v, np.exp(rng.normal(scale=0.2, size=sk.n_joints)))
    assert key.to_world(rig.lattice, sk, stretched) == pytest.approx(
        key.to_world(rig.lattice, sk, plain))
    d = rig.deformed_vertices(stretched, key) - rig.posed_vertices(stretched)
    d0 = rig.deformed_vertices(plain, key) - rig.posed_vertices(plain)
    assert d == pytest.approx(d0, abs=1e-12)


def test_layered_blend_mixes_the_scales_in_log_space(mannequin):
    ch = mannequin
    sk = ch.skeleton
    blender = MeshBlender(ch)
    wide = _arm_pose(ch, 1.44)
    plain = Pose.rest(sk)
    layers = KeyLayers(blender, [wide, plain], [None, None], plain)
    pose, _ = layers.state([0, 1], [0.5, 0.5])
    assert pose.scales[sk.index("L_Wrist")] == pytest.approx(1.2)
    on_key, _ = layers.state([0], [1.0])
    assert on_key.scales == pytest.approx(wide.scales)
    mesh = layers.mesh([0, 1], [0.5, 0.5])
    assert mesh == pytest.approx(Rig.of(ch).posed_vertices(_arm_pose(ch, 1.2)), abs=1e-9)


# -- the key deformation carries scales -------------------------------------------------------

def test_key_deformation_scales_round_trip_and_stretch_the_mesh(mannequin, tmp_path):
    ch = mannequin
    sk = ch.skeleton
    rig = Rig.of(ch)
    rng = np.random.default_rng(7)
    s = np.ones(sk.n_joints)
    s[sk.index("L_Wrist")] = 1.3
    key = KeyDeformation(rng.normal(scale=0.005, size=(rig.lattice.n_vertices, 3)),
                         bone_scales=s)
    buf = io.BytesIO()
    np.savez(buf, **key.to_arrays())
    path = atomic_write_bytes(tmp_path / "key.npz", buf.getvalue())
    back = KeyDeformation.from_arrays(read_npz(path), key.blend)
    assert back.bone_scales == pytest.approx(s) and back.offsets == pytest.approx(key.offsets)
    assert KeyDeformation.from_arrays({"offsets": key.offsets}).bone_scales is None
    # the key's mesh: its scales multiply the pose's
    pose = Pose.rest(sk)
    plain = KeyDeformation(key.offsets)
    assert rig.deformed_vertices(pose, back) == pytest.approx(
        rig.deformed_vertices(_arm_pose(ch, 1.3), plain), abs=1e-12)
    assert rig.deformed_vertices(_arm_pose(ch, 1.1), back) == pytest.approx(
        rig.deformed_vertices(_arm_pose(ch, 1.43), plain), abs=1e-12)
    with pytest.raises(InputError, match="bone_scales"):
        KeyDeformation(key.offsets, bone_scales=-s)
    with pytest.raises(InputError, match="bone scales"):
        KeyDeformation(key.offsets, bone_scales=s[:-1]).stretched(pose)


def test_blending_key_scales_at_weights_0_half_and_1(mannequin):
    ch = mannequin
    sk = ch.skeleton
    blender = MeshBlender(ch)
    L = blender.lattice.n_vertices
    s = np.ones(sk.n_joints)
    s[sk.index("L_Wrist")] = 1.44
    a = KeyDeformation(np.zeros((L, 3)), bone_scales=s)
    b = KeyDeformation(np.zeros((L, 3)))                     # no scales: ones
    pose = Pose.rest(sk)
    rig = Rig.of(ch)
    for w, want in ((0.0, 1.0), (0.5, 1.2), (1.0, 1.44)):     # exp(w log 1.44)
        mesh = blender.mesh(pose, [(w, a), (1.0 - w, b)])
        assert mesh == pytest.approx(rig.posed_vertices(_arm_pose(ch, want)), abs=1e-9), w
    # the weight left over (the base's) counts as no stretch, like the offsets
    assert blender.mesh(pose, [(0.5, a)]) == pytest.approx(
        rig.posed_vertices(_arm_pose(ch, 1.2)), abs=1e-9)
