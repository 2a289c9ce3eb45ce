"""The bundled example and ``vdanim demo``: the whole paper on six sketches of the mannequin,
checked against the ground truth the sketches were drawn from (which the pipeline never
reads)."""

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vdanim.demo import bundled_example, run_camera_showcase, run_demo
from vdanim.export.runtime import ExportedCharacter
from vdanim.io import load_character
from vdanim.project import load_project

EXAMPLE = bundled_example()
TRUTH = json.loads((EXAMPLE / "ground_truth.json").read_text())
VIEWS = ["front", "back", "left", "right", "top", "bottom"]


def _angle(u, v):
    return float(np.degrees(np.arccos(np.clip(np.dot(u, v), -1.0, 1.0))))


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The demo at a reduced setting: 8 frames of 96 × 96."""
    out = tmp_path_factory.mktemp("demo")
    assert run_demo(out_dir=out, frames=8, size=96, progress=False) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_the_example_has_six_sketches_from_the_papers_directions():
    proj = load_project(EXAMPLE)
    assert [s.name for s in proj.sketches] == VIEWS
    for s in proj.sketches:
        assert (EXAMPLE / s.image).is_file() and s.size == (512, 512)
        assert len(s.rigid_marks) >= 6 and s.joint_marks and s.chains
    models = {s.name: s.camera_model for s in proj.sketches}
    assert models["top"] == models["bottom"] == "projective"
    assert [s.name for s in proj.sketches if s.point_marks] == ["right"]
    # top and bottom are close-ups: the camera is nearer than the character is tall
    for v in ("top", "bottom"):
        from vdanim.camera import Camera

        cam = Camera.from_dict(TRUTH["sketches"][v]["camera"])
        root = load_character("mannequin").skeleton.rest_positions[0]
        assert np.linalg.norm(cam.center()[:3] - root) < 2.1
    # the project never refers to the ground truth
    assert "ground_truth" not in (EXAMPLE / "project.json").read_text()


def _close(a, b, atol: float) -> bool:
    """JSON values ``a`` and ``b`` equal, their numbers to within ``atol``."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(
            _close(a[k], b[k], atol) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(
            _close(x, y, atol) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, int | float) and not isinstance(b, bool):
        return abs(a - b) <= atol
    return a == b


