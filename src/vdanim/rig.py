"""The rig: a character, the tetrahedral lattice that carries its mesh, and the binding of the
mesh in that lattice — built once, frozen, and passed to every stage that moves the mesh
(posing's lattice, Algorithm 2, the view sphere's blends, the timeline, the exporter).

Paper §4.1/§4.3.1: every lattice cell belongs to one bone; the lattice vertices follow the
bones by bones blending (:func:`vdanim.lattice.skin_lattice`), the mesh follows the lattice by
its barycentric coordinates (``B (V, L)``, :class:`~vdanim.lattice.binding.Binding`):

    mesh(pose, key) = B · skin(L, pose) + w ∘ (B · R(pose) o)

with ``o (L, 3)`` a key deformation's offsets in their bones' frames
(:class:`KeyDeformation`), ``R (L, 3, 3)`` the blended rotations of the lattice vertices'
bones and ``w (V,)`` its radial-decay weights.

Squash and stretch: a pose's bone scales (:attr:`vdanim.pose.Pose.scales`) stretch each
bone's cells about its joint before the bones move them
(:meth:`vdanim.skeleton.Skeleton.bone_stretches`): ``skin(L, pose)`` is then
``Σ_k w_k M_k S_k L``, while the offsets ``o`` rotate with their bones and are not scaled
(``R`` comes from the rigid part of the bone motions).

:meth:`Rig.of` gives a character's default rig (lattice built with default options, once per
character); a project builds its own with its lattice settings (:meth:`Rig.build`, or
:meth:`Rig.from_lattice` for a lattice loaded from its cache).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from vdanim.errors import InputError, as_points
from vdanim.lattice import BLENDS, Lattice, build_lattice, lattice_rotations, skin_lattice
from vdanim.lattice.binding import Binding
from vdanim.pose import Pose, check_scales
from vdanim.skeleton import Skeleton

if TYPE_CHECKING:   # the character module builds default rigs, so rig must not import it
    from vdanim.character import Character

__all__ = ["Rig", "KeyDeformation", "posed_lattice"]


@dataclass(frozen=True, eq=False)
class KeyDeformation:
    """A key deformation: lattice offsets in the frames of their bones.

    offsets: (L, 3) metres, each lattice vertex's offset rotated back by the blended rotation
    of its bones (so at the rest pose they are world offsets). vertex_weights: (V,) radial
    decay weights of the mesh vertices, or None (every vertex follows the lattice fully).
    blend: the lattice blend the offsets were made with (their rotations are the same for
    both blends; kept so the mesh is evaluated the way it was made).
    bone_scales: (J,) > 0 the key's proportions (squash and stretch), or None (every 1): the
        key's mesh is made at the pose with its scales multiplied by these
        (:meth:`stretched`), so the bones are scaled about their parent joints and the cells
        of a bone scale with it. Blends weigh them in log space like the offsets
        (:class:`vdanim.blending.MeshBlender`: exp Σ wᵢ log sᵢ, the weight left over is
        no stretch). A fit's scales are also on its pose (``Pose.scales``); put them in
        one place, not both.
    """

    offsets: np.ndarray
    vertex_weights: np.ndarray | None = None
    blend: str = "linear"
    bone_scales: np.ndarray | None = None

    def __post_init__(self) -> None:
        o = np.array(as_points("offsets", self.offsets, (None, 3)))
        o.setflags(write=False)
        object.__setattr__(self, "offsets", o)
        if self.vertex_weights is not None:
            w = np.array(as_points("vertex_weights", self.vertex_weights, (None,)))
            if np.any(w < 0) or np.any(w > 1):
                raise InputError("vertex_weights must lie in [0, 1]")
            w.setflags(write=False)
            object.__setattr__(self, "vertex_weights", w)
        if self.blend not in BLENDS:
            raise InputError(f"unknown blend {self.blend!r}; choose one of {', '.join(BLENDS)}")
        if self.bone_scales is not None:
            b = check_scales("bone_scales", self.bone_scales, np.size(self.bone_scales))
            b.setflags(write=False)
            object.__setattr__(self, "bone_scales", b)

    def stretched(self, pose: Pose) -> Pose:
        """``pose`` with this key's bone scales multiplied into its own (``pose`` itself
        without bone scales)."""
        if self.bone_scales is None:
            return pose
        if self.bone_scales.shape != (pose.n_joints,):
            raise InputError(f"the key deformation has {self.bone_scales.shape[0]} bone scales "
                             f"but the pose has {pose.n_joints} joints")
        return pose.with_scales(pose.scale_factors * self.bone_scales)

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], blend: str = "linear"
                    ) -> KeyDeformation:
        """The key deformation of :meth:`to_arrays` (``offsets``; ``vertex_weights`` and
        ``bone_scales`` when saved)."""
        if "offsets" not in arrays:
            raise InputError("the saved key deformation has no 'offsets' array")
        return cls(arrays["offsets"], arrays.get("vertex_weights"), blend,
                   arrays.get("bone_scales"))

    @classmethod
    def zero(cls, lattice: Lattice, blend: str = "linear") -> KeyDeformation:
        """No deformation: the posed mesh model itself."""
        return cls(np.zeros((lattice.n_vertices, 3)), None, blend)

    @classmethod
    def from_world(cls, lattice: Lattice, skeleton: Skeleton, pose: Pose,
                   world_offsets: np.ndarray, vertex_weights: np.ndarray | None = None,
                   blend: str = "linear") -> KeyDeformation:
        """The key deformation of world lattice offsets (L, 3) made at ``pose``."""
        d = as_points("world_offsets", world_offsets, (lattice.n_vertices, 3))
        R = lattice_rotations(lattice, _rigid_transforms(lattice, skeleton, pose))
        return cls(np.einsum("lji,lj->li", R, d), vertex_weights, blend)

    def to_world(self, lattice: Lattice, skeleton: Skeleton, pose: Pose) -> np.ndarray:
        """(L, 3) world lattice offsets at ``pose``: ``R_l(pose) · offsets_l``."""
        self.check(lattice)
        R = lattice_rotations(lattice, _rigid_transforms(lattice, skeleton, pose))
        return np.einsum("lij,lj->li", R, self.offsets)

    def lattice_positions(self, lattice: Lattice, skeleton: Skeleton, pose: Pose) -> np.ndarray:
        """(L, 3) the deformed lattice at ``pose``: skin(lattice, pose) + world offsets."""
        lattice.check_skeleton(skeleton)
        return (posed_lattice(lattice, skeleton, self.stretched(pose), self.blend)
                + self.to_world(lattice, skeleton, pose))

    def check(self, lattice: Lattice, n_vertices: int | None = None) -> None:
        """Raise :class:`InputError` unless the offsets are for ``lattice`` (and the decay
        weights for a mesh of ``n_vertices``)."""
        if self.offsets.shape[0] != lattice.n_vertices:
            raise InputError(f"the key deformation has offsets for {self.offsets.shape[0]} "
                             f"lattice vertices but the lattice has {lattice.n_vertices}; "
                             "it was made on another lattice")
        if (n_vertices is not None and self.vertex_weights is not None
                and self.vertex_weights.shape[0] != n_vertices):
            raise InputError(f"the key deformation has decay weights for "
                             f"{self.vertex_weights.shape[0]} mesh vertices but the mesh has "
                             f"{n_vertices}")

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Arrays to save (``offsets``, and ``vertex_weights`` and ``bone_scales`` when there
        are any); :meth:`from_arrays` reads them back."""
        out = {"offsets": np.asarray(self.offsets)}
        if self.vertex_weights is not None:
            out["vertex_weights"] = np.asarray(self.vertex_weights)
        if self.bone_scales is not None:
            out["bone_scales"] = np.asarray(self.bone_scales)
        return out


