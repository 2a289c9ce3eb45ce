"""The shot is built in the background (vdanim.editor.shotbuild): the other endpoints answer
while a build runs, a build whose inputs changed meanwhile never replaces the newer state,
a failed build is not redone by every request, and a joint edit keeps the shot buildable
(the timeline's IK pose keys follow the new joints)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from vdanim.editor import shot as shotmod
from vdanim.editor.shotbuild import builder_of
from vdanim.project import load_project, pipeline

WAIT_S = 600   # a generous bound for a build on a loaded machine (not a timing assertion)


@pytest.fixture
def gated(monkeypatch):
    """Every sketch of a build waits for ``gate`` (set it to let the build go on);
    ``entered`` is set when a build has reached its first sketch."""
    gate, entered = threading.Event(), threading.Event()
    real = pipeline.run_model

    def slow(project, name, recompute=False):
        entered.set()
        assert gate.wait(WAIT_S), "the test never opened the gate"
        return real(project, name, recompute)
    monkeypatch.setattr(pipeline, "run_model", slow)
    return gate, entered


def _until(pred, what: str):
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def test_other_endpoints_answer_while_the_shot_is_built(client, gated):
    gate, entered = gated
    r = client.get("/api/timeline")     # answers at once: the build starts in the background
    assert r.status_code == 200 and r.json()["build"]["state"] == "building"
    assert "start" not in r.json()
    assert entered.wait(WAIT_S)
    # while the build waits on the gate, reads and a saved edit go through
    assert client.get("/api/project").status_code == 200
    assert client.get("/api/sketch/front").status_code == 200
    name, (x, y) = next(iter(load_project(client.folder).sketch("front").joint_marks.items()))
    r = client.post("/api/sketch/front/marks",
                    json={"put": [{"kind": "joint", "name": name, "xy": [x + 3.0, y]}]})
    assert r.status_code == 200, r.text
    assert load_project(client.folder).sketch("front").joint_marks[name] == (x + 3.0, y)
    prog = client.get("/api/timeline").json()["build"]
    assert prog["state"] == "building" and prog["done"] == 0 and prog["total"] == 9
    gate.set()
    tl = _until(lambda: (j := client.get("/api/timeline").json()).get("start") is not None
                and j, "the shot")
    assert tl["build"]["state"] == "done"
    # the first build read the project before the mark moved: it was discarded, and the shot
    # served is the one built from the project with the moved mark
    assert tl["build"]["discarded"] == 1 and tl["build"]["builds"] == 2
    assert builder_of(client.session).shot.generation == client.session.generation


def test_a_build_whose_inputs_changed_does_not_overwrite_the_newer_shot(client, gated):
    gate, entered = gated
    assert client.get("/api/timeline").json()["build"]["state"] == "building"
    assert entered.wait(WAIT_S)
    # meanwhile the shot's camera path changes: its last key moves from 6 s to 5 s
    spec = load_project(client.folder).timeline_spec
    old_end = spec["camera_path"]["keys"][-1]["time"]
    assert old_end == pytest.approx(6.0)
    keys = [dict(k) for k in spec["camera_path"]["keys"]]
    keys[-1]["time"] = 5.0
    segs = [dict(s) for s in spec["segments"]]
    segs[-1] = {**segs[-1], "end": 5.0, "keys": [{**segs[-1]["keys"][-1], "time": 5.0}]}
    body = {"timeline": {**spec, "camera_path": {**spec["camera_path"], "keys": keys},
                         "segments": segs}}
    r = client.post("/api/timeline", json=body)
    assert r.status_code == 200, r.text
    gen_after_edit = client.session.generation
    gate.set()
    b = builder_of(client.session)
    # the first build ends; its inputs (the 6 s path) are stale, so it is not kept
    _until(lambda: b.progress()["discarded"] == 1, "the stale build to end")
    assert b.shot is None or b.shot.generation == gen_after_edit
    tl = client.get("/api/timeline?wait=1").json()
    assert tl["end"] == pytest.approx(5.0) and tl["build"]["generation"] == gen_after_edit
    assert shotmod.shot(client.session).timeline.end == pytest.approx(5.0)


def test_a_frame_request_waits_for_the_build_without_the_lock(client, gated):
    gate, entered = gated
    out: dict[str, object] = {}

    def frame():
        out["r"] = client.get("/api/timeline/frame?t=2.0")
    t = threading.Thread(target=frame)
    t.start()
    assert entered.wait(WAIT_S)
    assert client.get("/api/project").status_code == 200   # the lock is free
    assert "r" not in out                                    # the frame waits for the shot
    gate.set()
    t.join(WAIT_S)
    assert out["r"].status_code == 200


def test_a_failed_build_is_kept_until_the_project_changes(client, monkeypatch):
    calls = []
    real = pipeline.run_model

    def counting(project, name, recompute=False):
        calls.append(name)
        return real(project, name, recompute)
    monkeypatch.setattr(pipeline, "run_model", counting)
    # a sketch without rigid marks has no camera: the build stops there with that message
    rigid = load_project(client.folder).sketch("top").rigid_marks
    r = client.post("/api/sketch/top/marks",
                    json={"delete": [{"kind": "rigid", "name": n} for n in rigid]})
    assert r.status_code == 200, r.text
    tl = client.get("/api/timeline?wait=1").json()
    assert "no rigid marks" in tl["error"] and tl["build"]["state"] == "failed"
    n = len(calls)
    assert 0 < n <= 9
    for _ in range(3):
        client.get("/api/timeline")
        assert "no rigid marks" in client.get("/api/timeline/frame?t=0.5").json()["error"]
    assert len(calls) == n   # the failure is kept: nothing was built again
    # until the project changes: the marks back (undo), and the shot builds
    assert client.post("/api/undo", json={}).status_code == 200
    assert "error" not in client.get("/api/timeline?wait=1").json()


def test_a_joint_added_removed_or_reparented_keeps_the_timeline_buildable(client):
    before = client.get("/api/timeline?wait=1").json()
    assert "error" not in before, before.get("error")
    p = client.get("/api/project").json()["character"]
    names = p["joints"]
    elbow = np.array(p["rest"][names.index("L_Elbow")])
    spec = load_project(client.folder).timeline_spec
    ik_pose = spec["segments"][0]["keys"][-1]["pose"]
    rot = np.array(ik_pose["rotations"])
    r = client.post("/api/skeleton", json={"op": "add", "name": "L_Pad", "parent": "L_Elbow",
                                           "position": (elbow + [0, 0.05, 0]).tolist()})
    assert r.status_code == 200, r.text
    r = client.post("/api/skeleton", json={"op": "reparent", "joint": "L_Pad",
                                           "new_parent": "Spine3"})
    assert r.status_code == 200, r.text
    after = client.get("/api/timeline?wait=1").json()
    assert "error" not in after, after["error"]
    assert after["end"] == pytest.approx(before["end"])
    proj = load_project(client.folder)
    sk = proj.character().skeleton
    pose = proj.timeline_spec["segments"][0]["keys"][-1]["pose"]
    new_rot = np.array(pose["rotations"])
    assert new_rot.shape == (len(names) + 1, 3)
    for i, n in enumerate(names):   # each joint keeps its own rotation, wherever it now is
        assert np.allclose(new_rot[sk.index(n)], rot[i])
    assert np.allclose(new_rot[sk.index("L_Pad")], 0.0)
    r = client.post("/api/skeleton", json={"op": "remove", "joint": "L_Pad"})
    assert r.status_code == 200, r.text
    back = load_project(client.folder).timeline_spec["segments"][0]["keys"][-1]["pose"]
    assert np.allclose(back["rotations"], rot)
    assert "error" not in client.get("/api/timeline?wait=1").json()
