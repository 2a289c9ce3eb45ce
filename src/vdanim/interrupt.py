"""Ctrl-C that cannot be lost.

Python raises :class:`KeyboardInterrupt` wherever the main thread happens to be when SIGINT
arrives; if that is inside a finaliser (``__del__``, a generator being closed, a C
callback), the exception is printed as "ignored" and the work goes on — a long render would
then finish and replace the file the user meant to keep. :func:`install` records the signal
as well, and long loops call :func:`check` once per step, so the interrupt takes effect at
the next step even when the first ``KeyboardInterrupt`` was swallowed.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType

__all__ = ["install", "check", "requested", "reset"]

_requested = threading.Event()


def _handler(signum: int, frame: FrameType | None) -> None:
    _requested.set()
    raise KeyboardInterrupt


def install() -> None:
    """Route SIGINT through the recording handler (main thread only; a no-op elsewhere)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _handler)


def requested() -> bool:
    """Whether SIGINT has arrived since the last :func:`reset`."""
    return _requested.is_set()


def reset() -> None:
    _requested.clear()


def check() -> None:
    """Raise :class:`KeyboardInterrupt` if SIGINT has arrived (call once per loop step)."""
    if _requested.is_set():
        raise KeyboardInterrupt
