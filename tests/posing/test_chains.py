"""Chain decomposition (vdanim.posing.chains): the mannequin's chains, the rules, groups."""

from __future__ import annotations

import pytest

from vdanim.errors import InputError
from vdanim.kinematics import depths
from vdanim.posing import chain_groups, decompose_chains
from vdanim.posing.chains import explicit_plan

from .helpers import MARKS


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
    root_depths = [depths(sk.parents)[sk.index(c[0])] for c in full.chains]
    assert root_depths == sorted(root_depths)
    with pytest.raises(InputError, match="max_segments"):
        decompose_chains(mannequin, MARKS, max_segments=0)


def test_decomposition_rejects_a_string(mannequin):
    with pytest.raises(InputError, match="marked must be a list of joint names"):
        decompose_chains(mannequin, "Pelvis")


def test_explicit_plan(mannequin):
    """Chains given by hand keep their order; the marked joints no chain ends at (but the
    root) are fixed; a chain must end at a marked joint."""
    sk = mannequin.skeleton
    marked = {sk.index(n): None for n in ["Pelvis", "Spine1", "L_Elbow", "L_Wrist"]}
    plan = explicit_plan(mannequin, [["L_Elbow", "L_Wrist"], ["L_Collar", "L_Shoulder",
                                                             "L_Elbow"]], marked)
    assert plan.chains == (("L_Elbow", "L_Wrist"), ("L_Collar", "L_Shoulder", "L_Elbow"))
    assert plan.fixed == ("Spine1",)
    with pytest.raises(InputError, match="ends at 'L_Shoulder', which has no mark"):
        explicit_plan(mannequin, [["L_Collar", "L_Shoulder"]], marked)
    with pytest.raises(InputError, match="chains must be a list of chains"):
        explicit_plan(mannequin, "L_Wrist", marked)
