"""The ``vdanim`` command end to end on a small synthetic project: every subcommand, its
``--json`` output, exit codes, one-line errors, and saves that survive a crash."""

import contextlib
import io
import json
import os
import re
import shlex
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from _common import gltf_sample
from project_helpers import EYES, marks_for, run, run_json, truth, write_marks, write_png
from vdanim import cli
from vdanim.cli import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_INTERNAL,
    EXIT_MISSING_DEPENDENCY,
    EXIT_OK,
    commands,
    main,
)
from vdanim.cli.parser import size_arg
from vdanim.project import load_project
from vdanim.project.lock import LOCK_FILE
from vdanim.project.pipeline import spec_refines_camera


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    """A project made with the CLI: new, add-sketch ×4, mark ×4 (exact marks)."""
    base = tmp_path_factory.mktemp("cli")
    root = base / "proj"
    code, data, _ = run_json("new", root)
    assert code == 0 and data["ok"] and data["joints"] == 54
    img = write_png(base / "blank.png")
    for name in EYES:
        assert run("add-sketch", root, img, "--name", name, "--camera-model", "projective")[0] == 0
        assert run("mark", root, name, write_marks(base, name))[0] == 0
    return root



def test_help_everywhere():
    code, out, _ = run("--help")
    assert code == 0 and "exit codes" in out
    for sub in ("new", "add-sketch", "mark", "status", "camera", "pose", "deform", "build",
                "render", "sheet", "export", "edit", "demo"):
        code, out, _ = run(sub, "--help")
        assert code == 0 and out.startswith(f"usage: vdanim {sub}"), sub


def test_the_exit_code_table_is_the_one_the_cli_uses():
    """docs/cli.md's table, the module docstring's and --help's epilog list the same codes
    as the constants main() returns."""
    doc = (Path(__file__).resolve().parents[2] / "docs" / "cli.md").read_text()
    table = dict(re.findall(r"^\| (\d+) \| (.+?) \|$", doc, flags=re.M))
    codes = {cli.EXIT_OK, cli.EXIT_FAILED, cli.EXIT_BAD_INPUT, cli.EXIT_NOT_AVAILABLE,
             cli.EXIT_MISSING_DEPENDENCY, cli.EXIT_INTERNAL, cli.EXIT_INTERRUPTED,
             cli.EXIT_TERMINATED, cli.EXIT_BROKEN_PIPE}
    assert {int(c) for c in table} == codes == {0, 1, 2, 3, 4, 5, 130, 141, 143}
    assert "check" in table["1"] and "bad input" in table["2"] and "not available" in table["3"]
    assert "missing" in table["4"] and "internal" in table["5"] and "Ctrl-C" in table["130"]
    assert {int(c) for c in re.findall(r"^(\d+) ", cli.__doc__, flags=re.M)} == codes
    _, out, _ = run("--help")
    assert {int(c) for c in re.findall(r"\b(\d+) (?:ok|a stage|bad|not|missing|internal|"
                                       r"interrupted|terminated|output)",
                                       " ".join(out.split()))} == codes


def test_a_missing_opengl_exits_4_naming_the_packages(copy, monkeypatch):
    from vdanim.render import RenderBackendError, gl

    def no_gl():
        raise RenderBackendError("could not create an offscreen OpenGL 3.3 context through "
                                 "EGL (libEGL.so.1: cannot open shared object file); install "
                                 "the system libraries with `sudo apt-get install libegl1`")

    monkeypatch.setattr(gl, "gl_context", no_gl)
    monkeypatch.setattr("vdanim.render.renderer.gl_context", no_gl)
    code, _, err = run("render", copy, "--size", "32", "--frames", "2", "--out", copy / "r")
    assert code == EXIT_MISSING_DEPENDENCY == 4 and len(err.strip().splitlines()) == 1
    assert "apt-get install libegl1" in err and "Traceback" not in err


