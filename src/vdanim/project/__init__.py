"""The project folder: ``project.json`` (versioned schema), the character asset, the sketches
and their marks, and a cache of derived results that can always be rebuilt.

Layout::

    my_project/
      project.json          the schema below; the only file a user edits by hand
      character/            the character asset, copied in by ``vdanim new`` (or "mannequin")
      sketches/             the sketch images (PNG/JPEG)
      cache/<sketch>/       camera-<key>.json, pose-<key>.json, deformation-<key>.npz

``project.json`` (schema 1; every field but ``format``, ``schema`` and ``character.source``
is optional and has the default shown)::

    {
      "format": "vdanim-project", "schema": 1, "name": "my_project",
      "character": {
        "source": "mannequin",                 # or a path relative to the folder (.glb, .obj …)
        "skeleton": null,                      # skeleton JSON for an OBJ/PLY mesh
        "surface_points": {"nose": {"face": 812, "barycentric": [0.2, 0.3, 0.5]}},
        "lattice": {"resolution": 16},         # options of vdanim.lattice.build_lattice:
                                               #   resolution, cell_size, dilation, fill,
                                               #   cell_bones, smoothing, max_influences,
                                               #   weights, separate, refine_error,
                                               #   max_cells, refine_boundaries,
                                               #   split_unrelated
        "lattice_file": null                   # a lattice saved in the project (.npz, the
                                               #   editor's hand edits) used instead
      },
      "sketches": [{
        "name": "front", "image": "sketches/front.png", "size": [512, 512],
        "camera_model": "projective",          # projective | affine | weak_perspective |
        "scale": null,                         #   orthographic (needs scale, px per metre)
        "robust": false,                       # RANSAC camera fit (rejects mis-clicks)
        "threshold": null,                     #   its inlier threshold, pixels (robust only)
        "refine_camera": false,                # refine camera and pose together on every
                                               #   mark (the pose stage; see below)
        "rigid_marks": {"Pelvis": [256.0, 300.5]},   # camera (paper §4.2), pixels
        "joint_marks": {"L_Wrist": [100.0, 80.0]},   # posing (Algorithm 1)
        "point_marks": [{"point": 1234, "xy": [90.0, 400.0]}],  # Algorithm 2; point is a
                                               #   vertex index, a surface point name or
                                               #   {"face": f, "barycentric": [b0, b1, b2]}
        "chains": null,                        # [[joint, …], …] or null (decomposed)
        "decay": null,                         # null | true | radius in metres
        "camera": null,                        # a hand-corrected camera (Camera.to_dict)
        "pose": null                           # a hand-corrected pose (Pose.to_dict)
      }],
      "view_sphere": {"sharpness": 1.0, "sharpening": "angular", "mode": "vertex",
                      "sketches": null},       # vdanim.viewsphere.ViewSphere's options;
                                               #   sketches: its keys (null: every sketch;
                                               #   the others are timeline keyframes only)
      "camera_path": {"preset": "orbit", "radius": 4.0, "elevation_deg": 15.0,
                      "duration": 4.0, "fov_deg": 40.0},   # or {"keys": [...]} (see below)
      "timeline": null,                        # null: one view-dependent segment over the
                                               #   camera path with the view sphere's keys;
                                               #   or {"segments": [...], "mode", "fade",
                                               #   "camera_path": the shot's own camera
                                               #   (default: camera_path)} — see below
      "render": {"size": [640, 640], "fps": 24, "style": "toon"}
    }

``refine_camera``: the pose stage starts from the camera stage's camera (fitted to the
rigid marks alone) and refines camera and pose together on every mark
(:func:`vdanim.posing.fit_camera_and_pose`); the refined camera is the sketch's camera from
then on (deformation, model, key viewpoint, sheet). A close projective camera fitted to a
torso alone trades focal length against distance; the limbs' marks settle it. A
hand-corrected ``camera`` or ``pose`` turns the joint fit off for that sketch, as does a
sketch without joint marks.

``timeline``: ``segments`` in time order, each ``{"kind": "ik", "start", "end", "keys":
[{"time", "pose" | "sketch" | "rest": true}, …]}`` or ``{"kind": "view_dependent", "start",
"end", "keyframes": [{"time", "sketches": [name, …]}, …], "sharpness"}`` (animated
view-dependent models: one view sphere per keyframe, each of its own sketches; no keyframes:
the view sphere's sketches); ``camera_path`` (same form as the top-level one) is the camera
the shot is seen through, so the top-level ``camera_path`` can stay the view sphere's orbit
(``vdanim render`` renders the timeline, ``--orbit`` the view sphere alone). The bundled
example's shot is made by ``examples/make_mannequin_example.py``.

Pixels are those of the sketch image (x right, y down, origin top-left), with its ``size``.
Loading validates every field and names the one at fault (``sketches[2].size``); a project
written with a newer schema is refused with a message saying so. Saves are atomic (temp file
+ rename, :mod:`vdanim.atomic`): an interrupted save leaves the previous ``project.json``.

Cache. Each stage's result is stored under ``cache/<sketch>/`` in a file named by a hash of
everything it depends on (vdanim's version, the character's geometry, skeleton, surface points
and lattice settings — the lattice format version and every build option, defaults included —
the sketch's marks and options, and the key of the stage before), so an
edit anywhere upstream makes it miss and the stage runs again; stale files are removed when a
new result is stored. Deleting ``cache/`` is always safe.

Concurrency. Every change to ``project.json`` is made under the project's write lock
(:func:`edit_project`: read afresh, change, check, write atomically), so concurrent commands
never lose an edit; a save is refused if the new file would not load back.

The package: :mod:`~vdanim.project.schema` (the fields and their validation),
:mod:`~vdanim.project.workspace` (:class:`Project`: save, sketches, marks, the character and its
rig), :mod:`~vdanim.project.folder` (create, load, edit under the write lock:
:mod:`~vdanim.project.lock`), :mod:`~vdanim.project.cache` (keys and storage),
:mod:`~vdanim.project.pipeline` (the stage engine run through the cache),
:mod:`~vdanim.project.scene` (camera path and timeline objects), :mod:`~vdanim.project.marks`
(marks files) and :mod:`~vdanim.project.output` (render jobs and match sheets).
"""

from vdanim.io.image import image_size
from vdanim.project.folder import create_project, edit_project, load_project
from vdanim.project.lock import project_lock
from vdanim.project.marks import MarksUpdate, read_marks_file
from vdanim.project.pipeline import BuildResult, StageReport
from vdanim.project.schema import (
    PROJECT_FILE,
    SCHEMA_VERSION,
    SKETCH_DIR,
    CharacterSpec,
    ProjectError,
    SketchSpec,
)
from vdanim.project.workspace import Project

__all__ = [
    "SCHEMA_VERSION",
    "PROJECT_FILE",
    "SKETCH_DIR",
    "ProjectError",
    "Project",
    "SketchSpec",
    "CharacterSpec",
    "StageReport",
    "BuildResult",
    "MarksUpdate",
    "create_project",
    "edit_project",
    "project_lock",
    "load_project",
    "read_marks_file",
    "image_size",
]
