"""vdanim view-dependent import: a Blender add-on that imports a rigged vdanim export
(``vdanim export --form rigged``) and makes the character follow the active camera.

The file is imported by Blender's own glTF importer (armature, skin, one shape key per key
deformation, the key and path cameras); the add-on then reads the file's
``VDANIM_view_dependent`` extension and, every frame and whenever the scene changes (a
``frame_change_post`` and a ``depsgraph_update_post`` handler), computes the view-sphere
weights of the active camera's direction to the character, blends the key poses (hemisphere
quaternion blend, as vdanim's layered blend) and sets the pose bones and the shape-key
values — so the character changes as the Blender camera moves and renders with Blender's own
renderers. Squash and stretch (the export's ``stretch``): the bone scales are blended in log
space too, and each joint's ``:stretch`` and ``:skin`` bones get the rotation and scale of
the singular value decomposition of the bone's stretch, so Blender's armature (which
multiplies the full matrices of bones that inherit scale) skins exactly as vdanim stretches.
The maths is numpy only (``runtime.py``), step for step as ``vdanim.export.runtime``;
docs/export.md ("The Blender add-on") describes it.

Python use (e.g. ``blender --background --python``)::

    import vdanim_import
    vdanim_import.register()
    arm = vdanim_import.import_export("shot.glb")   # the armature object
    arm.vdanim_timeline = False                     # the static model (sphere 0), no time
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import bpy
import numpy as np
from bpy.app.handlers import persistent
from bpy.props import BoolProperty, StringProperty
from bpy_extras.io_utils import ImportHelper
from mathutils import Matrix

from . import runtime

bl_info = {
    "name": "vdanim view-dependent import",
    "author": "vdanim",
    "version": (0, 1, 0),
    "blender": (4, 2, 0),
    "location": "File > Import > vdanim rigged export (.glb/.gltf)",
    "description": "Import a rigged vdanim export; the character follows the active camera",
    "category": "Import-Export",
}

EXTENSION = "VDANIM_view_dependent"
#: the custom property (on the armature object) holding what the handler needs, as JSON
PROP = "vdanim"
#: glTF is Y-up, Blender Z-up: the glTF importer maps (x, y, z) to (x, −z, y)
GLTF_TO_BLENDER = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])

_cache: dict[int, tuple[str, _Character]] = {}
_busy = False


def read_document(path) -> dict:
    """The glTF JSON of a ``.glb`` (its JSON chunk) or a ``.gltf``."""
    path = Path(path)
    data = path.read_bytes()
    if data[:4] == b"glTF":
        if len(data) < 20:
            raise ValueError(f"{path}: a truncated GLB file")
        length, kind = struct.unpack_from("<I4s", data, 12)
        if kind != b"JSON" or 20 + length > len(data):
            raise ValueError(f"{path}: the GLB's first chunk is not its JSON")
        return json.loads(data[20:20 + length])
    try:
        return json.loads(data)
    except ValueError as e:
        raise ValueError(f"{path}: neither a GLB nor glTF JSON ({e})") from None


def _named(objects, name: str, kind: str):
    """The new object the importer made for a glTF node called ``name`` (Blender adds .001
    suffixes on clashes)."""
    hits = [o for o in objects if o.type == kind
            and (o.name == name or o.name.rsplit(".", 1)[0] == name)]
    return hits[0] if hits else None


def import_export(filepath, context=None):
    """Import a rigged vdanim export and attach the view-dependent data to its armature
    (returned). ValueError (with what to do) for a file that is not a rigged vdanim export."""
    context = context or bpy.context
    doc = read_document(filepath)
    ext = (doc.get("extensions") or {}).get(EXTENSION)
    if not isinstance(ext, dict):
        raise ValueError(f"{filepath}: no {EXTENSION} extension; export it with vdanim export")
    if ext.get("form") != "rigged":
        raise ValueError(f"{filepath}: a baked export; it plays in Blender's own glTF importer "
                         "(File > Import > glTF) — the add-on is for rigged exports "
                         "(vdanim export --form rigged)")
    nodes = doc["nodes"]
    before = set(bpy.data.objects)
    if bpy.ops.import_scene.gltf(filepath=str(filepath)) != {"FINISHED"}:
        raise ValueError(f"{filepath}: Blender's glTF importer failed")
    new = [o for o in bpy.data.objects if o not in before]
    mesh_obj = _named(new, nodes[ext["mesh"]].get("name", ""), "MESH")
    mod = mesh_obj and next((m for m in mesh_obj.modifiers if m.type == "ARMATURE"), None)
    if mod is None or mod.object is None:
        raise ValueError(f"{filepath}: the importer made no skinned character mesh")
    arm = mod.object
    # the joints, and with squash and stretch each joint's :stretch and :skin nodes (bones
    # too: Blender's importer makes every node between the armature and a skin joint a bone)
    posed = list(ext["joints"])
    if "stretch" in ext:
        posed += [a for a, _ in ext["stretch"]["nodes"]] + [b for _, b in ext["stretch"]["nodes"]]
    bones = [nodes[n]["name"] for n in posed]
    missing = [b for b in bones if b not in arm.data.bones]
    if missing:
        raise ValueError(f"{filepath}: the armature lacks the bones {missing[:3]}")
    parent_of = {c: i for i, nd in enumerate(nodes) for c in nd.get("children", [])}
    joint_index = {n: j for j, n in enumerate(ext["joints"])}
    parents = [joint_index.get(parent_of.get(n), -1) for n in ext["joints"]]
    scene = context.scene
    fps = scene.render.fps / scene.render.fps_base
    data = {"ext": ext, "bones": bones, "parents": parents,
            "restTranslations": [nodes[n].get("translation", [0.0, 0.0, 0.0])
                                 for n in ext["joints"]],
            "mesh": mesh_obj.name, "fps": fps,
            "importMatrix": [list(r) for r in arm.matrix_world]}
    # the importer makes the first animation active (a key pose) and stashes the rest in
    # muted NLA tracks: the add-on drives the pose, so none stays active
    for idb in (arm, mesh_obj.data.shape_keys):
        if idb is not None and idb.animation_data is not None:
            idb.animation_data.action = None
            for track in idb.animation_data.nla_tracks:
                track.mute = True
    if mesh_obj.data.shape_keys is not None:
        for kb in mesh_obj.data.shape_keys.key_blocks[1:]:
            kb.slider_min, kb.slider_max = -10.0, 10.0
    for pb in arm.pose.bones:
        pb.rotation_mode = "QUATERNION"
    path = ext.get("cameraPath") or {}
    cam = _named(new, nodes[path["node"]].get("name", ""), "CAMERA") if "node" in path else None
    if cam is not None:
        action = bpy.data.actions.get(doc["animations"][path["animation"]].get("name", ""))
        if action is not None:
            cam.animation_data_create()
            cam.animation_data.action = action
            for track in cam.animation_data.nla_tracks:
                track.mute = True
        if scene.camera is None:
            scene.camera = cam
    ends = [s["end"] for s in ext.get("segments", [])]
    if ends:
        scene.frame_start, scene.frame_end = 0, max(1, round(max(ends) * fps))
    arm[PROP] = json.dumps(data)
    arm.vdanim_timeline = bool(ends)
    update(scene)
    return arm


class _Character:
    """One imported character's runtime: the view-dependent data and, per pose bone, the
    constant matrices that turn a joint's glTF skin matrix into the bone's ``matrix_basis``.

    With Q = A₀⁻¹·C (C the glTF → Blender axes, A₀ the armature's world matrix at import) a
    joint's skin matrix in armature space is G_j = Q·M_j·Q⁻¹, and Blender's armature deforms
    by ``pose_j · R_j⁻¹`` (R_j = ``bone.matrix_local``) with ``pose_j = pose_p · R_p⁻¹ · R_j ·
    basis_j``; so ``basis_j = R_j⁻¹ · Q · (M_p⁻¹ M_j) · Q⁻¹ · R_j`` — whatever rest
    orientation the importer gave the bones."""

    def __init__(self, arm, data: dict):
        ext = data["ext"]
        mesh = bpy.data.objects.get(data["mesh"])
        keys = mesh.data.shape_keys if mesh is not None else None
        self.mesh_name = data["mesh"]
        self.n_morphs = len(keys.key_blocks) - 1 if keys is not None else 0
        self.runtime = runtime.Runtime(ext, self.n_morphs)
        self.skeleton = runtime.Skeleton(data["parents"], ext["restRotations"],
                                         data["restTranslations"], ext.get("stretch"))
        self.bones = data["bones"]
        self.origin = np.asarray(ext["origin"], dtype=np.float64)
        self.fps = float(data["fps"])
        q = np.linalg.inv(np.asarray(data["importMatrix"], dtype=np.float64)) @ GLTF_TO_BLENDER
        self.q_inv = np.linalg.inv(q)
        R = np.stack([np.asarray(arm.data.bones[b].matrix_local, dtype=np.float64)
                      for b in self.bones])
        self.left = np.linalg.inv(R) @ q
        self.right = self.q_inv @ R
        self.last = None

    def direction(self, arm, camera) -> np.ndarray:
        """The view direction, glTF frame: the camera's position in the character's frame
        (the armature as it was at import) minus ``origin``."""
        p = np.linalg.inv(np.asarray(arm.matrix_world, dtype=np.float64)) @ np.append(
            np.asarray(camera.matrix_world.translation, dtype=np.float64), 1.0)
        return (self.q_inv @ p)[:3] - self.origin

    def apply(self, arm, scene, depsgraph=None) -> bool:
        """Set the pose and the shape keys for the scene's camera and frame; False when
        nothing changed (or there is no camera)."""
        cam = scene.camera
        if cam is None:
            return False
        if depsgraph is not None:
            cam, arm_eval = cam.evaluated_get(depsgraph), arm.evaluated_get(depsgraph)
        else:
            arm_eval = arm
        d = self.direction(arm_eval, cam)
        if not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-9:
            return False
        t = ((scene.frame_current + scene.frame_subframe) / self.fps
             if arm.vdanim_timeline else None)
        state_key = (tuple(np.round(d, 12)), t)
        if state_key == self.last:
            return False
        self.last = state_key
        morphs, root, quats, scales = self.runtime.state(d, t)
        basis = self.left @ self.skeleton.relative(root, quats, scales) @ self.right
        mesh = bpy.data.objects.get(self.mesh_name)
        keys = mesh.data.shape_keys if mesh is not None else None
        if keys is not None:
            for m, kb in enumerate(keys.key_blocks[1:]):
                if abs(kb.value - morphs[m]) > 1e-12:
                    kb.value = float(morphs[m])
        for name, B in zip(self.bones, basis, strict=True):
            arm.pose.bones[name].matrix_basis = Matrix(B.tolist())
        return True


def _character(arm):
    raw = arm.get(PROP)
    if not isinstance(raw, str):
        return None
    hit = _cache.get(arm.as_pointer())
    if hit is None or hit[0] != raw:
        hit = (raw, _Character(arm, json.loads(raw)))
        _cache[arm.as_pointer()] = hit
    return hit[1]


def update(scene, depsgraph=None) -> int:
    """Drive every vdanim character of ``scene`` from its active camera (the handlers call
    this; call it yourself after changing things from a script). Returns how many changed."""
    global _busy
    if _busy:
        return 0
    _busy = True
    try:
        changed = 0
        for obj in scene.objects:
            if obj.type == "ARMATURE" and PROP in obj:
                ch = _character(obj)
                if ch is not None and ch.apply(obj, scene, depsgraph):
                    changed += 1
        return changed
    finally:
        _busy = False


def _refresh(self, context):
    ch = _character(self)
    if ch is not None:
        ch.last = None
        update(context.scene)


@persistent
def _on_frame_change(scene, depsgraph=None):
    update(scene, depsgraph)


@persistent
def _on_depsgraph_update(scene, depsgraph=None):
    update(scene, depsgraph)


@persistent
def _on_load(*_args):
    _cache.clear()


class IMPORT_SCENE_OT_vdanim(bpy.types.Operator, ImportHelper):
    """Import a rigged vdanim export; the character follows the active camera"""

    bl_idname = "import_scene.vdanim"
    bl_label = "Import vdanim export"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".glb"
    filter_glob: StringProperty(default="*.glb;*.gltf", options={"HIDDEN"})

    def execute(self, context):
        try:
            arm = import_export(self.filepath, context)
        except (ValueError, OSError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"vdanim: {arm.name} follows the active camera")
        return {"FINISHED"}


class VIEW3D_PT_vdanim(bpy.types.Panel):
    bl_label = "vdanim"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "vdanim"

    @classmethod
    def poll(cls, context):
        obj = context.object
        return obj is not None and obj.type == "ARMATURE" and PROP in obj

    def draw(self, context):
        obj = context.object
        self.layout.prop(obj, "vdanim_timeline")
        cam = context.scene.camera
        self.layout.label(text=f"camera: {cam.name if cam else 'none (set one)'}")


def _menu(self, context):
    self.layout.operator(IMPORT_SCENE_OT_vdanim.bl_idname,
                         text="vdanim rigged export (.glb/.gltf)")


_classes = (IMPORT_SCENE_OT_vdanim, VIEW3D_PT_vdanim)
_handlers = ((bpy.app.handlers.frame_change_post, _on_frame_change),
             (bpy.app.handlers.depsgraph_update_post, _on_depsgraph_update),
             (bpy.app.handlers.load_post, _on_load))


def register():
    for c in _classes:
        bpy.utils.register_class(c)
    bpy.types.Object.vdanim_timeline = BoolProperty(
        name="Follow the shot's timeline",
        description="Play the export's timeline with the scene's frames (off: the static "
                    "view-dependent model, the camera alone decides)",
        default=True, update=_refresh)
    bpy.types.TOPBAR_MT_file_import.append(_menu)
    for lst, fn in _handlers:
        if fn not in lst:
            lst.append(fn)


def unregister():
    for lst, fn in _handlers:
        if fn in lst:
            lst.remove(fn)
    bpy.types.TOPBAR_MT_file_import.remove(_menu)
    del bpy.types.Object.vdanim_timeline
    for c in reversed(_classes):
        bpy.utils.unregister_class(c)
    _cache.clear()
