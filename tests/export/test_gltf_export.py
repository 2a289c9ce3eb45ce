"""glTF 2.0 exports (vdanim.export): both forms of the bundled example and of a timeline with
IK segments, checked by the Khronos validator, read back (pygltflib, vdanim's own glTF loader,
the reference runtime) and compared with vdanim's frames and blends."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import numpy as np
import pytest
from jsonschema import Draft202012Validator
from referencing import Registry, Resource
from web_tools import validate

from vdanim.blending import MeshBlender
from vdanim.camerapath import orbit
from vdanim.errors import AssetError, InputError
from vdanim.export import EXTENSION, export_baked, export_rigged
from vdanim.export.project_export import export_project
from vdanim.export.runtime import ExportedCharacter
from vdanim.export.shot import collect_shot
from vdanim.io import load_character
from vdanim.io.gltf import GltfFile, load_gltf
from vdanim.pose import Pose
from vdanim.rig import KeyDeformation
from vdanim.rotations import quat_to_expmap, quat_to_matrix
from vdanim.vdd import ViewDependentModel
from vdanim.viewsphere import ViewSphere


def _directions(n, seed):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_every_export_passes_the_khronos_validator(example):
    files = [r.files[-1] for r in example[4].values()]
    report = validate(files)
    for f in files:
        r = report[str(f)]
        assert (r["errors"], r["warnings"]) == (0, 0), r["messages"]
        # the one info: the validator does not know our extension (it is not required)
        assert {m["code"] for m in r["messages"]} <= {"UNSUPPORTED_EXTENSION"}


def test_the_extension_is_used_not_required(example):
    for rep in example[4].values():
        doc = GltfFile(rep.files[-1])
        g = doc.gltf
        assert g.extensionsUsed == [EXTENSION]
        assert not g.extensionsRequired
        assert doc.container.doc["extensions"][EXTENSION]["form"] == rep.form[:6]


def test_buffer_views_are_aligned_and_accessors_carry_min_max(example):
    for rep in example[4].values():
        doc = GltfFile(rep.files[-1])
        assert all(v.byteOffset % 4 == 0 for v in doc.gltf.bufferViews)
        for i, acc in enumerate(doc.gltf.accessors):
            a = doc.accessor(i)
            if doc.gltf.accessors[i].type == "MAT4":
                a = a.reshape(a.shape[0], -1)
            assert acc.min is not None and acc.max is not None
            np.testing.assert_array_equal(np.asarray(acc.min), a.min(axis=0))
            np.testing.assert_array_equal(np.asarray(acc.max), a.max(axis=0))


def test_baked_animation_plays_vdanims_frames(example):
    """At every sample of the weights channel, base + Σ w δ (the file's float32 data) is
    vdanim's frame (vertex mode), and the camera node is the path's camera."""
    _, _, path, tl, files = example
    rep = files["baked"]
    doc = GltfFile(rep.files[0])
    g = doc.gltf
    ext = doc.container.doc["extensions"][EXTENSION]
    anim = g.animations[ext["cameraPath"]["animation"]]
    by_path = {c.target.path: anim.samplers[c.sampler] for c in anim.channels}
    times = doc.accessor(by_path["weights"].input)[:, 0]
    W = doc.accessor(by_path["weights"].output).reshape(len(times), -1)
    eye = doc.accessor(by_path["translation"].output)
    prim = g.meshes[g.nodes[ext["mesh"]].mesh].primitives[0]
    base = doc.accessor(prim.attributes.POSITION)
    deltas = np.stack([doc.accessor(t.POSITION) for t in prim.targets])
    names = doc.container.doc["meshes"][0]["extras"]["targetNames"]
    assert names[:6] == [f"key:{n}" for n in example[1].models]
    worst = 0.0
    for i, t in enumerate(times):
        mesh = base + np.einsum("k,kvi->vi", W[i], deltas)
        worst = max(worst, np.abs(mesh - tl.frame(float(t)).vertices).max())
        np.testing.assert_allclose(eye[i], path.state(float(t)).eye, atol=1e-5)
    assert worst < 1e-5                                   # metres: float32 rounding
    assert rep.details["max_error_mm"] < 1e-2
    assert len(times) == 97 and times[0] == 0.0 and times[-1] == pytest.approx(4.0)


def test_baked_live_runtime_is_the_vertex_blend(example):
    _, built, _, _, files = example
    ch = ExportedCharacter(files["baked"].files[0])
    dirs = np.vstack([np.array([m.viewpoint for m in built.models.values()]), _directions(20, 1)])
    for d in dirs:
        want = built.sphere.deform(d, "vertex")
        assert np.abs(ch.mesh(d) - want).max() < 1e-5


def test_rigged_runtime_is_the_layered_blend_to_the_skin_error(example):
    """At each key viewpoint and 20 random views, the rigged file skinned as glTF does equals
    vdanim's layered blend up to what the skin costs (measured, mm) — where the stretched
    back key has weight too: its bone scales are blended as vdanim blends them and drive the
    stretch nodes (measured on 200 random views: 10.1 mm at worst where the back key has
    weight, 9.9 mm where it has none; before, when the stretch was a linearly fading morph
    target, 42.3 mm)."""
    _, built, _, _, files = example
    back = list(built.models).index("back")
    stretched = 0
    for name in ("rigged", "rigged8"):
        rep = files[name]
        ch = ExportedCharacter(rep.files[-1])
        dirs = np.vstack([np.array([m.viewpoint for m in built.models.values()]),
                          _directions(20, 2)])
        errs = np.array([np.linalg.norm(ch.mesh(d) - built.sphere.deform(d, "layered"),
                                        axis=1) for d in dirs]) * 1000.0
        skin = rep.details["skin"]
        worst = errs.max(axis=1)
        # measured on the mannequin: 12.1 mm at worst (a bent finger), stretched or not
        assert np.all(worst <= skin["max_mm"] + 0.5), worst
        stretched += sum(dict(zip(*built.sphere.weights(d), strict=True)).get(back, 0.0) > 0
                         for d in dirs[6:])
        # at the key viewpoints the file is the key model to the skin error at that pose
        assert errs[:6].max() <= skin["max_mm"] + 1e-3
        assert skin["max_mm"] < 15.0 and skin["rms_mm"] < 1.0
    assert stretched >= 6                  # views where the back key blends in were tested


def _vdanim_bones(blender, idx, w, rest):
    """vdanim's bone transforms (J, 4, 4) of the layered blend for view-sphere weights: the
    blended pose, its bone scales times the keys' deformation scales (exp Σ w log s), as
    MeshBlender.mesh stretches the lattice; and the rigid part."""
    pose, keys = blender.state(idx, w, rest)
    logs = np.zeros(pose.n_joints)
    for wk, k in keys:
        if k.bone_scales is not None:
            logs += wk * np.log(k.bone_scales)
    p = pose.with_scales(pose.scale_factors * np.exp(logs))
    sk = blender.rig.skeleton
    return sk.bone_transforms(p), sk.bone_transforms(p, stretch=False)


def test_rigged_stretch_is_vdanims_between_keys(example):
    """The scale part is exact: for any view the file's skin matrices (the runtime's blended
    scales through the stretch nodes) are vdanim's stretched bone transforms, to float32
    rounding — so what is left between keys is the skin's own pruning error."""
    _, built, _, _, files = example
    ch = ExportedCharacter(files["rigged"].files[0])
    J = len(ch.joint_nodes)
    assert ch.stretch_nodes is not None and len(ch.skin_nodes) == 2 * J
    blender = built.sphere.layered_blender()
    dirs = np.vstack([np.array([m.viewpoint for m in built.models.values()]),
                      _directions(40, 5)])
    worst, scaled = 0.0, 0
    for d in dirs:
        st = ch.state(d)
        M = ch.bone_transforms(st.root, st.quats, st.scales)
        idx, w = built.sphere.weights(d)
        full, rigid = _vdanim_bones(blender, idx, w, max(0.0, 1.0 - float(w.sum())))
        worst = max(worst, np.abs(M[J:] - full).max(), np.abs(M[:J] - rigid).max())
        scaled += bool(np.abs(np.log(st.scales)).max() > 0.05)
    assert worst < 2e-6, worst                     # float32 inverse bind matrices
    assert scaled >= 10                            # and the stretch was there to see


