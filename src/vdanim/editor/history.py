"""Undo and redo for the editor: each edit is recorded as the parts of ``project.json`` it
changed (a sketch, the character, the view sphere, the camera path, the timeline, the
render settings), with their values before and after.

Undo writes the *before* values back under the project's write lock, redo the *after*
values — each part only if it still holds what the edit left there: when the CLI or another
tab has changed it since, undo refuses with a message (a 409) rather than overwrite that
work. Parts are JSON values as ``project.json`` holds them, so an undone edit is exactly the
file as it was.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from vdanim.project import CharacterSpec, Project, ProjectError, SketchSpec
from vdanim.project.schema import (
    PROJECT_FILE,
    check_camera_path,
    check_render,
    check_timeline,
    check_view_sphere,
)

__all__ = ["Change", "Entry", "History", "ConflictError", "parts_of", "diff_parts",
           "apply_parts", "MAX_ENTRIES"]

#: how many edits undo remembers
MAX_ENTRIES = 200


class ConflictError(ProjectError):
    """The part an undo or redo would write back has been changed elsewhere since."""


@dataclass(frozen=True)
class Change:
    """One part of project.json: key (``"sketch:NAME"``, ``"character"``, ``"view_sphere"``,
    ``"camera_path"``, ``"timeline"``, ``"render"``), its JSON value before and after (None:
    absent)."""

    key: str
    before: Any
    after: Any


@dataclass(frozen=True)
class Entry:
    """One edit: what the user did (``label``) and the parts it changed."""

    label: str
    changes: tuple[Change, ...]


def parts_of(proj: Project) -> dict[str, Any]:
    """{part key: JSON value} of a project (see :class:`Change`)."""
    d = proj.to_dict()
    out: dict[str, Any] = {f"sketch:{s['name']}": s for s in d["sketches"]}
    out["sketch-order"] = [s["name"] for s in d["sketches"]]
    for k in ("character", "view_sphere", "camera_path", "timeline", "render"):
        out[k] = d.get(k)
    return out


def diff_parts(before: Mapping[str, Any], after: Mapping[str, Any]) -> tuple[Change, ...]:
    """The parts that differ between two :func:`parts_of` snapshots."""
    keys = list(dict.fromkeys([*before, *after]))
    return tuple(Change(k, before.get(k), after.get(k)) for k in keys
                 if before.get(k) != after.get(k))


def apply_parts(proj: Project, values: Mapping[str, Any]) -> None:
    """Set parts of ``proj`` (a project opened for editing) to ``values`` ({key: JSON or
    None}), each checked as loading ``project.json`` checks it."""
    file = PROJECT_FILE
    by_name = {s.name: i for i, s in enumerate(proj.sketches)}
    for key, value in values.items():
        if key.startswith("sketch:"):
            name = key[len("sketch:"):]
            if value is None:
                if name in by_name:
                    proj.sketches = [s for s in proj.sketches if s.name != name]
                    by_name = {s.name: i for i, s in enumerate(proj.sketches)}
                continue
            spec = SketchSpec.from_dict(value, f"sketches[{name!r}]", file)
            if name in by_name:
                proj.sketches[by_name[name]] = spec
            else:
                proj.sketches.append(spec)
                by_name[name] = len(proj.sketches) - 1
        elif key == "sketch-order":
            if value is not None:
                order = {n: i for i, n in enumerate(value)}
                proj.sketches.sort(key=lambda s: order.get(s.name, len(order)))
        elif key == "character":
            proj.set_character_spec(CharacterSpec.from_dict(value, file))
        elif key == "view_sphere":
            proj.view_sphere = check_view_sphere(dict(value or {}), file)
        elif key == "camera_path":
            proj.camera_path_spec = None if value is None else check_camera_path(dict(value),
                                                                                  file)
        elif key == "timeline":
            proj.timeline_spec = None if value is None else check_timeline(dict(value), file)
        elif key == "render":
            proj.render = check_render(dict(value or {}), file)
        else:
            raise ProjectError(f"unknown part of project.json {key!r}")


class History:
    """The editor's undo and redo stacks (thread-safe; shared by every tab of one server)."""

    def __init__(self, max_entries: int = MAX_ENTRIES) -> None:
        self._undo: list[Entry] = []
        self._redo: list[Entry] = []
        self._lock = threading.Lock()
        self.max_entries = max_entries

    def push(self, entry: Entry) -> None:
        """Record a new edit (forgets what could be redone)."""
        if not entry.changes:
            return
        with self._lock:
            self._undo.append(entry)
            del self._undo[:-self.max_entries]
            self._redo.clear()

    def peek(self, which: str) -> Entry | None:
        with self._lock:
            stack = self._undo if which == "undo" else self._redo
            return stack[-1] if stack else None

    def moved(self, which: str) -> None:
        """The top of ``which`` ("undo" or "redo") was applied: move it to the other stack."""
        with self._lock:
            src, dst = (self._undo, self._redo) if which == "undo" else (self._redo, self._undo)
            dst.append(src.pop())

    def summary(self) -> dict[str, Any]:
        """JSON-safe: how many steps each way and the labels of the next ones."""
        with self._lock:
            return {"undo": len(self._undo), "redo": len(self._redo),
                    "next_undo": self._undo[-1].label if self._undo else None,
                    "next_redo": self._redo[-1].label if self._redo else None}


def check_unchanged(proj: Project, entry: Entry, which: str) -> dict[str, Any]:
    """The values undo (``which="undo"``) or redo writes for ``entry``, after checking that
    every part still holds what the edit (or the undo) left there; else
    :class:`ConflictError`."""
    now = parts_of(proj)
    out = {}
    for c in entry.changes:
        expect, target = (c.after, c.before) if which == "undo" else (c.before, c.after)
        if now.get(c.key) != expect:
            what = c.key.replace("sketch:", "sketch ")
            raise ConflictError(f"cannot {which} {entry.label!r}: {what} has been changed "
                                "elsewhere since (another tab or a vdanim command); nothing "
                                "was changed")
        out[c.key] = target
    return out
