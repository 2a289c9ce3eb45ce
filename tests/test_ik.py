"""IK layer: analytic Jacobian, damped least squares on chains, singularities, unreachable
goals, stacked multi-chain solves, joint limits and chain validation."""

from __future__ import annotations

import numpy as np
import pytest

from _skeletons import humanoid, straight_chain
from vdanim.errors import InputError
from vdanim.ik import (
    SOLVE_OPTIONS,
    ChainSet,
    JointLimits,
    PositionJacobian,
    check_ik_options,
    position_jacobian,
    skeleton_of,
    solve_chain,
    solve_chains,
    validate_chain,
)
from vdanim.pose import Pose

ARM = ["L_Collar", "L_Shoulder", "L_Elbow", "L_Wrist"]
TOL = 1e-6


def _random_pose(sk, joints, scale, rng) -> Pose:
    p = Pose.rest(sk)
    p.rotations[joints] = rng.normal(scale=scale, size=(len(joints), 3))
    return p


@pytest.fixture(scope="module")
def sk():
    return humanoid(random_frames=True, seed=3)


# -- Jacobian ------------------------------------------------------------------------------

@pytest.mark.parametrize("chains", [
    [ARM],
    [["Spine1", "Spine2", "Spine3", "Neck", "Head"]],
    # chains that share joints and hang below one another
    [["Spine2", "Spine3", "L_Collar", "L_Shoulder"], ["Spine3", "Neck", "Head"],
     ["L_Shoulder", "L_Elbow", "L_Wrist"], ["R_Hip", "R_Knee", "R_Ankle"]],
    [["Pelvis", "Spine1", "Spine2"]],  # through the skeleton root
])
def test_jacobian_matches_finite_differences(sk, chains):
    rng = np.random.default_rng(0)
    cs = ChainSet.build(sk, chains)
    pose = _random_pose(sk, np.arange(sk.n_joints), 0.7, rng)
    pose.root[:] = [0.3, 1.1, -0.2]
    J = cs.jacobian(pose)
    assert J.shape == (3 * cs.n_goals, 3 * len(cs.dofs))
    h = 1e-6
    fd = np.zeros_like(J)
    for k, d in enumerate(cs.dofs):
        for a in range(3):
            plus, minus = pose.copy(), pose.copy()
            plus.rotations[d, a] += h
            minus.rotations[d, a] -= h
            dp = (sk.joint_positions(plus)[cs.effectors] - sk.joint_positions(minus)[cs.effectors])
            fd[:, 3 * k + a] = dp.ravel() / (2 * h)
    np.testing.assert_allclose(J, fd, atol=1e-8)
    np.testing.assert_allclose(cs.effector_positions(pose), sk.joint_positions(pose)[cs.effectors],
                               atol=1e-14)


def test_jacobian_with_identity_rest_frames():
    # the solver skips the rest rotations when they are all the identity (as the mannequin's)
    sk = humanoid(random_frames=False)
    cs = ChainSet.build(sk, [ARM, ["R_Hip", "R_Knee", "R_Ankle"]])
    pose = _random_pose(sk, np.arange(sk.n_joints), 0.5, np.random.default_rng(1))
    J = cs.jacobian(pose)
    h = 1e-6
    for k, d in enumerate(cs.dofs):
        for a in range(3):
            plus, minus = pose.copy(), pose.copy()
            plus.rotations[d, a] += h
            minus.rotations[d, a] -= h
            fd = (cs.effector_positions(plus) - cs.effector_positions(minus)).ravel() / (2 * h)
            np.testing.assert_allclose(J[:, 3 * k + a], fd, atol=1e-8)


