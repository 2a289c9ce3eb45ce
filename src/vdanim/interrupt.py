"""Ctrl-C that cannot be lost.

Python raises :class:`KeyboardInterrupt` wherever the main thread happens to be when SIGINT
arrives; if that is inside a finaliser (``__del__``, a generator being closed, a C
callback), the exception is printed as "ignored" and the work goes on — a long render would
then finish and replace the file the user meant to keep. :func:`install` records the signal
as well, and long loops call :func:`check` once per step, so the interrupt takes effect at
the next step even when the first ``KeyboardInterrupt`` was swallowed. Such a swallowed
interrupt is not printed either (Python would print "Exception ignored in …" and a traceback
under the user's Ctrl-C): :func:`install` sets a ``sys.unraisablehook`` that drops a
:class:`KeyboardInterrupt` the recorded signal raised in a finaliser and passes everything
else to the hook before it.
"""

from __future__ import annotations

import signal
import sys
import threading
from types import FrameType

__all__ = ["install", "check", "requested", "reset", "Terminated"]

_requested = threading.Event()
_terminated = threading.Event()


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived (``kill``, a job manager): stop as for Ctrl-C — files being written are
    left as they were — and exit with 143."""


def _handler(signum: int, frame: FrameType | None) -> None:
    _requested.set()
    if signum == signal.SIGTERM:
        _terminated.set()
        raise Terminated
    raise KeyboardInterrupt


def install() -> None:
    """Route SIGINT and SIGTERM through the recording handler (main thread only; a no-op
    elsewhere): both unwind the stack, so temporary files are removed and the old files kept.
    An interrupt that lands in a finaliser is recorded, not printed (:func:`_unraisable`)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _handler)
        signal.signal(signal.SIGTERM, _handler)
        if sys.unraisablehook is not _unraisable:
            global _previous_hook
            _previous_hook = sys.unraisablehook
            sys.unraisablehook = _unraisable


_previous_hook = sys.unraisablehook


def _unraisable(args: object) -> None:
    """``sys.unraisablehook``: a KeyboardInterrupt raised in a finaliser after the signal was
    recorded is the signal's (:func:`check` raises it at the next step): dropped; anything
    else goes to the hook that was there before."""
    if isinstance(getattr(args, "exc_value", None), KeyboardInterrupt) and _requested.is_set():
        return
    _previous_hook(args)


def requested() -> bool:
    """Whether SIGINT has arrived since the last :func:`reset`."""
    return _requested.is_set()


def reset() -> None:
    _requested.clear()
    _terminated.clear()


def check() -> None:
    """Raise :class:`KeyboardInterrupt` (:class:`Terminated` for SIGTERM) if the signal has
    arrived (call once per loop step)."""
    if _terminated.is_set():
        raise Terminated
    if _requested.is_set():
        raise KeyboardInterrupt