def test_rigged_reloads_as_the_same_character(example, tmp_path):
    """vdanim's glTF loader reads a rigged export back as the character: the stretch nodes'
    skin joints (the example stretches) are folded into their joints, the weights with
    them; a broken ``stretch.nodes`` is an error naming it."""
    proj, _, _, _, files = example
    ours = proj.character()
    for rep in (files["rigged"], files["rigged8"]):
        ch = load_gltf(rep.files[-1])
        assert ch.skeleton.names == ours.skeleton.names
        np.testing.assert_allclose(ch.skeleton.rest_world, ours.skeleton.rest_world, atol=1e-6)
        np.testing.assert_allclose(ch.vertices, ours.vertices, atol=1e-6)
        np.testing.assert_array_equal(ch.faces, ours.faces)
        assert ch.skin_joints.max() < ours.skeleton.n_joints
    src = files["rigged8"].files                           # .bin, .gltf
    doc = json.loads(src[-1].read_text())
    doc["extensions"][EXTENSION]["stretch"]["nodes"] = [[1, 2, 3]]
    (tmp_path / src[0].name).write_bytes(src[0].read_bytes())
    (tmp_path / src[-1].name).write_text(json.dumps(doc))
    with pytest.raises(AssetError, match=r"stretch\.nodes must hold one \[stretch, skin\]"):
        load_gltf(tmp_path / src[-1].name)