def _rigid_transforms(lattice: Lattice, skeleton: Skeleton, pose: Pose) -> np.ndarray:
    lattice.check_skeleton(skeleton)
    return skeleton.bone_transforms(pose, stretch=False)


def posed_lattice(lattice: Lattice, skeleton: Skeleton, pose: Pose,
                  blend: str = "linear") -> np.ndarray:
    """(L, 3) the lattice vertices carried by the bones at ``pose``, its bone scales
    included: each bone's cells stretched about its joint (``Skeleton.bone_stretches``),
    then moved rigidly (:func:`vdanim.lattice.skin_lattice` with ``stretches``; for the
    dual-quaternion blend the stretch is blended linearly first)."""
    M = skeleton.bone_transforms(pose, stretch=False)
    S = skeleton.bone_stretches(pose.scales) if pose.is_stretched else None
    return skin_lattice(lattice, M, blend, stretches=S)


@dataclass(frozen=True, eq=False)
class Rig:
    """A character (``V (V, 3)``, ``F (F, 3)``, skeleton, skin), its lattice and the binding
    of its rest mesh in the lattice. Frozen: build it once, pass it everywhere.

    Build with :meth:`of` (the character's default rig), :meth:`build` (a lattice built with
    options) or :meth:`from_lattice` (a lattice you have, e.g. loaded from a file).
    """

    character: Character
    lattice: Lattice
    binding: Binding

    def __post_init__(self) -> None:
        if not isinstance(self.lattice, Lattice):
            raise InputError(f"a Rig needs a Lattice, got {type(self.lattice).__name__}")
        self.lattice.check_skeleton(self.character.skeleton)
        if self.binding.n_points != self.character.n_vertices:
            raise InputError(f"the rig's binding holds {self.binding.n_points} points but the "
                             f"character has {self.character.n_vertices} vertices")

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def of(cls, source: Any) -> Rig:
        """``source`` itself if it is a Rig, else the default rig of the character
        ``source`` (:attr:`vdanim.character.Character.default_rig`, built once)."""
        if isinstance(source, Rig):
            return source
        rig = getattr(source, "default_rig", None)
        if not isinstance(rig, Rig):
            raise InputError(f"expected a Character or a Rig, got {type(source).__name__}")
        return rig

    @classmethod
    def build(cls, character: Character, **lattice_options: Any) -> Rig:
        """The rig of ``character`` with a lattice built by
        :func:`vdanim.lattice.build_lattice` with ``lattice_options`` (around its mesh,
        following its skin where it has one)."""
        lat = build_lattice(character.vertices, character.skeleton, faces=character.faces,
                            skin_joints=character.skin_joints,
                            skin_weights=character.skin_weights, **lattice_options)
        return cls.from_lattice(character, lat)

    @classmethod
    def from_lattice(cls, character: Character, lattice: Lattice) -> Rig:
        """The rig of ``character`` carried by ``lattice`` (its rest mesh bound in it)."""
        if not isinstance(lattice, Lattice):
            raise InputError(f"a Rig needs a Lattice, got {type(lattice).__name__}")
        lattice.check_skeleton(character.skeleton)
        return cls(character, lattice, lattice.bind(character.vertices))

    # -- evaluation --------------------------------------------------------------------------
    @property
    def skeleton(self) -> Skeleton:
        return self.character.skeleton

    @property
    def n_vertices(self) -> int:
        return self.character.n_vertices

    @property
    def vertices(self) -> np.ndarray:
        """(V, 3) the character's rest mesh."""
        return self.character.vertices

    @property
    def faces(self) -> np.ndarray:
        """(F, 3) the character's triangles."""
        return self.character.faces

    def bone_transforms(self, pose: Pose, stretch: bool = True) -> np.ndarray:
        """(J, 4, 4) rest → posed world motions of the bones (stretch=False: the rigid part,
        see :meth:`vdanim.skeleton.Skeleton.bone_transforms`)."""
        return self.skeleton.bone_transforms(pose, stretch)

    def posed_lattice(self, pose: Pose, blend: str = "linear") -> np.ndarray:
        """(L, 3) the lattice vertices carried by the bones at ``pose`` (bones blending; the
        pose's bone scales stretch each bone's cells about its joint, :func:`posed_lattice`)."""
        return posed_lattice(self.lattice, self.skeleton, pose, blend)

    def posed_vertices(self, pose: Pose, blend: str = "linear") -> np.ndarray:
        """(V, 3) the paper's *posed mesh model*: the mesh carried by the lattice as the
        skeleton takes ``pose`` (§4.3.1)."""
        return self.binding.apply(self.posed_lattice(pose, blend))

    def deformed_vertices(self, pose: Pose, key: KeyDeformation | None = None) -> np.ndarray:
        """(V, 3) the *deformed mesh model* at ``pose``: ``B · skin(L, pose) + w ∘ (B · R(pose)
        o)``; with ``key`` None the posed mesh model."""
        if key is None:
            return self.posed_vertices(pose)
        if not isinstance(key, KeyDeformation):
            raise InputError(f"key must be a KeyDeformation or None, got {type(key).__name__}")
        key.check(self.lattice, self.n_vertices)
        mesh = self.posed_vertices(key.stretched(pose), key.blend)
        d = self.binding.apply(key.to_world(self.lattice, self.skeleton, pose))
        if key.vertex_weights is not None:
            d = d * key.vertex_weights[:, None]
        return mesh + d