@pytest.mark.parametrize("random_frames", [False, True])
def test_position_jacobian_of_any_joints(random_frames):
    """position_jacobian: any joints (the root, joints no dof moves, a dof itself, joints
    below several dofs) against central finite differences; a joint does not move when it
    turns itself, nor when a dof outside its ancestors turns."""
    sk = humanoid(random_frames=random_frames, seed=4)
    rng = np.random.default_rng(2)
    pose = _random_pose(sk, np.arange(sk.n_joints), 0.6, rng)
    pose.root[:] = [0.1, 0.9, 0.2]
    joints = ["Pelvis", "L_Hip", "Spine3", "L_Elbow", "L_Wrist", "Head", "R_Ankle"]
    dofs = ["Pelvis", "Spine1", "Spine3", "L_Shoulder", "L_Elbow", "R_Knee"]
    p, J = position_jacobian(sk, pose, joints, dofs)
    np.testing.assert_allclose(p, sk.joint_positions(pose)[sk.indices(joints)], atol=1e-14)
    assert J.shape == (3 * len(joints), 3 * len(dofs))
    h = 1e-6
    fd = np.zeros_like(J)
    for k, d in enumerate(sk.indices(dofs)):
        for a in range(3):
            plus, minus = pose.copy(), pose.copy()
            plus.rotations[d, a] += h
            minus.rotations[d, a] -= h
            dp = sk.joint_positions(plus)[sk.indices(joints)] - sk.joint_positions(minus)[
                sk.indices(joints)]
            fd[:, 3 * k + a] = dp.ravel() / (2 * h)
    np.testing.assert_allclose(J, fd, atol=1e-8)
    blocks = np.abs(J).reshape(len(joints), 3, len(dofs), 3).max(axis=(1, 3))
    # the elbow does not move when it turns itself; the pelvis moves under no dof
    assert blocks[joints.index("L_Elbow"), dofs.index("L_Elbow")] == 0
    assert blocks[joints.index("Pelvis")].max() == 0
    assert blocks[joints.index("R_Ankle"), dofs.index("L_Shoulder")] == 0
    # the same as the chains' Jacobian for chain effectors
    cs = ChainSet.build(sk, [ARM])
    _, Jc = position_jacobian(sk, pose, ["L_Wrist"], cs.dofs)
    np.testing.assert_allclose(Jc, cs.jacobian(pose), atol=1e-12)


def test_position_jacobian_built_once_evaluated_many_times(sk):
    """PositionJacobian: built once for joints and dofs (names or indices alike), evaluated
    at several poses from their raw arrays, it gives position_jacobian's (p, J) at each (the
    latter checked against finite differences above), and the true joint positions."""
    joints = ["Pelvis", "L_Hip", "L_Wrist", "Head", "R_Ankle"]
    dofs = ["Spine1", "L_Shoulder", "L_Elbow", "R_Hip"]
    pj = PositionJacobian.build(sk, joints, dofs)
    assert pj.joints.dtype == np.int64 and pj.joints.shape == (5,) and pj.mask.shape == (5, 4)
    by_index = PositionJacobian.build(sk, sk.indices(joints), sk.indices(dofs))
    np.testing.assert_array_equal(by_index.mask, pj.mask)
    rng = np.random.default_rng(7)
    for _ in range(3):
        pose = _random_pose(sk, np.arange(sk.n_joints), 0.6, rng)
        pose.root[:] = rng.normal(size=3)
        p, J = pj.evaluate(pose.root, pose.rotations)
        p_ref, J_ref = position_jacobian(sk, pose, joints, dofs)
        assert J.shape == (3 * len(joints), 3 * len(dofs))
        np.testing.assert_allclose(p, sk.joint_positions(pose)[sk.indices(joints)], atol=1e-14)
        np.testing.assert_allclose(J, J_ref, atol=1e-14)
        np.testing.assert_allclose(p, p_ref, atol=1e-14)
        # positions alone: the same points, with bone scales too (the fits' FK of the
        # marked joints and their ancestors only, not the whole tree)
        scales = np.exp(rng.normal(scale=0.2, size=sk.n_joints))
        np.testing.assert_allclose(pj.positions(pose.root, pose.rotations), p, atol=1e-14)
        np.testing.assert_allclose(pj.positions(pose.root, pose.rotations, scales),
                                   sk.joint_positions(pose.with_scales(scales))[
                                       sk.indices(joints)], atol=1e-14)
    with pytest.raises(InputError, match="joints must be a list"):
        PositionJacobian.build(sk, "L_Wrist", dofs)
    with pytest.raises(InputError, match="no joint named 'Nose'"):
        PositionJacobian.build(sk, joints, ["Nose"])


