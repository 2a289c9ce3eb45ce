"""Run every benchmark in bench/ (each ``bench_*.py`` module's ``run()``) and print one table.

    python bench/run.py              # all benchmarks
    python bench/run.py -k camera    # only modules whose name contains "camera"
    python bench/run.py --json       # rows as JSON (one list), for tools

Exit status 1 if any benchmark module failed (its error is printed; the others still run).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # so that benchmark modules can `import _common`

from _common import check_row, format_table  # noqa: E402


def discover(pattern: str | None = None) -> list[Path]:
    """The ``bench_*.py`` files beside this script, sorted, optionally filtered by name."""
    files = sorted(HERE.glob("bench_*.py"))
    return [f for f in files if pattern is None or pattern in f.stem]


def run_module(path: Path) -> list[dict]:
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not callable(getattr(module, "run", None)):
        raise ValueError(f"{path.name} has no run() function")
    return [check_row(r) for r in module.run()]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-k", dest="pattern", help="run only modules whose name contains this")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = parser.parse_args(argv)
    files = discover(args.pattern)
    if not files:
        print(f"no benchmark matches {args.pattern!r}", file=sys.stderr)
        return 1
    rows, failed = [], []
    for path in files:
        t0 = time.perf_counter()
        try:
            got = run_module(path)
        except Exception:  # report and go on with the other benchmarks
            failed.append(path.name)
            print(f"{path.name} failed:\n{traceback.format_exc()}", file=sys.stderr)
            continue
        rows.extend(got)
        if not args.json:
            print(f"{path.name}: {len(got)} rows in {time.perf_counter() - t0:.1f} s",
                  file=sys.stderr)
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(format_table(rows))
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
