"""Issue 11 at the project level: concurrent edits are never lost (real processes), a failed
`new` leaves nothing half-made, a save that would not load back is refused, every path in
project.json stays inside the project, and marks are checked when they are set."""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from _common import gltf_sample
from project_helpers import write_png
from vdanim.project import (
    MarksUpdate,
    ProjectError,
    create_project,
    edit_project,
    load_project,
    project_lock,
)
from vdanim.project import folder as folder_module


@pytest.fixture()
def proj(tmp_path):
    p = create_project(tmp_path / "p")
    img = write_png(tmp_path / "blank.png", (200, 100))
    for name in ("a", "b"):
        p.add_sketch(img, name)
    p.save()
    return p


def _mark(root: str, sketch: str, x: float, hold: float) -> None:
    """In a forked process: one read-change-write of the project under its lock, holding the
    lock ``hold`` seconds (so the other process must wait for it)."""
    with edit_project(root) as p:
        p.set_marks(sketch, MarksUpdate({"Pelvis": (x, 10.0)}))
        time.sleep(hold)


def test_concurrent_edits_in_real_processes_lose_nothing(proj):
    ctx = multiprocessing.get_context("fork")
    for k in range(6):
        procs = [ctx.Process(target=_mark, args=(str(proj.root), s, 10.0 + k, 0.05))
                 for s in ("a", "b")]
        for q in procs:
            q.start()
        for q in procs:
            q.join(60)
            assert q.exitcode == 0
        back = load_project(proj.root)
        assert back.sketch("a").rigid_marks["Pelvis"] == (10.0 + k, 10.0)
        assert back.sketch("b").rigid_marks["Pelvis"] == (10.0 + k, 10.0)


def test_two_vdanim_mark_commands_at_once_keep_both_sketches_marks(proj, tmp_path):
    """The issue's case (12 of 12 lost an update before the lock): two real `vdanim mark`
    processes on two sketches of one project."""
    files = []
    for name, x in (("a", 20.0), ("b", 30.0)):
        f = tmp_path / f"{name}.json"
        f.write_text(json.dumps({"rigid": {"Pelvis": [x, 40.0]}, "joints": {"L_Wrist": [x, 50.0]}}))
        files.append((name, f))
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2] / "src"))
    for _ in range(2):
        procs = [subprocess.Popen([sys.executable, "-m", "vdanim", "mark", str(proj.root), n,
                                   str(f)], env=env, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE) for n, f in files]
        for q in procs:
            _, err = q.communicate(timeout=300)
            assert q.returncode == 0, err.decode()
        back = load_project(proj.root)
        assert back.sketch("a").rigid_marks == {"Pelvis": (20.0, 40.0)}
        assert back.sketch("b").joint_marks == {"L_Wrist": (30.0, 50.0)}


def test_the_lock_waits_then_says_who_holds_it(proj):
    with project_lock(proj.root), pytest.raises(ProjectError, match="another vdanim command"):
        with project_lock(proj.root, timeout=0.2):
            pass
    with project_lock(proj.root, timeout=0.2):   # released: taken at once
        pass


def test_an_edit_that_fails_saves_nothing(proj):
    before = proj.file.read_bytes()
    with pytest.raises(ProjectError, match="did you mean 'Pelvis'"):
        with edit_project(proj.root) as p:
            p.set_marks("a", MarksUpdate({"Pelvs": (1.0, 1.0)}))
    assert proj.file.read_bytes() == before


def test_a_save_that_would_not_load_back_is_refused(proj):
    before = proj.file.read_bytes()
    p = load_project(proj.root)
    p.sketches.append(p.sketches[0])          # two sketches of one name
    with pytest.raises(ProjectError, match="would not load back.*used twice"):
        p.save()
    assert proj.file.read_bytes() == before


def test_a_failed_new_leaves_nothing_and_can_be_retried(tmp_path, monkeypatch):
    sample = gltf_sample("RiggedSimple.gltf").parent
    calls = []
    real = folder_module.atomic_write_bytes

    def full_disk(path, data):
        calls.append(path)
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(folder_module, "atomic_write_bytes", full_disk)
    with pytest.raises(OSError):
        create_project(tmp_path / "hero", str(sample / "RiggedSimple.gltf"))
    assert calls and not (tmp_path / "hero").exists()
    assert [p.name for p in tmp_path.iterdir()] == []        # no temporary folder left
    monkeypatch.setattr(folder_module, "atomic_write_bytes", real)
    p = create_project(tmp_path / "hero", str(sample / "RiggedSimple.gltf"))   # again: fine
    assert p.character().n_vertices > 0
    # into an existing folder (without project.json) its files are kept
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    create_project(tmp_path / "mine")
    assert (tmp_path / "mine" / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["sketches"][0].update(image="/etc/passwd"), "sketches[0].image is '/etc/passwd'"),
    (lambda d: d["sketches"][0].update(image="../outside.png"), "no absolute path, no '..'"),
    (lambda d: d["character"].update(source="../hero.glb"), "character.source is '../hero.glb'"),
    (lambda d: d["character"].update(source="C:/hero.glb"), "must be relative"),
    (lambda d: d["character"].update(skeleton="/tmp/s.json"), "character.skeleton"),
])
def test_paths_in_project_json_stay_inside_the_project(proj, edit, words):
    data = json.loads(proj.file.read_text())
    edit(data)
    proj.file.write_text(json.dumps(data))
    with pytest.raises(ProjectError) as err:
        load_project(proj.root)
    assert words in str(err.value)


def test_a_symlink_out_of_the_project_is_not_followed(proj, tmp_path):
    outside = write_png(tmp_path / "outside.png", (200, 100))
    link = proj.root / "sketches" / "link.png"
    link.symlink_to(outside)
    data = json.loads(proj.file.read_text())
    data["sketches"][0]["image"] = "sketches/link.png"
    proj.file.write_text(json.dumps(data))
    p = load_project(proj.root)
    with pytest.raises(ProjectError, match="symbolic link that leads outside"):
        p.path(p.sketch("a").image, "sketches[0].image")


@pytest.mark.parametrize("update, words", [
    (MarksUpdate(points=[(10 ** 9, (5.0, 5.0))]), "point mark 0: point 0: mesh vertex"),
    (MarksUpdate(points=[((99999, (0.2, 0.3, 0.5)), (5.0, 5.0))]), "face 99999 out of range"),
    (MarksUpdate(points=[((3, (5.0, -7.0, 0.0)), (5.0, 5.0))]), "must be ≥ 0"),
    (MarksUpdate(points=[("nose", (5.0, 5.0))]), "surface point 'nose'"),
    (MarksUpdate(chains=[["L_Shoulder", "L_Wrist"]]), "is not the parent of"),
    (MarksUpdate(chains=[["L_Shoulder", "L_Elbw"]]), "L_Elbw"),
    (MarksUpdate({"Pelvis": (500.0, 5.0)}), "outside the 200×100 px sketch"),
    (MarksUpdate({"Pelvis": (1e12, 5.0)}), "outside the 200×100 px sketch"),
])
def test_marks_are_refused_when_set_not_at_build(proj, update, words):
    before = proj.file.read_bytes()
    with pytest.raises(ProjectError) as err:
        with edit_project(proj.root) as p:
            p.set_marks("a", update, source="m.json")
    assert words in str(err.value) and str(err.value).startswith("m.json")
    assert proj.file.read_bytes() == before
