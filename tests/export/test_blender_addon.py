"""The Blender add-on (blender/vdanim_import).

Its numpy runtime equals vdanim's reference runtime (always run). Against real Blender —
the ``bpy`` module from PyPI (Blender 4.5 as a Python module, built for Python 3.11; a
373 MB wheel pinning numpy < 2, so it is not in the dev extras: ``pip install 'bpy==4.5.*'``)
— the add-on installed from the zip ``vdanim export --blender-addon`` writes imports the
bundled example's rigged export, and at each key viewpoint, at 20 random views and along
the path camera the evaluated (depsgraph) mesh equals the reference runtime to Blender's
float32 (measured 5.6e-7 m at worst) and vdanim's layered blend to the skin's measured error.
Those tests run only where ``bpy`` imports (skipped otherwise, with the reason).
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from web_tools import LAYERED_SLACK_MM

from vdanim.export.bundles import addon_folder, write_blender_addon
from vdanim.export.runtime import ExportedCharacter

HERE = Path(__file__).parent
#: the Python that has Blender's bpy: $VDANIM_BLENDER_PYTHON (the set-up's .venv-blender, `make
#: blender-venv`: bpy pins numpy < 2, so it lives in a venv of its own), else this one if it has it
BLENDER_PYTHON = os.environ.get("VDANIM_BLENDER_PYTHON") or (
    sys.executable if importlib.util.find_spec("bpy") is not None else None)
HAVE_BPY = BLENDER_PYTHON is not None and Path(BLENDER_PYTHON).is_file()
needs_bpy = pytest.mark.skipif(
    not HAVE_BPY, reason="no Python with bpy (Blender 4.5 as a Python module, Python 3.11): "
    "make blender-venv, or pip install 'bpy==4.5.*'")


def _addon_runtime():
    """blender/vdanim_import/runtime.py, loaded by path (it needs numpy only, not bpy)."""
    spec = importlib.util.spec_from_file_location("vdanim_addon_runtime",
                                                  addon_folder() / "runtime.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _main_file(rep):
    """The .glb or .gltf of an export (a .gltf comes with its .bin)."""
    return next(f for f in rep.files if f.suffix in (".glb", ".gltf"))


def _directions(built, n=20, seed=11):
    keys = [np.asarray(m.viewpoint, dtype=np.float64) for m in built.models.values()]
    return keys, list(np.random.default_rng(seed).normal(size=(n, 3)))


def test_the_addon_runtime_is_the_reference_runtime(example):
    """Morph weights, pose and skin matrices of the add-on's numpy code equal
    vdanim.export.runtime's for key, random and timeline views (both influence counts)."""
    _, built, path, tl, files = example
    rt = _addon_runtime()
    keys, rand = _directions(built)
    times = np.linspace(tl.start, tl.end, 13)
    for name in ("rigged", "rigged8"):
        ref = ExportedCharacter(_main_file(files[name]))
        run = rt.Runtime(ref.ext, ref.n_morphs)
        sk = rt.Skeleton(ref.parents, ref.rest_q, ref.rest_t, ref.ext.get("stretch"))
        assert sk.n_nodes == 3 * len(ref.joint_nodes)         # the example stretches
        cases = [(d, None) for d in keys + rand] + [(path.viewpoint(float(t)), float(t))
                                                    for t in times]
        stretched = 0
        for d, t in cases:
            want = ref.state(d, t)
            morphs, root, quats, scales = run.state(d, t)
            np.testing.assert_allclose(morphs, want.morphs, atol=1e-12)
            np.testing.assert_allclose(root, want.root, atol=1e-12)
            np.testing.assert_allclose(quats, want.quats, atol=1e-12)
            np.testing.assert_allclose(scales, want.scales, rtol=1e-12)
            stretched += bool(np.abs(np.log(scales)).max() > 0.05)
            # inverse bind matrices from the rest frames = the file's (float32) ones; the
            # stretch through the SVD's rotation and scale = the reference's A' itself
            np.testing.assert_allclose(sk.skin_matrices(root, quats, scales),
                                       ref.bone_transforms(root, quats, scales), atol=2e-6)
        assert stretched >= 5


def test_the_addon_refuses_a_baked_export(example):
    ref = ExportedCharacter(_main_file(example[4]["baked"]))
    with pytest.raises(ValueError, match="--form rigged"):
        _addon_runtime().Runtime(ref.ext, ref.n_morphs)