def test_skeleton_of_and_option_checks(sk):
    class Holder:
        skeleton = sk

    assert skeleton_of(sk) is sk and skeleton_of(Holder()) is sk
    with pytest.raises(InputError, match="character .*or a Skeleton, got int"):
        skeleton_of(3)
    check_ik_options({"tol": 1e-6, "limits": None}, SOLVE_OPTIONS)   # known: no error
    with pytest.raises(InputError, match=r"unknown IK option\(s\) \['tolerance'\]; the "
                                         r"options are clamp, damping"):
        check_ik_options({"tolerance": 1e-3}, SOLVE_OPTIONS)


# -- single chains -------------------------------------------------------------------------

def test_reaches_reachable_goals(sk):
    rng = np.random.default_rng(1)
    cs = ChainSet.build(sk, [ARM])
    rest = Pose.rest(sk)
    for _ in range(40):
        goal = sk.joint_positions(_random_pose(sk, cs.dofs, 0.5, rng))[cs.effectors]
        r = cs.solve(rest, goal, tol=TOL)
        assert r.converged and r.reachable.all()
        assert r.error <= TOL
        assert r.iterations <= 20
        # the pose really puts the effector there, and only the chain moved
        np.testing.assert_allclose(sk.joint_positions(r.pose)[cs.effectors], goal, atol=TOL)
        others = np.setdiff1d(np.arange(sk.n_joints), cs.dofs)
        assert np.all(r.pose.rotations[others] == 0)
        assert np.all(np.linalg.norm(r.pose.rotations, axis=1) <= np.pi + 1e-12)


def test_effector_need_not_be_a_leaf(sk):
    rng = np.random.default_rng(2)
    chain = ["L_Hip", "L_Knee", "L_Ankle"]  # L_Ankle has a child (L_Foot)
    goal = sk.joint_positions(_random_pose(sk, sk.indices(chain[:-1]), 0.3, rng))[
        sk.index("L_Ankle")]
    r = solve_chain(sk, None, chain, goal, tol=TOL)
    assert r.converged
    np.testing.assert_allclose(sk.joint_positions(r.pose)[sk.index("L_Ankle")], goal, atol=TOL)


def test_starting_pose_is_respected(sk):
    rng = np.random.default_rng(4)
    start = _random_pose(sk, np.arange(sk.n_joints), 0.3, rng)
    cs = ChainSet.build(sk, [ARM])
    goal = cs.effector_positions(start) + [0.05, -0.03, 0.02]
    r = cs.solve(start, goal, tol=TOL)
    assert r.converged
    # the rest of the skeleton keeps the starting pose; the chain moves little
    others = np.setdiff1d(np.arange(sk.n_joints), cs.dofs)
    np.testing.assert_array_equal(r.pose.rotations[others], start.rotations[others])
    assert np.abs(r.pose.rotations[cs.dofs] - start.rotations[cs.dofs]).max() < 0.5


def test_straight_arm_singularity_does_not_blow_up():
    sk = straight_chain(3, 1.0)
    chain = ["j0", "j1", "j2", "j3"]
    # goal beyond the tip, along the arm: the stretch direction is singular (σ = 0)
    r = solve_chain(sk, None, chain, [5.0, 0.0, 0.0], tol=TOL)
    assert np.all(np.isfinite(r.pose.rotations))
    assert np.abs(r.pose.rotations).max() < 1e-9     # nothing to gain by moving
    np.testing.assert_allclose(r.error, 2.0, atol=1e-12)
    assert not r.converged and not r.reachable[0]
    # goal inside the reach, on the arm's own line: the chain must bend to get there
    r = solve_chain(sk, None, chain, [2.0, 0.0, 0.0], tol=TOL)
    assert r.converged and r.reachable[0]
    # goal just off the line, near full extension
    r = solve_chain(sk, None, chain, [2.999, 0.01, 0.0], tol=TOL)
    assert r.converged
    assert np.abs(r.pose.rotations).max() < 0.2      # small, bounded joint motion


@pytest.mark.parametrize("random_frames", [False, True])
def test_unreachable_goal_reaches_toward_it(random_frames):
    sk = straight_chain(3, 0.5, random_frames=random_frames, seed=5)
    chain = ["j0", "j1", "j2", "j3"]
    rng = np.random.default_rng(6)
    for _ in range(5):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        goal = direction * rng.uniform(2.0, 4.0)
        r = solve_chain(sk, None, chain, goal, tol=TOL)
        assert not r.converged and not r.reachable[0]
        np.testing.assert_allclose(r.reach, [1.5])
        np.testing.assert_allclose(r.error, np.linalg.norm(goal) - 1.5, atol=1e-6)
        # the arm points at the goal, straight
        tip = r.positions[0]
        np.testing.assert_allclose(tip / np.linalg.norm(tip), direction, atol=1e-5)
        assert r.iterations < 60


