"""Issue 11, done-when: a soak test. 200 random commands — ``mark`` (an edit), ``build``,
``render`` (tiny: 32 or 48 px, 2 or 3 frames, MP4 + GIF + PNG frames), ``status``, and pairs
of ``mark`` on two sketches at once — on one project, each in a forked process running
``vdanim`` (``cli.main``; forked from a fresh server process, not from pytest); about a
third are killed at a random moment with a real signal
(SIGKILL, SIGTERM or SIGINT). After each command:

- ``load_project`` succeeds and ``status`` exits 0 (the caches it reads are whole);
- every sketch's marks are the last ones set or, for a mark that was killed, the last ones or
  the new ones — never a mixture, and a mark that finished is never lost (not even when two
  ran at once);
- the render outputs are one set: the MP4, the GIF and the PNG frames have the same size and
  the MP4 as many frames as frames/ holds — the old set or the new one;
- a command that was not killed exits 0 or 1 (a residual check), never 2 or 5.

At the end, one more build and render leave no temporary file. The seed is fixed (the same
commands every run) but the moments of the kills depend on the machine's speed, so each run
tries other interleavings; ``VDANIM_SOAK_STEPS`` sets the number of commands (default 200)
and ``VDANIM_SOAK_SEED`` the seed. Deselect it with ``-m "not soak"``.
"""

from __future__ import annotations

import faulthandler
import json
import multiprocessing
import os
import signal
import sys
import time
import traceback
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from project_helpers import EYES, marks_for, run, write_png
from vdanim.atomic import TEMP_TAG
from vdanim.cli import main
from vdanim.project import load_project
from vdanim.render import read_video

pytestmark = pytest.mark.soak

STEPS = int(os.environ.get("VDANIM_SOAK_STEPS", "200"))
SEED = int(os.environ.get("VDANIM_SOAK_SEED", "11"))
SKETCHES = list(EYES)[:2]
SIGNALS = (signal.SIGKILL, signal.SIGTERM, signal.SIGINT)
#: exit codes of a killed command: finished anyway (0, 1), Ctrl-C (130), SIGTERM (143), or the
#: signal itself (before vdanim's handlers are installed, and always for SIGKILL)
KILLED_CODES = {0, 1, 130, 143, -signal.SIGKILL, -signal.SIGTERM, -signal.SIGINT}


#: the commands' processes fork from a server process started fresh (not from pytest): a
#: fork of pytest would inherit what earlier tests left running in it — Mesa's llvmpipe
#: threads and their OpenGL context, which a forked child's render then waits on forever
_FORKS = multiprocessing.get_context("forkserver")
_FORKS.set_forkserver_preload(["vdanim.cli", "vdanim.cli.commands", "vdanim.project"])


def _child(argv: list[str], log: str) -> None:
    """Run ``vdanim argv`` with its output in ``log`` (a traceback if anything escapes
    ``main``, faulthandler's for a crash) and exit with its code."""
    code = 99
    try:
        fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        sys.stdout = sys.stderr = open(fd, "w", buffering=1, closefd=False)  # noqa: SIM115
        faulthandler.enable(sys.stderr)
        code = main([str(a) for a in argv])
    except BaseException:
        traceback.print_exc()
    finally:
        os._exit(code)


def _spawn(argv: list[str], log: Path) -> multiprocessing.process.BaseProcess:
    """A process running ``vdanim argv`` (output to ``log``), started."""
    proc = _FORKS.Process(target=_child, args=([str(a) for a in argv], str(log)))
    proc.start()
    return proc


def _wait(proc: multiprocessing.process.BaseProcess) -> int:
    """Its exit code (−N for a signal N)."""
    proc.join()
    return int(proc.exitcode)


def _marks(root: Path) -> dict[str, dict]:
    data = json.loads((root / "project.json").read_text())
    return {s["name"]: s["rigid_marks"] for s in data["sketches"]}


def _check_render(out: Path) -> str:
    """The render outputs are one set (or absent); returns a label of the set."""
    mp4 = out / "animation.mp4"
    if not mp4.exists():
        assert not (out / "animation.gif").exists() and not (out / "frames").exists()
        return "none"
    video = read_video(mp4)
    gif = read_video(out / "animation.gif")
    frames = sorted((out / "frames").glob("*.png"))
    assert sorted(p.name for p in (out / "frames").iterdir()) == [p.name for p in frames]
    assert video.shape[0] == len(frames) and gif.shape[0] >= 1
    size = video.shape[1:3]
    assert gif.shape[1:3] == size
    for p in frames:
        with Image.open(p) as im:
            assert (im.height, im.width) == size
    return f"{size[1]}px×{len(frames)}"


