"""Atomic file writes: write to a temporary file beside the target, then ``os.replace``.

A reader never sees a half-written file, and a crash mid-save leaves the old file intact
(DESIGN.md: "Saves are atomic (temp file + rename)").

- :func:`atomic_path` — the one implementation: a context manager that yields a temporary
  path for any writer that opens a file by name (Pillow, ffmpeg, ``np.savez`` …) and renames
  it over the target when the block succeeds.
- :func:`atomic_write_bytes`, :func:`atomic_write_text` — bytes or text already in memory.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from vdanim.errors import InputError

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text"]

#: permission bits of a new file (``mkstemp`` alone would leave it private, ``0o600``)
NEW_FILE_MODE = 0o644


@contextmanager
def atomic_path(path: str | os.PathLike[str], *, suffix: str | None = None
                ) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it over ``path``.

    The temporary file is created (empty) in the target's folder, so ``os.replace`` is a
    rename within one file system, and named ``.<name>.<random><suffix>``; ``suffix``
    defaults to ``".tmp" + path.suffix`` (the same extension, for writers that choose the
    format by it). It gets the existing target's permission bits, or :data:`NEW_FILE_MODE`
    for a new file. When the ``with`` block ends normally the file is fsync'ed and renamed
    over ``path``; when it raises (including ``KeyboardInterrupt``) the temporary file is
    deleted and the old ``path``, if any, is left as it was. The parent folder must exist and
    ``path`` must not be a folder (else :class:`InputError`).
    """
    target = Path(path)
    if not target.parent.is_dir():
        raise InputError(f"cannot write {target}: the folder {target.parent} does not exist")
    if target.is_dir():
        raise InputError(f"cannot write {target}: it is a folder")
    try:
        mode = target.stat().st_mode & 0o7777
    except FileNotFoundError:
        mode = NEW_FILE_MODE
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.",
                                suffix=".tmp" + target.suffix if suffix is None else suffix,
                                dir=target.parent)
    tmp = Path(name)
    try:
        os.close(fd)
        os.chmod(tmp, mode)
        yield tmp
        with open(tmp, "rb+") as fh:   # the writer may have closed without syncing
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_path`); return the path.

    The temporary file is ``.<name>.<random>.tmp`` in the target's folder, fsync'ed before
    the rename, and removed if anything fails. An existing file keeps its
    permission bits; a new one gets ``0o644``.
    """
    target = Path(path)
    with atomic_path(target, suffix=".tmp") as tmp, open(tmp, "wb") as fh:
        fh.write(data)
    return target


def atomic_write_text(
    path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8"
) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`); return the path."""
    return atomic_write_bytes(path, text.encode(encoding))
