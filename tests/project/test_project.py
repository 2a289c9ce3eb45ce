"""The project folder: schema validation naming the field, atomic saves, marks files, the
stage cache keyed by its inputs, and the pipeline run through it."""

import dataclasses
import json
import os
import shutil

import numpy as np
import pytest

from _common import gltf_sample
from _scenes import CLOSE_LIMBS, CLOSE_RIGID, close_projective_scene
from project_helpers import (
    EYES,
    POINT_SHIFT,
    SIZE,
    marks_for,
    truth,
    write_marks,
    write_png,
)
from vdanim.io import load_character, save_character
from vdanim.pose import Pose
from vdanim.project import (
    SCHEMA_VERSION,
    MarksUpdate,
    ProjectError,
    create_project,
    load_project,
    read_marks_file,
)
from vdanim.project import schema as P
from vdanim.project.pipeline import spec_refines_camera


def _angle(u, v):
    return float(np.degrees(np.arccos(np.clip(np.dot(u, v), -1.0, 1.0))))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A four-sketch project with exact marks, built once."""
    root = tmp_path_factory.mktemp("proj") / "p"
    proj = create_project(root)
    img = write_png(root.parent / "blank.png")
    for name in EYES:
        proj.add_sketch(img, name)
        proj.set_marks(name, read_marks_file(write_marks(root.parent, name)))
    proj.save()
    proj = load_project(root)
    return proj, proj.build()


def _project_dict(tmp_path):
    proj = create_project(tmp_path / "p")
    proj.add_sketch(write_png(tmp_path / "s.png"), "front")
    proj.set_marks("front", MarksUpdate({"Pelvis": (1.0, 2.0)}, {"L_Wrist": (3.0, 4.0)},
                                        [(7, (5.0, 6.0))]))
    proj.save()
    return proj, json.loads(proj.file.read_text())


# -- schema ----------------------------------------------------------------------------------
def test_new_project_round_trips(tmp_path):
    proj, data = _project_dict(tmp_path)
    assert data["format"] == "vdanim-project" and data["schema"] == SCHEMA_VERSION
    assert (tmp_path / "p" / "sketches" / "front.png").is_file()
    again = load_project(tmp_path / "p")
    assert again.to_dict() == proj.to_dict()
    s = again.sketch("front")
    assert s.size == SIZE and s.image == "sketches/front.png"
    assert s.rigid_marks == {"Pelvis": (1.0, 2.0)} and s.point_marks == [(7, (5.0, 6.0))]


def _broken(tmp_path, edit):
    _, data = _project_dict(tmp_path)
    edit(data)
    (tmp_path / "p" / "project.json").write_text(json.dumps(data))
    with pytest.raises(ProjectError) as err:
        load_project(tmp_path / "p")
    return str(err.value)


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["sketches"][0].pop("size"), ["sketches[0].size is missing"]),
    (lambda d: d["sketches"][0].update(size="big"), ["sketches[0].size", "[width, height]"]),
    (lambda d: d.pop("character"), ["character is missing"]),
    (lambda d: d["character"].pop("source"), ["character.source is missing"]),
    (lambda d: d["sketches"][0]["rigid_marks"].update(Pelvis=[1]),
     ["sketches[0].rigid_marks['Pelvis']", "[x, y]"]),
    (lambda d: d["sketches"][0].update(camera_model="fisheye"),
     ["sketches[0].camera_model", "projective"]),
    (lambda d: d["sketches"][0].update(camera_model="orthographic"), ["sketches[0].scale"]),
    (lambda d: d["sketches"][0].update(refine_camera="yes"),
     ["sketches[0].refine_camera must be true or false"]),
    (lambda d: d["sketches"][0].update(refine_cam=True), ["did you mean 'refine_camera'"]),
    (lambda d: d["sketches"][0]["point_marks"][0].pop("xy"),
     ["sketches[0].point_marks[0].xy is missing"]),
    (lambda d: d.update(sketchs=[]), ["sketchs", "did you mean 'sketches'"]),
    (lambda d: d.update(format="something"), ["not a vdanim project"]),
    (lambda d: d["sketches"].append(dict(d["sketches"][0])), ["'front' is used twice"]),
    (lambda d: d.update(camera_path={"preset": "spiral"}), ["camera_path.preset", "orbit"]),
    (lambda d: d.update(camera_path={"preset": "orbit", "radius": -1}),
     ["camera_path.radius must be positive"]),
    (lambda d: d.update(render={"size": [640, 0]}), ["render.size"]),
    (lambda d: d.update(timeline={"segments": [{"kind": "ik", "start": 0, "end": 1,
                                                "keys": [{"time": 0, "sketch": "nope"}]}]}),
     ["timeline.segments[0].keys[0].sketch", "'nope'"]),
    (lambda d: d["character"].update(lattice={"resolution": "high"}),
     ["character.lattice.resolution"]),
    (lambda d: d["character"].update(lattice={"weights": "bones"}),
     ["character.lattice.weights", "'bones'", "auto, skin, cells"]),
    (lambda d: d["character"].update(lattice={"separate": True}),
     ["character.lattice.separate must be a string"]),
    (lambda d: d["character"].update(lattice={"refine_error": -0.1}),
     ["character.lattice.refine_error must be positive"]),
    (lambda d: d["character"].update(lattice={"max_cells": 0}),
     ["character.lattice.max_cells must be a whole number ≥ 1"]),
    (lambda d: d["character"].update(lattice={"max_cell": 10}),
     ["character.lattice.max_cell", "did you mean 'max_cells'"]),
])
def test_a_wrong_or_missing_field_is_reported_by_name(tmp_path, edit, words):
    msg = _broken(tmp_path, edit)
    assert msg.startswith(str(tmp_path / "p" / "project.json"))
    for w in words:
        assert w in msg


def test_every_lattice_option_of_build_lattice_is_a_project_option():
    import inspect

    from vdanim.lattice import build_lattice
    from vdanim.lattice.skin_fit import SEPARATE_MODES

    params = inspect.signature(build_lattice).parameters
    options = [k for k, p in params.items() if p.kind is p.KEYWORD_ONLY
               and k not in ("faces", "skin_joints", "skin_weights")]
    assert sorted(options) == sorted(P.LATTICE_OPTIONS)
    assert P.LATTICE_SEPARATE == ("auto", "none", *SEPARATE_MODES)


def test_lattice_options_reach_the_lattice_and_its_cache_key(tmp_path, monkeypatch):
    from vdanim import lattice
    from vdanim.io import lattice_npz
    from vdanim.lattice import build_lattice

    proj, data = _project_dict(tmp_path)
    default_key = proj.cache.lattice_key()
    settings = proj.lattice_settings()
    assert settings["version"] == lattice_npz.LATTICE_VERSION
    assert settings["options"]["refine_error"] == lattice.DEFAULT_REFINE_ERROR
    assert settings["options"]["weights"] == "auto"
    data["character"]["lattice"] = {"weights": "cells", "separate": "none",
                                    "refine_error": None, "max_cells": 5000}
    proj.file.write_text(json.dumps(data))
    p = load_project(proj.root)
    ch, lat = p.character(), p.rig().lattice
    ref = build_lattice(ch.vertices, ch.skeleton, faces=ch.faces, skin_joints=ch.skin_joints,
                        skin_weights=ch.skin_weights, weights="cells", separate="none")
    assert (lat.n_cells, lat.n_vertices) == (ref.n_cells, ref.n_vertices)
    np.testing.assert_array_equal(lat.weights, ref.weights)
    assert p.cache.lattice_key() != default_key
    # a new lattice format invalidates the cached lattice and everything after it
    fresh = load_project(proj.root)
    before = (fresh.cache.lattice_key(), fresh.cache.camera_key(fresh.sketch("front")))
    monkeypatch.setattr(lattice_npz, "LATTICE_VERSION", lattice_npz.LATTICE_VERSION + 1)
    bumped = load_project(proj.root)
    after = (bumped.cache.lattice_key(), bumped.cache.camera_key(bumped.sketch("front")))
    assert before[0] != after[0] and before[1] != after[1]


def test_a_newer_schema_says_so(tmp_path):
    msg = _broken(tmp_path, lambda d: d.update(schema=SCHEMA_VERSION + 1, vdanim="9.0"))
    assert f"schema {SCHEMA_VERSION + 1}" in msg and "upgrade vdanim" in msg and "9.0" in msg


def test_invalid_json_names_the_line(tmp_path):
    _project_dict(tmp_path)
    (tmp_path / "p" / "project.json").write_text('{\n  "format": "vdanim-project",\n  oops\n}')
    with pytest.raises(ProjectError, match="line 3"):
        load_project(tmp_path / "p")


def test_no_project_here(tmp_path):
    with pytest.raises(ProjectError, match="vdanim new"):
        load_project(tmp_path / "nothing")


# -- atomic saves ----------------------------------------------------------------------------
def test_an_interrupted_save_leaves_the_old_file(tmp_path, monkeypatch):
    proj, _ = _project_dict(tmp_path)
    before = proj.file.read_bytes()
    proj.set_marks("front", MarksUpdate({"Head": (9.0, 9.0)}))

    def crash(src, dst):
        raise OSError("disk unplugged")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError, match="unplugged"):
        proj.save()
    monkeypatch.undo()
    assert proj.file.read_bytes() == before
    assert sorted(p.name for p in proj.root.iterdir()) == ["project.json", "sketches"]
    assert "Head" not in load_project(proj.root).sketch("front").rigid_marks


def test_a_serializer_failure_leaves_the_old_file(tmp_path):
    proj, _ = _project_dict(tmp_path)
    before = proj.file.read_bytes()
    s = proj.sketch("front")
    s.rigid_marks["Head"] = (float("nan"), 1.0)   # not JSON: the save must fail before writing
    with pytest.raises(ValueError):
        proj.save()
    assert proj.file.read_bytes() == before


# -- sketches and marks ----------------------------------------------------------------------
def test_add_sketch_refuses_duplicates_and_other_formats(tmp_path):
    proj, _ = _project_dict(tmp_path)
    with pytest.raises(ProjectError, match="already has a sketch named 'front'"):
        proj.add_sketch(write_png(tmp_path / "front.png"))
    (tmp_path / "x.gif").write_bytes(b"GIF89a")
    with pytest.raises(ProjectError, match="PNG or JPEG"):
        proj.add_sketch(tmp_path / "x.gif")


def test_marks_json_and_csv(tmp_path):
    (tmp_path / "m.csv").write_text("kind,name,x,y\nrigid,Pelvis,1,2\njoint,L_Wrist,3.5,4\n"
                                    "point,17,5,6\npoint,nose,7,8\n")
    up = read_marks_file(tmp_path / "m.csv")
    assert up.rigid == {"Pelvis": (1.0, 2.0)} and up.joints == {"L_Wrist": (3.5, 4.0)}
    assert up.points == [(17, (5.0, 6.0)), ("nose", (7.0, 8.0))]
    (tmp_path / "bad.csv").write_text("rigid,Pelvis,1\n")
    with pytest.raises(ProjectError, match="line 1: expected 4 columns"):
        read_marks_file(tmp_path / "bad.csv")
    (tmp_path / "m.json").write_text(json.dumps({
        "rigid": {"Pelvis": [1, 2]}, "points": [{"point": {"face": 3, "barycentric":
                                                            [0.2, 0.3, 0.5]}, "xy": [4, 5]}],
        "chains": [["L_Shoulder", "L_Elbow", "L_Wrist"]], "camera_model": "affine"}))
    up = read_marks_file(tmp_path / "m.json")
    assert up.points == [((3, (0.2, 0.3, 0.5)), (4.0, 5.0))]
    assert up.chains == [["L_Shoulder", "L_Elbow", "L_Wrist"]] and up.camera_model == "affine"
    (tmp_path / "bad.json").write_text(json.dumps({"rigid": {"Pelvis": "here"}}))
    with pytest.raises(ProjectError, match=r"rigid\['Pelvis'\] must be a pixel"):
        read_marks_file(tmp_path / "bad.json")


def test_marks_merge_replace_and_rescale(tmp_path):
    proj, _ = _project_dict(tmp_path)
    proj.set_marks("front", MarksUpdate({"Head": (10.0, 20.0)}, image_size=(200, 150)))
    s = proj.sketch("front")
    assert s.rigid_marks == {"Pelvis": (1.0, 2.0), "Head": (20.0, 40.0)}  # 400x300 sketch
    assert s.joint_marks == {"L_Wrist": (3.0, 4.0)}
    proj.set_marks("front", MarksUpdate({"Neck": (1.0, 1.0)}), replace_all=True)
    s = proj.sketch("front")
    assert s.rigid_marks == {"Neck": (1.0, 1.0)} and not s.joint_marks and not s.point_marks


# -- the pipeline through the cache ----------------------------------------------------------
def test_build_recovers_the_synthetic_cameras_and_poses(built):
    proj, b = built
    ch = proj.character()
    root = ch.skeleton.rest_positions[0]
    assert list(b.models) == list(EYES)
    for name, m in b.models.items():
        cam, pose = truth(name)
        assert _angle(m.viewpoint, cam.viewpoint(root)) < 1e-4
        wrist = ch.marker_positions(["L_Wrist"], m.pose)
        np.testing.assert_allclose(m.camera.project(wrist),
                                   cam.project(ch.marker_positions(["L_Wrist"], pose)),
                                   atol=0.05)
    reps = {(r.sketch, r.stage): r for r in b.reports}
    assert reps["front", "camera"].rms_px < 1e-6 and reps["front", "camera"].info["marks"] == 10
    assert reps["front", "pose"].max_px < 0.05
    d = reps["front", "deformation"]
    assert d.max_px < 1e-2 and d.info["max_offset_m"] > 0
    # the deformation moved the marked vertex by the mark's offset, on the sketch
    m = b.models["front"]
    mesh = m.mesh(ch)
    posed = ch.posed_vertices(m.pose)
    moved = m.camera.project(mesh[[200]]) - m.camera.project(posed[[200]])
    np.testing.assert_allclose(moved[0], POINT_SHIFT, atol=0.05)
    assert b.sphere.n_keys == 4


def test_results_are_cached_and_rebuildable(built):
    proj, b = built
    again = load_project(proj.root).build()
    assert all(r.cached for r in again.reports)
    for name in EYES:
        np.testing.assert_array_equal(again.models[name].pose.rotations,
                                      b.models[name].pose.rotations)
        np.testing.assert_array_equal(again.models[name].camera.P, b.models[name].camera.P)
    # the cache is derived: delete it and the same results come back
    shutil.copytree(proj.root, proj.root.parent / "copy")
    other = load_project(proj.root.parent / "copy")
    other.clear_cache()
    fresh = other.build(["front"])
    assert not any(r.cached for r in fresh.reports)
    np.testing.assert_allclose(fresh.models["front"].camera.P, b.models["front"].camera.P,
                               rtol=1e-9, atol=1e-9)


def test_an_upstream_edit_invalidates_downstream_results(built, tmp_path):
    proj, _ = built
    shutil.copytree(proj.root, tmp_path / "p")
    p = load_project(tmp_path / "p")
    keys = (p.cache.camera_key(p.sketch("left")), p.cache.pose_key(p.sketch("left")),
            p.cache.deformation_key(p.sketch("left")))
    m = marks_for("left")
    p.set_marks("left", MarksUpdate({"Head": (m["rigid"]["Head"][0] + 2.0,
                                              m["rigid"]["Head"][1])}))
    s = p.sketch("left")
    new = (p.cache.camera_key(s), p.cache.pose_key(s), p.cache.deformation_key(s))
    assert all(a != b for a, b in zip(keys, new, strict=True))
    _, reps = p.model("left")
    assert not any(r.cached for r in reps)
    assert reps[0].residuals["Head"] > 0.1   # the moved mark now misses a little
    files = sorted(f.name.split("-")[0] for f in (tmp_path / "p" / "cache" / "left").iterdir())
    assert files == ["camera", "deformation", "pose"]   # stale results were removed
    # a point-mark edit leaves the camera and pose cached
    p.set_marks("left", MarksUpdate(points=[(200, (10.0, 10.0))]), replace_all=False)
    _, reps = p.model("left")
    assert [r.cached for r in reps] == [True, True, False]


def test_a_hand_corrected_camera_skips_recovery(built, tmp_path):
    proj, _ = built
    shutil.copytree(proj.root, tmp_path / "p")
    p = load_project(tmp_path / "p")
    cam, _ = truth("top")
    s = p.sketch("front")
    p.sketches[p.sketches.index(s)] = dataclasses.replace(s, camera=cam.to_dict())
    p.save()
    p = load_project(tmp_path / "p")
    got, rep = p.camera("front")
    np.testing.assert_array_equal(got.P, cam.P)
    assert rep.info["hand_corrected"] and rep.rms_px > 10   # front marks, top camera


def test_refine_camera_fits_camera_and_pose_together(tmp_path):
    """A close projective sketch (known camera and pose, noisy marks): with refine_camera
    the pose stage refines camera and pose together, every mark lands within the noise, the
    refined camera is the model's, and the result is cached."""
    from vdanim.camera import Camera

    proj = create_project(tmp_path / "p")
    sk = proj.character().skeleton
    scene = close_projective_scene(sk, seed=3)
    sigma, names, x, rigid, limbs = scene.sigma, scene.names, scene.x, CLOSE_RIGID, CLOSE_LIMBS
    cam, pose = scene.camera, scene.truth
    marks = {n: (float(a), float(b)) for n, (a, b) in zip(names, x, strict=True)}
    img = write_png(tmp_path / "close.png", (800, 800))
    for name, refine in (("plain", False), ("joint", True)):
        proj.add_sketch(img, name, refine_camera=refine, camera_model="projective")
        proj.set_marks(name, MarksUpdate({n: marks[n] for n in rigid},
                                         {n: marks[n] for n in limbs}))
    proj.save()
    assert "refine_camera" not in json.loads(proj.file.read_text())["sketches"][0]
    proj = load_project(tmp_path / "p")
    assert [s.refine_camera for s in proj.sketches] == [False, True]
    # one build per sketch: the two share a viewpoint, which a view sphere refuses
    plain, plain_reports = proj.model("plain")
    built = proj.build(["joint"])

    def per_mark(m):
        got = m.camera.project(sk.joint_positions(m.pose)[sk.indices(names)])
        return np.linalg.norm(got - x, axis=1)

    def rms(e):
        return float(np.sqrt(np.mean(np.square(e))))

    joint = built.models["joint"]
    before, after = per_mark(plain), per_mark(joint)
    # both within the noise (the plain pipeline's chains stop at the rigid marks, so the
    # torso stays on them), and refining camera and pose together is never worse
    assert rms(after) <= 2 * sigma and rms(before) <= 2 * sigma
    assert rms(after) <= rms(before) + 1e-9
    # the pose stage reports every mark through the refined camera, and the refined camera's
    # rms; the camera stage keeps the rigid-marks camera
    reps = {(r.sketch, r.stage): r for r in built.reports + plain_reports}
    rep = reps[("joint", "pose")]
    assert set(rep.residuals) == set(names)
    np.testing.assert_allclose([rep.residuals[n] for n in names], after, atol=1e-6)
    rc = rep.info["refined_camera"]
    assert rc["rms_px"] <= 2 * sigma and rc["marks"] == len(names)
    np.testing.assert_allclose(Camera.from_dict(rc["camera"]).P, joint.camera.P)
    cam0, _ = proj.camera("joint")
    assert not np.array_equal(cam0.P, joint.camera.P)
    np.testing.assert_allclose(proj.final_camera("joint").P, joint.camera.P)
    np.testing.assert_allclose(joint.viewpoint, joint.camera.viewpoint(joint.pose.root))
    assert "refined_camera" not in reps[("plain", "pose")].info
    np.testing.assert_array_equal(proj.final_camera("plain").P, plain.camera.P)
    # cached: a second build reuses every stage and gives the same camera and pose
    again = load_project(tmp_path / "p").build(["joint"])
    assert all(r.cached for r in again.reports)
    np.testing.assert_array_equal(again.models["joint"].camera.P, joint.camera.P)
    np.testing.assert_array_equal(again.models["joint"].pose.rotations, joint.pose.rotations)
    # the flag is in the pose key (and so the deformation's), not the camera's
    s = proj.sketch("joint")
    off = dataclasses.replace(s, refine_camera=False)
    assert proj.cache.pose_key(off) != proj.cache.pose_key(s)
    assert proj.cache.deformation_key(off) != proj.cache.deformation_key(s)
    assert proj.cache.camera_key(off) == proj.cache.camera_key(s)
    plain_spec = proj.sketch("plain")
    key = proj.cache.pose_key
    assert key(dataclasses.replace(off, name="plain")) == key(plain_spec)
    # a hand-corrected camera (or pose) turns the joint fit off
    hand = dataclasses.replace(s, camera=cam.to_dict())
    assert not spec_refines_camera(hand)
    assert not spec_refines_camera(dataclasses.replace(s, pose=pose.to_dict()))
    assert key(hand) == key(dataclasses.replace(hand, refine_camera=False))
    proj.sketches[proj.sketches.index(s)] = hand
    _, rep = proj.pose("joint")
    assert "refined_camera" not in rep.info and set(rep.residuals) == set(limbs)
    np.testing.assert_array_equal(proj.final_camera("joint").P, cam.P)