def test_goal_inside_minimum_reach_is_unreachable():
    # segments 1.0 and 0.3: the effector can come no nearer than 0.7 to the chain root
    from _skeletons import skeleton_from_world

    sk = skeleton_from_world(["a", "b", "c"], [-1, 0, 1],
                             np.array([[0, 0, 0], [1.0, 0, 0], [1.3, 0, 0]]))
    r = solve_chain(sk, None, ["a", "b", "c"], [0.2, 0.1, 0.0], tol=TOL)
    assert not r.reachable[0] and not r.converged
    np.testing.assert_allclose(r.error, 0.7 - np.hypot(0.2, 0.1), atol=1e-5)


def test_zero_length_segment_chain():
    # the mannequin's wrist and hand coincide: turning the wrist cannot move the hand
    from _skeletons import skeleton_from_world

    sk = skeleton_from_world(["a", "b", "c"], [-1, 0, 1],
                             np.array([[0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]]))
    r = solve_chain(sk, None, ["b", "c"], [1.0, 0.5, 0.0], tol=TOL)
    assert np.all(np.isfinite(r.pose.rotations))
    assert not r.converged and not r.reachable[0]
    np.testing.assert_allclose(r.error, 0.5, atol=1e-12)


def test_saddle_of_a_line_goal_is_escaped():
    # the effector (1, 0, 0) is the point of its sphere farthest along the goal line
    # x = 0.8, y = 0: J e = 0 there, but the line meets the sphere at (0.8, 0, ±0.6)
    sk = straight_chain(1, 1.0)
    r = solve_chain(sk, None, ["j0", "j1"], [0.8, 0.0, 0.0], direction=[0.0, 0.0, 1.0],
                    tol=TOL)
    assert r.converged and r.reachable[0]
    np.testing.assert_allclose(np.abs(r.positions[0]), [0.8, 0.0, 0.6], atol=1e-5)


def test_line_goal_lands_on_the_line(sk):
    cs = ChainSet.build(sk, [ARM])
    rest = Pose.rest(sk)
    origin = cs.effector_positions(rest) + [0.0, 0.2, 0.3]
    direction = np.array([[0.3, -0.2, 1.0]])
    r = cs.solve(rest, origin, directions=direction, tol=TOL)
    assert r.converged
    d = direction[0] / np.linalg.norm(direction[0])
    w = r.positions[0] - origin[0]
    assert np.linalg.norm(w - (w @ d) * d) <= TOL


# -- several chains at once ----------------------------------------------------------------

def test_multi_chain_stacked_solve(sk):
    rng = np.random.default_rng(8)
    chains = [["Spine2", "Spine3", "L_Collar", "L_Shoulder"],
              ["Spine2", "Spine3", "R_Collar", "R_Shoulder"],
              ["Spine2", "Spine3", "Neck", "Head"],
              ["L_Shoulder", "L_Elbow", "L_Wrist"],
              ["R_Hip", "R_Knee", "R_Ankle"]]
    cs = ChainSet.build(sk, chains)
    assert not cs.dep.all()  # the leg does not depend on the spine
    truth = _random_pose(sk, cs.dofs, 0.3, rng)
    goals = cs.effector_positions(truth)
    r = solve_chains(sk, None, chains, goals, tol=TOL)
    assert r.converged, r.errors
    assert r.errors.shape == (5,) and r.reachable.all()
    np.testing.assert_allclose(sk.joint_positions(r.pose)[cs.effectors], goals, atol=TOL)


