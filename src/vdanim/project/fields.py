"""The one validator of the JSON files vdanim reads (``project.json``, marks files, keypoint
files): :class:`Fields` reads typed fields from a JSON object and names what is wrong by its
path in the file (``sketches[2].rigid_marks['Pelvis']``) — JSON has its own types (a number,
a string, an object), which the argument checks of :mod:`vdanim.errors` (for Python callers)
do not speak — and :class:`ProjectError`, the error every such message is raised as."""

from __future__ import annotations

import difflib
import json
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

from vdanim.errors import InputError

__all__ = ["ProjectError", "Fields", "MAX_SIZE_PX", "is_num", "kind_of", "short"]

#: largest width or height (pixels) of a sketch or a render: far beyond any drawing (a 50 MP
#: sketch, the image reader's limit, is ~8660 × 5773) yet small enough that pixel arithmetic on
#: it stays exact and a size of 10³⁰ is refused here, not deep in a stage
MAX_SIZE_PX = 100_000


class ProjectError(InputError):
    """The project folder or its ``project.json`` is wrong; the message names the file and
    the field, and says what to do."""



# ------------------------------------------------------------------------------------------
# validation helpers: every error names the field as a path, e.g. sketches[2].rigid_marks
# ------------------------------------------------------------------------------------------
class Fields:
    """Typed reads from one JSON object at ``where`` (a field path), naming what is wrong."""

    def __init__(self, data: Any, where: str, file: str, allowed: Sequence[str]) -> None:
        self.file, self.where = file, where
        if not isinstance(data, Mapping):
            self.fail(f"{where or 'the file'} must be a JSON object, got {kind_of(data)}")
        self.data = data
        unknown = [k for k in data if k not in allowed]
        if unknown:
            k = unknown[0]
            near = difflib.get_close_matches(str(k), allowed, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else \
                f"; known fields: {', '.join(allowed)}"
            self.fail(f"{self.path(k)} is not a known field{hint}")

    def path(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else str(key)

    def fail(self, msg: str) -> None:
        raise ProjectError(f"{self.file}: {msg}")

    def has(self, key: str) -> bool:
        return key in self.data and self.data[key] is not None

    def raw(self, key: str, default: Any = None, *, required: bool = False) -> Any:
        if key not in self.data or (required and self.data[key] is None):
            if required:
                self.fail(f"{self.path(key)} is missing")
            return default
        return self.data[key]

    def str_(self, key: str, default: str | None = None, *, required: bool = False,
             choices: Sequence[str] | None = None) -> str | None:
        v = self.raw(key, default, required=required)
        if v is None:
            return None
        if not isinstance(v, str):
            self.fail(f"{self.path(key)} must be a string, got {kind_of(v)}")
        if choices is not None and v not in choices:
            self.fail(f"{self.path(key)} is {v!r}; choose one of {', '.join(choices)}")
        return v

    def num(self, key: str, default: float | None = None, *, required: bool = False,
            positive: bool = False) -> float | None:
        v = self.raw(key, default, required=required)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            self.fail(f"{self.path(key)} must be a finite number, got {kind_of(v)}")
        if positive and not v > 0:
            self.fail(f"{self.path(key)} must be positive, got {v}")
        return float(v)

    def relative_path(self, key: str) -> str | None:
        """A path of a file in the project: a relative path, ``/``-separated, with no ``..``
        part (every path in project.json stays inside the project's folder; symbolic links
        are checked when the file is used)."""
        v = self.str_(key)
        if v is None:
            return None
        if (not v or "\x00" in v or v.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", v)
                or "://" in v or ".." in re.split(r"[/\\]", v)):
            self.fail(f"{self.path(key)} is {v!r}; a path in project.json must be relative to "
                      "the project folder and stay inside it (no absolute path, no '..'): "
                      "copy the file into the project")
        return v

    def bool_(self, key: str, default: bool = False) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            self.fail(f"{self.path(key)} must be true or false, got {kind_of(v)}")
        return v

    def xy(self, value: Any, where: str) -> tuple[float, float]:
        if (not isinstance(value, list | tuple) or len(value) != 2
                or not all(is_num(c) for c in value)):
            self.fail(f"{where} must be a pixel position [x, y], got {short(value)}")
        return float(value[0]), float(value[1])

    def size(self, key: str, *, required: bool = False) -> tuple[int, int] | None:
        v = self.raw(key, None, required=required)
        if v is None:
            return None
        if (not isinstance(v, list | tuple) or len(v) != 2
                or not all(isinstance(c, int) and not isinstance(c, bool) and c > 0 for c in v)):
            self.fail(f"{self.path(key)} must be [width, height] in pixels (positive integers), "
                      f"got {short(v)}")
        if max(v) > MAX_SIZE_PX:
            self.fail(f"{self.path(key)} is {short(v)} pixels, more than {MAX_SIZE_PX} on a side; "
                      "give the image's real size in pixels")
        return int(v[0]), int(v[1])


def is_num(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v)


def kind_of(v: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean",
            type(None): "null"}.get(type(v), type(v).__name__ if not is_num(v) else "a number")


def short(v: Any) -> str:
    s = json.dumps(v) if _jsonable(v) else repr(v)
    return s if len(s) <= 40 else s[:37] + "..."


def _jsonable(v: Any) -> bool:
    try:
        json.dumps(v)
    except (TypeError, ValueError):
        return False
    return True