def test_marks_naming_unknown_joints_are_refused(built, tmp_path):
    proj, _ = built
    shutil.copytree(proj.root, tmp_path / "p")
    p = load_project(tmp_path / "p")
    # refused when set (issue 11: not only at build), the project unchanged
    before = p.sketch("front")
    with pytest.raises(ProjectError, match="did you mean 'Pelvis'"):
        p.set_marks("front", MarksUpdate({"Pelvs": (1.0, 1.0)}))
    assert p.sketch("front") is before
    # a project.json edited by hand is still checked when the stage runs
    p.sketches[0] = dataclasses.replace(before, rigid_marks={**before.rigid_marks,
                                                             "Pelvs": (1.0, 1.0)})
    with pytest.raises(ProjectError, match="did you mean 'Pelvis'"):
        p.camera("front")


def test_timeline_and_camera_path_from_the_project(built, tmp_path):
    proj, b = built
    shutil.copytree(proj.root, tmp_path / "p")
    p = load_project(tmp_path / "p")
    p.camera_path_spec = {"preset": "orbit", "radius": 3.0, "duration": 2.0, "elevation_deg": 10}
    p.timeline_spec = {"segments": [
        {"kind": "ik", "start": 0.0, "end": 1.0,
         "keys": [{"time": 0.0, "rest": True}, {"time": 1.0, "sketch": "front"}]},
        {"kind": "view_dependent", "start": 1.0, "end": 2.0}]}
    p.save()
    p = load_project(tmp_path / "p")
    path = p.camera_path(image_size=(64, 64))
    root = p.character().skeleton.rest_positions[0]
    np.testing.assert_allclose(path.state(0.5).target, root)
    assert path.end == 2.0
    tl = p.timeline(p.build(), path)
    f0, f1 = tl.frame(0.0), tl.frame(1.5)
    assert (f0.kind, f1.kind) == ("ik", "view_dependent")
    np.testing.assert_allclose(f0.vertices, p.character().posed_vertices(
        Pose.rest(p.character().skeleton)), atol=1e-9)
    keyed = p.camera_path()
    assert keyed.start == 0.0
    p.camera_path_spec = {"keys": [{"time": 0, "eye": [0, 1, 4], "fov_deg": 30},
                              {"time": 2, "eye": [4, 1, 0], "fov_deg": 30}]}
    kp = p.camera_path()
    np.testing.assert_allclose(kp.state(0).eye, [0, 1, 4])


