"""Which files does a call open? An ``open`` audit hook (``sys.addaudithook``), for tests that a
reader stays inside a folder.

    with opened_files() as log:
        load_character(asset)
    assert_opened_only_inside(log, asset.parent)

Every ``open`` audit event (builtin ``open``, ``os.open``, ``io.open_code``) raised in the
calling thread while the block runs is recorded as an absolute path (resolved, so a symlink
counts as the file it leads to). Python code files opened by an import (``.py``, ``.pyc``,
extension modules) are left out: they are the interpreter's, not the reader's; warm the
imports up before the block if in doubt. One hook serves the whole process (an audit hook can
never be removed), installed on first use.
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_CODE_SUFFIXES = (".py", ".pyc", ".so", ".pyd", ".pth")
_state = threading.local()
_installed = False
_lock = threading.Lock()


def _hook(event: str, args: tuple) -> None:
    if event != "open":
        return
    logs = getattr(_state, "logs", None)
    if not logs or not args:
        return
    target = args[0]
    if isinstance(target, int):      # an already-open descriptor (os.fdopen)
        return
    try:
        raw = os.fsdecode(target)
    except TypeError:
        return
    if raw.endswith(_CODE_SUFFIXES):
        return
    # realpath: no open of its own, so the hook does not recurse
    path = Path(os.path.realpath(os.path.abspath(raw)))
    for log in logs:
        log.append(path)


def _install() -> None:
    global _installed
    with _lock:
        if not _installed:
            sys.addaudithook(_hook)
            _installed = True


@contextmanager
def opened_files() -> Iterator[list[Path]]:
    """Record the files opened in this thread inside the block; yields the list (filled in as
    the block runs). Blocks nest; each records everything opened within it."""
    _install()
    log: list[Path] = []
    logs = getattr(_state, "logs", None)
    if logs is None:
        logs = _state.logs = []
    logs.append(log)
    try:
        yield log
    finally:
        del logs[next(i for i, x in enumerate(logs) if x is log)]   # by identity


def outside(log: list[Path], folder: str | os.PathLike[str]) -> list[Path]:
    """The recorded paths that are not inside ``folder`` (after resolving it)."""
    base = Path(os.path.realpath(folder))
    return [p for p in log if not p.is_relative_to(base)]


def assert_opened_only_inside(log: list[Path], folder: str | os.PathLike[str]) -> None:
    """Fail, listing them, if any recorded path is outside ``folder``."""
    bad = outside(log, folder)
    assert not bad, f"opened outside {folder}: {[str(p) for p in bad]}"