def test_usage_errors_exit_2_in_one_line():
    code, out, err = run()
    assert code == EXIT_BAD_INPUT and out == "" and "usage: vdanim" in err
    for argv in (["frobnicate"], ["camera"], ["render", "p", "--frames", "many"]):
        code, out, err = run(*argv)
        assert code == EXIT_BAD_INPUT and out == "", argv
        assert len(err.strip().splitlines()) == 1 and "--help" in err, argv
    assert "SKETCH" not in run("camera")[2]   # the sketch names are optional


def test_new_add_sketch_and_mark_report_what_they_did(tmp_path):
    code, data, _ = run_json("new", tmp_path / "p", "--name", "hero")
    assert code == 0 and data["command"] == "new" and data["lattice_cells"] > 100
    assert load_project(tmp_path / "p").name == "hero"
    img = write_png(tmp_path / "sk.png", (320, 240))
    code, data, _ = run_json("add-sketch", tmp_path / "p", img, "--camera-model", "affine")
    assert code == 0 and data["sketch"] == "sk" and data["size"] == [320, 240]
    assert data["camera_model"] == "affine"
    (tmp_path / "m.csv").write_text("kind,name,x,y\nrigid,Pelvis,160,120\nrigid,Head,160,30\n"
                                    "joint,L_Wrist,250,60\npoint,12,100,100\n")
    code, data, _ = run_json("mark", tmp_path / "p", "sk", tmp_path / "m.csv")
    assert code == 0 and data["read"] == 4
    assert (data["rigid_marks"], data["joint_marks"], data["point_marks"]) == (2, 1, 1)
    s = load_project(tmp_path / "p").sketch("sk")
    assert s.rigid_marks["Head"] == (160.0, 30.0) and s.point_marks == [(12, (100.0, 100.0))]
    # marks clicked on a half-size preview are rescaled to the sketch's pixels
    (tmp_path / "half.json").write_text(json.dumps({"image_size": [160, 120],
                                                    "rigid": {"Neck": [80, 20]}}))
    code, data, _ = run_json("mark", tmp_path / "p", "sk", tmp_path / "half.json")
    assert data["rescaled"]
    assert load_project(tmp_path / "p").sketch("sk").rigid_marks["Neck"] == (160.0, 40.0)
    code, out, _ = run("mark", tmp_path / "p", "sk", tmp_path / "m.csv", "--replace")
    assert code == 0 and "replaced" in out
    assert "Neck" not in load_project(tmp_path / "p").sketch("sk").rigid_marks


def test_stage_commands_print_residuals_and_cache(copy):
    code, out, _ = run("camera", copy)
    assert code == EXIT_OK
    assert "projective camera from 10 rigid marks: rms 0.00 px" in out
    assert "[cached]" not in out
    code, data, _ = run_json("camera", copy, "front")
    assert [r["sketch"] for r in data["results"]] == ["front"]
    r = data["results"][0]
    assert r["cached"] and r["rms_px"] < 1e-6 and len(r["residuals_px"]) == 10
    root = load_project(copy).character().skeleton.rest_positions[0]
    np.testing.assert_allclose(r["viewpoint"], truth("front")[0].viewpoint(root), atol=1e-6)
    code, data, _ = run_json("pose", copy)
    assert code == 0 and all(r["max_px"] < 0.05 for r in data["results"])
    assert data["results"][0]["chains"]
    code, data, _ = run_json("deform", copy, "left", "top")
    assert code == 0 and [r["sketch"] for r in data["results"]] == ["left", "top"]
    assert all(r["max_px"] < 1e-2 and r["iterations"] >= 1 for r in data["results"])
    code, data, _ = run_json("deform", copy, "left", "--recompute")
    assert not data["results"][0]["cached"]