def _blender(tmp_path, export, cases):
    addon = write_blender_addon(tmp_path / "vdanim_import.zip")
    (tmp_path / "cases.json").write_text(json.dumps(cases))
    out = tmp_path / "blender.npz"
    env = {**os.environ, "BLENDER_USER_SCRIPTS": str(tmp_path / "scripts"),
           "BLENDER_USER_CONFIG": str(tmp_path / "config")}   # not the user's own Blender
    proc = subprocess.run([BLENDER_PYTHON, str(HERE / "blender_eval.py"), str(addon),
                           str(export), str(tmp_path / "cases.json"), str(out)],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path, env=env)
    assert proc.returncode == 0 and out.is_file(), proc.stderr[-3000:]
    return np.load(out)


@needs_bpy
@pytest.mark.parametrize("name", ["rigged", "rigged8"])
def test_blender_shows_vdanims_blend(example, tmp_path, name):
    """Blender's glTF importer plus the add-on, evaluated by Blender's depsgraph: the rest
    mesh is the file's; at the key viewpoints the mesh is vdanim's key model (the layered
    blend there) and at 20 random views and along the path vdanim's layered blend — up to the
    glTF skin's measured error — and the reference runtime's mesh to float32; six views again
    after the scene is saved as a .blend and opened. With 8 influences Blender skins with all
    eight (JOINTS_0 and JOINTS_1), as the reference does."""
    _, built, path, tl, files = example
    rep = files[name]
    ref = ExportedCharacter(_main_file(rep))
    keys, rand = _directions(built)
    fps = 24.0                                  # the factory scene's, which the import keeps
    frames = np.linspace(0, round(tl.end * fps), 7).round()
    static = [{"direction": list(map(float, d)), "time": None} for d in keys + rand]
    cases = (static + [{"direction": None, "time": float(f / fps)} for f in frames]
             + [{"reload": True}] + static[:3] + static[-3:])   # and after saving the .blend
    got = _blender(tmp_path, _main_file(rep), cases)
    np.testing.assert_allclose(got["rest"], ref.base, atol=1e-6)
    skin_mm = rep.details["skin"]["max_mm"]
    layered = tl.with_mode("layered")
    to_runtime, to_vdanim = [], []
    for i, case in enumerate(cases):
        if case.get("reload"):
            continue
        mesh = got[f"mesh{i}"]
        if case["time"] is None:
            d = np.asarray(case["direction"])
            want = built.sphere.deform(d, "layered")
        else:
            t = case["time"]
            eye = path.state(t).eye
            # the path camera's animation is sampled at the frames: there it is the path
            np.testing.assert_allclose(got[f"eye{i}"], eye, atol=1e-4)
            d = got[f"eye{i}"] - ref.origin
            want = layered.frame(t).vertices
        st = ref.state(d, case["time"])
        np.testing.assert_allclose(got[f"morphs{i}"], st.morphs, atol=1e-6)
        to_runtime.append(np.abs(mesh - ref.mesh(d, case["time"])).max())
        to_vdanim.append(np.linalg.norm(mesh - want, axis=1).max() * 1000.0)
        assert to_vdanim[-1] <= skin_mm + LAYERED_SLACK_MM, (i, to_vdanim[-1])
    # measured (mannequin): 5.6e-7 m from the reference (4 influences; 6.0e-7 with 8), from
    # Blender's float32 matrices and the float32 camera position
    assert max(to_runtime) < 5e-6, max(to_runtime)
    # at the key viewpoints the mesh is the key model up to the skin's own error exactly;
    # elsewhere the layered blend to the skin's error (checked per view above), where the
    # stretched back key blends in too
    assert max(to_vdanim[:len(keys)]) <= skin_mm + 0.01, (to_vdanim[:len(keys)], skin_mm)


def test_the_addon_runtime_plays_ik_segments_as_the_reference(ik_shot):
    """IK segments (track slerp, the fading key offsets) and the view-dependent segment
    between them, at 41 times along the shot's camera."""
    rig, tl, _, rigged = ik_shot
    ref = ExportedCharacter(_main_file(rigged))
    run = _addon_runtime().Runtime(ref.ext, ref.n_morphs)
    fades = 0
    for t in np.linspace(tl.start, tl.end, 41):
        d = tl.camera.state(float(t)).eye - ref.origin
        want = ref.state(d, float(t))
        morphs, root, quats, scales = run.state(d, float(t))
        np.testing.assert_allclose(morphs, want.morphs, atol=1e-12)
        np.testing.assert_allclose(root, want.root, atol=1e-12)
        np.testing.assert_allclose(quats, want.quats, atol=1e-12)
        np.testing.assert_allclose(scales, want.scales, rtol=1e-12)
        fades += bool(morphs.any())
    assert fades > 0                                 # the key offsets did show somewhere


