"""The three.js runtime (web/vdanim-three: src/three/character.ts) on the bundled example's
exports, evaluated by three.js itself in Node (GLTFLoader, Mesh/SkinnedMesh.getVertexPosition):
it equals the numpy reference runtime to float32 rounding, and vdanim's own blends — the vertex
blend exactly (baked), the layered blend to the skin's measured error (rigged) — at every key
viewpoint, at 20 random views and along the camera path."""

from __future__ import annotations

import numpy as np
from web_tools import LAYERED_SLACK_MM, evaluate

from vdanim.export.runtime import ExportedCharacter


def _cases(built, path, tl):
    keys = [m.viewpoint for m in built.models.values()]
    rng = np.random.default_rng(7)
    rand = rng.normal(size=(20, 3))
    times = np.linspace(tl.start, tl.end, 9)
    return ([{"direction": list(map(float, d)), "time": None} for d in [*keys, *rand]]
            + [{"direction": list(map(float, path.viewpoint(float(t)))), "time": float(t)}
               for t in times])


def _want(built, tl, case, mode):
    d = np.asarray(case["direction"])
    if case["time"] is None:
        return built.sphere.deform(d, mode)
    return tl.with_mode(mode).frame(case["time"]).vertices


def test_three_runtime_baked_is_the_vertex_blend(example, tmp_path):
    _, built, path, tl, files = example
    cases = _cases(built, path, tl)
    verts, info = evaluate(files["baked"].files[0], cases, tmp_path)
    ref = ExportedCharacter(files["baked"].files[0])
    for case, got in zip(cases, verts, strict=True):
        d, t = np.asarray(case["direction"]), case["time"]
        assert np.abs(got - ref.mesh(d, t)).max() < 2e-6
        assert np.abs(got - _want(built, tl, case, "vertex")).max() < 1e-5


def test_three_runtime_rigged_is_the_layered_blend(example, tmp_path):
    """three.js skins with JOINTS_0/WEIGHTS_0 only (4 influences) and renormalises them; the
    export stores each vertex's weights largest first, so with 8 influences three.js shows
    exactly the 4-influence skin (that is what it is compared with)."""
    _, built, path, tl, files = example
    cases = _cases(built, path, tl)
    ref = ExportedCharacter(files["rigged"].files[0])
    for name in ("rigged", "rigged8"):
        rep = files[name]
        verts, info = evaluate(rep.files[-1], cases, tmp_path)
        vd = []
        for case, got in zip(cases, verts, strict=True):
            d, t = np.asarray(case["direction"]), case["time"]
            st = ref.state(d, t)
            np.testing.assert_allclose(info["morphs"][cases.index(case)], st.morphs, atol=1e-12)
            assert np.abs(got - ref.mesh(d, t)).max() < 2e-5       # float32 bone matrices
            gap = np.linalg.norm(got - _want(built, tl, case, "layered"), axis=1).max() * 1e3
            vd.append(gap)
            # the skin's own error (12.1 mm at worst, a bent finger), where the stretched back
            # key has weight too (its bone scales blended as vdanim's, the stretch nodes set)
            assert gap <= rep.details["skin"]["max_mm"] + LAYERED_SLACK_MM, gap


def test_three_runtime_plays_a_stretched_ik_timeline(stretched_ik_shot, tmp_path):
    """Squash and stretch in every part of a timeline (key poses and deformations, IK
    tracks, the fade after the transition): three.js with the runtime is the reference
    runtime to float32, and vdanim's layered timeline to the skin's error."""
    _, _, _, tl, rigged = stretched_ik_shot
    ref = ExportedCharacter(rigged.files[0])
    times = np.linspace(tl.start, tl.end, 33)
    cases = [{"direction": list(map(float, tl.camera.viewpoint(float(t)))), "time": float(t)}
             for t in times]
    verts, info = evaluate(rigged.files[0], cases, tmp_path)
    gaps = []
    for case, got in zip(cases, verts, strict=True):
        d, t = np.asarray(case["direction"]), case["time"]
        assert np.abs(got - ref.mesh(d, t)).max() < 2e-5
        gaps.append(np.linalg.norm(got - tl.frame(t).vertices, axis=1).max() * 1e3)
    # measured: 0.59 mm at worst (the skin's error over the file's poses: 1.38 mm)
    assert max(gaps) <= rigged.details["skin"]["max_mm"] + 0.1, max(gaps)
