"""Making, opening and changing a project folder: :func:`create_project` (built in a temporary
folder and renamed into place, so a failed ``vdanim new`` leaves nothing half-made),
:func:`load_project` (``project.json`` read with io's JSON rules and validated) and
:func:`edit_project` (read, change and write under the project's write lock).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from vdanim.atomic import atomic_write_bytes, remove_stale
from vdanim.errors import VdanimError
from vdanim.io import load_character
from vdanim.io.files import read_regular
from vdanim.io.gltf_container import gltf_dependencies
from vdanim.io.jsonfile import read_json
from vdanim.project.lock import DEFAULT_TIMEOUT_S, project_lock
from vdanim.project.schema import (
    CHARACTER_DIR,
    PROJECT_FILE,
    SKETCH_DIR,
    CharacterSpec,
    ProjectError,
)
from vdanim.project.workspace import Project

__all__ = ["create_project", "load_project", "edit_project", "MAX_ASSET_BYTES",
           "MAX_PROJECT_BYTES"]

#: the largest file `new` copies into a project (a character asset, a buffer, a texture)
MAX_ASSET_BYTES = 1 << 30
#: the largest project.json read
MAX_PROJECT_BYTES = 64 << 20


def create_project(folder: str | os.PathLike[str], character: str = "mannequin", *,
                   skeleton: str | os.PathLike[str] | None = None, name: str | None = None,
                   exist_ok: bool = False) -> Project:
    """Create a project folder with ``project.json``, ``sketches/`` and the character asset
    copied into ``character/`` (the files a glTF references and an OBJ/PLY's skeleton JSON
    come along; each must be inside the asset's folder). ``character``: "mannequin" or an
    asset path. ``folder`` may exist without a ``project.json``.

    The project is built in a temporary folder beside ``folder`` and moved into place at the
    end, ``project.json`` last: a failure (a bad asset, a full disk, Ctrl-C) leaves no
    project behind, and trying again works."""
    root = Path(folder)
    if (root / PROJECT_FILE).exists() and not exist_ok:
        raise ProjectError(f"{root / PROJECT_FILE} already exists; open it instead, or choose "
                           "another folder")
    if root.exists() and not root.is_dir():
        raise ProjectError(f"{root} exists and is not a folder")
    source, skel_rel, to_copy = _character_files(character, skeleton)
    parent = root.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{root.name}.new-", dir=parent))
    try:
        (tmp / SKETCH_DIR).mkdir()
        for src, rel in to_copy:
            dest = tmp / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(dest, read_regular(src, what=str(src), max_bytes=MAX_ASSET_BYTES,
                                                  error=ProjectError))
        proj = Project(tmp, name or root.resolve().name, CharacterSpec(source, skel_rel))
        proj.save()
        _move_into_place(tmp, root)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return load_project(root)


def _character_files(character: str, skeleton: str | os.PathLike[str] | None
                     ) -> tuple[str, str | None, list[tuple[Path, Path]]]:
    """(character.source, character.skeleton, [(file to copy, its path in the project)])."""
    source = str(character)
    if source.strip().lower().startswith("mannequin"):
        if skeleton is not None:
            raise ProjectError("the mannequin has its own skeleton; do not pass --skeleton")
        return source, None, []
    src = Path(source)
    if not src.is_file():
        raise ProjectError(f"{src}: no such character file")
    try:  # check it loads (and what it references) before anything is created
        load_character(src, skeleton=skeleton)
        refs = gltf_dependencies(src) if src.suffix.lower() in (".gltf", ".glb") else []
    except VdanimError as exc:
        raise ProjectError(str(exc)) from None
    home = Path(CHARACTER_DIR)
    to_copy = [(src, home / src.name)]
    to_copy += [(src.parent / r, home / r) for r in refs]   # checked relative paths
    skel_rel = None
    if skeleton is not None:
        sk = Path(skeleton)
        to_copy.append((sk, home / sk.name))
        skel_rel = (home / sk.name).as_posix()
    return (home / src.name).as_posix(), skel_rel, to_copy


def _move_into_place(tmp: Path, root: Path) -> None:
    """Move the built project ``tmp`` to ``root``: a rename when ``root`` does not exist,
    else its entries one by one into ``root``, ``project.json`` last."""
    if not root.exists():
        os.rename(tmp, root)
        return
    for entry in sorted(tmp.iterdir(), key=lambda p: p.name == PROJECT_FILE):
        dest = root / entry.name
        if entry.is_dir() and dest.is_dir():
            for sub in entry.rglob("*"):
                if sub.is_file():
                    target = dest / sub.relative_to(entry)
                    target.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(sub, target)
        else:
            os.replace(entry, dest)


def load_project(folder: str | os.PathLike[str]) -> Project:
    """Open a project folder (or its ``project.json``) and validate it."""
    p = Path(folder)
    if p.name == PROJECT_FILE and p.is_file():
        p = p.parent
    file = p / PROJECT_FILE
    if not file.is_file():
        hint = ("create one with `vdanim new " + str(p) + "`") if not p.exists() or p.is_dir() \
            else "give the project folder"
        raise ProjectError(f"{file}: no project here; {hint}")
    data = read_json(file, max_bytes=MAX_PROJECT_BYTES, error=ProjectError)
    return Project.from_dict(data, p, str(file))


@contextmanager
def edit_project(folder: str | os.PathLike[str], timeout: float = DEFAULT_TIMEOUT_S, *,
                 like: Project | None = None) -> Iterator[Project]:
    """Change a project safely: under its write lock, ``project.json`` is read afresh, the
    ``with`` block changes the :class:`Project` it yields, and it is saved (checked, then
    written atomically) when the block ends without an error — nothing is saved otherwise.
    Two commands editing one project wait for each other instead of losing an edit; the
    temporary files of a save that was killed are removed first.

    like: a :class:`Project` of the same folder already open (the editor's): its loaded
    character and rig are reused when the fresh ``project.json`` has the same character
    (:meth:`Project.share_character`)."""
    with project_lock(folder, timeout):
        remove_stale(folder)   # a killed save's temporary project.json (kill -9 mid-write)
        proj = load_project(folder)
        if like is not None:
            proj.share_character(like)
        yield proj
        proj.save()
