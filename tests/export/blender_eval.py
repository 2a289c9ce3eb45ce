"""Run by tests/export/test_blender_addon.py in a child process with Blender's ``bpy``
module (Blender as a Python module, from PyPI): install the add-on from its zip, import a
rigged export with it (File › Import › vdanim), and write the evaluated (depsgraph) mesh for
each case to an .npz.

usage: python blender_eval.py ADDON_ZIP EXPORT CASES_JSON OUT_NPZ

A case is ``{"direction": [x, y, z], "time": null}`` (a camera of the test's own placed at
``origin + direction`` in the glTF frame, the static model), ``{"time": t}`` (the export's
path camera, the scene at frame t · fps, the timeline followed) or ``{"reload": true}`` (save
the .blend and open it again; its entry in the results is skipped). The meshes are written in
the glTF frame (Blender's Z-up world mapped back), with the shape-key values the add-on set.
"""

from __future__ import annotations

import json
import os
import sys

import bpy
import numpy as np

BLENDER_TO_GLTF = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])


def evaluated(obj) -> np.ndarray:
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    me = ev.to_mesh()
    co = np.empty(len(me.vertices) * 3, dtype=np.float32)
    me.vertices.foreach_get("co", co)
    M = np.asarray(ev.matrix_world, dtype=np.float64)
    ev.to_mesh_clear()
    x = co.reshape(-1, 3).astype(np.float64) @ M[:3, :3].T + M[:3, 3]
    return x @ BLENDER_TO_GLTF.T


def main(addon_zip: str, export: str, cases_json: str, out: str) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    # installed and enabled as a user does (Preferences › Add-ons › Install from Disk), into
    # the BLENDER_USER_SCRIPTS folder the test points at a temporary one
    assert bpy.ops.preferences.addon_install(filepath=addon_zip) == {"FINISHED"}
    assert bpy.ops.preferences.addon_enable(module="vdanim_import") == {"FINISHED"}
    import vdanim_import  # the module Blender just installed and enabled
    assert vdanim_import.__file__.startswith(os.environ["BLENDER_USER_SCRIPTS"])
    scene = bpy.context.scene
    assert bpy.ops.import_scene.vdanim(filepath=export) == {"FINISHED"}   # File › Import
    arm = next(o for o in bpy.data.objects if vdanim_import.PROP in o)
    data = json.loads(arm[vdanim_import.PROP])
    mesh = bpy.data.objects[data["mesh"]]
    path_cam = scene.camera
    path_cam_name = path_cam.name
    origin = np.asarray(data["ext"]["origin"])
    cam_data = bpy.data.cameras.new("test camera")
    test_cam = bpy.data.objects.new("test camera", cam_data)
    scene.collection.objects.link(test_cam)
    # the rest mesh: no camera, nothing driven yet
    arm.vdanim_timeline = False
    for pb in arm.pose.bones:
        pb.matrix_basis.identity()
    for kb in mesh.data.shape_keys.key_blocks[1:]:
        kb.value = 0.0
    scene.camera = None
    results = {"rest": evaluated(mesh)}
    for i, case in enumerate(json.loads(open(cases_json).read())):
        if case.get("reload"):
            # save the scene and open it again: the data lives in the .blend, the handlers
            # (persistent) stay, the add-on's cache is rebuilt
            blend = os.path.splitext(out)[0] + ".blend"
            bpy.ops.wm.save_as_mainfile(filepath=blend)
            bpy.ops.wm.open_mainfile(filepath=blend)
            scene = bpy.context.scene
            arm = next(o for o in bpy.data.objects if vdanim_import.PROP in o)
            mesh, test_cam = bpy.data.objects[data["mesh"]], bpy.data.objects["test camera"]
            path_cam = bpy.data.objects[path_cam_name]
            continue
        if case["time"] is None:
            arm.vdanim_timeline = False
            scene.camera = test_cam
            p = origin + 3.0 * np.asarray(case["direction"]) / np.linalg.norm(case["direction"])
            test_cam.location = tuple(p @ BLENDER_TO_GLTF)     # glTF → Blender: Bᵀ = B⁻¹
            bpy.context.view_layer.update()   # the depsgraph_update_post handler drives it
        else:
            arm.vdanim_timeline = True
            scene.camera = path_cam
            scene.frame_set(round(case["time"] * data["fps"]))    # frame_change_post
        results[f"mesh{i}"] = evaluated(mesh)
        results[f"morphs{i}"] = np.array([kb.value for kb in mesh.data.shape_keys.key_blocks[1:]])
        cam = scene.camera.evaluated_get(bpy.context.evaluated_depsgraph_get())
        results[f"eye{i}"] = np.asarray(cam.matrix_world.translation) @ BLENDER_TO_GLTF.T
    np.savez(out, **results)


if __name__ == "__main__":
    main(*sys.argv[1:5])
    sys.stdout.flush()
    sys.stderr.flush()
    # bpy 4.5's exit handlers wait forever on a thread of its own (GlobalState's delayed
    # close thread, seen with gdb): leave without running them, the results are written
    os._exit(0)
