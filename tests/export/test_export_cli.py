"""``vdanim export``: both forms from the command line, the viewer page, and one-line errors
for bad paths and forms (nothing written)."""

from __future__ import annotations

import contextlib
import io
import json
import zipfile

from vdanim.cli.parser import main


def run(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def test_export_both_forms_with_the_viewer(example, tmp_path):
    proj = example[0]
    code, out, err = run("export", proj.root, "-o", tmp_path / "shot.glb", "--viewer", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["ok"] and data["form"] == "baked" and data["morph_targets"] == 6
    assert (tmp_path / "shot.glb").stat().st_size == data["bytes"]
    page = (tmp_path / "viewer.html").read_text()
    assert data["viewer"] == str(tmp_path / "viewer.html")
    assert '"main": "shot.glb"' in page and "vdanimReady" in page
    code, out, err = run("export", proj.root, "-o", tmp_path / "rig.gltf", "--form", "rigged")
    assert code == 0, err
    assert "skin: 4 joints a vertex" in out and "mm at worst" in out
    assert (tmp_path / "rig.gltf").is_file() and (tmp_path / "rig.bin").is_file()


def test_the_blender_addon_zip(example, tmp_path):
    proj = example[0]
    code, out, err = run("export", proj.root, "-o", tmp_path / "rig.glb", "--form", "rigged",
                         "--blender-addon")
    assert code == 0, err
    with zipfile.ZipFile(tmp_path / "vdanim_import.zip") as z:
        names = z.namelist()
    assert "vdanim_import/__init__.py" in names and "vdanim_import/runtime.py" in names


def test_bad_export_arguments_are_one_line_errors(example, tmp_path):
    proj = example[0]
    cases = [
        (["-o", tmp_path / "shot.fbx"], "must end in .glb"),
        (["-o", tmp_path / "missing" / "shot.glb"], "does not exist"),
        (["-o", tmp_path / "shot.glb", "--form", "fbx"], "invalid choice: 'fbx'"),
        (["-o", tmp_path / "shot.glb", "--fps", "0"], "--fps must be a positive number"),
        (["-o", tmp_path / "shot.glb", "--max-influences", "6"], "invalid choice: 6"),
    ]
    for extra, msg in cases:
        code, _, err = run("export", proj.root, *extra)
        assert code == 2 and msg in err, (extra, err)
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    code, _, err = run("export", tmp_path / "nowhere", "-o", tmp_path / "shot.glb")
    assert code == 2 and "nowhere" in err
    assert not list(tmp_path.glob("*.glb")) and not list(tmp_path.glob(".*"))
