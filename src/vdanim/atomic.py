"""Atomic file writes: write to a temporary file beside the target, then ``os.replace``.

A reader never sees a half-written file, and a crash mid-save leaves the old file intact
(DESIGN.md: "Saves are atomic (temp file + rename)").

- :func:`atomic_path` — the one implementation: a context manager that yields a temporary
  path for any writer that opens a file by name (Pillow, ffmpeg, ``np.savez`` …) and renames
  it over the target when the block succeeds.
- :func:`atomic_write_bytes`, :func:`atomic_write_text` — bytes or text already in memory.
- :func:`staged` — several outputs (files or folders) made under temporary names and
  committed together (:func:`commit`) by a journal, so an interrupted job leaves the old set
  or, once :func:`recover` has run (every job runs it first), the new one.
- :func:`remove_stale` — temporary files of processes that died (``kill -9``) are removed.

Temporary names are ``.<name>.vdtmp-<pid>-<random><suffix>``: the pid says whether the
process that made one is still alive.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from vdanim.errors import InputError

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "temp_prefix", "staged",
           "commit", "recover", "remove_stale", "TEMP_TAG"]

#: the tag of vdanim's temporary names: ``.<name>.vdtmp-<pid>-<random>…``
TEMP_TAG = ".vdtmp-"
_TEMP = re.compile(r"^\..*\.vdtmp-(\d+)-")
_JOURNAL = ".vdanim-commit"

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
    try:
        fd, name = tempfile.mkstemp(prefix=temp_prefix(target),
                                    suffix=".tmp" + target.suffix if suffix is None else suffix,
                                    dir=target.parent)
    except OSError as exc:   # named by the file the user asked for, not the temporary one
        raise OSError(exc.errno, exc.strerror, str(target)) from None
    tmp = Path(name)
    try:
        os.close(fd)
        os.chmod(tmp, mode)
        yield tmp
        with open(tmp, "rb+") as fh:   # the writer may have closed without syncing
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        # name what the user asked for: the temporary file, or no file at all (a write()
        # that fails with ENOSPC names none)
        if exc.filename in (str(tmp), None) and exc.errno is not None:
            raise OSError(exc.errno, exc.strerror, str(target)) from None
        raise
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


def temp_prefix(target: str | os.PathLike[str]) -> str:
    """The prefix of a temporary name for ``target``: ``.<name>.vdtmp-<pid>-``."""
    return f".{Path(target).name}{TEMP_TAG}{os.getpid()}-"


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # another user's process: alive
        return True
    return True


def remove_stale(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files and folders in ``folder`` left by processes that are no
    longer running (a ``kill -9`` mid-write); returns what was removed. Unfinished commit
    journals are finished first (:func:`recover`)."""
    recover(folder)
    out = []
    d = Path(folder)
    if not d.is_dir():
        return out
    for entry in d.iterdir():
        m = _TEMP.match(entry.name)
        if m and not _alive(int(m.group(1))):
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                entry.unlink(missing_ok=True)
            out.append(entry)
    return out


class Staging:
    """Outputs being made for one commit: :meth:`path` gives the temporary path (in the
    target's folder) that stands for a target until :func:`commit`."""

    def __init__(self) -> None:
        self.pairs: list[tuple[Path, Path]] = []

    def path(self, target: str | os.PathLike[str], *, folder: bool = False) -> Path:
        t = Path(target)
        if not t.parent.is_dir():
            raise InputError(f"cannot write {t}: the folder {t.parent} does not exist")
        try:
            if folder:
                tmp = Path(tempfile.mkdtemp(prefix=temp_prefix(t), dir=t.parent))
            else:
                fd, name = tempfile.mkstemp(prefix=temp_prefix(t), suffix=".tmp" + t.suffix,
                                            dir=t.parent)
                os.close(fd)
                tmp = Path(name)
                os.chmod(tmp, NEW_FILE_MODE)
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, str(t)) from None
        self.pairs.append((tmp, t))
        return tmp


@contextmanager
def staged() -> Iterator[Staging]:
    """Make several outputs and replace them together: write each to ``stage.path(target)``
    (``folder=True`` for a folder of files); when the ``with`` block ends normally they are
    committed (:func:`commit`), when it raises every temporary output is removed and the old
    ones are left as they were."""
    stage = Staging()
    try:
        yield stage
    except BaseException as exc:
        for tmp, _ in stage.pairs:
            _remove(tmp)
        if isinstance(exc, OSError) and exc.errno is not None:   # name the target
            for tmp, target in stage.pairs:
                if exc.filename == str(tmp):
                    raise OSError(exc.errno, exc.strerror, str(target)) from None
        raise
    commit(stage.pairs)


def commit(pairs: Sequence[tuple[Path, Path]]) -> None:
    """Replace each target by its temporary output (files and folders), as one commit: a
    journal listing the replacements is written first (atomically, beside the first
    target), then each is a rename; if the process dies in between, :func:`recover` (run by
    the next job on the folder) finishes the journal, so the outputs are the new set."""
    if not pairs:
        return
    folder = Path(pairs[0][1]).parent
    journal = folder / f"{_JOURNAL}{TEMP_TAG}{os.getpid()}-{os.urandom(4).hex()}.json"
    atomic_write_text(journal, json.dumps([[str(a), str(b)] for a, b in pairs]))
    _replay(pairs)
    journal.unlink(missing_ok=True)


def recover(folder: str | os.PathLike[str]) -> None:
    """Finish the commits in ``folder`` that a dead process left half done."""
    d = Path(folder)
    if not d.is_dir():
        return
    for journal in d.glob(f"{_JOURNAL}{TEMP_TAG}*.json"):
        m = re.search(r"vdtmp-(\d+)-", journal.name)
        if m is None or _alive(int(m.group(1))):
            continue
        try:
            pairs = [(Path(a), Path(b)) for a, b in json.loads(journal.read_text())]
        except (OSError, ValueError, TypeError):
            journal.unlink(missing_ok=True)
            continue
        _replay([(a, b) for a, b in pairs if a.exists()])
        journal.unlink(missing_ok=True)


def _replay(pairs: Sequence[tuple[Path, Path]]) -> None:
    for tmp, target in pairs:
        if tmp.is_dir() and not tmp.is_symlink():
            old = None
            if target.exists():
                old = Path(tempfile.mkdtemp(prefix=temp_prefix(target), dir=target.parent))
                os.rmdir(old)
                os.rename(target, old)
            os.rename(tmp, target)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p, ignore_errors=True)
    else:
        p.unlink(missing_ok=True)
