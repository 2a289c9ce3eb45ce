"""What the editor's page is sent: the project and each sketch's state as JSON, and the
meshes as float32 arrays (:mod:`vdanim.editor.binary`).

The browser draws the mesh from the posed lattice, as the rig evaluates it
(:meth:`vdanim.rig.Rig.deformed_vertices`)::

    mesh = B · lattice + w ∘ (B · offsets)

``B`` the binding (each vertex's 4 lattice corners and barycentric weights, sent once by
:func:`character_arrays`), ``lattice`` the posed lattice, ``offsets`` the key deformation's
world lattice offsets and ``w`` its radial-decay weights (all 1 when absent) — so a drag
sends ``L × 3`` floats, not ``V × 3``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vdanim import __version__
from vdanim.camera import MODELS, Camera
from vdanim.dffd import parse_points, point_positions
from vdanim.editor.session import VIEW_DIRECTIONS, Session, SketchResults
from vdanim.pose import Pose
from vdanim.project import Project
from vdanim.project.schema import CAMERA_MODELS, SketchSpec, point_to_json
from vdanim.render.camera_gl import gl_camera
from vdanim.render.culling import cull_order
from vdanim.rig import KeyDeformation, Rig

__all__ = ["project_state", "sketch_state", "character_arrays", "mesh_arrays", "camera_json",
           "mark_ticks", "camera_models", "alternatives_json", "stretch_json"]


def camera_models() -> list[str]:
    """The camera models a sketch may choose, as this vdanim has them (the project schema's,
    then any further model of :data:`vdanim.camera.MODELS`)."""
    return list(dict.fromkeys([*CAMERA_MODELS, *MODELS]))


def project_state(session: Session) -> dict[str, Any]:
    """JSON: the project, its character (joint tree, surface points), the choices the page
    offers (camera models, views), the shot settings and the undo state."""
    proj = session.project
    ch = proj.character()
    sk = ch.skeleton
    rig = proj.rig()
    sketches = []
    for s in proj.sketches:
        sketches.append({"name": s.name, "size": list(s.size), "camera_model": s.camera_model,
                         "rigid_marks": len(s.rigid_marks), "joint_marks": len(s.joint_marks),
                         "point_marks": len(s.point_marks), "image": s.image is not None})
    return {
        "vdanim": __version__, "name": proj.name, "folder": str(proj.root),
        "generation": session.generation, "sketches": sketches,
        "character": {
            "source": proj.character_spec.source, "joints": list(sk.names),
            "parents": [int(p) for p in sk.parents],
            "artificial": [bool(a) for a in sk.artificial],
            "rest": sk.rest_positions.tolist(),
            "surface_points": list(ch.surface_points.names),
            "vertices": ch.n_vertices, "faces": len(ch.faces),
            "height_m": float(np.ptp(ch.vertices[:, 1])),
        },
        "lattice": {"vertices": rig.lattice.n_vertices, "cells": rig.lattice.n_cells,
                    "cell_size_m": float(rig.lattice.cell_size),
                    "options": dict(proj.character_spec.lattice),
                    "file": proj.character_spec.lattice_file},
        "camera_models": camera_models(),
        # issue 10's view hints: sent to the project only when the schema has the field
        "views": list(VIEW_DIRECTIONS), "view_hint_field": session.hint_field,
        "view_sphere": dict(proj.view_sphere), "render": dict(proj.render),
        "camera_path": proj.camera_path_spec, "timeline": proj.timeline_spec,
        "history": session.history.summary(),
    }


def camera_json(camera: Camera, size: tuple[int, int], points: np.ndarray) -> dict[str, Any]:
    """JSON of a camera for the page: P, the model, and the OpenGL clip matrix (row-major
    4 × 4, :func:`vdanim.render.camera_gl.gl_camera`, y not flipped: the page flips it)
    whose depth range holds ``points`` (N, 3)."""
    g = gl_camera(camera, size, points)
    return {"model": camera.model, "P": camera.P.tolist(), "clip": g.clip.tolist(),
            "affine": bool(camera.is_affine), "eye": g.eye.tolist()}


def _point_labels(spec: SketchSpec) -> list[str]:
    out = []
    for p, _ in spec.point_marks:
        out.append(f"vertex {p}" if isinstance(p, int) else str(p) if isinstance(p, str)
                   else f"face {p[0]}")
    return out


def mark_ticks(rig: Rig, spec: SketchSpec, camera: Camera, pose: Pose,
               deformation: KeyDeformation | None) -> list[dict[str, Any]]:
    """Each mark of the sketch and where the result puts it, through ``camera``: rigid marks
    on the rest character (the camera's marks), joint marks on the posed skeleton, point
    marks on the deformed mesh (as the match sheet draws them)."""
    ch = rig.character
    out: list[dict[str, Any]] = []
    names = set(ch.skeleton.names) | set(ch.surface_points.names)
    rigid = [n for n in spec.rigid_marks if n in names]
    if rigid:
        x = camera.project(ch.marker_positions(rigid))
        out += [{"kind": "rigid", "name": n, "mark": list(spec.rigid_marks[n]),
                 "model": x[i].tolist()} for i, n in enumerate(rigid)]
    joints = [n for n in spec.joint_marks if n in ch.skeleton.names]
    if joints:
        x = camera.project(ch.marker_positions(joints, pose))
        out += [{"kind": "joint", "name": n, "mark": list(spec.joint_marks[n]),
                 "model": x[i].tolist()} for i, n in enumerate(joints)]
    if spec.point_marks:
        mesh = rig.deformed_vertices(pose, deformation)
        specs = []
        for p, _ in spec.point_marks:
            if isinstance(p, str):
                i = ch.surface_points.index(p)
                specs.append((int(ch.surface_points.faces[i]),
                              tuple(float(b) for b in ch.surface_points.barycentric[i])))
            else:
                specs.append(p)
        X = point_positions(parse_points(specs, ch.n_vertices, len(ch.faces)), mesh, ch.faces)
        x = camera.project(X)
        for k, ((p, xy), label) in enumerate(zip(spec.point_marks, _point_labels(spec),
                                                 strict=True)):
            out.append({"kind": "point", "name": label, "point": point_to_json(p),
                        "index": k, "mark": list(xy), "model": x[k].tolist(),
                        "position": X[k].tolist()})
    for t in out:
        t["residual_px"] = float(np.hypot(t["mark"][0] - t["model"][0],
                                          t["mark"][1] - t["model"][1]))
    return out


def _report(rep: Any) -> dict[str, Any] | None:
    return None if rep is None else rep.to_dict()


def alternatives_json(rep: Any, joints: np.ndarray) -> list[dict[str, Any]]:
    """The camera stage's mirror views (its report's ``alternatives``, best first), each with
    its viewpoint (and in words), its RMS and ``joints`` (J, 3) projected through it — for
    the page to draw them side by side."""
    out = []
    for i, alt in enumerate([] if rep is None else rep.info.get("alternatives") or []):
        cam = Camera.from_dict(alt["camera"])
        out.append({"index": i, "viewpoint": alt["viewpoint"],
                    "viewpoint_words": alt["viewpoint_words"], "rms_px": alt["rms_px"],
                    "joints_px": cam.project(joints).tolist()})
    return out


def stretch_json(spec: SketchSpec, pose_report: Any) -> dict[str, Any]:
    """The stretch fit of a sketch: its setting (true, false or null: on for an 'auto'
    sketch with joint marks), whether the pose stage fits it, and the bone scales it found
    ({joint: scale}, the bones changed by more than 1 %)."""
    return {"setting": spec.stretch, "on": bool(spec.sketch().fits_stretch),
            "bone_scales": dict((pose_report.info.get("bone_scales") or {})
                                if pose_report is not None else {})}


def sketch_state(session: Session, name: str) -> dict[str, Any]:
    """JSON of one sketch: its spec (marks and options), each stage's report or error, the
    camera to draw through (the guess view's until one is recovered), every joint projected
    through it at the pose (where unplaced marks start), and every mark's tick."""
    proj = session.project
    res: SketchResults = session.results(name)
    spec = res.spec
    rig = proj.rig()
    ch = rig.character
    cam = res.view_camera
    pose = res.pose if res.pose is not None else Pose.rest(ch.skeleton)
    lattice = rig.posed_lattice(pose)
    joints3d = ch.skeleton.joint_positions(pose)
    return {
        "name": spec.name, "spec": spec.to_dict(), "size": list(spec.size),
        "image": spec.image is not None, "view": session.view_of(spec),
        "generation": session.generation,
        "camera": {"report": _report(res.camera_report), "error": res.camera_error,
                   "guess": res.camera is None, "hand_set": spec.camera is not None,
                   "alternatives": alternatives_json(res.camera_report,
                                                     ch.skeleton.rest_positions),
                   **camera_json(cam, spec.size, lattice)},
        "pose": {"report": _report(res.pose_report), "error": res.pose_error,
                 "hand_set": spec.pose is not None,
                 "root": pose.root.tolist(), "rotations": pose.rotations.tolist()},
        "stretch": stretch_json(spec, res.pose_report),
        "deformation": {"report": _report(res.deformation_report),
                        "error": res.deformation_error, "present": res.deformation is not None},
        "chains": [list(c) for c in res.plan.values()],
        "joints_px": cam.project(joints3d).tolist(),
        "rest_joints_px": cam.project(ch.skeleton.rest_positions).tolist(),
        "surface_px": (cam.project(ch.surface_point_positions(
            rig.deformed_vertices(pose, res.deformation))).tolist()
            if len(ch.surface_points) else []),
        "ticks": mark_ticks(rig, spec, cam, pose, res.deformation)
        if res.camera is not None else [],
    }


def character_arrays(proj: Project) -> dict[str, np.ndarray]:
    """The arrays the page keeps for the whole session: the rest mesh (``vertices`` (V, 3),
    ``faces`` (F, 3)), its binding in the lattice (``corners`` (V, 4), ``bary`` (V, 4)),
    the rest lattice (``lattice`` (L, 3), ``tets`` (T, 4), ``cell_bones`` (T,)) and the rest
    joints (``joints`` (J, 3)); and the 3D view's draw order (:func:`vdanim.render.culling.
    cull_order`, as vdanim's renderer culls): ``draw_faces`` (F, 3) the faces of closed,
    consistently wound parts first, each turned to face outward (drawn one-sided), then the
    rest (two-sided), ``draw_index`` (F,) the face of ``faces`` each row is, ``draw_closed``
    (1,) how many rows are one-sided. Picks and marks speak of ``faces``' numbering."""
    rig = proj.rig()
    lat = rig.lattice
    order = cull_order(rig.faces, rig.vertices)
    return {"vertices": rig.vertices, "faces": rig.faces,
            "draw_faces": order.faces, "draw_index": order.index,
            "draw_closed": np.array([order.n_closed]), "corners": rig.binding.corners,
            "bary": rig.binding.bary, "lattice": lat.vertices, "tets": lat.tets,
            "cell_bones": lat.cell_bones, "nodes": lat.nodes,
            "joints": rig.skeleton.rest_positions}


def mesh_arrays(rig: Rig, pose: Pose, deformation: KeyDeformation | None
                ) -> dict[str, np.ndarray]:
    """The arrays of one posed (and deformed) mesh: ``lattice`` (L, 3) posed, ``joints``
    (J, 3), and with a key deformation ``offsets`` (L, 3) world offsets and, with decay,
    ``weights`` (V,) — see the module docstring."""
    blend = "linear" if deformation is None else deformation.blend
    out = {"lattice": rig.posed_lattice(pose, blend),
           "joints": rig.skeleton.joint_positions(pose)}
    if deformation is not None:
        out["offsets"] = deformation.to_world(rig.lattice, rig.skeleton, pose)
        if deformation.vertex_weights is not None:
            out["weights"] = deformation.vertex_weights
    return out
