"""The editor's live orbit of the blended view sphere in the browser (issue 12: "at ≥ 30 fps
on the CPU renderer (SwiftShader) at 1280×720"), on the bundled mannequin example: a real
``vdanim edit`` server, Debian's headless Chromium (``/usr/bin/chromium``, Playwright with
``executable_path``, WebGL on SwiftShader, composited in software as Chromium does without a
GPU, and through SwiftShader as headless Chromium does by default), the 3D view's canvas at
1280 × 720, its view-sphere mode; for four seconds every animation frame turns the orbit by
1.5° and the page blends the key meshes and their normals for the new direction
(``vdanim-three``'s weights and vertex blend; the keys' normals are computed once) and draws —
while orbiting from the orbit's coarse mesh (15 % of the triangles, meshoptimizer's
simplifier; ``web/editor/src/lod.ts``), whole once the orbit rests.

Baseline: the same orbit drawn whole every frame (``view.orbitDetail = false``). Beside it, the
orbit of the sketch's own mesh (the pose mode: drawing only, no blend) and the floor: an empty
frame cleared and presented. Skipped (no rows, a note on stderr)
without chromium, Playwright or the built page.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import row

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "mannequin"
CHROMIUM = Path("/usr/bin/chromium")
W, H = 1280, 720
SECONDS = 4.0
TRIANGLES = 48396   #: the mannequin's (examples/mannequin)

#: the 3D view's stage (its canvas) at W × H, over the whole viewport
STAGE_CSS = (f"#view3d .stage {{ position: fixed; left: 0; top: 0; width: {W}px; "
             f"height: {H}px; z-index: 100; }}")

#: every animation frame for `seconds`: turn the orbit, let the view blend and draw; → fps
ORBIT_JS = """async (seconds) => {
  const view = window.vdanimEditor.view;
  let frames = 0, a = 0;
  const t0 = performance.now();
  await new Promise((done) => {
    const tick = () => {
      a += Math.PI / 120;
      view.lookFrom([Math.sin(a), 0.25 + 0.2 * Math.sin(0.7 * a), Math.cos(a)]);
      frames += 1;
      if (performance.now() - t0 < 1000 * seconds) requestAnimationFrame(tick); else done();
    };
    requestAnimationFrame(tick);
  });
  return frames / ((performance.now() - t0) / 1000);
}"""


#: every animation frame for `seconds`: draw nothing (the 3D view's scene hidden) → fps:
#: what clearing and presenting a W × H WebGL frame costs here, the floor of any orbit
FLOOR_JS = """async (seconds) => {
  const view = window.vdanimEditor.view;
  view.scene.visible = false;
  let frames = 0;
  const t0 = performance.now();
  await new Promise((done) => {
    const tick = () => {
      view.renderer.render(view.scene, view.camera);
      frames += 1;
      if (performance.now() - t0 < 1000 * seconds) requestAnimationFrame(tick); else done();
    };
    requestAnimationFrame(tick);
  });
  view.scene.visible = true;
  return frames / ((performance.now() - t0) / 1000);
}"""


def _skip(why: str) -> list[dict]:
    print(f"bench_editor_orbit: skipped — {why}", file=sys.stderr)
    return []


def _serve(folder: Path) -> tuple[subprocess.Popen, str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "PYTHONUNBUFFERED": "1"}
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "vdanim", "edit", str(folder), "--port",
                             str(port), "--no-browser"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        m = re.search(r"http://127\.0\.0\.1:\d+/\?token=\S+", line)
        if m:
            return proc, m.group(0)
    proc.kill()
    raise RuntimeError("vdanim edit printed no URL")


#: Chromium's WebGL on SwiftShader (ANGLE), composited two ways: "software" — the compositor
#: on the CPU, as Chromium runs on a machine without a GPU (chrome://gpu: "Compositing:
#: Software only"), WebGL still on SwiftShader; "SwiftShader" — headless Chromium's default
#: with --use-angle=swiftshader, which also composites through SwiftShader
SWIFTSHADER = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"]
COMPOSITORS = {"software compositing": [*SWIFTSHADER, "--disable-gpu-compositing"],
               "SwiftShader compositing": SWIFTSHADER}


def _measure(p, url: str, args: list[str]) -> tuple[str, float, float, float, int]:
    """(renderer, blended orbit fps, one-mesh orbit fps, empty frame fps, keys) in a browser
    launched with ``args``."""
    browser = p.chromium.launch(executable_path=str(CHROMIUM), args=args)
    try:
        page = browser.new_context(viewport={"width": W, "height": H},
                                   bypass_csp=True).new_page()
        page.goto(url)
        page.locator("body[data-ready='1']").wait_for(state="attached", timeout=180_000)
        page.add_style_tag(content=STAGE_CSS)
        page.wait_for_function(
            f"() => {{ const c = document.querySelector('#view3d canvas'); "
            f"return c.width === {W} && c.height === {H}; }}")
        renderer = page.evaluate(
            "() => { const g = document.createElement('canvas').getContext('webgl2');"
            " const e = g && g.getExtension('WEBGL_debug_renderer_info');"
            " return e ? g.getParameter(e.UNMASKED_RENDERER_WEBGL) : 'unknown'; }")
        plain = page.evaluate(ORBIT_JS, SECONDS)
        page.evaluate("() => { const r = document.querySelector("
                      "'#view3d input[name=mode3d][value=sphere]'); r.checked = true; "
                      "r.dispatchEvent(new Event('change')); }")
        page.wait_for_function("() => window.vdanimEditor.view.sphereWeights !== null",
                               timeout=180_000)
        keys = len(page.evaluate("() => window.vdanimEditor.view.sphereWeights.w"))
        full = page.evaluate(ORBIT_JS, SECONDS)
        page.evaluate("() => { window.vdanimEditor.view.orbitDetail = false; }")
        whole = page.evaluate(ORBIT_JS, SECONDS)
        page.evaluate("() => { window.vdanimEditor.view.orbitDetail = true; }")
        floor = page.evaluate(FLOOR_JS, SECONDS)
        return renderer, full, whole, plain, floor, keys
    finally:
        browser.close()


def run() -> list[dict]:
    if not CHROMIUM.is_file():
        return _skip("no /usr/bin/chromium (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright  # local: optional, heavy
    except ImportError:
        return _skip("Playwright is not installed")
    sys.path.insert(0, str(ROOT / "src"))
    from vdanim.editor import static_ready  # local: after src is on the path
    if not static_ready():
        return _skip("the editor's page is not built (make web-build)")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "mannequin"
        shutil.copytree(EXAMPLE, folder, ignore=shutil.ignore_patterns("cache", "render", "out"))
        proc, url = _serve(folder)
        try:
            with sync_playwright() as p:
                for how, args in COMPOSITORS.items():
                    renderer, full, whole, plain, floor, keys = _measure(p, url, args)
                    load = os.getloadavg()[0]
                    where = (f"{how}; renderer {renderer}; load average {load:.1f} on "
                             f"{os.cpu_count()} cores; issue 12 asks >= 30 fps")
                    rows += [
                        row(f"editor: orbit of the blended view sphere, {how}, {W}x{H}", full,
                            "fps", whole, note=f"while orbiting drawn from 15 % of its "
                            f"{TRIANGLES} triangles (lod.ts), whole once it rests; baseline: "
                            f"the same orbit drawn whole every frame; {keys} keys weighted; "
                            f"{where}"),
                        row(f"editor: orbit of one mesh drawn whole, no blend, {how}, {W}x{H}",
                            plain, "fps", whole, note=f"the pose mode's orbit; baseline: the "
                            f"blended orbit drawn whole (what the blend costs); {where}"),
                        row(f"editor: an empty WebGL frame, {how}, {W}x{H}", floor, "fps",
                            note=f"the floor of any orbit here: the 3D view's scene hidden, "
                            f"each frame cleared and presented; {where}")]
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
    return rows
