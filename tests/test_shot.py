"""The bundled example's shot (issue 15): IK → animated view-dependent models → IK along its
own camera path, with no jump at the joins — on the meshes, the camera and the rendered
frames (docs/animation.md, "Joins")."""

import shutil

import numpy as np
import pytest

from vdanim.demo import bundled_example
from vdanim.project import PROJECT_FILE, SKETCH_DIR, load_project
from vdanim.timeline import IKSegment, ViewDependentSegment

FPS = 24.0
PX = 160            #: frame size of the rendered checks
#: the tolerances docs/animation.md states for a join
MESH_RATE = 5.0     #: m/s: |mesh(T ± h) − mesh(T)|∞ ≤ MESH_RATE · h as h → 0 (the shot: < 1)
CAMERA_RATE = 10.0  #: per second, on P / ‖P‖
STEP_RATIO = 3.0    #: the step across a boundary ≤ this × the largest step beside it
SILHOUETTE_RATIO = 1.5   #: silhouette change at a boundary ≤ this × the change beside it …
SILHOUETTE_SLACK = 0.001  #: … + this fraction of the frame's pixels (antialiasing noise)


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    src = bundled_example()
    work = tmp_path_factory.mktemp("shot")
    shutil.copy2(src / PROJECT_FILE, work / PROJECT_FILE)
    shutil.copytree(src / SKETCH_DIR, work / SKETCH_DIR)
    proj = load_project(work)
    built = proj.build()
    tl = proj.timeline(built, proj.camera_path(shot=True, image_size=(PX, PX)))
    return proj, built, tl


def _mesh(tl, t):
    return tl.frame(t).vertices.copy()


def _P(tl, t):
    P = tl.frame(t).camera.P
    return P / np.linalg.norm(P)


def test_the_shot_is_ik_then_animated_view_dependent_then_ik(shot):
    proj, built, tl = shot
    assert [type(s) for s in tl.segments] == [IKSegment, ViewDependentSegment, IKSegment]
    assert tl.start == 0.0 and tl.end == pytest.approx(6.0)
    vd = tl.segments[1]
    names = [set(n for n, m in built.models.items() if any(m is x for x in ms))
             for _, ms in vd.keyframes]
    assert len(names) == 2 and names[0].isdisjoint(names[1]) and all(
        3 <= len(n) <= 4 for n in names)
    # the shot's own camera, not the orbit's: it passes through the key viewpoints drawn
    assert tl.camera is not proj.camera_path()
    vp = {n: m.viewpoint for n, m in built.models.items()}
    for t, n in ((2.4, "front"), (3.3, "left")):
        ang = np.degrees(np.arccos(np.clip(tl.camera.viewpoint(t) @ vp[n], -1, 1)))
        assert ang < 4.0, (n, ang)   # the drawn viewpoint; the recovered one is within 4°
    # the orbit keeps the six-key view sphere: the shot's second keyframe is not in it
    assert built.sphere.n_keys == 6 and set(built.keys).isdisjoint(names[1])


def test_the_shot_meshes_and_camera_do_not_jump_at_the_joins(shot):
    _, _, tl = shot
    size = float(np.linalg.norm(np.ptp(tl.character.vertices, axis=0)))
    for T in (float(s.start) for s in tl.segments[1:]):
        at, P = _mesh(tl, T), _P(tl, T)
        for h in (1e-3, 1e-6):
            for t in (T - h, T + h):
                assert np.abs(_mesh(tl, t) - at).max() < MESH_RATE * h, (T, t)
                assert np.abs(_P(tl, t) - P).max() < CAMERA_RATE * h, (T, t)
        assert np.abs(_mesh(tl, T - 1e-9) - at).max() < 1e-6 * size
        h = 1.0 / FPS
        for f in (_mesh, _P):
            across = np.abs(f(tl, T + h / 2) - f(tl, T - h / 2)).max()
            beside = max(np.abs(f(tl, T + 1.5 * h) - f(tl, T + h / 2)).max(),
                         np.abs(f(tl, T - h / 2) - f(tl, T - 1.5 * h)).max())
            assert across <= STEP_RATIO * beside + 1e-12, (T, f.__name__, across, beside)


