"""The editor's skeleton and lattice tools (paper §4.1: the embedding tool), saved in the
project folder:

- skeleton edits — add (at a position, or where a click's ray puts it: inside the mesh or
  on the plane through the parent facing the view), move, re-parent, rename, remove joints
  (:class:`vdanim.character.Character`'s edits) — write the edited character to
  ``character/edited-<hash>.npz`` (:func:`vdanim.io.save_character`, without the project's
  own surface points, which ``project.json`` keeps) and point ``character.source`` at it;
  the sketches' marks and chains follow a rename, hand-set poses (indexed by joint) are
  dropped when the joints change, and the timeline's IK pose keys are remapped to the new
  joints (a new joint unrotated);
- lattice edits — moved vertices, reassigned cell bones — write the lattice to
  ``character/lattice-<hash>.npz`` (:func:`vdanim.io.lattice_npz.save_lattice`) and set
  ``character.lattice_file``; rebuilding at another resolution sets
  ``character.lattice.resolution`` and drops the file.

Files are named by the hash of their bytes and never overwritten, so undo (which writes the
old ``character`` field back) finds the old files where they were.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from vdanim.atomic import atomic_write_bytes
from vdanim.character import Character
from vdanim.editor.session import Session
from vdanim.errors import InputError
from vdanim.io import save_character
from vdanim.io.lattice_npz import save_lattice
from vdanim.lattice import Lattice
from vdanim.project import Project
from vdanim.project.schema import CHARACTER_DIR
from vdanim.raycast import Placement, place_on_ray

__all__ = ["SKELETON_OPS", "skeleton_edit", "place_joint", "remap_pose_json",
           "timeline_with_joints", "lattice_rebuild", "lattice_move", "lattice_cell_bone",
           "locate_cell"]

SKELETON_OPS = ("add", "move", "reparent", "rename", "remove")


def _store(proj: Project, stem: str, write: Any) -> str:
    """Write a file with ``write(path)`` into a temporary name, then keep it in
    ``character/`` as ``<stem>-<hash of its bytes>.npz``; returns its project path."""
    folder = proj.root / CHARACTER_DIR
    folder.mkdir(exist_ok=True)
    tmp = folder / f".{stem}-new.npz"
    write(tmp)
    data = tmp.read_bytes()
    tmp.unlink()
    rel = f"{CHARACTER_DIR}/{stem}-{hashlib.sha256(data).hexdigest()[:16]}.npz"
    if not (proj.root / rel).is_file():
        atomic_write_bytes(proj.root / rel, data)
    return rel


def _asset_character(proj: Project) -> Character:
    """The project's character without the surface points ``project.json`` adds to it."""
    ch = proj.character()
    for name in proj.character_spec.surface_points:
        ch = ch.remove_surface_point(name)
    return ch


def place_joint(ch: Character, parent: str, ray: dict[str, Any]) -> Placement:
    """Where a click in the 3D view (its ray through the rest mesh: ``origin``,
    ``direction``, optional ``facing`` — the view's direction) puts a new joint under
    ``parent``: inside the mesh where the ray first crosses it, else on the plane through the
    parent's rest position facing the view (:func:`vdanim.raycast.place_on_ray`)."""
    p = ch.skeleton.rest_positions[ch.skeleton.index(parent)]
    return place_on_ray(ch.vertices, ch.faces, ray["origin"], ray["direction"], p,
                        ray.get("facing"))