def _animated_world(doc, anim):
    """World matrices of every node after applying ``anim``'s first keyframe (TRS channels)."""
    trs = {}
    for n, nd in enumerate(doc.gltf.nodes):
        trs[n] = [np.asarray(nd.translation or [0, 0, 0], float),
                  np.asarray(nd.rotation or [0, 0, 0, 1], float),
                  np.asarray(nd.scale or [1, 1, 1], float)]
    slot = {"translation": 0, "rotation": 1, "scale": 2}
    for c in anim.channels:
        trs[c.target.node][slot[c.target.path]] = doc.accessor(
            anim.samplers[c.sampler].output)[0].astype(float)
    local = doc.local.copy()
    for n, (t, r, sc) in trs.items():
        local[n] = np.eye(4)
        local[n][:3, :3] = quat_to_matrix(r[[3, 0, 1, 2]] / np.linalg.norm(r)) * sc
        local[n][:3, 3] = t
    return doc.world_matrices(local)


def test_rigged_key_pose_animations_are_the_key_poses(example):
    """Each ``pose:<name>`` animation, as any glTF viewer plays it, skins the mesh as vdanim
    poses it: the joint nodes' worlds are vdanim's forward kinematics (stretched offsets
    included) and the ``:skin`` nodes' worlds times the inverse bind matrices are vdanim's
    stretched bone transforms — the back key's squash and stretch in a plain viewer."""
    proj, built, _, _, files = example
    doc = GltfFile(files["rigged"].files[0])
    g = doc.gltf
    ext = doc.container.doc["extensions"][EXTENSION]
    sk = proj.character().skeleton
    ibm = np.swapaxes(doc.accessor(g.skins[0].inverseBindMatrices).reshape(-1, 4, 4), 1, 2)
    for name, m in built.models.items():
        anim = next(a for a in g.animations if a.name == f"pose:{name}")
        world = _animated_world(doc, anim)
        pose = m.deformation.stretched(m.pose) if m.deformation is not None else m.pose
        np.testing.assert_allclose(world[ext["joints"]], sk.world_transforms(pose), atol=1e-5)
        M = world[g.skins[0].joints] @ ibm
        np.testing.assert_allclose(M[sk.n_joints:], sk.bone_transforms(pose), atol=1e-5)
    assert built.models["back"].pose.is_stretched