def test_refine_camera_round_trips_and_reports_the_refined_camera(copy, tmp_path):
    def saved():
        return json.loads((copy / "project.json").read_text())["sketches"]

    assert not any("refine_camera" in s for s in saved())   # absent by default
    code, data, _ = run_json("mark", copy, "front", write_marks(tmp_path, "front"),
                             "--refine-camera")
    assert code == 0 and data["refine_camera"] is True
    assert saved()[0]["refine_camera"] is True
    assert spec_refines_camera(load_project(copy).sketch("front"))
    code, data, _ = run_json("pose", copy, "front")
    assert code == 0
    r = data["results"][0]
    rc = r["refined_camera"]
    assert rc["model"] == "projective" and rc["rms_px"] < 0.05 and rc["camera"]["P"]
    assert rc["marks"] == len(r["residuals_px"]) > len(marks_for("front")["joints"])
    code, out, _ = run("pose", copy, "front")
    assert "[cached]" in out and "refined projective camera: rms" in out
    code, data, _ = run_json("build", copy, "front")
    assert code == 0
    np.testing.assert_allclose(data["view_sphere"]["keys"][0]["viewpoint"], rc["viewpoint"],
                               atol=1e-9)
    # --no-refine-camera turns it off again (the field is dropped); add-sketch takes it too
    code, data, _ = run_json("mark", copy, "front", write_marks(tmp_path, "front"),
                             "--no-refine-camera")
    assert code == 0 and data["refine_camera"] is False and "refine_camera" not in saved()[0]
    code, data, _ = run_json("add-sketch", copy, write_png(tmp_path / "new.png"),
                             "--refine-camera")
    assert code == 0 and data["refine_camera"] is True and saved()[-1]["refine_camera"]


def test_build_reports_the_view_sphere(copy):
    code, data, _ = run_json("build", copy)
    assert code == EXIT_OK and data["ok"]
    assert len(data["results"]) == 3 * len(EYES)
    keys = data["view_sphere"]["keys"]
    assert [k["sketch"] for k in keys] == list(EYES) and all(k["deformed"] for k in keys)
    code, out, _ = run("build", copy)
    assert "view sphere: 4 key viewpoints" in out and "apart" in out


def test_a_failed_check_exits_1_and_keeps_the_results(copy):
    noisy = write_marks(copy.parent, "front", noise=3.0, seed=1)
    assert run("mark", copy, "front", noisy)[0] == 0
    code, data, _ = run_json("camera", copy, "front", "--max-rms", "0.5")
    assert code == EXIT_FAILED and not data["ok"] and data["failed"] == ["front:camera"]
    assert data["results"][0]["rms_px"] > 0.5
    code, out, _ = run("camera", copy, "front", "--max-rms", "0.5")
    assert code == EXIT_FAILED and "CHECK FAILED" in out and "[cached]" in out
    assert run("camera", copy, "front", "--max-rms", "50")[0] == EXIT_OK


def test_a_broken_project_json_is_one_line_naming_the_field(copy):
    data = json.loads((copy / "project.json").read_text())
    del data["sketches"][1]["size"]
    (copy / "project.json").write_text(json.dumps(data))
    code, out, err = run("build", copy)
    assert code == EXIT_BAD_INPUT and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith("vdanim build: error: ")
    assert "project.json: sketches[1].size is missing" in lines[0]
    code, data, err = run_json("status", copy)
    assert code == EXIT_BAD_INPUT and not data["ok"] and "sketches[1].size" in data["error"]
    with pytest.raises(Exception, match="sketches.1..size is missing"):
        main(["--debug", "build", str(copy)])


def test_marks_for_unknown_joints_are_refused_and_not_saved(copy):
    before = (copy / "project.json").read_bytes()
    (copy / "bad.json").write_text(json.dumps({"rigid": {"Pelvs": [1, 2]}}))
    code, _, err = run("mark", copy, "front", copy / "bad.json")
    assert code == EXIT_BAD_INPUT and "'Pelvs'" in err and len(err.strip().splitlines()) == 1
    assert (copy / "project.json").read_bytes() == before


def test_an_interrupted_save_leaves_the_old_project(copy, monkeypatch):
    before = (copy / "project.json").read_bytes()

    def crash(src, dst):
        raise OSError(28, "No space left on device", str(dst))

    monkeypatch.setattr(os, "replace", crash)
    code, _, err = run("mark", copy, "top", write_marks(copy.parent, "top", noise=1.0))
    monkeypatch.undo()
    assert code == EXIT_BAD_INPUT and "No space left on device" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert (copy / "project.json").read_bytes() == before
    assert not [p for p in copy.iterdir() if p.name.startswith(".")
                and p.name != LOCK_FILE]   # no temp file left (the lock file stays)
    assert load_project(copy).sketch("top").rigid_marks == {
        k: tuple(v) for k, v in marks_for("top")["rigid"].items()}


