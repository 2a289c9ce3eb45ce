"""The editor's binary replies: named arrays and a JSON header in one body, so a drag sends
joint positions and the posed lattice as float32 rather than as JSON text.

Layout (little-endian)::

    b"VDA1"  uint32 n  header (n bytes of UTF-8 JSON)  padding to 8  array 0  padding  array 1 …

The header is ``{"meta": {...}, "arrays": [{"name", "dtype", "shape", "offset"}, …]}`` with
``dtype`` one of ``"f4"``, ``"u4"``, ``"i4"`` and ``offset`` the array's byte offset from the
start of the body (a multiple of 8, so the browser views it as a typed array in place:
``web/editor/src/binary.ts``).
"""

from __future__ import annotations

import json
import struct
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["MAGIC", "pack", "unpack", "MEDIA_TYPE"]

MAGIC = b"VDA1"
MEDIA_TYPE = "application/vnd.vdanim.arrays"
_DTYPES = {"f4": np.float32, "u4": np.uint32, "i4": np.int32}


def _align(n: int) -> int:
    return (n + 7) // 8 * 8


def pack(arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any] | None = None) -> bytes:
    """One body holding ``arrays`` ({name: array}; floats are sent as float32, integers as
    int32 or uint32 when ≥ 0) and the JSON-safe ``meta``."""
    prepared: list[tuple[str, str, np.ndarray]] = []
    for name, a in arrays.items():
        a = np.asarray(a)
        if a.dtype.kind == "f":
            code = "f4"
        elif a.dtype.kind in "iu":
            code = "u4" if a.size == 0 or a.min() >= 0 else "i4"
        else:
            raise TypeError(f"array {name!r}: cannot send dtype {a.dtype}")
        prepared.append((name, code, np.ascontiguousarray(a, dtype=_DTYPES[code])))
    start = 8
    while True:   # the offsets depend on the header's length, which depends on them
        offset = start
        entries = []
        for name, code, a in prepared:
            entries.append({"name": name, "dtype": code, "shape": list(a.shape),
                            "offset": offset})
            offset = _align(offset + a.nbytes)
        header = json.dumps({"meta": dict(meta or {}), "arrays": entries},
                            allow_nan=False).encode()
        if _align(8 + len(header)) <= start:
            break
        start = _align(8 + len(header))
    header = header.ljust(start - 8, b" ")
    out = bytearray(MAGIC + struct.pack("<I", len(header)) + header)
    for (_, _, a), e in zip(prepared, entries, strict=True):
        out += b"\0" * (e["offset"] - len(out))
        out += a.tobytes()
    return bytes(out)


def unpack(body: bytes) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``(meta, {name: array})`` of a body made by :func:`pack` (for tests and the bench)."""
    if body[:4] != MAGIC:
        raise ValueError("not a vdanim array body")
    (n,) = struct.unpack("<I", body[4:8])
    header = json.loads(body[8:8 + n])
    arrays = {}
    for e in header["arrays"]:
        dt = np.dtype(_DTYPES[e["dtype"]]).newbyteorder("<")
        count = int(np.prod(e["shape"], dtype=np.int64))
        arrays[e["name"]] = np.frombuffer(body, dt, count, e["offset"]).reshape(e["shape"])
    return header["meta"], arrays
