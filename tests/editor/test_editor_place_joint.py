"""A new joint placed by a click in the 3D view (/api/skeleton add with a ray): a ray
through a joint of the mannequin puts the new joint inside the mesh (its winding number —
an independent test of inside — is ≥ 1) near that joint; a ray that misses the mesh puts it
on the plane through the parent facing the camera; bad rays are refused, nothing saved."""

from __future__ import annotations

import numpy as np
import pytest

from vdanim.project import load_project

#: measured: these rays through 8 joints, from the front, the side, above or obliquely
#: (each where the joint's own body part is the first the ray meets), land 0.0–0.6 cm from
#: the joint, and 3.5 cm for the neck seen obliquely (the midpoint of the part's chord
#: along the ray, which the joint need not be at); 4 cm is the bound
NEAR_M = 0.04

RAYS = [("L_Elbow", [0, 0, -1]), ("R_Knee", [0, 0, -1]), ("L_Wrist", [0, -1, 0]),
        ("Spine2", [0, 0, -1]), ("Pelvis", [-1, 0, 0]), ("Head", [-1, 0, 0]),
        ("L_Elbow", [-1, -0.5, -1]), ("R_Knee", [-1, -0.5, -1]), ("Neck", [-1, -0.5, -1]),
        ("L_Ankle", [-1, 0, 0])]


def winding_number(V: np.ndarray, F: np.ndarray, p: np.ndarray) -> float:
    """The mesh's generalized winding number at ``p``: the solid angle of its triangles
    seen from ``p`` over 4π (Van Oosterom & Strackee 1983): 1 inside a closed shell, 0
    outside (2 inside two overlapping shells)."""
    a, b, c = V[F[:, 0]] - p, V[F[:, 1]] - p, V[F[:, 2]] - p
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    num = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
           + np.einsum("ij,ij->i", c, a) * lb)
    return float(np.sum(2 * np.arctan2(num, den)) / (4 * np.pi))


def _character(client):
    return load_project(client.folder).character()


@pytest.mark.parametrize(("joint", "direction"), RAYS)
def test_a_click_through_a_joint_puts_the_new_joint_inside_the_mesh_near_it(
        client, joint, direction):
    ch = _character(client)
    j = ch.skeleton.index(joint)
    X = ch.skeleton.rest_positions[j]
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    ray = {"origin": (X - 3.0 * d).tolist(), "direction": d.tolist(), "facing": d.tolist()}
    r = client.post("/api/skeleton", json={"op": "add", "name": "Clicked", "parent": joint,
                                           "ray": ray})
    assert r.status_code == 200, r.text
    placed = r.json()["placed"]
    assert placed["on"] == "mesh" and "inside the mesh" in r.json()["done"]
    ch2 = _character(client)
    P = ch2.skeleton.rest_positions[ch2.skeleton.index("Clicked")]
    assert P == pytest.approx(placed["position"], abs=1e-9)
    assert ch2.skeleton.parents[ch2.skeleton.index("Clicked")] == ch2.skeleton.index(joint)
    # on the click's ray, inside the mesh, near the joint the ray went through
    off = P - X
    assert np.linalg.norm(off - (off @ d) * d) < 1e-9
    assert winding_number(ch.vertices, ch.faces, P) > 0.5
    assert np.linalg.norm(off) < NEAR_M
    assert 0.0 < placed["depth"] < 1.0


def test_a_click_beside_the_model_puts_the_joint_on_the_parents_plane(client):
    ch = _character(client)
    head = ch.skeleton.rest_positions[ch.skeleton.index("Head")]
    # from the front, 0.4 m above the head: the ray misses the mesh
    origin = head + [0.1, 0.4, 3.0]
    facing = np.array([0.0, -0.2, -1.0]) / np.linalg.norm([0.0, -0.2, -1.0])  # the view
    d = np.array([0.0, 0.0, -1.0])
    r = client.post("/api/skeleton", json={
        "op": "add", "name": "Halo", "parent": "Head",
        "ray": {"origin": origin.tolist(), "direction": d.tolist(), "facing": facing.tolist()}})
    assert r.status_code == 200, r.text
    assert r.json()["placed"]["on"] == "plane" and "missed the model" in r.json()["done"]
    ch2 = _character(client)
    P = ch2.skeleton.rest_positions[ch2.skeleton.index("Halo")]
    assert (P - head) @ facing == pytest.approx(0.0, abs=1e-9)      # on the parent's plane
    assert P[:2] == pytest.approx(origin[:2], abs=1e-9)               # on the ray
    assert winding_number(ch.vertices, ch.faces, P) < 0.5
    # typed entry is still there, for precision
    r = client.post("/api/skeleton", json={"op": "add", "name": "Typed", "parent": "Head",
                                           "position": (head + [0, 0.1, 0]).tolist()})
    assert r.status_code == 200 and "placed" not in r.json()
    assert _character(client).skeleton.rest_positions[-1] == pytest.approx(head + [0, 0.1, 0])


@pytest.mark.parametrize(("body", "message"), [
    ({"ray": {"origin": [0, 1, 3], "direction": [0, 0, 0]}}, "must not be all 0"),
    ({"ray": {"origin": [0, 1, 3]}}, "direction is missing"),
    ({"ray": {"origin": [0, 1], "direction": [0, 0, -1]}}, "3 finite numbers"),
    ({"ray": {"origin": [0, 1, 3], "direction": [0, 0, -1], "up": 1}}, "up"),
    ({"ray": {"origin": [0, 5, 3], "direction": [0, 0, 1]}}, "misses the model"),
    ({}, "one of the two"),
    ({"position": [0, 1, 0], "ray": {"origin": [0, 1, 3], "direction": [0, 0, -1]}},
     "one of the two"),
])
def test_bad_clicks_are_refused_and_nothing_is_saved(client, body, message):
    before = (client.folder / "project.json").read_bytes()
    r = client.post("/api/skeleton", json={"op": "add", "name": "Nope", "parent": "Head",
                                           **body})
    assert r.status_code == 400 and message in r.json()["error"], r.text
    assert (client.folder / "project.json").read_bytes() == before