@pytest.fixture
def project(tmp_path):
    root = tmp_path / "proj"
    assert run("new", root)[0] == 0
    img = write_png(tmp_path / "blank.png")
    for name in SKETCHES:
        assert run("add-sketch", root, img, "--name", name)[0] == 0
        assert run("mark", root, name, _marks_file(tmp_path, name, 0))[0] == 0
    return root


def _marks_file(folder: Path, name: str, k: int) -> Path:
    p = folder / f"{name}_{k}.json"
    if not p.exists():
        p.write_text(json.dumps(marks_for(name, noise=0.5 * (k > 0), seed=k)))
    return p


def test_200_random_commands_some_killed_leave_a_whole_project(project, tmp_path):
    rng = np.random.default_rng(SEED)
    root = project
    out = root / "render"
    known = _marks(root)
    kinds = {"mark": 0, "pair": 0, "build": 0, "render": 0, "status": 0, "killed": 0}
    renders = set()
    for step in range(STEPS):
        kind = rng.choice(["mark", "mark", "pair", "build", "build", "render", "render",
                           "status"])
        kinds[kind] += 1
        if kind in ("mark", "pair"):
            names = SKETCHES if kind == "pair" else [SKETCHES[rng.integers(len(SKETCHES))]]
            files = {n: _marks_file(tmp_path, n, int(rng.integers(1, 6))) for n in names}
            argvs = [["mark", root, n, f] for n, f in files.items()]
        elif kind == "build":
            argvs = [["build", root]]
        elif kind == "render":
            argvs = [["render", root, "--size", str(rng.choice([32, 48])), "--frames",
                      str(rng.choice([2, 3])), "--format", "mp4,gif,png"]]
        else:
            argvs = [["status", root]]
        kill = rng.random() < 0.35
        sig = SIGNALS[rng.integers(len(SIGNALS))]
        delay = float(rng.uniform(0.0, 0.5 if kind == "render" else 0.25))
        logs = [tmp_path / f"log-{step}-{k}.txt" for k in range(len(argvs))]
        pids = [_spawn(a, p) for a, p in zip(argvs, logs, strict=True)]
        if kill:
            time.sleep(delay)
            victim = pids[rng.integers(len(pids))]
            try:
                os.kill(victim.pid, sig)
            except ProcessLookupError:
                pass
        else:
            victim = None
        codes = {pid: _wait(pid) for pid in pids}
        where = f"step {step}: {kind} {argvs}, kill={kill and sig.name} after {delay:.2f}s"
        for (pid, code), log in zip(codes.items(), logs, strict=True):
            said = log.read_text(errors="replace")[-3000:] if log.exists() else ""
            if pid == victim:
                kinds["killed"] += 1
                assert code in KILLED_CODES, (where, code, said)
            else:
                assert code in (0, 1), (where, code, said)
            assert "Traceback" not in said, (where, said)
            log.unlink(missing_ok=True)
        # the project loads and its caches are readable
        load_project(root)
        code, _, err = run("status", root, "--json")
        assert code == 0, (where, err)
        # edits: finished ones kept, killed ones whole (old or new)
        now = _marks(root)
        if kind in ("mark", "pair"):
            for (pid, code), argv in zip(codes.items(), argvs, strict=True):
                name = argv[2]
                new = json.loads(Path(argv[3]).read_text())["rigid"]
                if pid != victim or code == 0:
                    assert now[name] == new, (where, name)
                else:
                    assert now[name] in (known[name], new), (where, name)
        assert now.keys() == known.keys()
        known = now
        renders.add(_check_render(out))
    # the run did what it says: commands of each kind, kills, more than one render set
    assert kinds["killed"] > STEPS // 5 and min(kinds.values()) > 0, kinds
    assert len(renders) >= 2, renders
    # a last build and render finish and leave no temporary file anywhere
    assert main(["build", str(root)]) in (0, 1)
    assert main(["render", str(root), "--size", "32", "--frames", "2",
                 "--format", "mp4,gif,png"]) == 0
    assert _check_render(out) == "32px×2"
    left = [str(p.relative_to(root)) for p in root.rglob("*") if TEMP_TAG in p.name]
    assert left == [], left
