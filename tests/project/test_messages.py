"""Issue 11, item 9: the messages of the failures a hostile user found — one line each, naming
the file the user asked for (not a temporary one), no raw ffmpeg output, the first few of many
unknown names and a count, a clear word for a non-UTF-8 project.json, a glTF path given once,
and the CLI's own ``--skeleton`` for a bare mesh."""

from __future__ import annotations

import json
import os
import signal
import tempfile

import pytest

from project_helpers import EYES, one_line, run, write_marks, write_png
from vdanim import atomic
from vdanim.cli import EXIT_BAD_INPUT, parser
from vdanim.project import load_project
from vdanim.render import video


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    base = tmp_path_factory.mktemp("messages")
    root = base / "proj"
    assert run("new", root)[0] == 0
    img = write_png(base / "blank.png")
    for name in list(EYES)[:2]:
        assert run("add-sketch", root, img, "--name", name)[0] == 0
        assert run("mark", root, name, write_marks(base, name))[0] == 0
    return root




def _no_temporaries(folder):
    return [p for p in folder.rglob("*") if atomic.TEMP_TAG in p.name] == []


def test_a_full_disk_under_ffmpeg_names_the_video_not_ffmpeg_lines(copy, monkeypatch):
    """The real encoder writes into /dev/full (every write fails with ENOSPC, as on a full
    disk): the message names animation.mp4, once, and carries none of ffmpeg's own lines."""
    real = video._ffmpeg_command
    monkeypatch.setattr(video, "_ffmpeg_command",
                        lambda tmp, *a: real(tmp, *a)[:-1] + ["/dev/full"])
    out = copy / "render"
    code, _, err = run("render", copy, "--out", out, "--size", "32", "--frames", "2",
                       "--format", "mp4")
    line = one_line(err)
    assert code == EXIT_BAD_INPUT and "No space left on device" in line
    assert line.endswith(str(out / "animation.mp4")), line
    words = line.replace(str(out / "animation.mp4"), "")
    assert words == "vdanim render: error: No space left on device: ", words
    assert not (out / "animation.mp4").exists() and _no_temporaries(copy)


def test_a_full_disk_while_saving_names_project_json(copy, monkeypatch):
    """A write() that fails with ENOSPC names no file; the message names project.json (the
    temporary file is opened on /dev/full, so the kernel itself says the disk is full)."""
    before = (copy / "project.json").read_bytes()
    real_open = open

    def full_open(path, mode="r", *a, **kw):
        return real_open("/dev/full", mode, *a, **kw) if "w" in mode else real_open(path, mode,
                                                                                    *a, **kw)

    monkeypatch.setattr(atomic, "open", full_open, raising=False)
    code, _, err = run("mark", copy, "front", write_marks(copy.parent, "front", noise=1.0))
    monkeypatch.undo()
    line = one_line(err)
    assert code == EXIT_BAD_INPUT and line.endswith(
        f"No space left on device: {copy / 'project.json'}"), line
    assert (copy / "project.json").read_bytes() == before and _no_temporaries(copy)


def test_a_read_only_folder_names_the_target_not_the_temporary_file(copy, monkeypatch):
    """Creating the temporary file is refused (EACCES, as in a read-only folder — simulated:
    the tests may run as root, who may write anywhere): the message names project.json."""
    def refuse(*a, prefix="", dir=None, **kw):
        raise PermissionError(13, "Permission denied", os.path.join(dir, prefix + "x.tmp"))

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    code, _, err = run("mark", copy, "front", write_marks(copy.parent, "front", noise=1.0))
    monkeypatch.undo()
    line = one_line(err)
    assert code == EXIT_BAD_INPUT and line.endswith(
        f"Permission denied: {copy / 'project.json'}"), line
    assert atomic.TEMP_TAG not in line


def test_a_refused_rename_names_the_target(copy, monkeypatch):
    def refuse(src, dst):
        raise PermissionError(13, "Permission denied", str(src), None, str(dst))

    monkeypatch.setattr(os, "replace", refuse)
    code, _, err = run("mark", copy, "front", write_marks(copy.parent, "front", noise=1.0))
    monkeypatch.undo()
    line = one_line(err)
    assert code == EXIT_BAD_INPUT and line.endswith(f"Permission denied: {copy / 'project.json'}")
    assert _no_temporaries(copy)