@needs_bpy
def test_blender_plays_an_ik_timeline(ik_shot, tmp_path):
    """The rigged IK shot in Blender, the path camera and the timeline followed, at every
    sixth frame (on the camera animation's samples): the reference runtime's mesh to
    float32, vdanim's layered timeline to the skin's error."""
    rig, tl, _, rigged = ik_shot
    ref = ExportedCharacter(_main_file(rigged))
    fps = 24.0
    frames = np.arange(0, round(tl.end * fps) + 1, 6)
    cases = [{"direction": None, "time": float(f / fps)} for f in frames]
    got = _blender(tmp_path, _main_file(rigged), cases)
    layered = tl.with_mode("layered")
    to_runtime, to_vdanim = [], []
    for i, case in enumerate(cases):
        t = case["time"]
        np.testing.assert_allclose(got[f"eye{i}"], tl.camera.state(t).eye, atol=1e-4)
        d = got[f"eye{i}"] - ref.origin
        np.testing.assert_allclose(got[f"morphs{i}"], ref.state(d, t).morphs, atol=1e-6)
        mesh = got[f"mesh{i}"]
        to_runtime.append(np.abs(mesh - ref.mesh(d, t)).max())
        to_vdanim.append(np.linalg.norm(mesh - layered.frame(t).vertices, axis=1).max() * 1e3)
    # measured: 4.7e-7 m from the reference; 4.7e-4 mm from vdanim (its skin: 1.2e-4 mm)
    assert max(to_runtime) < 5e-6, max(to_runtime)
    assert max(to_vdanim) <= rigged.details["skin"]["max_mm"] + 0.01, max(to_vdanim)


def test_the_addon_runtime_plays_a_stretched_ik_timeline(stretched_ik_shot):
    """Squash and stretch everywhere (key poses, key deformations, IK tracks, the fade after
    the transition): the add-on's state and skin matrices are the reference's."""
    _, _, _, tl, rigged = stretched_ik_shot
    ref = ExportedCharacter(_main_file(rigged))
    rt = _addon_runtime()
    run = rt.Runtime(ref.ext, ref.n_morphs)
    sk = rt.Skeleton(ref.parents, ref.rest_q, ref.rest_t, ref.ext["stretch"])
    for t in np.linspace(tl.start, tl.end, 41):
        d = tl.camera.state(float(t)).eye - ref.origin
        want = ref.state(d, float(t))
        morphs, root, quats, scales = run.state(d, float(t))
        np.testing.assert_allclose(morphs, want.morphs, atol=1e-12)
        np.testing.assert_allclose(scales, want.scales, rtol=1e-12)
        np.testing.assert_allclose(sk.skin_matrices(root, quats, scales),
                                   ref.bone_transforms(root, quats, scales), atol=2e-6)


@needs_bpy
def test_blender_plays_a_stretched_ik_timeline(stretched_ik_shot, tmp_path):
    """The stretched IK shot in Blender along its path camera: the reference runtime's mesh
    to float32 (the :stretch/:skin bones' rotations and scales reproduce each bone's stretch)
    and vdanim's layered timeline to the skin's error."""
    _, _, _, tl, rigged = stretched_ik_shot
    ref = ExportedCharacter(_main_file(rigged))
    fps = 24.0
    frames = np.arange(0, round(tl.end * fps) + 1, 6)
    cases = [{"direction": None, "time": float(f / fps)} for f in frames]
    got = _blender(tmp_path, _main_file(rigged), cases)
    to_runtime, to_vdanim = [], []
    for i, case in enumerate(cases):
        t = case["time"]
        d = got[f"eye{i}"] - ref.origin
        mesh = got[f"mesh{i}"]
        to_runtime.append(np.abs(mesh - ref.mesh(d, t)).max())
        to_vdanim.append(np.linalg.norm(mesh - tl.frame(t).vertices, axis=1).max() * 1e3)
    # measured: 5.3e-7 m from the reference; 0.58 mm from vdanim (its skin: 1.38 mm)
    assert max(to_runtime) < 5e-6, max(to_runtime)
    assert max(to_vdanim) <= rigged.details["skin"]["max_mm"] + 0.1, max(to_vdanim)
