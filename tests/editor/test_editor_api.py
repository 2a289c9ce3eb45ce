"""The editor's API against a real project folder: an edit made through the API is in
project.json and is what the stage engine then uses; undo restores project.json byte for
byte; the guard refuses a foreign Host, a missing or wrong token, a non-JSON POST and an
oversized body — with a 4xx and a message, nothing saved."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vdanim.editor.binary import unpack
from vdanim.project import load_project

TOKEN = "t" * 40   # conftest's


def _put(kind: str, name: str, xy) -> dict:
    return {"put": [{"kind": kind, "name": name, "xy": list(xy)}]}


def _project_bytes(c) -> bytes:
    return (c.folder / "project.json").read_bytes()


def _px(P, X) -> np.ndarray:
    h = np.asarray(P) @ np.append(X, 1.0)
    return h[:2] / h[2]


def _effector(sk) -> str:
    """An effector of Algorithm 1 on the sketch (the end of a chain, the root of none)."""
    roots = {c[0] for c in sk["chains"]}
    return next(c[-1] for c in sk["chains"] if c[-1] not in roots)


def test_page_state_matches_the_project(client):
    p = client.get("/api/project").json()
    on_disk = json.loads(_project_bytes(client))
    assert [s["name"] for s in p["sketches"]] == [s["name"] for s in on_disk["sketches"]]
    assert len(p["character"]["joints"]) == len(p["character"]["parents"])
    sk = client.get("/api/sketch/front").json()["sketch"]
    assert sk["spec"]["rigid_marks"] == on_disk["sketches"][0]["rigid_marks"]
    # every tick's residual is the distance from the mark to the model's point
    for t in sk["ticks"]:
        assert t["residual_px"] == pytest.approx(np.hypot(*np.subtract(t["mark"], t["model"])))


def test_moving_a_joint_mark_is_saved_and_posed_by_the_stage_engine(client):
    before = client.get("/api/sketch/front").json()["sketch"]
    names = client.get("/api/project").json()["character"]["joints"]
    joint = _effector(before)   # it can reach its mark
    j = names.index(joint)
    old = np.array(before["spec"]["joint_marks"][joint])
    new = old + [25.0, -15.0]
    r = client.post("/api/sketch/front/marks",
                    json={"put": [{"kind": "joint", "name": joint, "xy": new.tolist()}]})
    assert r.status_code == 200, r.text
    after = r.json()["sketch"]
    # saved: project.json on disk has the new mark
    disk = json.loads(_project_bytes(client))
    assert disk["sketches"][0]["joint_marks"][joint] == pytest.approx(new.tolist())
    # used: the pose the page is sent puts the joint near its new mark (Algorithm 1 fitted it)
    moved = np.array(after["joints_px"][j])
    assert np.linalg.norm(moved - new) < np.linalg.norm(np.array(before["joints_px"][j]) - new)
    assert np.linalg.norm(moved - new) < 1.0
    # and it is the stage engine's pose: a fresh load of the folder poses the same
    fresh = load_project(client.folder)
    pose, report = fresh.pose("front")
    cam = fresh.final_camera("front")
    X = fresh.character().skeleton.joint_positions(pose)[j]
    assert _px(cam.P, X) == pytest.approx(moved, abs=1e-3)
    assert joint in report.residuals


def test_a_new_rigid_mark_changes_the_recovered_camera(client):
    sk = client.get("/api/sketch/front").json()["sketch"]
    P0 = np.array(sk["camera"]["P"])
    name = next(iter(sk["spec"]["rigid_marks"]))
    xy = (np.array(sk["spec"]["rigid_marks"][name]) + [60.0, 0.0]).tolist()
    r = client.post("/api/sketch/front/marks", json=_put("rigid", name, xy))
    assert r.status_code == 200
    rep = r.json()["sketch"]["camera"]["report"]
    assert rep["residuals_px"][name] > sk["camera"]["report"]["residuals_px"][name]
    assert not np.allclose(np.array(r.json()["sketch"]["camera"]["P"]), P0)
    fresh_cam, _ = load_project(client.folder).camera("front")
    assert np.allclose(fresh_cam.P, r.json()["sketch"]["camera"]["P"], atol=1e-6)


def test_drag_previews_without_saving(client):
    before = _project_bytes(client)
    sk = client.get("/api/sketch/front").json()["sketch"]
    joint = _effector(sk)
    xy = (np.array(sk["spec"]["joint_marks"][joint]) + [10.0, 10.0]).tolist()
    r = client.post("/api/sketch/front/drag", json={"kind": "joint", "name": joint, "xy": xy})
    assert r.status_code == 200, r.text
    meta, arrays = unpack(r.content)
    assert arrays["lattice"].dtype == np.float32 and arrays["lattice"].shape[1] == 3
    assert len(meta["joints_px"]) == arrays["joints"].shape[0]
    j = client.get("/api/project").json()["character"]["joints"].index(joint)
    assert np.linalg.norm(np.subtract(meta["joints_px"][j], xy)) < 1.0   # the pose followed
    assert _project_bytes(client) == before


def test_undo_restores_project_json_byte_for_byte_and_redo_reapplies(client):
    original = _project_bytes(client)
    sk = client.get("/api/sketch/front").json()["sketch"]
    name = next(iter(sk["spec"]["rigid_marks"]))
    xy = (np.array(sk["spec"]["rigid_marks"][name]) + [7.0, 3.0]).tolist()
    r = client.post("/api/sketch/front/marks", json=_put("rigid", name, xy))
    assert r.status_code == 200
    assert client.post("/api/sketch/front/view", json={"view": "left"}).status_code == 200
    r = client.post("/api/sketch/front/pose/joint",
                    json={"joint": "L_Elbow", "target": [0.5, 1.2, 0.3], "commit": True})
    assert r.status_code == 200, r.text
    edited = _project_bytes(client)
    assert edited != original
    for _ in range(3):
        r = client.post("/api/undo", json={})
        if r.status_code != 200:
            break
    assert _project_bytes(client) == original
    assert client.post("/api/undo", json={}).status_code in (400, 409)   # nothing left
    while client.get("/api/project").json()["history"]["redo"]:
        assert client.post("/api/redo", json={}).status_code == 200
    assert _project_bytes(client) == edited


@pytest.mark.parametrize("headers, status", [
    ({"host": "evil.example:8765"}, 403),            # DNS rebinding
    ({"host": "127.0.0.1.evil.example:8765"}, 403),
    ({"x-vdanim-token": ""}, 401),
    ({"x-vdanim-token": "wrong-" + TOKEN}, 401),
])
def test_guard_refuses_foreign_host_and_bad_token(client, headers, status):
    before = _project_bytes(client)
    r = client.post("/api/sketch/front/marks", headers=headers,
                    json=_put("rigid", "Pelvis", [1, 2]))
    assert r.status_code == status
    assert "refused" in r.json()["error"]
    assert _project_bytes(client) == before


def test_guard_token_url_gives_a_cookie_that_then_works(client):
    bare = {"x-vdanim-token": ""}
    assert client.get("/api/project", headers=bare).status_code == 401
    r = client.get(f"/?token={TOKEN}", headers=bare, follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/"
    assert "HttpOnly" in r.headers["set-cookie"] and "SameSite=Strict" in r.headers["set-cookie"]
    assert client.get("/api/project", headers=bare).status_code == 200   # the cookie now
    assert client.get("/?token=nope", headers=bare, follow_redirects=False).status_code == 403


def test_guard_refuses_a_form_post_and_an_oversized_body(client):
    before = _project_bytes(client)
    r = client.post("/api/undo", content=b"a=1",
                    headers={"content-type": "application/x-www-form-urlencoded"})
    assert r.status_code == 415
    big = json.dumps({"filename": "m.json", "content": "x" * (17 << 20)})
    r = client.post("/api/sketch/front/import", content=big,
                    headers={"content-type": "application/json"})
    assert r.status_code == 413 and "larger" in r.json()["error"]
    assert _project_bytes(client) == before


@pytest.mark.parametrize("path, body, status, words", [
    ("/api/sketch/front/marks", b"{not json", 400, "malformed JSON"),
    ("/api/sketch/front/marks", _put("joint", "Tail", [1, 2]), 404, "no joint named 'Tail'"),
    ("/api/sketch/front/marks", _put("joint", "Pelvis", [1, "2"]), 400,
     "list of 2 finite numbers"),
    ("/api/sketch/front/marks", {"put": [], "colour": 1}, 400, "unknown field"),
    ("/api/sketch/nope/marks", _put("rigid", "Pelvis", [1, 2]), 404, "no sketch named"),
    ("/api/sketch/front/view", {"view": "sideways"}, 400, "choose one of"),
    ("/api/sketch/front/camera/adjust", {"yaw": 400}, 400, "must be in"),
])
def test_bad_requests_are_4xx_with_a_message_and_save_nothing(client, path, body, status, words):
    before = _project_bytes(client)
    if isinstance(body, bytes):
        r = client.post(path, content=body, headers={"content-type": "application/json"})
    else:
        r = client.post(path, json=body)
    assert r.status_code == status, r.text
    assert words in r.json()["error"]
    assert _project_bytes(client) == before
    assert client.get("/api/project").json()["history"]["undo"] == 0


def test_hand_correction_orbits_the_view_and_is_kept_until_reset(client):
    sk = client.get("/api/sketch/front").json()["sketch"]
    v0 = np.array(sk["camera"]["report"]["viewpoint"])
    r = client.post("/api/sketch/front/camera/adjust", json={"yaw": 30})   # a preview
    assert r.status_code == 200
    v1 = np.array(r.json()["viewpoint"])
    assert np.degrees(np.arccos(np.clip(v0 @ v1 / np.linalg.norm(v0) / np.linalg.norm(v1),
                                        -1, 1))) == pytest.approx(30, abs=0.5)
    assert _sketch_of_disk(client, "front").get("camera") is None   # not saved
    r = client.post("/api/sketch/front/camera/adjust", json={"yaw": 30, "commit": True})
    assert r.status_code == 200
    kept = r.json()["sketch"]
    assert kept["camera"]["hand_set"] is True
    saved = _sketch_of_disk(client, "front")["camera"]
    assert np.allclose(np.array(saved["P"]) / saved["P"][2][3],
                       np.array(kept["camera"]["P"]) / kept["camera"]["P"][2][3], atol=1e-9)
    # the root keeps its pixel while the view turns about it
    root = client.get("/api/project").json()["character"]["parents"].index(-1)
    assert np.allclose(kept["joints_px"][root], sk["joints_px"][root], atol=0.5)
    assert client.post("/api/sketch/front/camera/reset", json={}).status_code == 200
    assert _sketch_of_disk(client, "front").get("camera") is None


def test_dragging_a_mesh_point_deforms_the_mesh_toward_it(client):
    sk = client.get("/api/sketch/front").json()["sketch"]
    P = np.array(sk["camera"]["P"])
    _, char = unpack(client.get("/api/character").content)
    _, mesh = unpack(client.get("/api/sketch/front/mesh").content)
    faces = char["faces"]
    face = 47   # on the chest (the example's 'chest' surface point)
    bary = [1 / 3, 1 / 3, 1 / 3]

    def point_px(arrays) -> np.ndarray:
        corners, w = char["corners"].astype(int), char["bary"].astype(float)
        lat = arrays["lattice"].astype(float)
        V = np.einsum("vk,vkd->vd", w, lat[corners])
        if "offsets" in arrays:
            s = arrays.get("weights", np.ones(len(V)))
            V = V + s[:, None] * np.einsum("vk,vkd->vd", w, arrays["offsets"][corners])
        return _px(P, np.asarray(bary) @ V[faces[face]])

    start = point_px(mesh)
    goal = start + [12.0, -8.0]
    body = {"anchor": {"face": face, "barycentric": bary}, "radius": 0.0, "xy": goal.tolist()}
    r = client.post("/api/sketch/front/deform", json=body)   # live preview
    assert r.status_code == 200, r.text
    _, preview = unpack(r.content)
    assert np.linalg.norm(point_px(preview) - goal) < 0.25 * np.linalg.norm(start - goal)
    r = client.post("/api/sketch/front/deform", json={**body, "commit": True})
    assert r.status_code == 200
    assert r.json()["sketch"]["deformation"]["present"]
    marks = _sketch_of_disk(client, "front")["point_marks"]
    assert any(m["xy"] == pytest.approx(goal.tolist()) for m in marks)


def _sketch_of_disk(c, name: str) -> dict:
    return next(s for s in json.loads(_project_bytes(c))["sketches"] if s["name"] == name)


def test_the_character_carries_a_draw_order_for_one_sided_drawing(client):
    """/api/character's draw order: every face once (draw_index a permutation, each row its
    face's corners, turned or not), the one-sided rows first — closed parts, each facing
    outward (a positive signed volume) — the page's picks mapping back to ``faces``."""
    _, ch = unpack(client.get("/api/character").content)
    F, V = ch["faces"].astype(int), ch["vertices"].astype(float)
    D, idx = ch["draw_faces"].astype(int), ch["draw_index"].astype(int)
    n = int(ch["draw_closed"][0])
    assert sorted(idx.tolist()) == list(range(len(F))) and 0 < n <= len(F)
    for row, f in zip(D, F[idx], strict=True):   # its face, as given or turned (b and c swapped)
        assert list(row) in (list(f), [f[0], f[2], f[1]])
    a, b, c = V[D[:n, 0]], V[D[:n, 1]], V[D[:n, 2]]
    assert np.einsum("ij,ij->", a, np.cross(b, c)) > 0           # the closed part faces out