def test_the_committed_example_matches_its_generator(tmp_path):
    """Regenerating gives the same project: the committed files are the script's output.
    Names, chains, camera models, poses and viewpoints are compared exactly; pixel positions
    to within a few pixels, since the framing of each drawing and the marks that go through
    the lattice (rigid surface points, the stretched limb) move when the lattice defaults
    change."""
    script = Path(__file__).resolve().parents[1] / "examples" / "make_mannequin_example.py"
    res = subprocess.run([sys.executable, str(script), "--out", str(tmp_path / "ex")],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    new = json.loads((tmp_path / "ex" / "project.json").read_text())
    old = json.loads((EXAMPLE / "project.json").read_text())
    # the camera path's eyes are computed (trigonometry, rounded to 1 µm): equal to within
    # that rounding, not bit for bit, on another machine (issue 11, item 10)
    assert new["character"] == old["character"]
    assert _close(new["camera_path"], old["camera_path"], 2e-6)
    for a, b in zip(new["sketches"], old["sketches"], strict=True):
        for key in ("name", "image", "size", "camera_model", "chains"):
            assert a[key] == b[key], (a["name"], key)
        assert list(a["joint_marks"]) == list(b["joint_marks"]), a["name"]
        for kind in ("rigid_marks", "joint_marks"):
            both = [k for k in a[kind] if k in b[kind]]
            assert len(both) >= len(b[kind]) - 2, (a["name"], kind)
            d = np.linalg.norm(np.array([a[kind][k] for k in both])
                               - np.array([b[kind][k] for k in both]), axis=1)
            assert d.max() < 8.0, (a["name"], kind, d.max())
        assert len(a["point_marks"]) == len(b["point_marks"])
    gt = json.loads((tmp_path / "ex" / "ground_truth.json").read_text())
    for v in VIEWS:
        # to the last bits: the poses are built by float arithmetic that numpy's SIMD paths
        # may round differently on another machine
        for key in ("root", "rotations"):
            np.testing.assert_allclose(gt["sketches"][v]["pose"][key],
                                       TRUTH["sketches"][v]["pose"][key], rtol=0, atol=1e-12)
        np.testing.assert_allclose(gt["sketches"][v]["viewpoint"],
                                   TRUTH["sketches"][v]["viewpoint"], atol=1e-12)


def test_demo_writes_the_animation_sheet_and_summary(demo):
    from vdanim.render import read_png, read_video

    out, summary = demo
    for name in ("animation.mp4", "animation.gif", "match_sheet.png", "strip.png",
                 "summary.json"):
        assert (out / name).is_file(), name
    mp4 = read_video(out / "animation.mp4")
    assert mp4.shape == (8, 96, 96, 3)
    assert read_video(out / "animation.gif").shape[0] >= 4
    # the character changes with the view: frames differ, and different keys dominate
    assert np.abs(mp4[0].astype(int) - mp4[3].astype(int)).mean() > 1.0
    dominant = {max(w["weights"], key=w["weights"].get)
                for w in summary["orbit"]["weights_along_the_orbit"]}
    assert len(dominant) >= 3
    # the shot exported in both glTF forms (issue 13), read back as vdanim exports
    for name, form in (("mannequin.glb", "baked"), ("mannequin-rigged.glb", "rigged")):
        assert summary["files"][f"gltf_{form}"] == str(out / name)
        assert ExportedCharacter(out / name).form == form
    sheet = read_png(out / "match_sheet.png")
    assert sheet.shape[0] > 3 * 96 and sheet.shape[1] > 6 * 96   # 3 rows of 2 × 3 panels
    # the demo works on a copy: the pipeline never saw the ground truth, and the bundled
    # example stays as committed (no cache written into the repository)
    assert not (out / "project" / "ground_truth.json").exists()
    assert (out / "project" / "cache").is_dir()
    assert not (EXAMPLE / "cache").exists()


def test_demo_recovers_the_cameras_poses_and_stretch(demo):
    out, summary = demo
    rows = {r["sketch"]: r for r in summary["sketches"]}
    assert list(rows) == VIEWS
    for v in VIEWS:
        r = rows[v]
        # within a few degrees of the view the sketch was drawn from (1.5 px click jitter)
        assert _angle(r["viewpoint"], TRUTH["sketches"][v]["viewpoint"]) < 4.0, v
        if not TRUTH["sketches"][v].get("scales"):   # drawn in the mannequin's proportions
            assert r["camera_rms_px"] < 3.5, v   # σ = 1.5 px per coordinate: ≈ 2 px expected
    # each key viewpoint in words names its view; the warnings reach the summary
    for v in VIEWS:
        assert rows[v]["viewpoint_words"].startswith(v), (v, rows[v]["viewpoint_words"])
        assert isinstance(rows[v]["warnings"], list)
    assert any("coplanar" in w for w in rows["top"]["warnings"])   # a projective top view
    # the back is drawn broad-shouldered and short-legged: no camera fits the mannequin's
    # torso to it, the stretch fit finds the proportions (up to the figure's overall size)
    back = rows["back"]
    assert back["camera_rms_px"] > 5.0 and back["requested_camera_model"] == "auto"
    sc = back["bone_scales"]
    size = sc.get("Neck", 1.0)                   # the figure's overall size, a free factor
    assert sc["L_Shoulder"] / size > 1.15 and sc["L_Hip"] / size > 1.15, sc   # truth 1.3, 1.25
    assert sc.get("L_Knee", 1.0) / size < 0.95, sc                           # truth 0.85
    assert back["pose_rms_px"] < 3.5
    for v in ("front", "back", "left", "top", "bottom"):
        assert rows[v]["pose_rms_px"] < 3.5, v
    # the stretched leg: the skeleton cannot reach the drawn ankle and foot …
    assert {"R_Ankle", "R_Foot"} <= set(rows["right"]["unreachable"])
    assert rows["right"]["pose_rms_px"] > 5.0
    # … and the mesh deformation meets the silhouette marks
    assert rows["right"]["deformation_rms_px"] < 0.5 and rows["right"]["point_marks"] >= 10
    proj = load_project(out / "project")
    ch = proj.character()
    m, _ = proj.model("right")
    posed = ch.posed_vertices(m.pose)
    mesh = m.mesh(ch)
    pts = TRUTH["sketches"]["right"]["deformed_points"]
    vi = [v for v, _ in pts]
    drawn = np.array([x for _, x in TRUTH["sketches"]["right"]["marks_exact"]["points"]])
    err_deformed = np.linalg.norm(m.camera.project(mesh[vi]) - drawn, axis=1)
    err_posed = np.linalg.norm(m.camera.project(posed[vi]) - drawn, axis=1)
    assert np.median(err_deformed) < 3.0 < np.median(err_posed)
    # what pose alone cannot give; the deformation meets the marks to their jitter (1.5 px)
    assert err_posed.max() > 15.0 and err_deformed.max() < 6.0
    # the shin got longer: the marked points are > 10 % further from the knee in 3D
    sk = ch.skeleton
    knee = sk.joint_positions(m.pose)[sk.index("R_Knee")]
    grow = (np.linalg.norm(mesh[vi] - knee, axis=1).mean()
            / np.linalg.norm(posed[vi] - knee, axis=1).mean())
    assert grow > 1.1


def test_the_match_sheet_overlays_each_key_model_on_its_sketch(demo, tmp_path):
    """Each cell: the sketch, the key model through the recovered camera, and the model over
    the sketch. In the overlay the model's (red) outline lies on the sketch's pencil lines and
    follows them — the match an animator checks; the same outline over another sketch does
    not."""
    from scipy import ndimage

    from vdanim.project.output import render_sheet
    from vdanim.render import read_png
    from vdanim.render.sheet import sheet_layout, text_line_height

    out, _ = demo
    proj = load_project(out / "project")
    panel = 256
    render_sheet(proj, proj.build(), tmp_path / "sheet.png", panel=panel, columns=2)
    sheet = read_png(tmp_path / "sheet.png").astype(int)
    def layout(lines):
        return sheet_layout(6, lines, columns=2, panel_size=(panel, panel), title=True,
                            panels=3, line_height=text_line_height(14))

    # each cell has room for the longest caption: camera, viewpoint, pose (+ warnings)
    lines = [n for n in range(3, 20) if layout(n).size[::-1] == sheet.shape[:2]]
    assert lines, sheet.shape
    lay = layout(lines[0])

    def crop(i, k):
        x, y, w, h = lay.panel_box(i, k)
        return sheet[y : y + h, x : x + w]

    def red_of(img):   # the overlay's outline colour (219, 41, 26); the model's darkest cel
        r, g, b = img[..., 0], img[..., 1], img[..., 2]      # tone is (147, 87, 81)
        return (r > 150) & (r - g > 110) & (r - b > 110)

    def fit(red, dark):
        """Fraction of outline pixels within 2 px of a pencil line, and of pencil pixels
        within 2 px of the outline."""
        return ((red & ndimage.binary_dilation(dark, iterations=2)).sum() / red.sum(),
                (dark & ndimage.binary_dilation(red, iterations=2)).sum() / dark.sum())

    reds, darks = [], []
    for i, v in enumerate(VIEWS):
        sketch, key, over = crop(i, 0), crop(i, 1), crop(i, 2)
        red = red_of(over)
        dark = sketch.mean(axis=2) < 170
        reds.append(red)
        darks.append(dark)
        assert red.sum() > 500 and dark.sum() > 500, v
        on_lines, lines_covered = fit(red, dark)
        assert on_lines > 0.85 and lines_covered > 0.75, (v, on_lines, lines_covered)
        # the middle panel is the key model alone, on paper: no red outline, no pencil
        assert red_of(key).sum() < 20 and (key.mean(axis=2) < 60).sum() > 300, v
    for i in range(len(VIEWS)):   # a wrong sketch under the model does not match
        wrong = fit(reds[i], darks[(i + 2) % len(VIEWS)])[0]
        assert wrong < 0.6, (VIEWS[i], wrong)


def test_the_key_models_are_the_sketches_at_their_viewpoints(demo):
    """Sitting on a key viewpoint gives exactly that key's deformed mesh (paper §5)."""
    out, _ = demo
    proj = load_project(out / "project")
    b = proj.build()
    assert all(r.cached for r in b.reports)
    for name in ("top", "right"):
        m = b.models[name]
        np.testing.assert_allclose(b.sphere.deform(m.viewpoint), m.mesh(proj.character()),
                                   atol=1e-9)


def test_demo_command_json(tmp_path, capsys):
    from vdanim.cli import main

    assert main(["demo", "--json", "--frames", "3", "--size", "64", "--out",
                 str(tmp_path / "d")]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["ok"] and data["command"] == "demo" and data["orbit"]["frames"] == 3
    assert Path(data["files"]["mp4"]).is_file()
    assert main(["demo", "--frames", "1", "--out", str(tmp_path / "e")]) == 2


def test_camera_only_showcase(capsys):
    assert run_camera_showcase(json_output=True) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["models"]["projective"]["viewpoint_error_deg"] < 1.0
    assert report["misclicked_robust"]["rejected"] == ["l_wrist"]


def test_full_demo_runs_well_under_two_minutes(tmp_path):
    """The default demo (96 frames of 512 × 512): the README's main command."""
    t = time.perf_counter()
    assert run_demo(out_dir=tmp_path, progress=False) == 0
    assert time.perf_counter() - t < 60.0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["orbit"]["frames"] == 96 and summary["orbit"]["size"] == [512, 512]
