"""The editor API's request and reply types: a request's parameters and its checked JSON body
(:class:`Body`: every field by name and type), and the non-JSON replies (:class:`Binary`
float32 arrays, :class:`File`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vdanim.errors import InputError

__all__ = ["Body", "Binary", "File", "NotFound", "Request", "kind_name"]


class NotFound(InputError):
    """The request names a sketch, joint or file that is not there (404)."""


@dataclass
class Binary:
    """A reply of float32/int arrays and JSON meta (:func:`vdanim.editor.binary.pack`)."""

    arrays: Mapping[str, np.ndarray]
    meta: Mapping[str, Any] = field(default_factory=dict)


@dataclass
class File:
    """A reply that is a file of the project (already checked to be inside it)."""

    path: Path
    media_type: str


@dataclass
class Request:
    """What a handler gets: path parameters, query parameters and the parsed JSON body."""

    params: Mapping[str, str]
    query: Mapping[str, str]
    body: Any = None


def kind_name(v: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "true/false",
            type(None): "null"}.get(type(v), "a number" if isinstance(v, int | float)
                                    else type(v).__name__)


class Body:
    """Typed reads of a JSON object (the request body, or a part of it at ``where``): every
    refusal names the field and says what was expected. Unknown fields are refused too."""

    def __init__(self, data: Any, allowed: tuple[str, ...], where: str = "body") -> None:
        if not isinstance(data, dict):
            raise InputError(f"{where} must be a JSON object, got {kind_name(data)}")
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise InputError(f"{where}: unknown field(s) {', '.join(unknown)}; known: "
                             f"{', '.join(allowed) or 'none'}")
        self.data, self.where = data, where

    def _name(self, key: str) -> str:
        return f"{self.where}.{key}"

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, required: bool = False) -> Any:
        if key not in self.data:
            if required:
                raise InputError(f"{self._name(key)} is missing")
            return None
        return self.data[key]

    def str_(self, key: str, required: bool = False, choices: tuple[str, ...] | None = None,
             default: str | None = None) -> str | None:
        v = self.raw(key, required)
        if v is None:
            return default
        if not isinstance(v, str):
            raise InputError(f"{self._name(key)} must be a string, got {kind_name(v)}")
        if choices is not None and v not in choices:
            raise InputError(f"{self._name(key)} is {v!r}; choose one of {', '.join(choices)}")
        return v

    def num(self, key: str, required: bool = False, default: float | None = None,
            positive: bool = False, lo: float | None = None, hi: float | None = None
            ) -> float | None:
        v = self.raw(key, required)
        if v is None:
            return default
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise InputError(f"{self._name(key)} must be a finite number, got {kind_name(v)}")
        if positive and not v > 0:
            raise InputError(f"{self._name(key)} must be > 0, got {v}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise InputError(f"{self._name(key)} must be in [{lo}, {hi}], got {v}")
        return float(v)

    def int_(self, key: str, required: bool = False, default: int | None = None,
             lo: int = 0) -> int | None:
        v = self.raw(key, required)
        if v is None:
            return default
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise InputError(f"{self._name(key)} must be a whole number ≥ {lo}, got {kind_name(v)}"
                             f"{'' if not isinstance(v, int | float) else ' ' + str(v)}")
        return int(v)

    def bool_(self, key: str, default: bool = False) -> bool:
        v = self.raw(key)
        if v is None:
            return default
        if not isinstance(v, bool):
            raise InputError(f"{self._name(key)} must be true or false, got {kind_name(v)}")
        return v

    def vec(self, key: str, n: int, required: bool = True) -> tuple[float, ...] | None:
        v = self.raw(key, required)
        if v is None:
            return None
        if (not isinstance(v, list) or len(v) != n or not all(
                not isinstance(c, bool) and isinstance(c, int | float) and math.isfinite(c)
                for c in v)):
            raise InputError(f"{self._name(key)} must be a list of {n} finite numbers, got "
                             f"{kind_name(v)}")
        return tuple(float(c) for c in v)

    def names(self, key: str, required: bool = False) -> list[str] | None:
        v = self.raw(key, required)
        if v is None:
            return None
        if not isinstance(v, list) or not all(isinstance(c, str) for c in v):
            raise InputError(f"{self._name(key)} must be a list of names, got {kind_name(v)}")
        return list(v)

    def obj(self, key: str, allowed: tuple[str, ...], required: bool = False) -> Body | None:
        v = self.raw(key, required)
        return None if v is None else Body(v, allowed, self._name(key))

    def items(self, key: str) -> list[Any]:
        v = self.raw(key)
        if v is None:
            return []
        if not isinstance(v, list):
            raise InputError(f"{self._name(key)} must be a list, got {kind_name(v)}")
        return v
