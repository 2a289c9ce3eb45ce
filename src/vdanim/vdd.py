"""The paper's *view-dependent deformation (VDD) system* (§3–4) under its own name: one sketch →
one key viewpoint with its key deformation.

The pieces live where their layer is — the data in :mod:`vdanim.sketch` (:class:`Sketch`,
:class:`ViewDependentModel`), the stages in :mod:`vdanim.stages` (:func:`build_model` and the
stage functions it runs); this module gathers them under the paper's name, as
``vdanim.vdd.build_model(character, sketch, ...)``.
"""

from vdanim.sketch import Sketch, ViewDependentModel, model_from_pose
from vdanim.stages import (
    StageResult,
    build_model,
    camera_stage,
    deformation_stage,
    key_model,
    pose_stage,
)

__all__ = ["Sketch", "ViewDependentModel", "model_from_pose", "build_model", "StageResult",
           "camera_stage", "pose_stage", "deformation_stage", "key_model"]
