"""The one ``.npz`` reader: numpy arrays from a zip archive, no pickles, sizes checked first.

``np.load`` raises ``EOFError``, ``zipfile.BadZipFile`` or ``TypeError`` for a file that is
not an ``.npz`` (an empty file, a text file, a bare ``.npy``), and allocates whatever shape an
array's header claims before finding the data short. :func:`read_npz` instead:

- reads a regular file of at most :data:`MAX_NPZ_BYTES` (:mod:`vdanim.io.files`);
- refuses anything but a zip archive of ``.npy`` members, with one message;
- sums the members' uncompressed sizes (at most :data:`MAX_NPZ_UNPACKED_BYTES`: a zip bomb is
  refused before anything is decompressed);
- reads each member's ``.npy`` header (format 1.0 or 2.0) and checks that its dtype holds no
  Python objects and that its shape fits in the member's bytes *before* allocating the array.

Every failure is the caller's ``error`` class (default
:class:`~vdanim.errors.AssetError`) naming the file and, where it applies, the array.
"""

from __future__ import annotations

import math
import os
import tokenize
import zipfile
import zlib
from typing import Any

import numpy as np

from vdanim.errors import AssetError, VdanimError
from vdanim.io.files import format_bytes, open_regular

__all__ = ["read_npz", "MAX_NPZ_BYTES", "MAX_NPZ_UNPACKED_BYTES"]

#: largest ``.npz`` file read (bytes on disk)
MAX_NPZ_BYTES = 2 * 2**30
#: largest total of the arrays in one ``.npz`` once decompressed (bytes)
MAX_NPZ_UNPACKED_BYTES = 4 * 2**30
_MAX_MEMBERS = 10_000

# what zipfile and numpy's format reader raise for a damaged archive or member (numpy parses
# an .npy header with the tokenize module)
_BROKEN = (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, OSError, EOFError, ValueError,
           NotImplementedError, RuntimeError, SyntaxError, tokenize.TokenError)


def _read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, where: str,
                 error: type[VdanimError]) -> np.ndarray:
    with zf.open(info) as fp:
        version = np.lib.format.read_magic(fp)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fp)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fp)
        else:
            raise error(f"{where}: .npy format version {version} is not supported")
        if dtype.hasobject:
            raise error(f"{where}: holds Python objects (a pickle); vdanim files never do")
        count = math.prod(shape)
        need = count * dtype.itemsize
        if need > info.file_size:
            raise error(f"{where}: its header claims {shape} {dtype} ({format_bytes(need)}), "
                        f"more than the {format_bytes(info.file_size)} stored")
        arr = np.empty(count, dtype=dtype)
        got = fp.readinto(arr.view(np.uint8)) if need else 0
        if got != need:
            raise error(f"{where}: the array data is cut short ({got} of {need} bytes)")
    return arr.reshape(shape, order="F" if fortran else "C")


def read_npz(path: str | os.PathLike[str], *, what: str | None = None,
             error: type[VdanimError] = AssetError) -> dict[str, Any]:
    """Every array of the ``.npz`` file ``path``, by name (the member name without
    ``.npy``), as numpy arrays (dtype and shape as saved, writable). ``what`` names the file
    in messages (default: its path). Raises ``error`` for every failure (module docstring)."""
    where = str(path) if what is None else what
    with open_regular(path, what=where, max_bytes=MAX_NPZ_BYTES, error=error) as fh:
        try:
            zf = zipfile.ZipFile(fh)
        except _BROKEN:
            raise error(f"{where}: not an .npz file (not a zip archive of numpy arrays); was "
                        "it written by vdanim?") from None
        with zf:
            infos = zf.infolist()
            if len(infos) > _MAX_MEMBERS:
                raise error(f"{where}: {len(infos)} members, more than {_MAX_MEMBERS}")
            total = sum(i.file_size for i in infos)
            if total > MAX_NPZ_UNPACKED_BYTES:
                raise error(f"{where}: its arrays unpack to {format_bytes(total)}, more than "
                            f"the limit of {format_bytes(MAX_NPZ_UNPACKED_BYTES)}")
            out: dict[str, Any] = {}
            for info in infos:
                if not info.filename.endswith(".npy"):
                    raise error(f"{where}: member {info.filename!r} is not a .npy array")
                key = info.filename[:-4]
                if key in out:
                    raise error(f"{where}: the array {key!r} is stored twice")
                try:
                    out[key] = _read_member(zf, info, f"{where}: array {key!r}", error)
                except VdanimError:
                    raise
                except _BROKEN as exc:
                    raise error(f"{where}: array {key!r} is damaged ({type(exc).__name__}: "
                                f"{str(exc)[:200]})") from None
    return out
