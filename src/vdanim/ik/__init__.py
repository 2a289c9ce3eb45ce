"""Inverse kinematics on simple kinematic chains by damped least squares through the SVD.

A **chain** is a run of joints ``[c₀, c₁, …, c_k]`` (names or indices), each the parent of
the next, with no branch in between: ``c₀`` is the chain root, ``c_k`` the end effector (not
necessarily a leaf). Its **rotating joints** are ``c₀ … c_{k−1}``: turning the effector itself
does not move its position. A **goal** is a target position (3,) for the effector, in world
metres — or, with a direction, the line through that point (the error is then the distance to
the line; this is how a back-projected ray is used as a goal).

The state is the pose's exponential maps ``v`` (J, 3) (Grassia 1998). For a rotating joint i
whose parent frame has world rotation G (parent world rotation × rest rotation), a change dvᵢ
turns it at world angular velocity ω = G J_l(vᵢ) dvᵢ, so an effector at p moves by
ω × (p − oᵢ), oᵢ the joint's origin:

    ∂p/∂vᵢ = −[p − oᵢ]× G J_l(vᵢ)          (ALGORITHMS.md; J_l the SO(3) left Jacobian)

Each iteration solves J Δθ = e by damped least squares through the SVD J = U Σ Vᵀ
(Wampler 1986; Buss, *Introduction to inverse kinematics …*, 2004, Eq. 11 and §5):

    Δθ = Σᵢ σᵢ / (σᵢ² + λ²) · vᵢ uᵢᵀ e

with λ chosen by numerical filtering (Maciejewski & Klein 1988): λ² = λ_max² (1 − (σ_min/ε)²)
when σ_min < ε, else 0 — pure Gauss–Newton away from singularities, bounded steps near them —
plus a Levenberg–Marquardt term that grows when a step would increase the error, so that every
accepted step decreases it. The error e is clamped per goal (Buss 2004, §7 "clamping the
target"), the step per joint, and |v| is reparametrised to ≤ π after every step
(Grassia 1998). Several chains reaching several goals are solved at once by stacking their
Jacobians over the union of their rotating joints ([BMW87]); a joint's columns are filled for
every goal it actually moves.

Precomputation is split from the solve: :class:`ChainSet` is built once for a set of chains
(indices, the joints whose transforms must be recomputed, dependency masks) and then solves
for any pose and targets; :func:`solve_chain` and :func:`solve_chains` do both in one call.
:class:`PositionJacobian` does the same for the positions of any joints and their Jacobian
with respect to any dofs (:func:`position_jacobian` in one call).

A chain of one bone without limits is solved in closed form instead (:func:`point_bone`: the
bone turned to its goal by the least rotation), where the iterations would land.

The package: :mod:`~vdanim.ik.chains` (:class:`ChainSet`, the solve), :mod:`~vdanim.ik.bone`
(:func:`point_bone`), :mod:`~vdanim.ik.limits` (:class:`JointLimits`),
:mod:`~vdanim.ik.jacobian` (:class:`PositionJacobian`) and :mod:`~vdanim.ik.common`.
"""

from vdanim.ik.bone import point_bone
from vdanim.ik.chains import ChainSet, IKResult, solve_chain, solve_chains, validate_chain
from vdanim.ik.common import SOLVE_OPTIONS, check_ik_options, skeleton_of
from vdanim.ik.jacobian import PositionJacobian, position_jacobian
from vdanim.ik.limits import JointLimits

__all__ = [
    "JointLimits",
    "IKResult",
    "ChainSet",
    "validate_chain",
    "solve_chain",
    "solve_chains",
    "point_bone",
    "position_jacobian",
    "PositionJacobian",
    "skeleton_of",
    "check_ik_options",
    "SOLVE_OPTIONS",
]