@pytest.mark.parametrize("command", ["mark", "render"])
def test_ctrl_c_exits_130_in_one_line_and_leaves_the_old_files(copy, monkeypatch, command):
    """Ctrl-C (KeyboardInterrupt) while a file is being replaced: exit 130, one line on
    stderr (and a JSON object with --json), the old project.json or video untouched, no
    temporary file left."""
    from vdanim.render import Renderer

    out = copy / "r"
    assert run("render", copy, "--out", out, "--size", "32", "--frames", "2",
               "--preset", "orbit")[0] == 0
    before = {p: p.read_bytes() for p in (copy / "project.json", out / "animation.mp4")}
    if command == "mark":
        def interrupt(src, dst):
            raise KeyboardInterrupt

        monkeypatch.setattr(os, "replace", interrupt)
        argv = ["mark", copy, "top", write_marks(copy.parent, "top", noise=1.0)]
    else:
        calls = []
        real = Renderer.render

        def interrupt(self, *a, **k):   # Ctrl-C on the third frame of the render
            calls.append(1)
            if len(calls) == 3:
                raise KeyboardInterrupt
            return real(self, *a, **k)

        monkeypatch.setattr(Renderer, "render", interrupt)
        argv = ["render", copy, "--out", out, "--size", "32", "--frames", "6",
                "--preset", "orbit"]
    code, stdout, err = run(*argv)
    assert code == cli.EXIT_INTERRUPTED == 130
    assert err.strip().splitlines() == [f"vdanim {command}: interrupted; files being written "
                                        "were left as they were before"]
    if command == "render":
        calls.clear()
    code, stdout, err = run(*argv, "--json")
    assert code == 130 and json.loads(stdout)["exit_code"] == 130
    monkeypatch.undo()
    for p, data in before.items():
        assert p.read_bytes() == data, p
    leftovers = [p for d in (copy, out) for p in d.iterdir()
                 if p.name.startswith(".") and p.name != LOCK_FILE]
    assert not leftovers


