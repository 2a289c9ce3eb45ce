"""A small progress bar on stderr for long renders (no dependency)."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """``[#####.....]  12/48  2.1 s  ETA 6.3 s`` redrawn in place on ``stream``.

    ``total``: number of steps, or None when unknown (then only the count and time show).
    ``enabled``: None shows the bar only when ``stream`` is a terminal. Redraws at most
    ``max_rate`` times a second; :meth:`close` prints the final state and a newline.
    """

    def __init__(
        self,
        total: int | None,
        label: str = "",
        *,
        stream: TextIO | None = None,
        enabled: bool | None = None,
        width: int = 30,
        max_rate: float = 10.0,
    ):
        self.total = total
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = enabled
        self.width = width
        self.count = 0
        self._start = time.perf_counter()
        self._last = -1.0
        self._interval = 1.0 / max_rate
        self._closed = False

    def text(self) -> str:
        """The bar as one line of text (without the carriage return)."""
        elapsed = time.perf_counter() - self._start
        parts = [self.label] if self.label else []
        if self.total:
            frac = min(self.count / self.total, 1.0)
            fill = int(round(frac * self.width))
            parts.append("[" + "#" * fill + "." * (self.width - fill) + "]")
            parts.append(f"{self.count}/{self.total}")
            parts.append(f"{elapsed:.1f} s")
            if 0 < self.count < self.total:
                parts.append(f"ETA {elapsed / self.count * (self.total - self.count):.1f} s")
        else:
            parts.append(f"{self.count}")
            parts.append(f"{elapsed:.1f} s")
        return "  ".join(parts)

    def update(self, n: int = 1) -> None:
        """Advance by ``n`` steps and redraw if enough time has passed."""
        self.count += n
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last >= self._interval or (self.total and self.count >= self.total):
            self._last = now
            self.stream.write("\r" + self.text())
            self.stream.flush()

    def close(self) -> None:
        """Draw the final state and end the line (once)."""
        if self._closed:
            return
        self._closed = True
        if self.enabled:
            self.stream.write("\r" + self.text() + "\n")
            self.stream.flush()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
