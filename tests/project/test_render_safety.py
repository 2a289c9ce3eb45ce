"""Issue 11, item 5: a render's outputs (MP4, GIF, frames/) are replaced as a set — an
interrupted render (Ctrl-C, SIGTERM, kill -9) leaves the old set, a shorter render leaves no
stale frames, temporary files of a killed render are cleaned by the next one, and the ffmpeg
child dies with vdanim."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from project_helpers import EYES, write_marks, write_png
from vdanim.atomic import commit, recover, remove_stale, staged
from vdanim.cli import main
from vdanim.render import read_video

SRC = str(Path(__file__).resolve().parents[2] / "src")


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    base = tmp_path_factory.mktemp("render")
    root = base / "proj"
    assert main(["new", str(root)]) == 0
    img = write_png(base / "blank.png")
    for name in list(EYES)[:2]:
        assert main(["add-sketch", str(root), str(img), "--name", name]) == 0
        assert main(["mark", str(root), name, str(write_marks(base, name))]) == 0
    return root



def _render(root: Path, out: Path, frames: int, *extra: str) -> int:
    return main(["render", str(root), "--out", str(out), "--size", "32", "--frames",
                 str(frames), "--preset", "orbit", "--format", "mp4,gif,png", *extra])


def _temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".vdtmp-" in p.name)


def test_a_shorter_render_replaces_the_frames_as_a_set(copy):
    out = copy / "r"
    assert _render(copy, out, 6) == 0
    assert len(list((out / "frames").glob("*.png"))) == 6
    assert _render(copy, out, 3) == 0
    assert sorted(p.name for p in (out / "frames").iterdir()) == [
        "frame_0000.png", "frame_0001.png", "frame_0002.png"]
    assert len(read_video(out / "animation.mp4")) == 3 and _temporaries(out) == []


def test_ctrl_c_mid_render_keeps_the_old_set(copy, monkeypatch):
    from vdanim import render

    out = copy / "r"
    assert _render(copy, out, 4) == 0
    before = {p: p.read_bytes() for p in [out / "animation.mp4", out / "animation.gif",
                                          *sorted((out / "frames").iterdir())]}
    real = render.write_png
    calls = []

    def stop_at_third(path, img):
        calls.append(path)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(path, img)

    monkeypatch.setattr(render, "write_png", stop_at_third)
    assert _render(copy, out, 8) == 130
    monkeypatch.undo()
    after = {p: p.read_bytes() for p in [out / "animation.mp4", out / "animation.gif",
                                         *sorted((out / "frames").iterdir())]}
    assert after == before and _temporaries(out) == []


def _start(copy: Path, out: Path, frames: int) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=SRC)
    return subprocess.Popen(
        [sys.executable, "-m", "vdanim", "render", str(copy), "--out", str(out), "--size",
         "64", "--frames", str(frames), "--preset", "orbit", "--format", "mp4,gif,png"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_for_frames(p: subprocess.Popen, out: Path, n: int) -> None:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        assert p.poll() is None, p.communicate()
        staged_frames = [d for d in out.iterdir() if d.name.startswith(".frames.vdtmp-")]
        if staged_frames and len(list(staged_frames[0].glob("*.png"))) >= n:
            return
        time.sleep(0.05)
    raise AssertionError("the render did not start")


def _encoders_of(pid: int) -> list[int]:
    """ffmpeg processes whose parent is (or was) ``pid`` and that are still running."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
                cmd = (d / "cmdline").read_bytes()
            except OSError:
                continue
            if b"ffmpeg" in cmd and b".animation.mp4.vdtmp-" in cmd and str(pid).encode() in cmd:
                out.append(int(d.name))
            elif b"ffmpeg" in cmd and int(stat.split(")")[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def test_kill_9_leaves_the_old_set_and_the_next_render_cleans_up(copy):
    out = copy / "r"
    assert _render(copy, out, 4) == 0
    old = {n: (out / n).read_bytes() for n in ("animation.mp4", "animation.gif")}
    old_frames = sorted(p.name for p in (out / "frames").iterdir())
    p = _start(copy, out, 3000)
    try:
        _wait_for_frames(p, out, 5)
        os.kill(p.pid, signal.SIGKILL)
        p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    # the old outputs, whole; temporaries named by the dead pid
    assert {n: (out / n).read_bytes() for n in old} == old
    assert sorted(q.name for q in (out / "frames").iterdir()) == old_frames
    left = _temporaries(out)
    assert left and all(f"vdtmp-{p.pid}-" in n for n in left)
    # the encoder died with it (PR_SET_PDEATHSIG), no orphan keeps writing
    deadline = time.monotonic() + 10
    while _encoders_of(p.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _encoders_of(p.pid) == []
    # the next render removes them and writes a new set
    assert _render(copy, out, 2) == 0
    assert _temporaries(out) == [] and len(read_video(out / "animation.mp4")) == 2


def test_sigterm_exits_143_and_leaves_nothing_behind(copy):
    out = copy / "r"
    assert _render(copy, out, 4) == 0
    old = (out / "animation.mp4").read_bytes()
    p = _start(copy, out, 3000)
    try:
        _wait_for_frames(p, out, 3)
        os.kill(p.pid, signal.SIGTERM)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 143, err
    assert err.strip().splitlines() == ["vdanim render: terminated; files being written were "
                                        "left as they were before"]
    assert (out / "animation.mp4").read_bytes() == old and _temporaries(out) == []


def _dead_pid() -> int:
    q = subprocess.Popen([sys.executable, "-c", "pass"])
    q.wait()
    return q.pid


def test_a_commit_cut_between_its_renames_is_finished_by_the_next_job(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    b.write_text("old b")
    with staged() as stage:
        stage.path(a).write_text("new a")
        stage.path(b).write_text("new b")
    assert (a.read_text(), b.read_text()) == ("new a", "new b") and _temporaries(tmp_path) == []
    # a process that died after its journal and the first rename
    pid = _dead_pid()
    ta, tb = tmp_path / f".a.txt.vdtmp-{pid}-x.tmp.txt", tmp_path / f".b.txt.vdtmp-{pid}-y.tmp.txt"
    ta.write_text("newer a")
    tb.write_text("newer b")
    journal = tmp_path / f".vdanim-commit.vdtmp-{pid}-z.json"
    journal.write_text(f'[["{ta}", "{a}"], ["{tb}", "{b}"]]')
    os.replace(ta, a)                                   # ... and then it was killed
    assert (a.read_text(), b.read_text()) == ("newer a", "new b")
    recover(tmp_path)
    assert (a.read_text(), b.read_text()) == ("newer a", "newer b")
    assert _temporaries(tmp_path) == [] and not journal.exists()
    # a live process's journal and temporaries are left alone
    mine = tmp_path / f".c.txt.vdtmp-{os.getpid()}-q.tmp"
    mine.write_text("mine")
    assert remove_stale(tmp_path) == [] and mine.exists()
    commit([])   # nothing to do


def test_a_staged_folder_replaces_the_old_one_whole(tmp_path):
    d = tmp_path / "frames"
    d.mkdir()
    for i in range(5):
        (d / f"{i}.png").write_bytes(b"old")
    with staged() as stage:
        new = stage.path(d, folder=True)
        for i in range(2):
            (new / f"{i}.png").write_bytes(b"new")
    assert sorted(p.name for p in d.iterdir()) == ["0.png", "1.png"]
    assert {p.read_bytes() for p in d.iterdir()} == {b"new"}
    with pytest.raises(RuntimeError), staged() as stage:
        stage.path(d, folder=True)
        raise RuntimeError("stop")
    assert sorted(p.name for p in d.iterdir()) == ["0.png", "1.png"]
    assert _temporaries(tmp_path) == []
    assert np.all(np.array([1]))


def test_an_interrupt_in_a_finaliser_is_recorded_not_printed(tmp_path):
    """Ctrl-C landing in a finaliser (an open file's __del__ at the moment of the signal):
    Python cannot raise it there and would print "Exception ignored in … Traceback"; after
    vdanim.interrupt.install() it is recorded and not printed — check() raises it at the next
    step — while an error of another kind in a finaliser is still reported."""
    script = tmp_path / "fin.py"
    script.write_text(
        "import gc, os, signal, sys\n"
        "from vdanim import interrupt\n"
        "interrupt.install()\n"
        "class Slow:\n"
        "    def __del__(self):\n"
        "        os.kill(os.getpid(), signal.SIGINT)   # the signal arrives in the finaliser\n"
        "class Bad:\n"
        "    def __del__(self):\n"
        "        raise ValueError('a real error in a finaliser')\n"
        "Slow(); gc.collect()\n"
        "print('requested', interrupt.requested(), flush=True)\n"
        "Bad(); gc.collect()\n"
        "try:\n"
        "    interrupt.check()\n"
        "except KeyboardInterrupt:\n"
        "    print('raised at the next step', flush=True)\n")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2] / "src")}
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                       env=env, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "requested True" in r.stdout and "raised at the next step" in r.stdout
    assert "KeyboardInterrupt" not in r.stderr
    assert "ValueError: a real error in a finaliser" in r.stderr
