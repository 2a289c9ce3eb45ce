"""The ``vdanim`` command: one subcommand per stage of the paper, each printing what it did
and how well (residuals in pixels). See ``docs/cli.md``.

Exit codes (scripts may rely on them):

====  ======================================================================================
0     success
1     a stage ran but failed its check (a residual above ``--max-rms``); results are kept
2     bad input: usage, a missing or broken project/marks/image file, degenerate marks
3     the feature is not available yet (``export``, ``edit``)
4     a dependency is missing (the renderer's OpenGL/moderngl, Pillow, ffmpeg)
5     internal error (a bug in vdanim: rerun with ``--debug`` and report the traceback)
130   interrupted (Ctrl-C)
143   terminated (SIGTERM): as for Ctrl-C, the files being written are left as they were
141   the output pipe was closed (``vdanim … | head``)
====  ======================================================================================

Errors are one line on stderr — what went wrong, where, and what to do — unless ``--debug``
is given, which shows the traceback. With ``--json`` every command prints one JSON object on
stdout (``{"command": …, "ok": …, …}``), also on error (``"error"``, ``"exit_code"``).

The package: :mod:`~vdanim.cli.parser` (the parser, :func:`main`, exit codes of errors),
:mod:`~vdanim.cli.commands` (one function per command), :mod:`~vdanim.cli.base` (what they
share).
"""

from vdanim.cli.base import (
    EXIT_BAD_INPUT,
    EXIT_BROKEN_PIPE,
    EXIT_FAILED,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_MISSING_DEPENDENCY,
    EXIT_NOT_AVAILABLE,
    EXIT_OK,
    EXIT_TERMINATED,
)
from vdanim.cli.parser import build_parser, main

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT",
           "EXIT_NOT_AVAILABLE", "EXIT_MISSING_DEPENDENCY", "EXIT_INTERNAL",
           "EXIT_INTERRUPTED", "EXIT_TERMINATED", "EXIT_BROKEN_PIPE"]