def skeleton_edit(session: Session, op: str, args: dict[str, Any]) -> dict[str, Any]:
    """Apply one skeleton edit (``op`` in :data:`SKELETON_OPS`; ``args``: ``name``,
    ``parent``, ``position`` (3,) m or ``ray`` (a click: :func:`place_joint`), ``joint``,
    ``new_name``, ``new_parent``, ``children``) and save the edited character in the project;
    returns ``done`` (a one-line description) and, for a joint placed by a click, ``placed``
    (:class:`~vdanim.raycast.Placement`)."""
    if op not in SKELETON_OPS:
        raise InputError(f"unknown skeleton edit {op!r}; choose one of {', '.join(SKELETON_OPS)}")
    out: dict[str, Any] = {}

    def change(proj: Project) -> None:
        ch = _asset_character(proj)
        spec_points = set(proj.character_spec.surface_points)
        renamed: dict[str, str] = {}
        removed: set[str] = set()
        same_joints = True
        n_old = ch.skeleton.n_joints
        old_to_new = np.arange(n_old)
        if op == "add":
            name = args["name"]
            if name in spec_points:
                raise InputError(f"the name {name!r} is already a surface point")
            where = ""
            position = args.get("position")
            if args.get("ray") is not None:
                placed = place_joint(ch, args["parent"], args["ray"])
                position = placed.position
                out["placed"] = placed
                where = (f" inside the mesh ({100 * placed.depth:.1f} cm deep along the click)"
                         if placed.on == "mesh" else
                         " on the plane through it facing you (the click missed the model)")
            ch = ch.add_joint(name, args["parent"], position)
            same_joints = False
            out["done"] = f"added joint {name!r} under {args['parent']!r}{where}"
        elif op == "move":
            ch = ch.move_joint(args["joint"], args["position"],
                               children=args.get("children", "keep"))
            out["done"] = f"moved joint {args['joint']!r}"
        elif op == "reparent":
            ch, old_to_new = ch.reparent(args["joint"], args["new_parent"])
            same_joints = False
            out["done"] = f"re-parented {args['joint']!r} under {args['new_parent']!r}"
        elif op == "rename":
            old, new = args["joint"], args["new_name"]
            if new in spec_points:
                raise InputError(f"the name {new!r} is already a surface point")
            ch = ch.rename_joint(old, new)
            renamed[old] = new
            out["done"] = f"renamed {old!r} to {new!r}"
        else:
            joint = args["joint"]
            ch, old_to_new = ch.remove_joint(joint)
            removed.add(joint)
            same_joints = False
            out["done"] = f"removed joint {joint!r}"
        rel = _store(proj, "edited", lambda p: save_character(ch, p))
        proj.set_character_spec(replace(proj.character_spec, source=rel, skeleton=None,
                                        lattice_file=None))
        if not same_joints and proj.timeline_spec is not None:
            proj.timeline_spec = timeline_with_joints(proj.timeline_spec, old_to_new,
                                                      ch.skeleton.n_joints)
        for i, s in enumerate(proj.sketches):
            def rn(d: dict[str, Any]) -> dict[str, Any]:
                return {renamed.get(k, k): v for k, v in d.items() if k not in removed}
            chains = None if s.chains is None else [
                [renamed.get(j, j) for j in c] for c in s.chains
                if not any(j in removed for j in c)] or None
            proj.sketches[i] = replace(s, rigid_marks=rn(s.rigid_marks),
                                       joint_marks=rn(s.joint_marks), chains=chains,
                                       pose=s.pose if same_joints else None)
    session.edit(f"skeleton: {op}", change)
    session.forget()
    return out


def remap_pose_json(pose: dict[str, Any], old_to_new: np.ndarray, n_joints: int
                    ) -> dict[str, Any]:
    """A pose as JSON (``root``, ``rotations`` (J, 3), optional ``scales`` (J,)) for the
    skeleton after a joint edit: row ``i`` moves to ``old_to_new[i]`` (−1: the joint is
    gone); a new joint gets no rotation (and scale 1)."""
    rot = np.asarray(pose["rotations"], dtype=float)
    idx = np.asarray(old_to_new, dtype=np.int64)
    if rot.shape != (idx.size, 3):
        raise InputError(f"a pose of the timeline has {rot.shape[0]} joint rotations but the "
                         f"skeleton had {idx.size} joints: fix it in the timeline's JSON first")
    keep = idx >= 0
    new_rot = np.zeros((n_joints, 3))
    new_rot[idx[keep]] = rot[keep]
    out = {**pose, "rotations": new_rot.tolist()}
    if pose.get("scales") is not None:
        new_sc = np.ones(n_joints)
        new_sc[idx[keep]] = np.asarray(pose["scales"], dtype=float)[keep]
        out["scales"] = new_sc.tolist()
    return out


