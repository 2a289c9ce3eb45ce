"""Loading and saving whole characters: the one entry point that picks a loader by the
source (``"mannequin"``, a glTF/GLB file, an OBJ/PLY mesh with a skeleton JSON, or vdanim's own
``.npz``), and :func:`save_character` for the lossless ``.npz``.

The model layer (:mod:`vdanim.character`) never imports this package; io imports the model.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

from vdanim.character import Character
from vdanim.errors import AssetError, InputError
from vdanim.io.character_npz import load_character_npz
from vdanim.io.character_npz import save_character as write_character_npz
from vdanim.io.gltf import load_gltf
from vdanim.io.mannequin import load_mannequin
from vdanim.io.meshfile import read_mesh
from vdanim.io.skeleton_json import load_skeleton
from vdanim.skeleton import Skeleton

__all__ = ["load_character", "save_character"]


def save_character(character: Character, path: str | os.PathLike[str]) -> Path:
    """Save ``character`` losslessly to a vdanim character file ``.npz`` (atomic write; see
    :mod:`vdanim.io.character_npz`); :func:`load_character` reads it back."""
    if not isinstance(character, Character):
        raise InputError(f"save_character needs a Character, got {type(character).__name__}")
    if Path(path).suffix.lower() != ".npz":
        raise InputError(f"a character is saved as .npz (load_character reads it back by "
                         f"that suffix), not {str(path)!r}")
    return write_character_npz(character, path)


def load_character(
    source: str | os.PathLike[str],
    *,
    skeleton: str | os.PathLike[str] | Skeleton | None = None,
    skin: int | str | None = None,
    name: str | None = None,
) -> Character:
    """Load a character.

    source:
        ``"mannequin"`` — the bundled wooden mannequin (:mod:`vdanim.io.mannequin`);
        a ``.glb``/``.gltf`` path — a skinned glTF 2.0 asset (:mod:`vdanim.io.gltf`; pick a
        skin with ``skin=`` when the file has several);
        an ``.obj``/``.ply`` path — a mesh, with ``skeleton=`` a skeleton JSON path or a
        :class:`Skeleton` (:mod:`vdanim.io.skeleton_json`); no skin weights;
        a ``.npz`` path — a character saved by :func:`save_character`.
    name: optional label (default: the file's stem).

    Raises :class:`AssetError` (naming the file and the joint/node/vertex) for a bad asset and
    :class:`InputError` for an unknown source or a missing file.
    """
    if not isinstance(source, str | os.PathLike):
        raise InputError(f"source must be 'mannequin' or a file path, got {source!r}")
    if skeleton is not None and not isinstance(skeleton, str | os.PathLike | Skeleton):
        raise InputError(f"skeleton must be a skeleton JSON path or a Skeleton, got {skeleton!r}")
    if isinstance(source, str) and source.strip().lower() in ("mannequin", "mannequin:wooden"):
        if skeleton is not None:
            raise InputError("the mannequin has its own skeleton; do not pass skeleton=")
        ch = load_mannequin()
        return ch if name is None else replace(ch, name=name)

    path = Path(source)
    suffix = path.suffix.lower()
    known = (".glb", ".gltf", ".obj", ".ply", ".npz")
    if suffix not in known:
        raise InputError(
            f"cannot load a character from {str(source)!r}: use 'mannequin' or a file ending "
            f"in {', '.join(known)}"
        )
    if not path.is_file():
        raise InputError(f"no such file: {path}")
    if suffix in (".glb", ".gltf"):
        if skeleton is not None:
            raise InputError("a glTF file carries its own skeleton; do not pass skeleton=")
        return load_gltf(path, skin=skin, name=name)
    if suffix == ".npz":
        ch = load_character_npz(path)
        return ch if name is None else replace(ch, name=name)
    # mesh + skeleton JSON
    if skeleton is None:
        raise InputError(
            f"{path.name} is a bare mesh (no skeleton): pass its skeleton JSON file "
            "(`vdanim new DIR --character MESH --skeleton SKELETON.json`; in Python, "
            "skeleton='skeleton.json')"
        )
    sk = skeleton if isinstance(skeleton, Skeleton) else load_skeleton(skeleton)
    V, F = read_mesh(path)
    try:
        return Character(V, F, sk, name=name or path.stem, source=str(path),
                         meta={"skeleton": None if isinstance(skeleton, Skeleton)
                               else str(skeleton)})
    except AssetError as exc:
        raise AssetError(f"{path}: {exc}") from None
