"""End to end: a real `vdanim edit` server on a copy of the bundled example, driven in
Debian's headless Chromium by Playwright (no browser download): drag a mark on the sketch,
recover the camera and read its RMS on the page, pick the front view hint, drag a joint in
the 3D view (IK), undo it, reload and find the edits kept; form a chain in the joint tree and
pose it; rename a joint and undo it; no console errors; a screenshot of each panel, not
blank, kept in out/editor-e2e/."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vdanim.editor import static_ready
from vdanim.project import load_project

CHROMIUM = Path("/usr/bin/chromium")
ROOT = Path(__file__).resolve().parents[2]
ARTEFACTS = ROOT / "out" / "editor-e2e"

pytestmark = [
    pytest.mark.skipif(not CHROMIUM.is_file(), reason="no /usr/bin/chromium: the end-to-end "
                       "test drives Debian's chromium (apt-get install chromium)"),
    pytest.mark.skipif(not static_ready(), reason="the editor's page is not built: run "
                       "`make web-build` (cd web && npm ci && npm run build)"),
]


@pytest.fixture
def server(project_dir: Path):
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "PYTHONUNBUFFERED": "1"}
    with socket.socket() as sock:   # a free port (vdanim edit takes 1–65535)
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "vdanim", "edit", str(project_dir),
                             "--port", str(port), "--no-browser"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    url, lines = None, []
    deadline = time.monotonic() + 120
    while url is None and time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        m = re.search(r"http://127\.0\.0\.1:\d+/\?token=\S+", line)
        url = m.group(0) if m else None
    if url is None:
        proc.kill()
        pytest.fail("vdanim edit printed no URL:\n" + "".join(lines))
    yield url, project_dir
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()


def _not_blank(path: Path) -> None:
    from PIL import Image  # local: only this test reads images
    a = np.asarray(Image.open(path).convert("L"), dtype=float)
    assert a.std() > 8, f"{path.name} looks blank (std {a.std():.1f})"
    hist = np.histogram(a, bins=16, range=(0, 256))[0]
    assert (hist > 0.005 * a.size).sum() >= 3, f"{path.name} has almost a single colour"


def _sketch_of(folder: Path, name: str) -> dict:
    data = json.loads((folder / "project.json").read_text())
    return next(s for s in data["sketches"] if s["name"] == name)


def _open(p, url: str, height: int, problems: list[str]):
    """(browser, page): Debian's Chromium on SwiftShader, the editor opened at ``url`` in a
    1600 × ``height`` viewport and ready; console errors and page errors go to ``problems``."""
    browser = p.chromium.launch(executable_path=str(CHROMIUM), args=[
        "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"])
    # bypass_csp: page.evaluate needs eval, which the editor's policy (rightly) forbids
    page = browser.new_context(viewport={"width": 1600, "height": height},
                               bypass_csp=True).new_page()
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.goto(url)
    page.locator("body[data-ready='1']").wait_for(state="attached", timeout=120_000)
    return browser, page


def _wait_or_shoot(page, condition: str, timeout: int, what: str) -> None:
    """Wait for the page's ``condition`` (a JS function); failing, keep a screenshot as
    failed.png and say ``what`` was tried and what the page's status says."""
    try:
        page.wait_for_function(condition, timeout=timeout)
    except Exception:
        page.screenshot(path=str(ARTEFACTS / "failed.png"))
        raise AssertionError(f"{what}: the page says {page.inner_text('.status')!r}") from None


