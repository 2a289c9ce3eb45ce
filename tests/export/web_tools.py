"""Running the web tools from pytest: the Khronos glTF validator (npm ``gltf-validator``) and
the Node scripts of ``web/vdanim-three``. A missing tool FAILS the test that needs it (the
set-up is ``make web-test``: ``npm ci`` from the committed lock file), it never skips."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
WEB = ROOT / "web"
PKG = WEB / "vdanim-three"


def node() -> str:
    exe = shutil.which("node")
    if exe is None:
        pytest.fail("Node.js is not installed: the export tests need it (scripts/install-node.sh, "
                    "run by `make test`)")
    return exe


def need_module(name: str) -> None:
    if not (WEB / "node_modules" / name).is_dir() and not (PKG / "node_modules" / name).is_dir():
        pytest.fail(f"the npm package {name!r} is missing from web/node_modules: run `cd web && "
                    "npm ci` (`make web-test` does)")


def validate(paths: list[Path]) -> dict:
    """The validator's report per file ({path: {errors, warnings, infos, hints, messages}})."""
    need_module("gltf-validator")
    r = subprocess.run([node(), str(PKG / "scripts" / "validate.mjs"), *map(str, paths)],
                       capture_output=True, text=True, timeout=600)
    if r.returncode not in (0, 1):
        pytest.fail(f"the glTF validator did not run (exit {r.returncode}): {r.stderr[-2000:]}")
    return json.loads(r.stdout)