def test_create_copies_a_character_asset(tmp_path):
    from project_helpers import mannequin

    asset = save_character(mannequin(), tmp_path / "hero.npz")
    proj = create_project(tmp_path / "p", asset)
    assert proj.character_spec.source == "character/hero.npz"
    assert (tmp_path / "p" / "character" / "hero.npz").is_file()
    ch = load_project(tmp_path / "p").character()
    assert ch.n_vertices == mannequin().n_vertices
    with pytest.raises(ProjectError, match="already exists"):
        create_project(tmp_path / "p")
    with pytest.raises(ProjectError, match="no such character file"):
        create_project(tmp_path / "q", tmp_path / "missing.glb")


def test_surface_points_from_the_project_are_marks(tmp_path):
    proj, data = _project_dict(tmp_path)
    data["character"]["surface_points"] = {"nose": {"face": 10, "barycentric": [0.2, 0.3,
                                                                                 0.5]}}
    proj.file.write_text(json.dumps(data))
    ch = load_project(proj.root).character()
    assert "nose" in ch.surface_points.names
    tri = ch.vertices[ch.faces[10]]
    np.testing.assert_allclose(ch.marker_positions(["nose"])[0], [0.2, 0.3, 0.5] @ tri)


def test_rigid_marks_are_required_for_the_camera(tmp_path):
    proj, _ = _project_dict(tmp_path)
    proj.set_marks("front", MarksUpdate(), replace_all=True)
    with pytest.raises(ProjectError, match="no rigid marks"):
        proj.camera("front")



