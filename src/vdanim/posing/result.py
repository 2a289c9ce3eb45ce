"""What :func:`vdanim.posing.fit_camera_and_pose` returns: :class:`CameraPoseResult`."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from vdanim.errors import InputError
from vdanim.pose import Pose
from vdanim.posing.rigid_camera import RigidCameraResult
from vdanim.rig import Rig

__all__ = ["CameraPoseResult"]


@dataclass(frozen=True, eq=False)
class CameraPoseResult:
    """What :func:`fit_camera_and_pose` returns.

    camera: the refined :class:`vdanim.camera.Camera`; its ``fit`` holds the residuals of
        ``camera_marks`` (``fit.initial_rms``: theirs after round 0, through the first
        camera); when ``stage`` is "rigid", the first camera itself.
    pose: the :class:`~vdanim.pose.Pose`.
    residuals: {name: pixels} — every mark (rigid, posed, rejected and unused), between the
        mark and the projection of its point through ``camera``: joints at ``pose``, other
        points at their rest positions.
    rigid: the rigid marks (the root first): the first camera was fitted to these, and they
        are not posed. posed: the joint marks the chains move (every other joint mark, but
        for marked joints no chain can move, which are rigid with the root). rejected: rigid
        marks a robust first fit rejected as mis-clicks (not used after it). unused: joint
        marks that are not rigid but that explicit ``chains`` leave out, left out of the
        fits (they would pull the camera toward their starting positions); their residuals
        are reported all the same.
    camera_marks: the marks the returned camera was fitted to — every mark used, or the
        rigid ones alone when it is the first camera (none for a given ``camera=``).
    chains: the chains posed; unreachable: effectors whose ray passes beyond their
        chain's reach through the final camera.
    history: the total reprojection RMS (pixels, over every mark used: rigid and posed)
        after each step run, in order: Algorithm 1 through the first camera, the joint
        refinement, then per re-posing round Algorithm 1 and the refinement again.
    rounds: re-posing rounds run (after round 0).
    iterations: Levenberg–Marquardt iterations of the joint refinement, summed over rounds.
    stage: "rigid" — the first camera and Algorithm 1 through it (the refinement found
        nothing better, or was not run) — "joint" (the refined camera and pose) or
        "stretch" (camera, pose and bone scales refined together, ``stretch=True``).
    rigid_camera: the first camera (a :class:`RigidCameraResult`), or None when a
        starting ``camera=`` was given.
    """

    camera: Any
    pose: Pose
    residuals: dict[str, float]
    rigid: tuple[str, ...]
    posed: tuple[str, ...]
    camera_marks: tuple[str, ...]
    chains: tuple[tuple[str, ...], ...]
    history: tuple[float, ...]
    rounds: int
    iterations: int
    stage: str
    rigid_camera: RigidCameraResult | None = None
    rejected: tuple[str, ...] = ()
    unused: tuple[str, ...] = ()
    unreachable: tuple[str, ...] = ()
    character: Any = None
    objective: float | None = None
    view: str | None = None

    @property
    def bone_scales(self) -> np.ndarray:
        """(J,) the fitted bone scales: ``bone_scales[j]`` multiplies joint j's rest offset
        from its parent (``rest_local[j][:3, 3]``); 1 = unchanged (the root's, the bones no
        mark sees, and every bone without ``stretch``). The same as ``pose.scales``."""
        return self.pose.scale_factors

    @cached_property
    def vertices(self) -> np.ndarray:
        """(V, 3) the posed, stretched mesh (the character's default rig at ``pose``, its
        bone scales included: :meth:`vdanim.rig.Rig.posed_vertices`); computed on first use.
        Needs a character (not a bare skeleton)."""
        if self.character is None or not hasattr(self.character, "faces"):
            raise InputError("result.vertices needs the fit to be given a character (a mesh), "
                             "not a bare skeleton")
        return Rig.of(self.character).posed_vertices(self.pose)

    @property
    def rms(self) -> float:
        """RMS of the residuals of the marks used (all but ``rejected`` and ``unused``),
        pixels."""
        out = set(self.rejected) | set(self.unused)
        r = np.array([v for k, v in self.residuals.items() if k not in out])
        return float(np.sqrt(np.mean(r * r))) if r.size else 0.0

    @property
    def max_residual(self) -> float:
        """Largest residual of the marks used (all but ``rejected`` and ``unused``), pixels."""
        out = set(self.rejected) | set(self.unused)
        return max((v for k, v in self.residuals.items() if k not in out), default=0.0)