def _silhouette(r, tl, vertices, camera):
    img = r.render(vertices, tl.character.faces, camera, style="plain", color=(0, 0, 0),
                   background=(1.0, 1.0, 1.0))
    return img.mean(axis=2) < 128


def test_the_rendered_shot_does_not_jump_at_the_joins(shot):
    """Frames at 24 fps on both sides of each boundary: the silhouette changes across the
    boundary no more than between neighbouring frames inside the segments — and a real jump
    (the first key's sketched pose put in at the boundary) would show."""
    from vdanim.render import Renderer

    _, built, tl = shot
    with Renderer(PX, PX) as r:
        for T in (float(s.start) for s in tl.segments[1:]):
            times = T + np.arange(-3, 4) / FPS     # the frames the demo renders around T
            masks = []
            for t in times:
                f = tl.frame(float(t))
                masks.append(_silhouette(r, tl, f.vertices, f.camera))
            change = np.array([(a ^ b).mean() for a, b in zip(masks[:-1], masks[1:], strict=True)])
            across = change[2]                     # frame T − 1/24 → frame T
            beside = max(change[:2].max(), change[3:].max())
            assert across <= SILHOUETTE_RATIO * beside + SILHOUETTE_SLACK, (T, change)
            assert masks[3].mean() > 0.01          # the character is in the frame
        # the control: a jump to the sketched front key at the first boundary shows
        T = float(tl.segments[1].start)
        before, at = tl.frame(T - 1 / FPS), tl.frame(T)
        jump = _silhouette(r, tl, built.models["front"].mesh(tl.rig), at.camera)
        prev = _silhouette(r, tl, before.vertices, before.camera)
        assert (jump ^ prev).mean() > SILHOUETTE_RATIO * beside + SILHOUETTE_SLACK


def test_the_blend_weights_of_the_shot(shot):
    """Timeline.blend: the transition key alone at the IK → view-dependent boundary; both
    keyframes' sketches inside; the IK pose with the whole leftover at the view-dependent →
    IK boundary, faded by the end; weights sum to 1 everywhere."""
    _, _, tl = shot
    for t in np.linspace(tl.start, tl.end, 49):
        b = tl.blend(float(t))
        assert sum(w for *_, w in b.keys) + b.base + b.ik == pytest.approx(1.0, abs=1e-12)
    b = tl.blend(1.5)
    assert b.kind == "view_dependent" and b.keys == ((0, -1, 1.0),)
    mid = tl.blend(3.0)
    assert {kf for kf, _, w in mid.keys if w > 0.05} == {0, 1}
    left = tl.blend(4.5 - 1e-9)
    assert left.kind == "view_dependent" and {kf for kf, _, w in left.keys if w > 0.5} == {1}
    b = tl.blend(4.5)
    assert b.kind == "ik" and b.fade == 1.0 and tl.blend(6.0).fade == 0.0


def test_the_shot_exports_as_it_plays(shot, tmp_path):
    """`vdanim export` (and the demo's glTF) carries the shot: its three segments, along its
    own camera path, the baked form's frames those of the timeline (vertex mode)."""
    from vdanim.export.project_export import export_project
    from vdanim.export.runtime import ExportedCharacter

    proj, built, tl = shot
    rep = export_project(proj, tmp_path / "shot.glb", "baked", built=built, fps=4.0)
    ch = ExportedCharacter(rep.files[0])
    assert [s["kind"] for s in ch.ext["segments"]] == ["ik", "view_dependent", "ik"]
    vertex = tl.with_mode("vertex")
    for t in (0.0, 1.5, 3.0, 4.5, 6.0):   # on the samples (4 fps)
        d = tl.camera.viewpoint(t)
        assert np.abs(ch.mesh(d, t) - vertex.frame(t).vertices).max() < 1e-5, t