def test_a_real_sigint_to_the_process_group_mid_render(copy):
    """What a terminal's Ctrl-C does: SIGINT to vdanim and its ffmpeg child at once, while
    the MP4 is being written. Exit 130, one line, the old video kept, no temp file left."""
    import signal
    import subprocess
    import time

    out = copy / "r"
    assert run("render", copy, "--out", out, "--size", "32", "--frames", "2",
               "--preset", "orbit")[0] == 0
    old = (out / "animation.mp4").read_bytes()
    p = subprocess.Popen(
        [sys.executable, "-m", "vdanim", "render", str(copy), "--out", str(out), "--size",
         "64", "--frames", "5000", "--preset", "orbit", "--format", "mp4"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not list(out.glob(".animation.mp4.*")) and time.monotonic() < deadline:
            assert p.poll() is None, p.communicate()
            time.sleep(0.05)
        time.sleep(0.3)   # some frames into the encoder
        os.killpg(p.pid, signal.SIGINT)
        stdout, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err
    assert err.strip().splitlines() == ["vdanim render: interrupted; files being written were "
                                        "left as they were before"]
    assert (out / "animation.mp4").read_bytes() == old
    assert not [q for q in out.iterdir() if q.name.startswith(".")]


def test_bad_option_values_are_one_line_naming_the_option(copy):
    for argv, words in (
            (["render", copy, "--fps", "-3"], "--fps must be a positive number, got -3"),
            (["render", copy, "--duration", "0", "--preset", "orbit"],
             "--duration must be a positive number"),
            (["render", copy, "--frames", "0"], "--frames must be ≥ 1, got 0"),
            (["render", copy, "--format", "avi"], "--format 'avi'"),
            (["sheet", copy, "--panel", "0"], "--panel must be 16–4096 pixels, got 0"),
            (["sheet", copy, "--out", copy / "sheet.jpg"], "ending in .png"),
            (["camera", copy, "nosuch"], "no sketch named 'nosuch'"),
            (["build", copy, "nosuch"], "no sketch named 'nosuch'")):
        code, out, err = run(*argv)
        assert code == EXIT_BAD_INPUT and out == "", argv
        assert len(err.strip().splitlines()) == 1 and words in err, (argv, err)


def test_marks_outside_the_sketch_are_refused(copy):
    before = (copy / "project.json").read_bytes()
    (copy / "far.json").write_text(json.dumps({"rigid": {"Pelvis": [150, 100],
                                                         "Head": [410.0, -3.0]}}))
    code, out, err = run("mark", copy, "front", copy / "far.json")
    assert code == EXIT_BAD_INPUT and len(err.strip().splitlines()) == 1
    assert "rigid mark 'Head' at (410, -3) px is outside the 400×300 px sketch" in err
    assert "image_size" in err and (copy / "project.json").read_bytes() == before
    # clicked on a double-size copy: with its image_size the same marks are inside
    (copy / "far.json").write_text(json.dumps({"image_size": [800, 600],
                                               "rigid": {"Head": [410.0, 30.0]}}))
    assert run("mark", copy, "front", copy / "far.json")[0] == EXIT_OK


def test_json_output_on_usage_errors(copy):
    code, data, err = run_json("camera")
    assert code == EXIT_BAD_INPUT and not data["ok"] and data["exit_code"] == 2
    assert "the following arguments are required: folder" in data["error"]
    assert data["command"] == "camera" and len(err.strip().splitlines()) == 1
    # no command is "not available yet" now (export and edit both exist): exit 3 is unused


def test_status_lists_sketches_and_cache(copy):
    run("camera", copy, "left")
    code, data, _ = run_json("status", copy, "--joints")
    assert code == 0 and [s["sketch"] for s in data["sketches"]] == list(EYES)
    left = data["sketches"][1]
    assert left["cached"] == {"camera": True, "pose": False, "deformation": False}
    assert left["rigid_marks"] == 10 and "L_Wrist" in data["joints"]


def test_render_writes_video_gif_and_frames(copy):
    from vdanim.render import read_png, read_video

    out = copy / "r"
    code, data, _ = run_json("render", copy, "--out", out, "--size", "64x48", "--frames", "5",
                             "--format", "mp4,gif,png", "--preset", "orbit")
    assert code == 0 and data["frames"] == 5 and data["size"] == [64, 48]
    mp4 = read_video(out / "animation.mp4")
    assert mp4.shape == (5, 48, 64, 3)
    assert read_video(out / "animation.gif").shape[1:] == (48, 64, 3)
    pngs = sorted((out / "frames").glob("frame_*.png"))
    assert len(pngs) == 5
    first = read_png(pngs[0])
    assert first.shape == (48, 64, 3) and first.std() > 1.0   # the character is drawn
    assert not np.array_equal(first, read_png(pngs[2]))       # the camera moved


def test_render_takes_the_frame_rate_and_duration(copy):
    import imageio_ffmpeg

    out = copy / "r12"
    code, data, _ = run_json("render", copy, "--out", out, "--size", "48", "--fps", "12",
                             "--duration", "1.5", "--preset", "orbit", "--format", "mp4")
    # a closed orbit loops: 1.5 s at 12 fps is 18 frames, the last one not repeating the first
    assert code == 0 and data["frames"] == 18 and data["fps"] == 12.0 and data["loop"]
    frames = imageio_ffmpeg.read_frames(str(out / "animation.mp4"))
    meta = next(frames)
    assert meta["fps"] == 12.0 and tuple(meta["size"]) == (48, 48)
    assert sum(1 for _ in frames) == 18
    assert not (out / "animation.gif").exists()


def test_render_renders_the_timeline_and_orbit_the_view_sphere_alone(copy):
    """With a timeline, `render` renders it along its own camera path; `--orbit` renders the
    view sphere alone along the project's camera_path (issue 15)."""
    proj = load_project(copy)
    proj.camera_path_spec = {"preset": "orbit", "radius": 3.0, "duration": 2.0}
    proj.timeline_spec = {"camera_path": {"keys": [
        {"time": 0.0, "eye": [0.0, 1.0, 4.0], "fov_deg": 30.0},
        {"time": 3.0, "eye": [4.0, 1.0, 0.0], "fov_deg": 30.0}]}, "segments": [
        {"kind": "ik", "start": 0.0, "end": 1.0, "keys": [{"time": 0.0, "rest": True}]},
        {"kind": "view_dependent", "start": 1.0, "end": 3.0}]}
    proj.save()
    code, data, _ = run_json("render", copy, "--out", copy / "r", "--size", "32",
                             "--frames", "2", "--format", "gif")
    assert code == 0 and data["seconds_of_animation"] == 3.0 and not data["loop"]
    code, data, out = run_json("render", copy, "--out", copy / "r", "--size", "32",
                               "--frames", "2", "--format", "gif", "--orbit")
    assert code == 0 and data["seconds_of_animation"] == 2.0 and data["loop"]


def test_two_sketches_from_one_viewpoint_are_named(copy):
    from project_helpers import write_png as blank

    img = blank(copy.parent / "again.png")
    assert run("add-sketch", copy, img, "--name", "front2")[0] == 0
    assert run("mark", copy, "front2", write_marks(copy.parent, "front"))[0] == 0
    code, _, err = run("build", copy)
    assert code == EXIT_BAD_INPUT and len(err.strip().splitlines()) == 1
    assert "view sphere: " in err and "4 = 'front2'" in err and "0 = 'front'" in err


def test_a_jpeg_sketch_is_read(copy):
    from PIL import Image

    from vdanim.render import read_png

    Image.new("RGB", (400, 300), (250, 250, 250)).save(copy / "sketches" / "left.jpg")
    data = json.loads((copy / "project.json").read_text())
    data["sketches"][1]["image"] = "sketches/left.jpg"
    (copy / "project.json").write_text(json.dumps(data))
    code, _, err = run("sheet", copy, "--out", copy / "sheet.png", "--panel", "64")
    assert code == 0, err
    assert read_png(copy / "sheet.png").shape[1] > 2 * 3 * 64


def test_sheet_writes_the_match_sheet(copy):
    from vdanim.render import read_png

    code, data, _ = run_json("sheet", copy, "--out", copy / "sheet.png", "--panel", "96")
    assert code == 0 and data["panels"] == len(EYES)
    img = read_png(copy / "sheet.png")
    assert img.shape[0] > 96 and img.shape[1] > 2 * 96


def test_sheet_names_a_missing_or_wrong_sized_sketch_image(copy):
    from project_helpers import write_png as blank

    (copy / "sketches" / "left.png").unlink()
    code, out, err = run("sheet", copy)
    assert code == EXIT_BAD_INPUT and len(err.strip().splitlines()) == 1
    assert "project.json: sketches[1].image 'sketches/left.png': no such image file" in err
    blank(copy / "sketches" / "left.png", (200, 150))   # half the size the marks are in
    code, out, err = run("sheet", copy)
    assert code == EXIT_BAD_INPUT and len(err.strip().splitlines()) == 1
    assert "sketches[1].size is 400×300 but sketches/left.png is 200×150 px" in err
    (copy / "sketches" / "left.png").write_text("not an image")
    code, out, err = run("sheet", copy)
    assert code == EXIT_BAD_INPUT and "sketches[1].image" in err and "Traceback" not in err


def test_a_missing_render_dependency_exits_4(copy, monkeypatch):
    monkeypatch.setitem(sys.modules, "vdanim.render", None)   # import now fails
    code, _, err = run("sheet", copy)
    assert code == EXIT_MISSING_DEPENDENCY and "pip install" in err


def test_an_internal_error_is_one_line_and_exit_5(copy, monkeypatch):
    def boom(*a, **k):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(commands, "_report_line", boom)
    code, _, err = run("camera", copy, "front")
    assert code == EXIT_INTERNAL and "internal error: ZeroDivisionError" in err
    assert "--debug" in err and len(err.strip().splitlines()) == 1


def test_a_missing_project_says_how_to_make_one(tmp_path):
    code, _, err = run("camera", tmp_path / "none")
    assert code == EXIT_BAD_INPUT and "vdanim new" in err


def test_sizes_are_checked():
    assert size_arg("64x48") == (64, 48) and size_arg("100") == (100, 100)
    code, _, err = run("render", "x", "--size", "big")
    assert code == EXIT_BAD_INPUT and "WIDTHxHEIGHT" in err



# -- the tutorial, command by command ----------------------------------------------------------
TUTORIAL = Path(__file__).resolve().parents[2] / "docs" / "tutorial.md"


def _blocks(lang):
    text = TUTORIAL.read_text()
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def _rigged_figure():
    return gltf_sample("RiggedFigure.gltf")


def test_the_tutorial_commands(tmp_path, monkeypatch):
    """Every `vdanim …` line of docs/tutorial.md, in order, on RiggedFigure and two drawings
    of it made with known cameras; then the Python snippet. The marks file shown in the
    tutorial is the one used."""
    from project_helpers import TUTORIAL_VIEWS, tutorial_scene
    from vdanim.io import load_character
    from vdanim.io.meshfile import read_obj
    from vdanim.render import Renderer, read_png, read_video, write_png

    src = _rigged_figure()
    shutil.copy(src, tmp_path / "RiggedFigure.gltf")
    ch = load_character(src)
    scenes = {n: tutorial_scene(ch, n) for n in TUTORIAL_VIEWS}
    with Renderer(480, 480) as r:
        for name, (cam, pose, marks) in scenes.items():
            write_png(tmp_path / f"{name}.png", r.render(
                ch.posed_vertices(pose), ch.faces, cam, style="toon", color=(1.0, 1.0, 1.0),
                background=(1.0, 1.0, 1.0)))
            (tmp_path / f"{name}.json").write_text(json.dumps(marks))
    shown = json.loads(_blocks("json")[0])
    assert shown == json.loads((tmp_path / "wave.json").read_text())
    monkeypatch.chdir(tmp_path)
    # (`vdanim edit` serves the editor until stopped: tests/editor drives it)
    commands = [line.strip() for block in _blocks("sh") for line in block.splitlines()
                if line.strip().startswith("vdanim ")
                and not line.strip().startswith("vdanim edit")]
    assert len(commands) >= 10
    for line in commands:
        code, out, err = run(*shlex.split(line)[1:])
        assert code == EXIT_OK, f"{line}: {err}"
    hero = tmp_path / "hero"
    proj = load_project(hero)
    for name, (cam, pose, marks) in scenes.items():   # the key models match the drawings
        V, _ = read_obj(hero / "key_models" / f"{name}.obj")
        err = np.linalg.norm(cam.project(V) - cam.project(ch.posed_vertices(pose)), axis=1)
        assert np.median(err) < 0.5 and np.percentile(err, 90) < 5.0, name  # limb twist is
        m, _ = proj.model(name)                                 # free: the rest is exact
        joints = list(marks["joints"])
        np.testing.assert_allclose(m.camera.project(ch.marker_positions(joints, m.pose)),
                                   [marks["joints"][j] for j in joints], atol=0.3)
    video = read_video(hero / "render" / "animation.mp4")
    assert video.shape == (48, 480, 480, 3)
    assert read_png(hero / "render" / "match_sheet.png").shape[1] > 480
    ns: dict = {}
    exec(compile(_blocks("python")[0], "tutorial.md", "exec"), ns)   # the Python snippet
    assert ns["mesh"].shape == (ch.n_vertices, 3)
    assert all(r.rms_px < 0.1 for r in ns["reports"])


def test_a_closed_output_pipe_stops_quietly(copy):
    class Closed(io.StringIO):
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

    err = io.StringIO()
    with contextlib.redirect_stdout(Closed()), contextlib.redirect_stderr(err):
        code = main(["status", str(copy), "--json"])
    assert code == cli.EXIT_BROKEN_PIPE and err.getvalue() == ""
