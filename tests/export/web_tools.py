"""Running the web tools from pytest: the Khronos glTF validator (npm ``gltf-validator``) and
the Node scripts of ``web/vdanim-three``. A missing tool FAILS the test that needs it (the
set-up is ``make web-test``: ``npm ci`` from the committed lock file), it never skips."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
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


def need_build(*files: str) -> None:
    missing = [f for f in files if not (PKG / "dist" / f).is_file()]
    if missing:
        pytest.fail(f"web/vdanim-three/dist/{missing[0]} is missing: build the runtime with "
                    "`cd web && npm ci && npm run build` (`make web-test` does)")


def evaluate(file: Path, cases: list[dict], work: Path) -> tuple[np.ndarray, dict]:
    """three.js + the runtime in Node (scripts/evaluate.mjs) on ``cases`` [{direction, time}]:
    the vertices (N, V, 3) three.js computes on the CPU and the script's JSON report."""
    need_module("three")
    need_build("three/character.js")
    spec = work / "cases.json"
    spec.write_text(json.dumps({"file": str(file), "cases": cases}))
    out = work / "vertices.bin"
    r = subprocess.run([node(), str(PKG / "scripts" / "evaluate.mjs"), str(spec), str(out)],
                       capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        pytest.fail(f"scripts/evaluate.mjs failed (exit {r.returncode}): {r.stderr[-3000:]}")
    info = json.loads(r.stdout)
    verts = np.fromfile(out, dtype="<f8").reshape(len(cases), info["vertices"], 3)
    return verts, info


CHROMIUM = Path("/usr/bin/chromium")


def browser(page: Path, views: list[dict], size: tuple[int, int], work: Path,
            bench: int = 0) -> tuple[list[Path], dict]:
    """Render ``views`` of a viewer page in headless Chromium (scripts/browser.mjs): the
    silhouette PNGs and the script's JSON report (runtime ms per view, bench)."""
    need_module("playwright-core")
    if not CHROMIUM.is_file():
        pytest.fail(f"{CHROMIUM} is missing: install Debian's chromium "
                    "(scripts/install-chromium.sh, run by `make test` as root)")
    spec = work / "browser.json"
    spec.write_text(json.dumps({"page": str(page), "size": list(size), "out": str(work),
                                "views": views, "bench": bench}))
    r = subprocess.run([node(), str(PKG / "scripts" / "browser.mjs"), str(spec)],
                       capture_output=True, text=True, timeout=900)
    if r.returncode != 0:
        pytest.fail(f"scripts/browser.mjs failed (exit {r.returncode}): {r.stderr[-3000:]}")
    info = json.loads(r.stdout)
    return [Path(p) for p in info["images"]], info


#: how far (mm) beyond the skin's own measured error a rigged file may land from vdanim's
#: layered blend, at any view (squash and stretch included: the runtimes blend the bone scales
#: as vdanim does and drive the stretch nodes with them)
LAYERED_SLACK_MM = 0.5