# -- a timeline with IK segments (the ik_shot fixture: conftest.py) ----------------------
def test_ik_timeline_exports_are_valid(ik_shot):
    _, _, baked, rigged = ik_shot
    report = validate([baked.files[0], rigged.files[0]])
    for r in report.values():
        assert (r["errors"], r["warnings"]) == (0, 0), r["messages"]


def test_ik_timeline_baked_reproduces_every_frame(ik_shot):
    rig, tl, baked, _ = ik_shot
    assert baked.details["max_error_mm"] < 1e-2
    ch = ExportedCharacter(baked.files[0])
    kinds = [s["kind"] for s in ch.ext["segments"]]
    assert kinds == ["ik", "view_dependent", "ik"]
    for t in np.linspace(0.0, 4.0, 49):      # on the samples (12 fps) and half-way between
        d = tl.camera.viewpoint(t)
        err = np.abs(ch.mesh(d, t) - tl.frame(t).vertices).max()
        on_sample = abs(t * 12 - round(t * 12)) < 1e-9
        assert err < (1e-5 if on_sample else 0.02), (t, err)


def test_ik_timeline_rigged_follows_the_layered_timeline(ik_shot):
    """Along the whole timeline — IK, the transitions, the animated view-dependent models,
    the fade — the rigged file as the runtime plays it is vdanim's layered timeline up to
    the skin's error."""
    rig, tl, _, rigged = ik_shot
    layered = tl.with_mode("layered")
    ch = ExportedCharacter(rigged.files[0])
    worst = 0.0
    for t in np.linspace(0.0, 4.0, 41):
        d = tl.camera.viewpoint(t)
        worst = max(worst, np.linalg.norm(ch.mesh(d, t) - layered.frame(t).vertices,
                                          axis=1).max())
    assert worst * 1000 < 15.0
    seg = ch.ext["segments"][2]
    assert seg["kind"] == "ik" and seg["track"][0]["time"] == 3.0   # the transition key
    assert seg["fade"]["end"] == pytest.approx(3.5)


# -- errors ------------------------------------------------------------------------------------
def test_bad_paths_and_forms(example, tmp_path):
    proj, built = example[0], example[1]
    with pytest.raises(InputError, match=r"\.glb .*or \.gltf"):
        export_project(proj, tmp_path / "shot.obj", built=built)
    with pytest.raises(InputError, match="does not exist"):
        export_project(proj, tmp_path / "nowhere" / "shot.glb", built=built)
    with pytest.raises(InputError, match="is a folder"):
        (tmp_path / "d.glb").mkdir()
        export_project(proj, tmp_path / "d.glb", built=built)
    with pytest.raises(InputError, match="unknown export form 'fbx'"):
        export_project(proj, tmp_path / "shot.glb", "fbx", built=built)
    with pytest.raises(InputError, match="max_influences must be 4 or 8"):
        export_project(proj, tmp_path / "shot.glb", "rigged", built=built, max_influences=6)
    assert not list(tmp_path.glob("*.glb*"))[1:]      # nothing but the folder was left


# -- the extension's JSON schema (docs/export.md) --------------------------------------------
def _doc_schemas():
    """(extension schema, view-sphere data schema) from docs/export.md's ```json blocks."""
    text = (Path(__file__).parents[2] / "docs" / "export.md").read_text(encoding="utf-8")
    ext = re.search(r"### Extension schema.*?```json\n(.*?)\n```", text, re.S)
    vs = re.search(r"## The view-sphere data.*?### Schema.*?```json\n(.*?)\n```", text, re.S)
    assert ext and vs, "docs/export.md: a ```json schema block is missing"
    return json.loads(ext.group(1)), json.loads(vs.group(1))


def _validator():
    ext, vs = _doc_schemas()
    registry = Registry().with_resource(vs["$id"], Resource.from_contents(vs))
    Draft202012Validator.check_schema(ext)
    return Draft202012Validator(ext, registry=registry)