def test_multi_chain_weights_trade_off_conflicting_goals(sk):
    # two goals that cannot both be met by the shared spine: the heavier wins
    chains = [["Spine2", "Spine3", "L_Collar"], ["Spine2", "Spine3", "R_Collar"]]
    cs = ChainSet.build(sk, chains)
    here = cs.effector_positions(Pose.rest(sk))
    goals = here + np.array([[0.0, 0.1, 0.0], [0.0, -0.1, 0.0]]) + [0.2, 0, 0]
    light = cs.solve(Pose.rest(sk), goals, weights=[1.0, 1.0])
    heavy = cs.solve(Pose.rest(sk), goals, weights=[100.0, 1.0])
    assert heavy.errors[0] < light.errors[0]
    assert heavy.errors[1] > light.errors[1]


# -- joint limits --------------------------------------------------------------------------

def test_box_limits_are_respected_and_others_make_up(sk):
    rng = np.random.default_rng(9)
    cs = ChainSet.build(sk, [ARM])
    lim = JointLimits.from_dict(sk, {"L_Shoulder": {"lower": [-0.05, -0.05, -0.05],
                                                    "upper": [0.05, 0.05, 0.05]}})
    met = 0
    for _ in range(10):
        truth = _random_pose(sk, cs.dofs, 0.4, rng)
        goal = cs.effector_positions(truth)
        r = cs.solve(Pose.rest(sk), goal, limits=lim, tol=TOL)
        assert lim.violation(r.pose.rotations) <= 1e-12
        met += r.converged
        # a goal made within the limits is always reachable within them
        truth.rotations[sk.index("L_Shoulder")] = np.clip(
            truth.rotations[sk.index("L_Shoulder")], -0.05, 0.05)
        goal = cs.effector_positions(truth)
        r = cs.solve(Pose.rest(sk), goal, limits=lim, tol=TOL)
        assert lim.violation(r.pose.rotations) <= 1e-12
        assert r.error < 1e-3
    assert met >= 1


def test_max_angle_limit(sk):
    cs = ChainSet.build(sk, [["L_Shoulder", "L_Elbow", "L_Wrist"]])
    lim = JointLimits.from_dict(sk, {"L_Shoulder": {"max_angle": 0.2},
                                     "L_Elbow": {"max_angle": 0.3}})
    # far away: the chain turns as far as its limits allow toward the goal
    goal = cs.effector_positions(Pose.rest(sk)) + [-0.3, 0.4, 0.3]
    r = cs.solve(Pose.rest(sk), goal, limits=lim, tol=TOL)
    angles = np.linalg.norm(r.pose.rotations, axis=1)
    assert angles[sk.index("L_Shoulder")] <= 0.2 + 1e-12
    assert angles[sk.index("L_Elbow")] <= 0.3 + 1e-12
    assert not r.converged
    free = cs.solve(Pose.rest(sk), goal, tol=TOL)
    assert free.error < r.error


def test_joint_limits_validation(sk):
    with pytest.raises(InputError, match="excludes its rest pose"):
        JointLimits.from_dict(sk, {"L_Knee": {"lower": [0.1, 0, 0], "upper": [1, 1, 1]}})
    with pytest.raises(InputError, match="unknown joint-limit key"):
        JointLimits.from_dict(sk, {"L_Knee": {"min": 0}})
    with pytest.raises(InputError, match="no joint named"):
        JointLimits.from_dict(sk, {"Knee": {"max_angle": 1}})
    with pytest.raises(InputError, match="limits are for 3 joints"):
        solve_chain(sk, None, ARM, [0, 0, 0], limits=JointLimits.free(3))


# -- chain validation ----------------------------------------------------------------------

def test_chain_validation_names_the_joints(sk):
    with pytest.raises(InputError, match="'L_Shoulder' is not the parent of 'L_Wrist'.*"
                                         "its parent is 'L_Elbow'"):
        validate_chain(sk, ["L_Shoulder", "L_Wrist"])
    with pytest.raises(InputError, match="'L_Wrist' is not the parent of 'L_Elbow'"):
        validate_chain(sk, ["L_Wrist", "L_Elbow"])
    with pytest.raises(InputError, match="needs a chain root and an end effector"):
        validate_chain(sk, ["L_Wrist"])
    with pytest.raises(InputError, match="list of joint names"):
        validate_chain(sk, "L_Wrist")
    with pytest.raises(InputError, match="no joint named 'L_Wirst'"):
        validate_chain(sk, ["L_Elbow", "L_Wirst"])
    np.testing.assert_array_equal(validate_chain(sk, ARM), sk.indices(ARM))
    with pytest.raises(InputError, match="same effector"):
        ChainSet.build(sk, [ARM, ["L_Elbow", "L_Wrist"]])
    with pytest.raises(InputError, match="no chains"):
        ChainSet.build(sk, [])
    with pytest.raises(InputError, match=r"targets must have shape \(1, 3\)"):
        ChainSet.build(sk, [ARM]).solve(Pose.rest(sk), np.zeros((2, 3)))
    with pytest.raises(InputError, match="NaN"):
        solve_chain(sk, None, ARM, [np.nan, 0, 0])


