"""Atomic file writes: write to a temporary file beside the target, then ``os.replace``.

A reader never sees a half-written file, and a crash mid-save leaves the old file intact
(DESIGN.md: "Saves are atomic (temp file + rename)").
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from vdanim.errors import InputError

__all__ = ["atomic_write_bytes", "atomic_write_text"]


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return the path.

    The temporary file is created in the target's directory (so that ``os.replace`` is a
    rename within one file system), flushed and fsync'ed before the rename, and removed if
    anything fails. The parent directory must exist (else :class:`InputError`, as when
    ``path`` is a folder). An existing file keeps its permission
    bits; a new one gets ``0o644`` (``mkstemp`` alone would leave it private, ``0o600``).
    """
    target = Path(path)
    if not target.parent.is_dir():
        raise InputError(f"cannot write {target}: the folder {target.parent} does not exist")
    if target.is_dir():
        raise InputError(f"cannot write {target}: it is a folder")
    try:
        mode = target.stat().st_mode & 0o7777
    except FileNotFoundError:
        mode = 0o644
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        os.chmod(tmp, mode)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return target


def atomic_write_text(
    path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8"
) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`); return the path."""
    return atomic_write_bytes(path, text.encode(encoding))