def _extension(path):
    return GltfFile(path).container.doc["extensions"][EXTENSION]


def test_every_extension_follows_the_documented_schema(example, ik_shot):
    v = _validator()
    reps = [*example[4].values(), ik_shot[2], ik_shot[3]]
    kinds = set()
    for rep in reps:
        ext = _extension(next(f for f in rep.files if f.suffix in (".glb", ".gltf")))
        errors = [f"{list(e.absolute_path)}: {e.message}" for e in v.iter_errors(ext)]
        assert not errors, (rep.files, errors[:5])
        kinds |= {(ext["form"], s["kind"]) for s in ext["segments"]}
    # both forms, with view-dependent and IK segments each, were checked
    assert kinds == {(f, k) for f in ("baked", "rigged") for k in ("view_dependent", "ik")}


def test_the_schema_rejects_broken_extensions(example, ik_shot):
    v = _validator()
    rigged, baked = _extension(ik_shot[3].files[0]), _extension(ik_shot[2].files[0])
    breaks = [
        (rigged, lambda e: e.pop("origin")),                        # a required field
        (rigged, lambda e: e.pop("joints")),                        # rigged needs its skeleton
        (rigged, lambda e: e.update(mode="vertex")),                # form and mode disagree
        (baked, lambda e: e.update(poses=[])),                      # baked has no poses
        (rigged, lambda e: e["keys"][0].update(viewpoint=[1, 0])),  # not a 3-vector
        (rigged, lambda e: e["spheres"][0]["viewSphere"].update(kind="cube")),
        (rigged, lambda e: e["segments"][0].update(kind="walk")),
        (baked, lambda e: e["segments"][0].update(track=[])),       # a rigged IK field
        (rigged, lambda e: e.update(extra=1)),
        (rigged, lambda e: e["poses"][0].update(scales=[1.0, -0.5])),   # a scale ≤ 0
        (rigged, lambda e: e.update(stretch={"nodes": [[1, 2, 3]], "terms": []})),
        (rigged, lambda e: e.update(stretch={"nodes": [[1, 2]], "terms": [
            {"joint": 0, "scale": 0, "matrix": [1, 0, 0]}]})),          # not a 3 × 3
        (baked, lambda e: e.update(stretch={"nodes": [[1, 2]], "terms": []})),
    ]
    for ext, broken in breaks:
        e = copy.deepcopy(ext)
        broken(e)
        assert not v.is_valid(e), e.keys()


def test_stretched_keys_in_both_forms(tmp_path):
    """A key that stretches bones (KeyDeformation.bone_scales): the baked form holds the
    stretched mesh; the rigged form carries the scales in the key's pose and the stretch
    nodes, so at the key viewpoint and between keys the file skinned as glTF does is vdanim's
    layered blend to the skin's error at those poses."""
    ch = load_character("mannequin")
    rig, sk = ch.default_rig, ch.skeleton
    scales = np.ones(sk.n_joints)
    scales[sk.index("L_Elbow")] = 1.4
    stretch = KeyDeformation(np.zeros((rig.lattice.n_vertices, 3)), bone_scales=scales)
    dirs = [[1, 0, 0], [0, 0, -1], [-1, 0, 0], [0, 0, 1]]
    models = {f"k{i}": ViewDependentModel(d, Pose.rest(sk), stretch if i == 1 else None)
              for i, d in enumerate(dirs)}
    sphere = ViewSphere(list(models.values()), character=rig)
    cam = orbit(sk.rest_positions[0], 4.0, elevation_deg=10, turns=0.5)
    baked = export_baked(rig, models, sphere, cam, None, tmp_path / "s.glb", fps=6)
    assert baked.details["max_error_mm"] < 1e-2
    d1 = np.asarray(dirs[1], float)
    want = sphere.deform(d1, "layered")
    assert np.abs(want - rig.vertices).max() > 0.01            # the elbow did stretch
    np.testing.assert_allclose(ExportedCharacter(baked.files[0]).mesh(d1), want, atol=1e-5)
    rigged = export_rigged(rig, models, sphere, cam, None, tmp_path / "r.glb", fps=6)
    ref = ExportedCharacter(rigged.files[0])
    ext = ref.ext
    assert ext["poses"][ext["keys"][1]["pose"]]["scales"][sk.index("L_Elbow")] == 1.4
    assert "stretch" in ext and rigged.details["stretch"]
    skin_mm = rigged.details["skin"]["max_mm"]          # over the rest and the stretched pose
    # at the key, between it and its neighbours, and around
    views = [d1, np.asarray(dirs[0], float) + d1, np.asarray(dirs[2], float) + 2 * d1,
             *_directions(8, 3)]
    gaps = [np.linalg.norm(ref.mesh(d) - sphere.deform(d, "layered"), axis=1).max() * 1e3
            for d in views]
    # measured: 1.6e-4 mm at worst (float32; the skin's error at these poses is 1e-4 mm);
    # before, the stretch was a morph target fading linearly where vdanim blends the scales
    # in log space
    assert max(gaps) <= skin_mm + 1e-3, (gaps, skin_mm)
    report = validate([rigged.files[0]])[str(rigged.files[0])]
    assert (report["errors"], report["warnings"]) == (0, 0), report["messages"]