def timeline_with_joints(spec: dict[str, Any], old_to_new: np.ndarray, n_joints: int
                         ) -> dict[str, Any]:
    """The timeline spec with its IK keys' poses (indexed by joint) remapped after a joint
    was added, removed or re-parented (:func:`remap_pose_json`) — else the shot's IK
    segments would no longer load and the timeline could not be built."""
    segs = []
    for seg in spec["segments"]:
        if seg.get("keys"):
            seg = {**seg, "keys": [{**k, "pose": remap_pose_json(k["pose"], old_to_new,
                                                                  n_joints)}
                                   if k.get("pose") is not None else k for k in seg["keys"]]}
        segs.append(seg)
    return {**spec, "segments": segs}


def _lattice_edit(session: Session, label: str, edit: Any) -> None:
    def change(proj: Project) -> None:
        lat = edit(proj.rig().lattice, proj)
        rel = _store(proj, "lattice", lambda p: save_lattice(lat, p))
        proj.set_character_spec(replace(proj.character_spec, lattice_file=rel))
    session.edit(label, change)
    session.forget()


def lattice_rebuild(session: Session, resolution: int) -> None:
    """Rebuild the lattice at ``resolution`` cells along the character's longest side (the
    project's ``character.lattice.resolution``; a hand-edited lattice file is dropped)."""
    if not isinstance(resolution, int) or isinstance(resolution, bool) or not 2 <= resolution \
            <= 64:
        raise InputError(f"resolution must be a whole number 2–64, got {resolution!r}")

    def change(proj: Project) -> None:
        spec = proj.character_spec
        proj.set_character_spec(replace(spec, lattice={**spec.lattice, "resolution": resolution},
                                        lattice_file=None))
        proj.rig()   # built (and cached) now, so a lattice that cannot be built is refused
    session.edit(f"lattice resolution {resolution}", change)
    session.forget()


def lattice_move(session: Session, indices: Sequence[int], positions: Sequence[Sequence[float]],
                 copies: bool = True) -> None:
    """Move rest lattice vertices ``indices`` to ``positions`` (N, 3) m; with ``copies`` every
    copy of each vertex's node moves with it (:meth:`vdanim.lattice.Lattice.moved`)."""
    idx = np.asarray(indices, dtype=np.int64)
    pos = np.asarray(positions, dtype=float)

    def edit(lat: Lattice, proj: Project) -> Lattice:
        if idx.size and (idx.min() < 0 or idx.max() >= lat.n_vertices):
            raise InputError(f"lattice vertex indices must be 0..{lat.n_vertices - 1}")
        if pos.shape != (idx.size, 3):
            raise InputError(f"positions must be {idx.size} × 3, got {list(pos.shape)}")
        if not copies:
            return lat.moved(idx, pos)
        all_idx, all_pos = [], []
        for i, p in zip(idx, pos, strict=True):
            same = np.flatnonzero(lat.nodes == lat.nodes[i])
            all_idx += same.tolist()
            all_pos += [p] * len(same)
        return lat.moved(np.array(all_idx), np.array(all_pos))
    _lattice_edit(session, f"move {idx.size} lattice vertices", edit)


def lattice_cell_bone(session: Session, cells: Sequence[int], bone: str) -> None:
    """Reassign lattice ``cells`` to ``bone`` (a joint name;
    :meth:`vdanim.lattice.Lattice.with_cell_bones`)."""
    c = np.asarray(cells, dtype=np.int64)

    def edit(lat: Lattice, proj: Project) -> Lattice:
        sk = proj.character().skeleton
        if bone not in sk.names:
            raise InputError(f"no joint named {bone!r}")
        if c.size and (c.min() < 0 or c.max() >= lat.n_cells):
            raise InputError(f"cell indices must be 0..{lat.n_cells - 1}")
        return lat.with_cell_bones(c, bone, sk)
    _lattice_edit(session, f"cells → {bone}", edit)


def locate_cell(session: Session, point: Sequence[float]) -> dict[str, Any]:
    """The lattice cell holding world rest point ``point`` (3,) m (the nearest cell when it
    lies in none): its index, bone and corners."""
    rig = session.project.rig()
    lat = rig.lattice
    b = lat.bind(np.asarray(point, float)[None], clamp=True)
    cell = int(b.cells[0])
    bone = int(lat.cell_bones[cell])
    return {"cell": cell, "bone": rig.skeleton.names[bone],
            "corners": [int(v) for v in lat.tets[cell]]}

