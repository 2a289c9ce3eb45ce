"""View-dependent posing (paper §4.3.1, Algorithm 1): pose a skeleton so that its joints,
seen through a recovered camera, land on the joints marked on a sketch — and the camera of
the sketch from its rigid marks (§4.2), alone or refined together with the pose.

Marks are ``{name: (x, y)}`` in pixels (x right, y down, origin top-left). The package:

- :mod:`vdanim.posing.chains` — the chain decomposition (:func:`decompose_chains`: one short
  chain per marked joint, ordered from the root outward; :func:`chain_groups`: the chains
  that meet at a branch and are solved together).
- :mod:`vdanim.posing.algorithm1` — Algorithm 1 (:func:`pose_to_sketch`: back-project each
  effector's mark into a ray, Eq. 3, and reach for it by IK, Eq. 4; :class:`PoseResult`),
  :func:`pose_chain` (re-run one chain) and :func:`tweak_joint` (drag one joint by hand).
- :mod:`vdanim.posing.rigid_camera` — the camera from the marks that have not moved from the
  rest pose (:func:`recover_camera_from_rigid_marks`, :class:`RigidCameraResult`), their
  rest positions (:func:`rest_points`).
- :mod:`vdanim.posing.joint_fit` — :func:`fit_camera_and_pose`: §4.2 and Algorithm 1 in turn,
  then the camera and the pose refined together (the paper's "refine a recovered view or
  pose", automatically), on the least-squares problem of
  :mod:`vdanim.posing.joint_problem` (:class:`JointProblem`).

Layering: posing imports the camera, IK, kinematics, pose and skeleton layers, never the
pipeline (:mod:`vdanim.vdd`) or the project.
"""

from vdanim.posing.algorithm1 import PoseResult, pose_chain, pose_to_sketch, tweak_joint
from vdanim.posing.chains import ChainPlan, chain_groups, decompose_chains
from vdanim.posing.joint_fit import CameraPoseResult, fit_camera_and_pose
from vdanim.posing.joint_problem import JointProblem
from vdanim.posing.rigid_camera import (
    RigidCameraResult,
    recover_camera_from_rigid_marks,
    rest_points,
)

__all__ = [
    "ChainPlan",
    "PoseResult",
    "RigidCameraResult",
    "decompose_chains",
    "chain_groups",
    "pose_to_sketch",
    "pose_chain",
    "tweak_joint",
    "recover_camera_from_rigid_marks",
    "rest_points",
    "CameraPoseResult",
    "fit_camera_and_pose",
    "JointProblem",
]
