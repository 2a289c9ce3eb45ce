"""The project's write lock: every command that changes ``project.json`` reads it, changes it
and writes it back while holding an exclusive lock on ``.vdanim.lock`` beside it, so two
commands (two ``vdanim mark`` runs, the CLI and the editor, two editor tabs) never lose each
other's edits.

The lock is an advisory ``flock`` on the lock file (POSIX): the kernel releases it when the
process ends, however it ends (a ``kill -9`` leaves no stale lock behind). Readers
(``load_project``) take no lock: saves are atomic (temp file + rename), so a reader sees the
old file or the new one, whole.
"""

from __future__ import annotations

import fcntl
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from vdanim.project.schema import PROJECT_FILE, ProjectError

__all__ = ["LOCK_FILE", "DEFAULT_TIMEOUT_S", "project_lock"]

#: the lock file, beside project.json
LOCK_FILE = ".vdanim.lock"
#: how long a command waits for another to finish writing the project (seconds)
DEFAULT_TIMEOUT_S = 60.0
_POLL_S = 0.02


@contextmanager
def project_lock(folder: str | os.PathLike[str], timeout: float = DEFAULT_TIMEOUT_S
                 ) -> Iterator[Path]:
    """Hold the exclusive write lock of the project in ``folder`` for the ``with`` block;
    yields the lock file's path. Waits up to ``timeout`` seconds for another process holding
    it, then raises :class:`ProjectError` saying so. Not re-entrant: take it once per
    read-change-write."""
    root = Path(folder)
    if not (root / PROJECT_FILE).is_file():
        raise ProjectError(f"{root / PROJECT_FILE}: no project here; create one with "
                           f"`vdanim new {root}`")
    path = root / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
    except OSError as exc:
        raise ProjectError(f"{path}: cannot open the project's lock file "
                           f"({exc.strerror or exc}); is the folder writable?") from None
    try:
        deadline = time.monotonic() + max(0.0, float(timeout))
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    raise ProjectError(
                        f"{root}: another vdanim command (or the editor) has been writing "
                        f"this project for {timeout:g} s; wait for it to finish and try "
                        "again") from None
                time.sleep(_POLL_S)
        try:
            yield path
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)
