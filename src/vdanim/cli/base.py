"""What every ``vdanim`` command shares: the exit codes, the result collector (text lines, or
one JSON object with ``--json``) and small formatting helpers. Light: no numpy pipeline here,
so ``vdanim --help`` and usage errors answer at once.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vdanim.errors import VdanimError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
EXIT_NOT_AVAILABLE, EXIT_MISSING_DEPENDENCY, EXIT_INTERNAL = 3, 4, 5
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143     #: 128 + SIGTERM
EXIT_BROKEN_PIPE = 141   #: 128 + SIGPIPE, as a shell reports a command killed by a closed pipe

#: default check of the stage commands: the RMS residual, % of the marked figure's height
DEFAULT_MAX_RMS = "1%"

__all__ = ["Output", "NotAvailableError", "vec", "DEFAULT_MAX_RMS", "EXIT_OK", "EXIT_FAILED",
           "EXIT_BAD_INPUT", "EXIT_NOT_AVAILABLE", "EXIT_MISSING_DEPENDENCY", "EXIT_INTERNAL",
           "EXIT_INTERRUPTED", "EXIT_TERMINATED", "EXIT_BROKEN_PIPE"]


class NotAvailableError(VdanimError):
    """The feature is planned but not built yet (exit code 3)."""


class Output:
    """Collects the command's result; prints text lines as they come (unless --json)."""

    def __init__(self, command: str, json_mode: bool) -> None:
        self.command = command
        self.json = json_mode
        self.data: dict[str, Any] = {"command": command}

    def line(self, text: str = "") -> None:
        if not self.json:
            print(text, flush=True)

    def finish(self, code: int) -> int:
        if self.json:
            self.data["ok"] = code == EXIT_OK
            self.data["exit_code"] = code
            print(json.dumps(self.data, indent=2, default=json_default))
        return code

    def finish_error(self, code: int, message: str) -> int:
        self.data["error"] = message
        return self.finish(code)


def json_default(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(f"not JSON-serialisable: {type(v).__name__}")


def vec(v: Sequence[float]) -> str:
    return "(" + ", ".join(f"{c:+.3f}" for c in v) + ")"
