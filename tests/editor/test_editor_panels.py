"""The editor's API for the panels added last: the camera's mirror views picked by index (the
view hint the recovery then takes), the stretch fit switched on and off (its bone scales
reported), the view hint saved and read back, joints added and moved, lattice vertices moved,
and the timeline (its segments and keys, a frame at a time). Each edit is in project.json,
undoable, and bad input is a 4xx with a message that saves nothing."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from vdanim.camera import Camera
from vdanim.editor import Session
from vdanim.editor.binary import unpack
from vdanim.project import load_project

#: nearly coplanar joints of the T-posed mannequin (z within ±5 cm over 1.5 m)
FLAT = ["Pelvis", "L_Hip", "R_Hip", "Spine2", "Neck", "Head", "L_Shoulder", "R_Shoulder",
        "L_Elbow", "R_Elbow", "L_Wrist", "R_Wrist", "L_Knee", "R_Knee"]


def _disk(c, name: str) -> dict:
    data = json.loads((c.folder / "project.json").read_text())
    return next(s for s in data["sketches"] if s["name"] == name)


def _angle(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b),
                                              -1, 1))))


def flat_marks(rest: np.ndarray, spec: dict) -> tuple[dict, np.ndarray]:
    """The FLAT joints (rest positions ``rest`` (len(FLAT), 3)) drawn flat (their depth
    squashed) through a weak-perspective camera 20° to the character's left and 15° above:
    marks that fit this view and its mirror (below, to the right) about as well. Returns the
    body of a /marks request that puts them as rigid marks in place of the sketch ``spec``'s
    marks, and the true viewpoint (also for the end-to-end test)."""
    az, el = np.radians(20.0), np.radians(15.0)
    v = np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
    flat = np.array(rest, dtype=float)
    flat[:, 2] = flat[:, 2].mean()
    cam = Camera.affine_look_at(v, np.mean(rest, axis=0), (0, 1, 0), 250.0, (512, 512),
                                model="weak_perspective")
    x = cam.project(flat) + np.random.default_rng(1).normal(0.0, 0.3, (len(FLAT), 2))
    body = {"put": [{"kind": "rigid", "name": n, "xy": xy.tolist()}
                    for n, xy in zip(FLAT, x, strict=True)],
            "delete": [{"kind": "rigid", "name": n} for n in spec["rigid_marks"]]
            + [{"kind": "joint", "name": n} for n in spec["joint_marks"]]}
    return body, v


def _flat_drawing(c) -> np.ndarray:
    """The front sketch's marks replaced by :func:`flat_marks`; returns the true viewpoint."""
    p = c.get("/api/project").json()["character"]
    R = np.array(p["rest"])[[p["joints"].index(n) for n in FLAT]]
    body, v = flat_marks(R, c.get("/api/sketch/front").json()["sketch"]["spec"])
    r = c.post("/api/sketch/front/marks", json=body)
    assert r.status_code == 200, r.text
    return v


def test_a_mirror_view_is_picked_by_index_and_kept_as_the_view_hint(client):
    truth = _flat_drawing(client)
    st = client.post("/api/sketch/front/camera/recover", json={}).json()["sketch"]
    alts = st["camera"]["alternatives"]
    assert alts, st["camera"]["report"]["warnings"]
    chosen = st["camera"]["report"]["viewpoint"]
    views = [chosen, *(a["viewpoint"] for a in alts)]
    assert min(_angle(v, truth) for v in views) < 4.0   # the truth is among them
    # each alternative's joints are the rest joints through that camera: drawn side by side
    J = len(client.get("/api/project").json()["character"]["joints"])
    assert all(len(a["joints_px"]) == J for a in alts)
    pick = min(range(len(views)), key=lambda i: _angle(views[i], truth))
    if pick == 0:   # the recovery chose the truth: pick its mirror, then come back
        pick = 1
    r = client.post("/api/sketch/front/camera/alternative", json={"index": pick - 1})
    assert r.status_code == 200, r.text
    st2 = r.json()["sketch"]
    want = views[pick]
    assert _angle(st2["camera"]["report"]["viewpoint"], want) < 2.0
    assert _angle(_disk(client, "front")["view"], want) < 1e-6   # saved as the view hint
    assert st2["view"] == pytest.approx(list(np.asarray(want) / np.linalg.norm(want)))
    # a fresh load of the project recovers the same view (it is the project's, not the page's)
    _, rep = load_project(client.folder).camera("front")
    assert _angle(rep.info["viewpoint"], want) < 2.0
    assert client.post("/api/undo", json={}).status_code == 200
    assert _disk(client, "front").get("view") is None