def test_100000_unknown_mark_names_give_the_first_and_a_count(copy):
    before = (copy / "project.json").read_bytes()
    many = copy.parent / "many.json"
    many.write_text(json.dumps({"joints": {f"joint{i}": [1.0, 1.0] for i in range(100_000)}}))
    code, _, err = run("mark", copy, "front", many)
    line = one_line(err)
    assert code == EXIT_BAD_INPUT and len(line) < 400, len(line)
    assert "'joint0'" in line and "99999 more" in line
    assert (copy / "project.json").read_bytes() == before


def test_a_non_utf8_project_json_is_named_as_such(copy):
    raw = (copy / "project.json").read_bytes()
    (copy / "project.json").write_bytes(raw.replace(b'"name": "proj"', b'"name": "pr\xe9j"'))
    code, _, err = run("status", copy)
    line = one_line(err)
    assert code == EXIT_BAD_INPUT and "not UTF-8" in line and "project.json" in line
    assert "Expecting value" not in line
    (copy / "project.json").write_bytes(b"\xff\xfe" + raw.decode().encode("utf-16-le"))
    code, _, err = run("status", copy)
    assert code == EXIT_BAD_INPUT and "not UTF-8" in one_line(err)


@pytest.mark.parametrize("doc", [
    {"asset": {"version": "2.0"}, "buffers": [{"uri": "../../etc/passwd", "byteLength": 10}]},
    {"asset": {"version": "2.0"}, "buffers": [{"uri": "/etc/passwd", "byteLength": 10}]},
    {"asset": {"version": "2.0"}, "meshes": "nope"},
    "not a glTF object",
])
def test_a_gltf_error_gives_its_path_once(tmp_path, doc):
    path = tmp_path / "bad.gltf"
    path.write_text(json.dumps(doc))
    code, _, err = run("new", tmp_path / "p", "--character", path)
    line = one_line(err)
    assert code == EXIT_BAD_INPUT and line.count("bad.gltf") == 1, line
    assert not (tmp_path / "p").exists()


def test_a_bare_mesh_without_a_skeleton_points_at_the_option(tmp_path):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    code, _, err = run("new", tmp_path / "p", "--character", tmp_path / "m.obj")
    line = one_line(err)
    assert code == EXIT_BAD_INPUT and "--skeleton" in line and "load_character" not in line
    assert not (tmp_path / "p").exists()


def test_the_project_still_loads_after_each_failure(copy):
    assert load_project(copy).sketch("front").rigid_marks


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"),
                                             (signal.SIGTERM, 143, "terminated")])
def test_a_signal_while_the_command_line_is_parsed_isone_line(copy, monkeypatch, sig, code,
                                                               word):
    """A real signal, sent to this process while argparse builds the parser (the soak test
    found kills there escaping as a traceback)."""
    real = parser.build_parser

    def build():
        os.kill(os.getpid(), sig)
        return real()

    monkeypatch.setattr(parser, "build_parser", build)
    before = (copy / "project.json").read_bytes()
    got, _, err = run("mark", copy, "front", write_marks(copy.parent, "front", noise=1.0))
    assert got == code and f"{word} before the command started" in one_line(err)
    assert (copy / "project.json").read_bytes() == before


def test_a_ctrl_c_that_surfaces_as_another_error_is_an_interruption(copy, monkeypatch):
    """Ctrl-C landing in an extension module's import surfaces as an ImportError
    ("initialization failed", found by the soak test): still exit 130 in one line, not 5."""
    from vdanim.cli import commands

    def status(args, out):
        try:
            os.kill(os.getpid(), signal.SIGINT)        # a real signal; the handler raises
        except KeyboardInterrupt:
            raise ImportError("initialization failed") from None
        raise AssertionError("no KeyboardInterrupt")

    monkeypatch.setattr(commands, "status", status)
    code, _, err = run("status", copy)
    assert code == 130 and "interrupted" in one_line(err) and "internal" not in err