def test_a_duration_does_not_silently_retime_a_keyframed_path(built, tmp_path):
    proj, _ = built
    shutil.copytree(proj.root, tmp_path / "p")
    p = load_project(tmp_path / "p")
    p.camera_path_spec = {"keys": [{"time": 0, "eye": [0, 1, 4], "fov_deg": 30},
                              {"time": 2, "eye": [4, 1, 0], "fov_deg": 30}]}
    with pytest.raises(ProjectError, match="keyframed"):
        p.camera_path(duration=5.0)
    assert p.camera_path("orbit", duration=5.0).end == 5.0


def test_a_gltf_brings_its_buffer_files_and_nothing_outside(tmp_path):
    """`new` copies the buffers a .gltf references (inside its folder) with it; an asset that
    references a file outside its folder is refused before anything is created (the rules
    themselves: tests/io/test_gltf_references.py)."""
    import base64

    sample = gltf_sample("RiggedSimple.gltf").parent
    doc = json.loads((sample / "RiggedSimple.gltf").read_text())
    data = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    asset = tmp_path / "asset"
    (asset / "bin").mkdir(parents=True)
    (asset / "bin" / "hero data.bin").write_bytes(data)
    doc["buffers"][0]["uri"] = "bin/hero%20data.bin"
    (asset / "hero.gltf").write_text(json.dumps(doc))
    proj = create_project(tmp_path / "p", str(asset / "hero.gltf"))
    assert (proj.root / "character" / "bin" / "hero data.bin").read_bytes() == data
    assert proj.character().n_vertices == load_character(asset / "hero.gltf").n_vertices
    doc["buffers"][0]["uri"] = "../outside.bin"
    (asset / "bad.gltf").write_text(json.dumps(doc))
    with pytest.raises(ProjectError, match=r"\.\.' part"):
        create_project(tmp_path / "q", str(asset / "bad.gltf"))
    assert not (tmp_path / "q").exists()