def test_picking_a_mirror_view_is_refused_without_one(client):
    before = (client.folder / "project.json").read_bytes()
    st = client.get("/api/sketch/front").json()["sketch"]
    assert st["camera"]["alternatives"] == []
    r = client.post("/api/sketch/front/camera/alternative", json={"index": 0})
    assert r.status_code == 400 and "no mirror views" in r.json()["error"]
    _flat_drawing(client)
    client.post("/api/sketch/front/camera/recover", json={})
    for body, words in [({"index": 9}, "choose an index"), ({"index": -1}, "whole number"),
                        ({"index": "0"}, "whole number"), ({}, "missing")]:
        mid = (client.folder / "project.json").read_bytes()
        r = client.post("/api/sketch/front/camera/alternative", json=body)
        assert r.status_code == 400 and words in r.json()["error"], r.text
        assert (client.folder / "project.json").read_bytes() == mid
    assert before != mid


def test_the_stretch_switch_is_saved_and_changes_the_fit(client):
    # the example's back sketch is drawn in other proportions; stretch is on by default there
    st = client.get("/api/sketch/back").json()["sketch"]
    assert st["stretch"]["setting"] is None and st["stretch"]["on"] is True
    scales = st["stretch"]["bone_scales"]
    assert scales and any(abs(np.log(s)) > 0.05 for s in scales.values())
    rms_on = st["pose"]["report"]["rms_px"]
    r = client.post("/api/sketch/back/options", json={"stretch": False})
    assert r.status_code == 200, r.text
    off = r.json()["sketch"]
    assert off["stretch"] == {"setting": False, "on": False, "bone_scales": {}}
    assert _disk(client, "back")["stretch"] is False
    assert off["pose"]["report"]["rms_px"] > rms_on   # the proportions no longer explained
    r = client.post("/api/sketch/back/options", json={"stretch": None})   # back to auto
    assert r.status_code == 200 and "stretch" not in _disk(client, "back")
    assert r.json()["sketch"]["stretch"]["bone_scales"] == pytest.approx(scales)
    bad = client.post("/api/sketch/back/options", json={"stretch": "yes"})
    assert bad.status_code == 400 and "true or false" in bad.json()["error"]


def test_the_view_hint_is_saved_and_read_back(client):
    assert client.post("/api/sketch/front/view", json={"view": "left"}).status_code == 200
    assert _disk(client, "front")["view"] == "left"
    again = Session(client.folder)   # a new server over the same folder
    assert again.view_of(again.sketch_spec("front")) == "left"
    assert client.get("/api/sketch/front").json()["sketch"]["view"] == "left"
    r = client.post("/api/sketch/front/options", json={"view": [0.0, 0.0, 0.0]})
    assert r.status_code == 400 and "all 0" in r.json()["error"]


def test_joints_are_added_and_moved(client):
    p = client.get("/api/project").json()["character"]
    elbow = np.array(p["rest"][p["joints"].index("L_Elbow")])
    r = client.post("/api/skeleton", json={"op": "add", "name": "L_Pad", "parent": "L_Elbow",
                                           "position": (elbow + [0, 0.05, 0]).tolist()})
    assert r.status_code == 200, r.text
    ch = r.json()["project"]["character"]
    i = ch["joints"].index("L_Pad")
    assert ch["parents"][i] == ch["joints"].index("L_Elbow")
    assert ch["rest"][i] == pytest.approx((elbow + [0, 0.05, 0]).tolist(), abs=1e-9)
    r = client.post("/api/skeleton", json={"op": "move", "joint": "L_Pad",
                                           "position": (elbow + [0, 0.08, 0.01]).tolist()})
    assert r.status_code == 200, r.text
    ch = r.json()["project"]["character"]
    assert ch["rest"][ch["joints"].index("L_Pad")] == pytest.approx(
        (elbow + [0, 0.08, 0.01]).tolist(), abs=1e-9)
    assert load_project(client.folder).character().skeleton.names[i] == "L_Pad"
    bad = client.post("/api/skeleton", json={"op": "move", "joint": "L_Pad",
                                             "position": [0, 1]})
    assert bad.status_code == 400 and "3 finite numbers" in bad.json()["error"]
    assert client.post("/api/undo", json={}).status_code == 200
    assert client.post("/api/undo", json={}).status_code == 200
    assert "L_Pad" not in client.get("/api/project").json()["character"]["joints"]


