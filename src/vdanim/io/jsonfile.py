"""The one JSON reader: strict, bounded, and every failure a one-line vdanim error.

:func:`read_json` reads a file (a regular file of at most :data:`MAX_JSON_BYTES`, see
:mod:`vdanim.io.files`); :func:`parse_json` parses bytes or text already in memory (a GLB's
JSON chunk, an ``.npz`` header). Both refuse, naming the file:

- text that is not UTF-8 ("not UTF-8 text", with the byte offset) — a UTF-8 byte order mark
  is allowed and skipped;
- nesting deeper than :data:`MAX_JSON_DEPTH` arrays/objects, checked on the text *before*
  parsing (so a 100,000-deep file is refused without recursion);
- an integer of more than :data:`MAX_INT_DIGITS` digits (Python's own limit on ``int(str)``),
  a number that overflows a float (``1e999``), and the non-standard ``NaN``/``Infinity``
  literals that Python's ``json`` would otherwise accept;
- JSON syntax errors, with line and column.

The error class is :class:`~vdanim.errors.InputError` unless the caller passes another
(:class:`~vdanim.errors.AssetError` for an asset, the project's error for ``project.json``).
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
from typing import Any

import numpy as np

from vdanim.errors import InputError, VdanimError
from vdanim.io.files import read_regular

__all__ = ["read_json", "parse_json", "json_depth", "MAX_JSON_BYTES", "MAX_JSON_DEPTH",
           "MAX_INT_DIGITS"]

#: largest JSON file read (bytes). vdanim's JSON files (project, marks, skeleton, a glTF
#: document) are kilobytes to a few megabytes; a glTF with data-URI buffers can be larger
MAX_JSON_BYTES = 256 * 2**20
#: deepest nesting of arrays/objects accepted; vdanim's formats nest fewer than 10 levels
MAX_JSON_DEPTH = 128
#: most digits in one integer (Python refuses longer ``int(str)`` conversions itself)
MAX_INT_DIGITS = sys.get_int_max_str_digits() or 4300

# a JSON string literal (the unrolled-loop form: no backtracking on long strings)
_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"', re.DOTALL)


class _BadNumber(Exception):
    """Raised from the parse hooks; turned into the caller's error with the message."""


def _parse_int(s: str) -> int:
    digits = len(s.lstrip("-"))
    if digits > MAX_INT_DIGITS:
        raise _BadNumber(f"an integer has {digits} digits, more than {MAX_INT_DIGITS}")
    return int(s)


def _parse_float(s: str) -> float:
    x = float(s)
    if not math.isfinite(x):
        raise _BadNumber(f"the number {s[:40]}{'…' if len(s) > 40 else ''} is too large for "
                         "a 64-bit float")
    return x


def _parse_constant(s: str) -> float:
    raise _BadNumber(f"{s} is not a JSON number (write a finite number, or null)")


def json_depth(data: bytes) -> int:
    """The deepest nesting of ``[``/``{`` in the JSON text ``data`` (UTF-8 bytes), ignoring
    brackets inside strings. ``0`` for a bare number or string. Linear time, no recursion."""
    bare = _STRING.sub(b'""', data)
    arr = np.frombuffer(bare, dtype=np.uint8)
    opens = (arr == ord("[")) | (arr == ord("{"))
    closes = (arr == ord("]")) | (arr == ord("}"))
    idx = np.flatnonzero(opens | closes)
    if idx.size == 0:
        return 0
    steps = np.where(opens[idx], 1, -1).astype(np.int64)
    return int(np.cumsum(steps).max(initial=0))


def parse_json(data: bytes | str, *, where: str, error: type[VdanimError] = InputError,
               allow_nan: bool = False) -> Any:
    """The value of the JSON document ``data`` (UTF-8 bytes, or text); ``where`` starts every
    message (usually the file's path). Raises ``error`` for the cases in the module
    docstring. ``allow_nan=True`` reads ``NaN``/``Infinity`` and overflowing numbers as
    non-finite floats, for a format whose own checks name the field that holds one."""
    if isinstance(data, str):
        raw = data.encode("utf-8", errors="surrogatepass")
        text = data
    else:
        raw = bytes(data)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise error(f"{where}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                        f"{exc.start}); save it as UTF-8") from None
    if text.startswith("\ufeff"):
        text = text[1:]
    depth = json_depth(raw)
    if depth > MAX_JSON_DEPTH:
        raise error(f"{where}: JSON nested {depth} levels deep, more than {MAX_JSON_DEPTH}; "
                    "this is not a file vdanim wrote or reads")
    try:
        if allow_nan:
            return json.loads(text, parse_int=_parse_int)
        return json.loads(text, parse_int=_parse_int, parse_float=_parse_float,
                          parse_constant=_parse_constant)
    except _BadNumber as exc:
        raise error(f"{where}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise error(f"{where}: not valid JSON (line {exc.lineno}, column {exc.colno}: "
                    f"{exc.msg})") from None
    except RecursionError:   # only if MAX_JSON_DEPTH is raised above the recursion limit
        raise error(f"{where}: JSON nested too deeply to read") from None


def read_json(path: str | os.PathLike[str], *, what: str | None = None,
              max_bytes: int = MAX_JSON_BYTES, error: type[VdanimError] = InputError,
              allow_nan: bool = False) -> Any:
    """The value of the JSON file ``path`` (a regular file of at most ``max_bytes``).

    ``what``: how messages name the file (default: its path). Raises ``error`` (default
    :class:`~vdanim.errors.InputError`) for a missing, non-regular or too large file and for
    everything :func:`parse_json` refuses (``allow_nan`` as there).
    """
    where = str(path) if what is None else what
    return parse_json(read_regular(path, what=where, max_bytes=max_bytes, error=error),
                      where=where, error=error, allow_nan=allow_nan)
