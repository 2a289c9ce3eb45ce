"""The shared format of vdanim's benchmarks (see bench/README.md).

A benchmark is a module ``bench/bench_<topic>.py`` with ``def run() -> list[dict]``. Each
dict is one *row* of the table that ``bench/run.py`` prints; build rows with :func:`row`:

=========  ===============  ==============================================================
key        type             meaning
=========  ===============  ==============================================================
name       str              what was measured, ``"<topic>: <case>"``
value      float            the measurement, in ``unit``
unit       str              ``"ms"``, ``"us"``, ``"deg"``, ``"px"``, …
baseline   float or None    the same measurement of the reference run beside it, same unit
ratio      float or None    value / baseline (for times: < 1 means faster than the baseline)
note       str              what the baseline is, the parameters, anything to read it by
=========  ===============  ==============================================================

Time with :func:`time_call` (``time.perf_counter``; the minimum and the median of repeated
runs — the minimum is the least disturbed by other load on the machine, the median is what a
user sees).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["KEYS", "Timing", "time_call", "row", "check_row", "format_table"]

KEYS = ("name", "value", "unit", "baseline", "ratio", "note")


@dataclass(frozen=True)
class Timing:
    """Seconds per call: the minimum and median over ``repeats`` timed runs."""

    min: float
    median: float
    repeats: int

    @property
    def min_ms(self) -> float:
        return self.min * 1e3

    @property
    def median_ms(self) -> float:
        return self.median * 1e3


def time_call(
    fn: Callable[[], Any], *, repeat: int = 50, number: int = 1, warmup: int = 3
) -> Timing:
    """Time ``fn()``: ``warmup`` untimed calls, then ``repeat`` runs of ``number`` calls each.
    Returns seconds per call (min and median over the runs)."""
    for _ in range(warmup):
        fn()
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        runs.append((time.perf_counter() - t0) / number)
    runs.sort()
    mid = len(runs) // 2
    median = runs[mid] if len(runs) % 2 else 0.5 * (runs[mid - 1] + runs[mid])
    return Timing(runs[0], median, repeat)


def row(
    name: str, value: float, unit: str, baseline: float | None = None, note: str = ""
) -> dict[str, Any]:
    """One table row; ``ratio`` is computed as value / baseline when there is a baseline."""
    ratio = None if baseline in (None, 0) else float(value) / float(baseline)
    return {
        "name": name,
        "value": float(value),
        "unit": unit,
        "baseline": None if baseline is None else float(baseline),
        "ratio": ratio,
        "note": note,
    }


def check_row(r: Any) -> dict[str, Any]:
    """Validate a row from a benchmark module; raise ValueError naming what is wrong."""
    if not isinstance(r, dict):
        raise ValueError(f"a row must be a dict, got {type(r).__name__}")
    missing = [k for k in ("name", "value", "unit") if k not in r]
    if missing:
        raise ValueError(f"row {r.get('name', '?')!r} lacks {', '.join(missing)}")
    out = {k: r.get(k) for k in KEYS}
    out["note"] = out["note"] or ""
    if out["ratio"] is None and out["baseline"] not in (None, 0):
        out["ratio"] = float(out["value"]) / float(out["baseline"])
    return out


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        a = abs(v)
        return f"{v:.4g}" if a == 0 or 1e-3 <= a < 1e5 else f"{v:.3e}"
    return str(v)


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """Rows as one aligned text table: name, value, unit, baseline, ratio, note."""
    header = ["name", "value", "unit", "baseline", "ratio", "note"]
    cells = [header] + [
        [r["name"], _fmt(r["value"]), r["unit"], _fmt(r["baseline"]),
         "—" if r["ratio"] is None else f"{r['ratio']:.3f}", r["note"]]
        for r in rows
    ]
    widths = [max(len(c[i]) for c in cells) for i in range(len(header))]
    right = {1, 3, 4}
    lines = []
    for k, c in enumerate(cells):
        padded = [s.rjust(w) if i in right else s.ljust(w)
                  for i, (s, w) in enumerate(zip(c, widths, strict=True))]
        lines.append("  ".join(padded).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)