# -- bad input -----------------------------------------------------------------------------

@pytest.mark.parametrize("kw, match", [
    ({"tol": -1.0}, "tol must be positive"),
    ({"tol": np.nan}, "tol must be finite"),
    ({"max_iter": 0}, "max_iter must be ≥ 1"),
    ({"max_iter": "many"}, "max_iter must be an integer"),
    ({"damping": -0.1}, "damping must be ≥ 0"),
    ({"max_step": 0.0}, "max_step must be positive"),
    ({"clamp": np.nan}, "clamp must be finite"),
    ({"tolerance": 1e-3}, r"unknown IK option\(s\) \['tolerance'\]"),
    ({"direction": [1.0, 2.0]}, r"direction must have shape \(3,\)"),
    ({"limits": [1, 2]}, "limits must be a JointLimits"),
])
def test_bad_solver_options(sk, kw, match):
    with pytest.raises(InputError, match=match):
        solve_chain(sk, None, ARM, [0.5, 1.4, 0.0], **kw)


def test_bad_chains_and_poses(sk):
    goal = np.zeros((1, 3))
    with pytest.raises(InputError, match="given by its name .* or its number"):
        solve_chain(sk, None, [["Spine3", "Neck"], ["Neck", "Head"]], [0, 1, 0])  # nested
    with pytest.raises(InputError, match="chains must be a list of chains"):
        solve_chains(sk, None, None, goal)
    with pytest.raises(InputError, match="'L_Collar' is not the parent of 'R_Collar'"):
        solve_chains(sk, None, [["Spine3", "L_Collar", "R_Collar"]], goal)  # a branch
    with pytest.raises(InputError, match="pose must be a vdanim.pose.Pose"):
        solve_chain(sk, np.zeros((sk.n_joints, 3)), ARM, [0, 1, 0])
    with pytest.raises(InputError, match="given by its name"):
        sk.index(True)


def test_bad_joint_limits(sk):
    with pytest.raises(InputError, match="max_angle must be ≥ 0"):
        JointLimits.from_dict(sk, {"L_Elbow": {"max_angle": -1}})
    with pytest.raises(InputError, match="max_angle must be a number"):
        JointLimits.from_dict(sk, {"L_Elbow": {"max_angle": "wide"}})
    with pytest.raises(InputError, match="must be a dict with max_angle"):
        JointLimits.from_dict(sk, {"L_Elbow": 3})
    with pytest.raises(InputError, match="joint limits must be a dict"):
        JointLimits.from_dict(sk, [("L_Elbow", {})])
    with pytest.raises(InputError, match=r"JointLimits.lower must have shape \(3, 3\)"):
        JointLimits(np.zeros(3), np.zeros((2, 3)), np.zeros((3, 3)))
    # a dict is accepted wherever limits are, and means JointLimits.from_dict
    lim = {"L_Elbow": {"max_angle": 0.1}}
    r = solve_chain(sk, None, ARM, [0.3, 1.7, 0.3], limits=lim)
    assert np.linalg.norm(r.pose.rotations[sk.index("L_Elbow")]) <= 0.1 + 1e-12


def test_step_bound_iteration_limit_and_tolerance(sk):
    """Each step turns no joint by more than max_step; the solver stops at max_iter (and
    says it has not converged) and, with a looser tol, earlier — within that tol."""
    cs = ChainSet.build(sk, [ARM])
    rest = Pose.rest(sk)
    rng = np.random.default_rng(11)
    goal = cs.effector_positions(_random_pose(sk, cs.dofs, 0.8, rng))
    for max_step in (0.05, 0.2):
        one = cs.solve(rest, goal, max_iter=1, max_step=max_step, tol=TOL)
        assert one.iterations == 1 and not one.converged
        step = np.linalg.norm(one.pose.rotations[cs.dofs], axis=1)
        assert step.max() <= max_step + 1e-12
    capped = cs.solve(rest, goal, max_iter=3, tol=TOL)
    assert capped.iterations == 3 and not capped.converged and capped.error > TOL
    full = cs.solve(rest, goal, tol=TOL)
    loose = cs.solve(rest, goal, tol=1e-2)
    assert full.converged and loose.converged
    assert loose.iterations < full.iterations and TOL < loose.error <= 1e-2