def test_stretched_ik_timeline_follows_the_layered_timeline(stretched_ik_shot):
    """Squash and stretch in every part of a timeline — key poses, key deformations, IK
    tracks, the stretched keys fading out after the transition — plays in the rigged file as
    vdanim's layered timeline, to the skin's error (which the file measures at every pose it
    holds) plus what the offsets' stretch costs (below)."""
    rig, models, sphere, tl, rigged = stretched_ik_shot
    ch = ExportedCharacter(rigged.files[0])
    ext = ch.ext
    fade = ext["segments"][2]["fade"]
    assert "scales" in fade and fade["morphs"]                  # the stretch fades out
    assert any("scales" in ext["poses"][k["pose"]] for k in ext["segments"][0]["track"])
    report = validate([rigged.files[0]])[str(rigged.files[0])]
    assert (report["errors"], report["warnings"]) == (0, 0), report["messages"]
    # the morph targets' key deformations, their bone scales taken out (the state's scales
    # hold them)
    of_morph = _morph_deformations(rig, models, sphere, tl, ch)
    blender = MeshBlender(rig)
    state_gap, worst = 0.0, 0.0
    for t in np.linspace(0.0, 4.0, 41):
        d = tl.camera.viewpoint(t)
        want = tl.frame(t).vertices
        st = ch.state(d, t)
        pose = Pose(st.root, quat_to_expmap(st.quats), st.scales)
        keys = [(float(st.morphs[m]), of_morph[m]) for m in np.flatnonzero(st.morphs)]
        state_gap = max(state_gap, np.abs(blender.mesh(pose, keys) - want).max())
        worst = max(worst, np.linalg.norm(ch.mesh(d, t) - want, axis=1).max())
    # the file's state (pose, log-blended scales, morph weights) is vdanim's: measured 7e-16 m
    assert state_gap < 1e-9, state_gap
    # and its mesh is vdanim's to the skin's error: measured 0.59 mm at worst (the skin's
    # error over the file's 16 poses: 1.38 mm)
    assert worst * 1000 < rigged.details["skin"]["max_mm"] + 0.1, (worst * 1000,
                                                                  rigged.details["skin"])


def _morph_deformations(rig, models, sphere, tl, ch):
    """{morph target: its KeyDeformation without bone scales} of a rigged export of ``tl``
    (one target per distinct deformation, in the order of the shot's keys)."""
    shot = collect_shot(rig, models, sphere, tl.with_mode("layered"))
    out, seen = {}, set()
    for name, m in shot.keys:
        d = m.deformation
        if d is None or id(d) in seen:
            continue
        seen.add(id(d))
        k = len(out)
        assert ch.target_names[k] == f"offsets:{name}"
        out[k] = KeyDeformation(d.offsets, d.vertex_weights)
    return out
