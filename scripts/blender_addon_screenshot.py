"""The screenshot of docs/export.md ("The Blender add-on"): the bundled example's rigged
export imported into Blender with the add-on and rendered by Blender's Cycles from three
cameras — two key viewpoints and one between them — the character changing with the view.

    python scripts/blender_addon_screenshot.py out/demo/mannequin-rigged.glb docs/img/x.png

Needs ``bpy`` (Blender 4.5 as a Python module, Python 3.11: ``pip install 'bpy==4.5.*'``) and
Pillow. Writes one PNG, the three renders side by side.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "blender"))
import vdanim_import  # noqa: E402  (the add-on from the source tree, sys.path set above)

GLTF_TO_BLENDER = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
SIZE = 360


def main(export: str, out: str) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    vdanim_import.register()
    scene = bpy.context.scene
    arm = vdanim_import.import_export(export)
    arm.vdanim_timeline = False
    ext = json.loads(arm[vdanim_import.PROP])["ext"]
    origin = np.asarray(ext["origin"])
    keys = {k["name"]: np.asarray(k["viewpoint"]) for k in ext["keys"]}
    between = keys["front"] + keys["right"]
    views = [("front", keys["front"]), ("between", between / np.linalg.norm(between)),
             ("right", keys["right"])]
    cam = bpy.data.objects.new("shot camera", bpy.data.cameras.new("shot camera"))
    scene.collection.objects.link(cam)
    cam.data.lens = 50.0
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    scene.collection.objects.link(sun)
    sun.rotation_euler = (0.7, 0.2, 0.6)
    sun.data.energy = 4.0
    world = bpy.data.worlds.new("world")
    world.color = (0.18, 0.2, 0.24)
    scene.world = world
    scene.camera = cam
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 64
    scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = SIZE
    scene.render.film_transparent = False
    target = Vector(tuple(GLTF_TO_BLENDER @ origin))
    tiles = []
    tmp = Path(tempfile.mkdtemp())
    for name, d in views:
        cam.location = Vector(tuple(GLTF_TO_BLENDER @ (origin + 3.0 * d)))
        cam.rotation_euler = (target - cam.location).to_track_quat("-Z", "Y").to_euler()
        bpy.context.view_layer.update()          # the add-on follows the camera
        scene.render.filepath = str(tmp / f"{name}.png")
        bpy.ops.render.render(write_still=True)
        tiles.append(Image.open(tmp / f"{name}.png").convert("RGB"))
    sheet = Image.new("RGB", (SIZE * len(tiles), SIZE), "white")
    for i, t in enumerate(tiles):
        sheet.paste(t, (i * SIZE, 0))
    sheet.save(out)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
    sys.stdout.flush()
    os._exit(0)    # bpy 4.5 hangs in its exit handlers (see tests/export/blender_eval.py)