def test_a_lattice_vertex_is_moved(client):
    _, ch = unpack(client.get("/api/character").content)
    lat = ch["lattice"].astype(float)
    k = int(np.argmax(lat[:, 1]))   # a top vertex
    goal = lat[k] + [0.0, 0.03, 0.0]
    r = client.post("/api/lattice/move", json={"indices": [k], "positions": [goal.tolist()]})
    assert r.status_code == 200, r.text
    _, ch2 = unpack(client.get("/api/character").content)
    assert ch2["lattice"][k] == pytest.approx(goal, abs=1e-5)
    others = np.delete(np.arange(len(lat)), k)
    moved = np.linalg.norm(ch2["lattice"][others] - lat[others], axis=1) > 1e-6
    # only copies of the same node (the same place) move with it
    assert np.all(np.linalg.norm(lat[others][moved] - lat[k], axis=1) < 1e-6)
    assert r.json()["project"]["lattice"]["file"]   # a hand-edited lattice file
    bad = client.post("/api/lattice/move", json={"indices": [k], "positions": [[0, 0]]})
    assert bad.status_code == 400


def test_the_timeline_lists_its_keys_and_gives_frames(client):
    tl = client.get("/api/timeline?wait=1").json()
    # the shot's own camera path (timeline.camera_path), else the project's
    keys = (tl["timeline"] or {}).get("camera_path", tl["camera_path"])["keys"]
    assert tl["start"] == pytest.approx(keys[0]["time"]) and tl["end"] == pytest.approx(
        keys[-1]["time"])
    assert tl["segments"][0]["start"] == pytest.approx(tl["start"])   # the default: one
    assert tl["segments"][-1]["end"] == pytest.approx(tl["end"])       # view-dependent segment
    mid = 0.5 * (tl["start"] + tl["end"])
    r = client.get(f"/api/timeline/frame?t={mid}")
    assert r.status_code == 200
    meta, arrays = unpack(r.content)
    assert meta["time"] == pytest.approx(mid)
    V = client.get("/api/project").json()["character"]["vertices"]
    assert arrays["vertices"].shape == (V, 3)
    # the frame's clip matrix draws what its P projects (the page draws through it)
    P, clip = np.asarray(arrays["P"], float), np.asarray(meta["clip"], float)
    X = arrays["vertices"][:50].astype(float)
    h = np.c_[X, np.ones(len(X))]
    px = (h @ P.T)[:, :2] / (h @ P.T)[:, 2:]
    c = h @ clip.T
    w, hgt = meta["image_size"]
    ndc = c[:, :2] / c[:, 3:]
    assert np.allclose((ndc[:, 0] + 1) / 2 * w, px[:, 0], atol=1e-2)
    assert np.allclose((ndc[:, 1] + 1) / 2 * hgt, px[:, 1], atol=1e-2)
    assert client.get("/api/timeline/frame?t=abc").status_code == 400
    # an IK segment saved through the API is in the timeline's segments
    body = {"timeline": {"segments": [
        {"kind": "view_dependent", "start": tl["start"], "end": mid},
        {"kind": "ik", "start": mid, "end": tl["end"],
         "keys": [{"time": mid, "sketch": "front"}, {"time": tl["end"], "rest": True}]}]}}
    r = client.post("/api/timeline?wait=1", json=body)
    assert r.status_code == 200, r.text
    assert [s["start"] for s in r.json()["segments"]] == pytest.approx([tl["start"], mid])
    bad = client.post("/api/timeline", json={"timeline": {"segments": [{"kind": "walk"}]}})
    assert bad.status_code == 400 and "view_dependent" in bad.json()["error"]


def test_a_render_runs_in_the_background_with_its_progress(client):
    assert client.get("/api/render").json() == {"state": "idle"}
    r = client.post("/api/render", json={"formats": ["gif"], "fps": 2, "size": [64, 64]})
    assert r.status_code == 200, r.text
    seen, deadline = [], time.monotonic() + 600
    while time.monotonic() < deadline:
        st = client.get("/api/render").json()
        seen.append((st["state"], st.get("done"), st.get("frames")))
        if st["state"] in ("done", "failed"):
            break
        time.sleep(0.2)
    assert st["state"] == "done", st
    tl = client.get("/api/timeline?wait=1").json()
    # the example's shot ends elsewhere than it starts (not a loop): its last frame is drawn
    assert st["frames"] == round((tl["end"] - tl["start"]) * 2) + 1
    assert st["done"] == st["frames"]
    rendering = [(d, n) for s, d, n in seen if s == "rendering"]
    assert all(n == st["frames"] for _, n in rendering)   # the bar's length known up front
    done = [d for d, _ in rendering]
    assert done == sorted(done)   # the progress only grows
    f = client.get("/api/render/file/animation.gif")
    assert f.status_code == 200 and f.content[:6] in (b"GIF87a", b"GIF89a")
    assert client.post("/api/render", json={"formats": ["avi"]}).status_code == 400
    assert client.get("/api/render/file/secrets.txt").status_code == 404