def test_editor_end_to_end(server):
    from playwright.sync_api import sync_playwright  # local: an optional, heavy import
    url, folder = server
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    problems: list[str] = []
    with sync_playwright() as p:
        browser, page = _open(p, url, 900, problems)
        assert page.url.endswith("/") and "token" not in page.url   # traded for a cookie
        assert page.inner_text(".status").startswith("opened")

        # 1. drag a rigid mark on the sketch by (+30, +20) panel pixels
        ed = "window.vdanimEditor"
        name = page.evaluate(f"() => {ed}.store.sketchName")
        spec0 = _sketch_of(folder, name)
        mark = next(iter(spec0["rigid_marks"]))
        x0, y0 = spec0["rigid_marks"][mark]
        scale = page.evaluate(f"() => {ed}.sketch.s")
        px, py = page.evaluate(f"([x, y]) => {ed}.sketch.pagePoint(x, y)", [x0, y0])
        page.mouse.move(px, py)
        page.mouse.down()
        for k in range(1, 6):
            page.mouse.move(px + 6 * k, py + 4 * k)
            page.wait_for_timeout(60)
        page.mouse.up()
        page.wait_for_function(f"() => {ed}.store.status === 'saved {mark}'", timeout=30_000)
        moved = _sketch_of(folder, name)["rigid_marks"][mark]
        assert moved == pytest.approx([x0 + 30 / scale, y0 + 20 / scale], abs=0.05)

        # 2. recover the camera; the RMS on the page is the stage engine's
        page.click("#camera button.recover")
        page.wait_for_function(f"() => {ed}.store.status.startsWith('camera recovered')")
        shown = float(re.search(r"RMS ([\d.]+) px", page.inner_text("#camera .rms")).group(1))
        _, report = load_project(folder).camera(name)
        assert shown == pytest.approx(report.rms_px, abs=0.006)
        assert report.residuals[mark] > 1.0   # the moved mark no longer fits exactly

        # 3. the front view hint
        page.click("#camera button.view[data-view=front]")
        # (front is lit before the click too: the default guess view) wait for the save
        page.wait_for_function(f"() => {ed}.store.status.startsWith('view hint front')",
                               timeout=60_000)
        page.wait_for_selector("#camera button.view.on[data-view=front]")

        # 4. drag a joint in the 3D view (IK), then undo it (Ctrl+Z)
        before_pose = (folder / "project.json").read_bytes()
        joint = page.evaluate(f"() => {ed}.store.sketch.chains.at(-1).at(-1)")
        jx, jy = page.evaluate(f"(n) => {ed}.view.screenOf(n)", joint)
        page.mouse.move(jx, jy)
        page.mouse.down()
        for k in range(1, 6):
            page.mouse.move(jx + 8 * k, jy - 6 * k)
            page.wait_for_timeout(60)
        page.mouse.up()
        _wait_or_shoot(page, f"() => {ed}.store.status.startsWith('posed {joint} by IK')",
                       30_000, f"joint drag: {joint} at {(jx, jy)}")
        assert _sketch_of(folder, name).get("pose") is not None
        page.screenshot(path=str(ARTEFACTS / "page.png"))
        for panel in ("joints", "sketch", "view3d", "camera", "pose"):
            shot = ARTEFACTS / f"{panel}.png"
            page.locator(f"#{panel}").screenshot(path=str(shot))
            _not_blank(shot)
        page.locator("#sketch canvas.marks").focus()
        page.keyboard.press("Control+z")
        page.wait_for_function(f"() => {ed}.store.status.startsWith('undid')")
        assert (folder / "project.json").read_bytes() == before_pose

        # 4b. the view sphere: looking from a key's viewpoint shows that key alone
        page.click("#view3d input[name=mode3d][value=sphere]")
        page.wait_for_function(f"() => {ed}.view.sphereWeights !== null", timeout=120_000)
        keys = page.evaluate("() => fetch('/api/viewsphere?wait=1').then((r) => r.json())")[
            "data"]["keys"]
        page.evaluate(f"(d) => {ed}.view.lookFrom(d)", keys[0])
        w = page.evaluate(f"() => {ed}.view.sphereWeights")
        weight = dict(zip(w["idx"], w["w"], strict=True))
        assert weight.get(0) == pytest.approx(1.0, abs=1e-6) and w["rest"] == 0
        between = [(a + b) for a, b in zip(keys[0], keys[1], strict=True)]
        page.evaluate(f"(d) => {ed}.view.lookFrom(d)", between)
        w = page.evaluate(f"() => {ed}.view.sphereWeights")
        assert max(w["w"]) < 1.0 - 1e-3   # between two keys: a blend
        # an orbit frame draws the coarse mesh (lod.ts); once the orbit rests, the full one,
        # blended with the same weights
        assert page.evaluate(f"() => {ed}.view.drawnWhole") is False
        page.wait_for_function(f"() => {ed}.view.drawnWhole", timeout=10_000)
        settled = page.evaluate(f"() => {ed}.view.sphereWeights")
        assert settled["idx"] == w["idx"] and settled["w"] == pytest.approx(w["w"], abs=1e-12)
        shot = ARTEFACTS / "viewsphere.png"
        page.locator("#view3d").screenshot(path=str(shot))
        _not_blank(shot)
        page.click("#view3d input[name=mode3d][value=pose]")

        # 5. reload: the mark drag is kept, the pose undone
        page.reload()
        page.locator("body[data-ready='1']").wait_for(state="attached", timeout=120_000)
        kept = page.evaluate(f"(m) => {ed}.store.sketch.spec.rigid_marks[m]", mark)
        assert kept == pytest.approx(moved, abs=1e-6)
        assert page.evaluate(f"() => {ed}.store.sketch.pose.hand_set") is False
        assert page.evaluate(f"() => {ed}.store.sketch.view") == "front"

        # 6. the joint tree: click a chain's root, shift-click its end, pose that chain alone
        chain = page.evaluate(f"() => {ed}.store.sketch.chains.at(-1)")
        page.click(f"#joints .row[data-joint='{chain[0]}']")
        page.click(f"#joints .row[data-joint='{chain[-1]}']", modifiers=["Shift"])
        assert page.evaluate(f"() => {ed}.store.chain") == chain
        page.click("#pose button.solve-chain")
        page.wait_for_function(f"() => {ed}.store.status.startsWith('posed {chain[0]}')")
        assert _sketch_of(folder, name).get("pose") is not None

        # 7. rename the selected joint with the tools panel, then undo it
        page.fill("#tools input.new-name", "wrist_renamed")
        page.click("#tools button.rename")
        page.wait_for_selector("#joints .row[data-joint='wrist_renamed']")
        page.locator("#sketch canvas.marks").focus()
        page.keyboard.press("Control+z")
        page.wait_for_selector(f"#joints .row[data-joint='{chain[-1]}']")
        assert "wrist_renamed" not in page.evaluate(f"() => {ed}.store.character.names")
        browser.close()
    assert not problems, f"console errors: {problems}"