def test_one_bone_in_closed_form_lands_where_the_iterations_do(sk):
    """A chain of one bone without limits is solved in closed form (the bone turned to its
    goal): on a line goal it lands on the line at the bone's length, on the depth branch
    nearer the effector's start; a line beyond reach: toward the line's point nearest the
    joint; a point goal: pointing at it — each where the damped least squares iterations
    land (the same chain with an inactive joint limit, which keeps the solver iterative).
    Only the bone's joint turns, by the least rotation (no twist about the bone)."""
    cs = ChainSet.build(sk, [["L_Shoulder", "L_Elbow"]])
    assert cs._one_bone
    j, e = sk.index("L_Shoulder"), sk.index("L_Elbow")
    lim = JointLimits.from_dict(sk, {"L_Shoulder": {"max_angle": 3.14}})
    rng = np.random.default_rng(5)
    for _ in range(40):
        start = _random_pose(sk, [j, sk.index("L_Collar")], 0.4, rng)
        X = sk.joint_positions(start)
        o, p0 = X[j], X[e]
        length = np.linalg.norm(p0 - o)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        t = o + rng.uniform(0.2, 1.4) * length * rng.normal(size=3) / np.sqrt(3)
        res = cs.solve(start, t[None], directions=d[None], tol=1e-9)
        it = cs.solve(start, t[None], directions=d[None], tol=1e-9, limits=lim)
        assert res.iterations == 1 and it.iterations > 1
        np.testing.assert_allclose(res.positions, it.positions, atol=1e-6)
        P = sk.joint_positions(res.pose)
        moved = np.flatnonzero(np.any(res.pose.rotations != start.rotations, axis=1))
        assert set(moved.tolist()) <= {j}
        np.testing.assert_allclose(P[e], res.positions[0], atol=1e-12)
        assert np.linalg.norm(P[e] - o) == pytest.approx(length, rel=1e-12)
        w = t - o
        foot = t - (w @ d) * d                                   # the line's point nearest o
        gap = np.linalg.norm(foot - o)
        if gap <= length:
            assert res.errors[0] < 1e-9 and res.converged and res.reachable[0]
            # the nearer of the two branches: on the start's side of the foot
            assert (P[e] - foot) @ d * ((p0 - foot) @ d) >= -1e-12
        else:
            u = (foot - o) / gap
            np.testing.assert_allclose(P[e], o + length * u, atol=1e-12)
            assert res.errors[0] == pytest.approx(gap - length, abs=1e-12)
            assert not res.reachable[0]
        # the least rotation: the world change of the joint's frame turns about a × b
        a, b = (p0 - o) / length, (P[e] - o) / length
        T0, T1 = sk.world_transforms(start)[j], sk.world_transforms(res.pose)[j]
        dR = T1[:3, :3] @ T0[:3, :3].T
        axis = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
        if np.linalg.norm(axis) > 1e-9:
            assert abs(axis @ a) < 1e-9 * max(1.0, np.linalg.norm(axis))
            np.testing.assert_allclose(dR @ a, b, atol=1e-12)
    # a point goal: the bone points at it (the effector at the bone's length toward it)
    start = Pose.rest(sk)
    o = sk.joint_positions(start)[j]
    goal = o + np.array([0.1, 0.4, 0.2])
    res = cs.solve(start, goal[None], tol=1e-9)
    P = sk.joint_positions(res.pose)[e]
    u = (goal - o) / np.linalg.norm(goal - o)
    np.testing.assert_allclose((P - o) / np.linalg.norm(P - o), u, atol=1e-12)
    it = cs.solve(start, goal[None], tol=1e-9, limits=lim)
    assert it.iterations > 1
    np.testing.assert_allclose(it.positions, res.positions, atol=1e-7)
