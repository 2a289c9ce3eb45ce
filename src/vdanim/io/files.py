"""Reading files safely: paths kept inside a folder, regular files only, sizes capped.

Every reader of an untrusted file goes through here, so that one set of rules holds:

- :func:`resolve_inside` — a *reference* written in a file (a glTF buffer URI, a path in
  ``project.json``) names a file inside a given folder: it is relative, has no ``..`` part,
  and after symlinks are resolved it is still inside the folder. Nothing is opened.
- :func:`check_regular` — the file exists, is a regular file (not a folder, device such as
  ``/dev/zero``, FIFO, socket) and is at most a given number of bytes. Only ``stat``.
- :func:`read_regular` / :func:`open_regular` — the same checks, then the bytes (never more
  than the limit, or than a declared length) or an open binary file object.

A violation is an :class:`~vdanim.errors.InputError` (or the ``error`` class a caller passes)
naming the file or reference and the rule. Messages never show anything of a file outside
the folder (not its size, not its contents): a refused reference is never opened.
"""

from __future__ import annotations

import os
import re
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import BinaryIO

from vdanim.errors import InputError, VdanimError

__all__ = ["resolve_inside", "reference_path", "check_regular", "read_regular", "open_regular",
           "format_bytes"]

#: a URI scheme ("http:", "file:") or a Windows drive ("C:")
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.\-]*:")


def format_bytes(n: int) -> str:
    """``n`` bytes as a short human figure ("512 MiB", "3.2 KiB", "17 bytes")."""
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            v = n / size
            return f"{v:.0f} {unit}" if v == int(v) else f"{v:.1f} {unit}"
    return f"{n} bytes"


def resolve_inside(folder: str | os.PathLike[str], reference: str, *, what: str,
                   error: type[VdanimError] = InputError) -> Path:
    """The absolute, symlink-free path that ``reference`` (a relative path, ``/``-separated)
    names inside ``folder``; raises ``error`` naming ``what`` (e.g. ``"buffer 0 uri
    'a.bin'"``) and the rule when it is not a plain relative path or leaves the folder.

    Refused: an empty reference or one with a NUL; an absolute path (``/etc/passwd``,
    ``\\\\server\\x``, ``C:\\x``); a URL scheme (``file:``, ``http:``); any ``..`` part (even
    one that would come back: a reference is read as written); a reference that, with the
    symlinks on its way resolved, ends outside ``folder``. The file need not exist. Nothing is
    opened (``Path.resolve`` only reads links).
    """
    if not isinstance(reference, str) or not reference:
        raise error(f"{what}: must be a non-empty relative path, got {reference!r}")
    if "\x00" in reference:
        raise error(f"{what}: contains a NUL character")
    if reference.startswith(("/", "\\")) or PureWindowsPath(reference).drive:
        raise error(f"{what}: is an absolute path; an asset or project may only name files "
                    "inside its own folder, by a relative path")
    if _SCHEME.match(reference):
        raise error(f"{what}: is a URL or drive path ({reference.split(':', 1)[0]}:); only "
                    "relative paths to files inside the folder are allowed")
    parts = re.split(r"[/\\]", reference)
    if ".." in parts:
        raise error(f"{what}: has a '..' part; only files inside the folder (and its "
                    "subfolders) may be named")
    base = Path(folder).resolve()
    target = (base / reference_path(reference)).resolve()
    if not target.is_relative_to(base):
        raise error(f"{what}: is a symbolic link that leads outside the folder {base}; copy "
                    "the file into the folder instead")
    return target


def reference_path(reference: str) -> PurePosixPath:
    """The relative path a reference names, as :func:`resolve_inside` reads it: ``/`` or ``\\``
    separated, empty and ``.`` parts dropped (``./tex//a.png`` → ``tex/a.png``). Call it on a
    reference :func:`resolve_inside` accepted; copying ``folder / reference_path(r)`` to
    ``destination / reference_path(r)`` keeps ``r`` valid beside the copy."""
    return PurePosixPath(*[p for p in re.split(r"[/\\]", reference) if p not in ("", ".")])


def check_regular(path: str | os.PathLike[str], *, what: str, max_bytes: int,
                  error: type[VdanimError] = InputError) -> int:
    """The size in bytes of ``path`` after checking (``stat`` only, nothing opened) that it
    exists, is a regular file and is at most ``max_bytes``; else ``error`` naming ``what``."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{what}: no such file") from None
    except OSError as exc:
        raise error(f"{what}: cannot read it ({exc.strerror or exc})") from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "a device, FIFO or socket"
        raise error(f"{what}: is {kind}, not a regular file")
    if st.st_size > max_bytes:
        raise error(f"{what}: is {format_bytes(st.st_size)}, more than the limit of "
                    f"{format_bytes(max_bytes)}")
    return int(st.st_size)


@contextmanager
def open_regular(path: str | os.PathLike[str], *, what: str, max_bytes: int,
                 error: type[VdanimError] = InputError) -> Iterator[BinaryIO]:
    """An open binary file (buffered, read-only) of ``path`` after :func:`check_regular`;
    the open file is checked again (it is still a regular file within the limit), so a file
    swapped for a FIFO or device in between is refused, never read."""
    check_regular(path, what=what, max_bytes=max_bytes, error=error)
    try:
        # O_NONBLOCK: if a FIFO was swapped in after the check, opening it does not hang
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise error(f"{what}: cannot read it ({exc.strerror or exc})") from None
    fh = os.fdopen(fd, "rb")
    with fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode) or st.st_size > max_bytes:
            raise error(f"{what}: changed while it was opened; not a regular file within "
                        f"{format_bytes(max_bytes)}")
        yield fh


def read_regular(path: str | os.PathLike[str], *, what: str, max_bytes: int,
                 length: int | None = None,
                 error: type[VdanimError] = InputError) -> bytes:
    """The bytes of ``path`` (a regular file of at most ``max_bytes``, see
    :func:`open_regular`); with ``length``, exactly its first ``length`` bytes (``error`` when
    the file is shorter) — never more is read."""
    with open_regular(path, what=what, max_bytes=max_bytes, error=error) as fh:
        try:
            data = fh.read(max_bytes + 1 if length is None else length)
        except OSError as exc:
            raise error(f"{what}: cannot read it ({exc.strerror or exc})") from None
    if length is not None and len(data) < length:
        raise error(f"{what}: has {len(data)} bytes, {length} were expected")
    if len(data) > max_bytes:
        raise error(f"{what}: grew past the limit of {format_bytes(max_bytes)} while read")
    return data