def _flat_marks(folder: Path) -> dict:
    """The body of a /marks request that replaces the front sketch's marks by rigid marks of
    nearly coplanar joints drawn flat from 20° left, 15° above (test_editor_panels'): marks
    that fit this view and its mirror about as well."""
    sys.path.insert(0, str(Path(__file__).parent))
    from test_editor_panels import FLAT, flat_marks  # local: the panels tests' drawing
    sk = load_project(folder).character().skeleton
    return flat_marks(sk.rest_positions[[sk.names.index(n) for n in FLAT]],
                      _sketch_of(folder, "front"))[0]


def test_editor_panels_end_to_end(server):
    """The stretch switch, a mirror view picked, a joint added (typed, and by a click in the
    3D view), the timeline scrubbed and played: each through the page's controls, each
    checked in project.json or against the server's frame."""
    from playwright.sync_api import sync_playwright  # local: an optional, heavy import
    url, folder = server
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    problems: list[str] = []
    ed = "window.vdanimEditor"
    with sync_playwright() as p:
        browser, page = _open(p, url, 1000, problems)

        # 0. the timeline: open it, scrub to a time, play a little
        page.click("#timeline summary")
        page.wait_for_function(f"() => {ed}.timeline.frameTime !== null || "
                               f"({ed}.timeline.data && {ed}.timeline.data.error)", timeout=300_000)
        data = page.evaluate(f"() => {ed}.timeline.data")
        assert not data.get("error"), data["error"]
        assert page.locator("#timeline .tl-key.camera").count() == len(data["camera_path"]["keys"])
        assert page.locator("#timeline .tl-seg").count() == len(data["segments"])
        t = round(data["start"] + 0.37 * (data["end"] - data["start"]), 2)
        page.evaluate("(t) => { const s = document.querySelector('#timeline input.scrub'); "
                      "s.value = String(t); s.dispatchEvent(new Event('input')); }", t)
        step = 1 / data["render"]["fps"]
        page.wait_for_function(f"(t) => Math.abs({ed}.timeline.frameTime - t) <= {step}", arg=t)
        shown = page.inner_text("#timeline .tl-time")
        assert float(shown.split()[0]) == pytest.approx(t, abs=step)
        shot = ARTEFACTS / "timeline.png"
        page.locator("#timeline").screenshot(path=str(shot))
        _not_blank(shot)
        page.click("#timeline button.play")
        page.wait_for_function(f"(t) => {ed}.timeline.frameTime > t + 0.2", arg=t,
                               timeout=60_000)
        page.click("#timeline button.play")   # pause
        assert page.inner_text("#timeline button.play") == "play"
        page.click("#timeline summary")   # closed: later edits do not rebuild the shot

        # 1. the stretch switch on the back sketch (drawn in other proportions)
        page.select_option("header .sketch-select", "back")
        page.wait_for_function(f"() => {ed}.store.sketch && {ed}.store.sketch.name === 'back'")
        assert page.input_value("#pose select.stretch") == "auto"
        page.wait_for_selector("#pose .bone-scales .scale")
        shown = page.locator("#pose .bone-scales .scale").count()
        assert shown == len(page.evaluate(f"() => {ed}.store.sketch.stretch.bone_scales"))
        page.select_option("#pose select.stretch", "off")
        page.wait_for_function(f"() => {ed}.store.status === 'stretch fit off'", timeout=60_000)
        assert _sketch_of(folder, "back")["stretch"] is False
        assert page.locator("#pose .bone-scales .scale").count() == 0
        assert "lengths kept" in page.inner_text("#pose .stretch-state")

        # 2. a mirror view picked among the camera's alternatives
        page.select_option("header .sketch-select", "front")
        page.wait_for_function(f"() => {ed}.store.sketch.name === 'front'")
        body = _flat_marks(folder)
        status = page.evaluate("(b) => fetch('/api/sketch/front/marks', {method: 'POST', "
                               "headers: {'Content-Type': 'application/json'}, "
                               "body: JSON.stringify(b)}).then((r) => r.status)", body)
        assert status == 200
        page.evaluate(f"() => {ed}.store.refreshSketch()")
        page.click("#camera button.recover")
        page.wait_for_selector("#camera .alternatives button.pick-alt", timeout=60_000)
        alt = page.evaluate(f"() => {ed}.store.sketch.camera.alternatives[0].viewpoint")
        shot = ARTEFACTS / "alternatives.png"
        page.locator("#camera").screenshot(path=str(shot))
        _not_blank(shot)
        page.click("#camera .alternatives button.pick-alt[data-index='0']")
        page.wait_for_function(f"() => {ed}.store.status.startsWith('mirror view chosen')",
                               timeout=60_000)
        saved = np.array(_sketch_of(folder, "front")["view"])
        assert saved == pytest.approx(np.array(alt) / np.linalg.norm(alt), abs=1e-9)
        now = np.array(page.evaluate(f"() => {ed}.store.sketch.camera.report.viewpoint"))
        assert np.degrees(np.arccos(np.clip(now @ saved / np.linalg.norm(now), -1, 1))) < 2.0

        # 2b. drag a lattice vertex in the 3D view's lattice mode: saved on release
        page.click("#view3d input[name=mode3d][value=lattice]")
        k = page.evaluate(f"() => {{ const L = {ed}.store.character.lattice; let k = 0; "
                          "for (let i = 0; i < L.length / 3; i++) if (L[3 * i + 1] > L[3 * k + 1]) "
                          "k = i; return k; }")   # the top vertex: nothing in front of it
        before = page.evaluate(f"() => Array.from({ed}.store.character.lattice)")
        vx, vy = page.evaluate(f"(k) => {ed}.view.screenOfLatticeVertex(k)", k)
        page.mouse.move(vx, vy)
        page.mouse.down()
        for s in range(1, 5):
            page.mouse.move(vx, vy - 5 * s)
            page.wait_for_timeout(40)
        page.mouse.up()
        # the vertex nearest the ray is picked (the top one or a neighbour in front)
        _wait_or_shoot(page, f"() => /^lattice vertex \\d+ moved$/.test({ed}.store.status)",
                       120_000, f"lattice drag: vertex {k} at {(vx, vy)}")
        picked = int(page.inner_text(".status").split()[2])
        after = page.evaluate(f"() => Array.from({ed}.store.character.lattice)")
        assert before[3 * picked + 1] == pytest.approx(before[3 * k + 1])   # a top vertex
        assert after[3 * picked + 1] > before[3 * picked + 1] + 0.005   # dragged up: up
        assert json.loads((folder / "project.json").read_text())["character"]["lattice_file"]
        page.click("#view3d input[name=mode3d][value=pose]")

        # 2c. move a joint's rest position by dragging it in the skeleton mode
        page.click("#view3d input[name=mode3d][value=skeleton]")
        head0 = load_project(folder).character().skeleton
        y0 = head0.rest_positions[head0.names.index("Head")][1]
        hx, hy = page.evaluate(f"() => {ed}.view.screenOf('Head')")
        page.mouse.move(hx, hy)
        page.mouse.down()
        for s in range(1, 5):
            page.mouse.move(hx, hy - 4 * s)
            page.wait_for_timeout(40)
        page.mouse.up()
        page.wait_for_function(f"() => {ed}.store.status === \"moved joint 'Head'\"",
                               timeout=120_000)
        head1 = load_project(folder).character().skeleton
        assert head1.rest_positions[head1.names.index("Head")][1] > y0 + 0.005
        page.click("#view3d input[name=mode3d][value=pose]")

        # 3. add a joint under the selected one, at the position typed
        page.click("#joints .row[data-joint='L_Elbow']")
        assert float(page.input_value("#tools input.jy")) == pytest.approx(1.41, abs=0.01)
        page.fill("#tools input.jy", "1.5")
        page.fill("#tools input.add-name", "L_Pad")
        page.click("#tools button.add-joint")
        page.wait_for_selector("#joints .row[data-joint='L_Pad']", timeout=60_000)
        ch = load_project(folder).character().skeleton
        assert ch.rest_positions[ch.names.index("L_Pad")][1] == pytest.approx(1.5)

        # 3b. add a joint by clicking the model in the 3D view's add mode: it goes inside
        # the mesh where the click's ray first crosses it (here: at the left wrist)
        page.click("#joints .row[data-joint='L_Wrist']")
        page.fill("#tools input.add-name", "L_Clicked")
        page.click("#tools button.place-joint")
        assert page.is_checked("#view3d input[name=mode3d][value=add]")
        wx, wy = page.evaluate(f"() => {ed}.view.screenOf('L_Wrist')")
        page.mouse.click(wx, wy)
        page.wait_for_selector("#joints .row[data-joint='L_Clicked']", timeout=120_000)
        # the tree shows the joint once the character is reloaded; the page says where it
        # went after the sketch is refreshed too
        page.wait_for_function(f"() => {ed}.store.status.includes('inside the mesh')",
                               timeout=60_000)
        ch = load_project(folder).character().skeleton
        new = ch.names.index("L_Clicked")
        assert ch.parents[new] == ch.names.index("L_Wrist")
        gap = ch.rest_positions[new] - ch.rest_positions[ch.names.index("L_Wrist")]
        assert np.linalg.norm(gap) < 0.05   # the wrist's part, halfway through it
        page.click("#view3d input[name=mode3d][value=pose]")

        # 3c. pick a mesh point by clicking the model (the view draws the mesh in its culling
        # order; the mark is saved in the mesh's own face numbering): at the left elbow
        page.click("#view3d input[name=mode3d][value=pick]")
        before = len(_sketch_of(folder, "front")["point_marks"])
        ex, ey = page.evaluate(f"() => {ed}.view.screenOf('L_Elbow')")
        page.mouse.click(ex, ey)
        page.wait_for_function(f"() => {ed}.store.status.startsWith('added a point mark')",
                               timeout=60_000)
        marks = _sketch_of(folder, "front")["point_marks"]
        assert len(marks) == before + 1
        pt = marks[-1]["point"]
        rig = load_project(folder).rig()
        corners = rig.vertices[rig.faces[pt["face"]]]
        at = np.asarray(pt["barycentric"]) @ corners
        sk = rig.skeleton
        # the surface over the elbow at rest (the sketch poses the arm; the rest elbow is
        # where the mark's rest point must be, within the arm's radius)
        assert np.linalg.norm(at - sk.rest_positions[sk.names.index("L_Elbow")]) < 0.08
        page.click("#view3d input[name=mode3d][value=pose]")

        page.screenshot(path=str(ARTEFACTS / "page-panels.png"))
        browser.close()
    assert not problems, f"console errors: {problems}"
