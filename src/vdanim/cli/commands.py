"""The ``vdanim`` commands: each takes the parsed arguments and the
:class:`~vdanim.cli.base.Output` collector, runs the project's stages (app layer: no geometry
here) and returns an exit code. :mod:`vdanim.cli.parser` imports this module only when a
command runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vdanim.cli.base import (
    EXIT_FAILED,
    EXIT_OK,
    NotAvailableError,
    Output,
    vec,
)
from vdanim.demo import run_demo
from vdanim.editor import serve
from vdanim.errors import InputError
from vdanim.export.bundles import write_blender_addon, write_viewer
from vdanim.export.project_export import check_export_path, export_project
from vdanim.io.jsonfile import read_json
from vdanim.io.meshfile import write_obj
from vdanim.project import (
    MarksUpdate,
    ProjectError,
    create_project,
    edit_project,
    load_project,
    read_marks_file,
)
from vdanim.project.diagnose import RmsLimit, diagnose, figure_height_px
from vdanim.project.keypoints import MANNEQUIN_MAP, MANNEQUIN_RIGID, KeypointMap, read_mapping
from vdanim.project.output import render_animation, render_sheet

__all__ = ["new", "add_sketch", "mark", "status", "stage", "build", "render", "sheet",
           "export", "not_yet", "demo", "edit"]


# ------------------------------------------------------------------------------------------
# project set-up: new, add-sketch, mark, status
# ------------------------------------------------------------------------------------------
def new(args: argparse.Namespace, out: Output) -> int:
    proj = create_project(args.folder, args.character, skeleton=args.skeleton, name=args.name)
    ch, lat = proj.character(), proj.rig().lattice
    out.data.update(project=str(proj.root), character=proj.character_spec.source,
                    joints=ch.skeleton.n_joints, vertices=ch.n_vertices,
                    lattice_vertices=lat.n_vertices, lattice_cells=lat.n_cells)
    out.line(f"created {proj.file}")
    out.line(f"  character {proj.character_spec.source}: {ch.skeleton.n_joints} joints, "
             f"{ch.n_vertices} vertices; lattice {lat.n_cells} cells, "
             f"{lat.n_vertices} vertices")
    out.line(f"  next: vdanim add-sketch {args.folder} SKETCH.png")
    return EXIT_OK


def _sketch_options(args: argparse.Namespace) -> dict[str, Any]:
    """The sketch options given on the command line (those left out: not given)."""
    out: dict[str, Any] = {}
    if getattr(args, "view", None) is not None:
        out["view"] = list(args.view) if isinstance(args.view, tuple) else args.view
    for arg, key in (("view_tolerance", "view_tolerance_deg"), ("stretch", "stretch"),
                     ("silhouette", "silhouette"),
                     ("robust", "robust"), ("threshold", "threshold"),
                     ("camera_model", "camera_model"), ("refine_camera", "refine_camera")):
        v = getattr(args, arg, None)
        if v is not None:
            out[key] = v
    return out


def _describe(s: Any) -> str:
    bits = [f"{s.camera_model} camera"]
    if s.view is not None:
        bits.append(f"seen from the {s.view}" if isinstance(s.view, str)
                    else f"seen from {vec(s.view)}")
    if s.refine_camera:
        bits.append("camera refined with the pose")
    if s.stretch:
        bits.append("bones stretched to the drawing")
    if s.silhouette:
        bits.append("outline fitted to the drawn figure")
    if s.robust:
        bits.append("robust")
    return ", ".join(bits)


def add_sketch(args: argparse.Namespace, out: Output) -> int:
    opts = _sketch_options(args)
    extra = {k: opts[k] for k in ("view", "stretch", "silhouette") if k in opts}
    if "view_tolerance_deg" in opts:
        extra["view_tolerance_deg"] = opts["view_tolerance_deg"]
    with edit_project(args.folder) as proj:   # under the write lock; saved at the end
        s = proj.add_sketch(args.image, args.name, camera_model=args.camera_model,
                            scale=args.scale, refine_camera=args.refine_camera, **extra)
        if opts.get("robust") or "threshold" in opts:
            s = proj.set_marks(s.name, MarksUpdate(robust=opts.get("robust"),
                                                   threshold=opts.get("threshold")),
                               source="the command line")
    out.data.update(project=str(proj.root), sketch=s.name, image=s.image, size=list(s.size),
                    camera_model=s.camera_model, refine_camera=s.refine_camera, view=s.view,
                    stretch=s.stretch, silhouette=s.silhouette)
    out.line(f"added sketch {s.name!r}: {s.image}, {s.size[0]}×{s.size[1]} px, {_describe(s)}")
    out.line(f"  next: vdanim mark {args.folder} {s.name} MARKS.json")
    return EXIT_OK


def _mapping(proj: Any, path: str | None) -> KeypointMap | None:
    """The keypoint mapping: the file given, else the mannequin's built-in one, else None."""
    if path is not None:
        return read_mapping(read_json(path, error=ProjectError), path)
    if proj.character_spec.source.strip().lower().startswith("mannequin"):
        return KeypointMap(MANNEQUIN_MAP, MANNEQUIN_RIGID)
    return None


def mark(args: argparse.Namespace, out: Output) -> int:
    proj = load_project(args.folder)
    update = read_marks_file(args.marks, mapping=_mapping(proj, args.mapping),
                             person=args.person)
    opts = _sketch_options(args)       # the flags win over the marks file's fields
    if opts:
        update = dataclasses.replace(update, **opts)
    with edit_project(args.folder) as proj:   # checked, then saved, under the write lock
        s = proj.set_marks(args.sketch, update, replace_all=args.replace,
                           source=str(args.marks))
    scaled = update.image_size is not None and tuple(update.image_size) != tuple(s.size)
    out.data.update(project=str(proj.root), sketch=s.name, read=update.count,
                    rigid_marks=len(s.rigid_marks), joint_marks=len(s.joint_marks),
                    point_marks=len(s.point_marks), rescaled=scaled,
                    refine_camera=s.refine_camera, camera_model=s.camera_model, view=s.view,
                    stretch=s.stretch, silhouette=s.silhouette, format=update.format,
                    unmapped=list(update.unmapped))
    src = "" if update.format == "vdanim" else (
        f" ({update.format}, person {update.person} of {update.people})")
    out.line(f"sketch {s.name!r}: read {update.count} marks from {args.marks}{src}"
             + (f" (rescaled from {update.image_size[0]}×{update.image_size[1]} px)"
                if scaled else "")
             + ("; replaced the old marks" if args.replace else ""))
    if update.unmapped:
        shown = ", ".join(update.unmapped[:10]) + (" …" if len(update.unmapped) > 10 else "")
        out.line(f"  left out (no joint in the mapping): {shown}")
    out.line(f"  now {len(s.rigid_marks)} rigid, {len(s.joint_marks)} joint, "
             f"{len(s.point_marks)} point marks; {_describe(s)}")
    return EXIT_OK


def status(args: argparse.Namespace, out: Output) -> int:
    proj = load_project(args.folder)
    ch = proj.character()
    rows = []
    out.line(f"project {proj.name!r} ({proj.root}): character {proj.character_spec.source}, "
             f"{len(proj.sketches)} sketch(es)")
    for s in proj.sketches:
        cached = proj.cached_stages(s.name)
        rows.append({"sketch": s.name, "image": s.image, "size": list(s.size),
                     "camera_model": s.camera_model, "rigid_marks": len(s.rigid_marks),
                     "joint_marks": len(s.joint_marks), "point_marks": len(s.point_marks),
                     "cached": cached})
        done = ", ".join(k for k, v in cached.items() if v) or "nothing"
        out.line(f"  {s.name:<12} {s.camera_model:<17} {len(s.rigid_marks):3d} rigid "
                 f"{len(s.joint_marks):3d} joint {len(s.point_marks):3d} point marks   "
                 f"cached: {done}")
    out.data.update(project=str(proj.root), name=proj.name, sketches=rows)
    if args.joints:
        out.data["joints"] = list(ch.skeleton.names)
        out.data["surface_points"] = list(ch.surface_points.names)
        out.line("joints: " + " ".join(ch.skeleton.names))
        if len(ch.surface_points):
            out.line("surface points: " + " ".join(ch.surface_points.names))
    return EXIT_OK


# ------------------------------------------------------------------------------------------
# the stages: camera, pose, deform, build
# ------------------------------------------------------------------------------------------
def _report_line(r: Any) -> str:
    i = r.info
    tag = " [cached]" if r.cached else ""
    if r.stage == "camera":
        extra = f"viewpoint {vec(i['viewpoint'])}"
        if i.get("viewpoint_words"):
            extra += f" ({i['viewpoint_words']})"
        if i.get("rejected"):
            extra += f"  rejected {', '.join(i['rejected'])}"
        if i.get("hand_corrected"):
            extra += "  (hand-set camera)"
        if i.get("alternatives"):
            extra += f"  {len(i['alternatives'])} mirror view(s) fit as well"
        chosen = i["model"]
        if i.get("requested_model"):
            chosen += f" (chosen by {i['requested_model']})"
        head = f"{chosen} camera from {i['marks']} rigid marks"
    elif r.stage == "pose":
        if i.get("note"):
            return f"  {r.sketch:<12} pose: {i['note']}{tag}"
        n = len(i.get("chains", []))
        head = f"pose from {i['marks']} joint marks"
        extra = (f"{n} chains, {i.get('iterations', 0)} IK iterations"
                 if "chains" in i else "(hand-set pose)")
        if i.get("unreachable"):
            extra += f"  unreachable: {', '.join(i['unreachable'])}"
        rc = i.get("refined_camera")
        if rc:
            head = f"camera and pose from {i['marks']} marks"
            extra += (f"; refined {rc['model']} camera: rms {rc['rms_px']:.2f} px, max "
                      f"{rc['max_px']:.2f} px over {rc['marks']} marks, viewpoint "
                      f"{vec(rc['viewpoint'])}"
                      + (f" ({rc['viewpoint_words']})" if rc.get("viewpoint_words") else ""))
        if i.get("bone_scales"):
            most = sorted(i["bone_scales"].items(), key=lambda kv: -abs(math.log(kv[1])))
            shown = ", ".join(f"{k} ×{v:.2f}" for k, v in most[:4])
            more = " …" if len(i["bone_scales"]) > 4 else ""
            extra += f"; bones stretched: {shown}{more}"
    else:
        if i.get("note"):
            return f"  {r.sketch:<12} deformation: {i['note']}{tag}"
        head = f"deformation from {i['marks']} point marks"
        extra = (f"{i['iterations']} iterations, lattice moved ≤ "
                 f"{1000 * i['max_offset_m']:.1f} mm")
        if "iou" in i:
            head = ("deformation from the drawn outline" if not i["marks"] else
                    f"deformation from the drawn outline and {i['marks']} point marks")
            if not i["marks"]:
                line = (f"  {r.sketch:<12} {head}: silhouette IoU {i['iou']:.2f} (was "
                        f"{i['iou_before']:.2f}), outline {i['contour_px']:.1f} px off (was "
                        f"{i['contour_px_before']:.1f}); {i['iterations']} iterations{tag}")
                return "\n".join([line] + [f"  {'':<12} warning: {w}" for w in r.warnings])
            extra = (f"silhouette IoU {i['iou']:.2f} (was {i['iou_before']:.2f}), outline "
                     f"{i['contour_px']:.1f} px off (was {i['contour_px_before']:.1f}); "
                     + extra)
    line = (f"  {r.sketch:<12} {head}: rms {r.rms_px:.2f} px, max {r.max_px:.2f} px   "
            f"{extra}{tag}")
    return "\n".join([line] + [f"  {'':<12} warning: {w}" for w in r.warnings])


def _check(proj: Any, reports: Sequence[Any], max_rms: str, out: Output) -> int:
    """Exit 1 when a stage's RMS is above the limit (per sketch, in pixels when the limit is
    relative to the figure's size), saying what the residual comes from."""
    limit = RmsLimit.parse(max_rms)
    bad = []
    limits = {}
    for r in reports:
        px = limit.pixels(figure_height_px(proj.sketch(r.sketch)))
        limits[f"{r.sketch}:{r.stage}"] = px
        if r.rms_px > px:
            bad.append((r, px))
    out.data["max_rms"] = str(limit)
    out.data["max_rms_px"] = limits
    out.data["failed"] = [f"{r.sketch}:{r.stage}" for r, _ in bad]
    out.data["why"] = {}
    for r, px in bad:
        why = diagnose(proj, r)
        out.data["why"][f"{r.sketch}:{r.stage}"] = why
        rel = f" ({limit})" if limit.unit == "%" else ""
        out.line(f"  CHECK FAILED: {r.sketch} {r.stage} rms {r.rms_px:.2f} px > {px:.2f} px"
                 f"{rel}: {why} (or pass --max-rms)")
    return EXIT_FAILED if bad else EXIT_OK


def stage(args: argparse.Namespace, out: Output) -> int:
    """``vdanim camera|pose|deform``: one stage (``args.stage``) for the named sketches."""
    name = args.stage
    proj = load_project(args.folder)
    t0 = time.perf_counter()
    reports = []
    sketches = proj.select(args.sketches)
    out.line(f"{name} ({proj.name}):")
    for s in sketches:
        _, rep = getattr(proj, name)(s.name, recompute=args.recompute)
        reports.append(rep)
        out.line(_report_line(rep))
    out.data.update(project=str(proj.root), stage=name, results=[r.to_dict() for r in reports],
                    seconds=time.perf_counter() - t0)
    return _check(proj, reports, args.max_rms, out)


def build(args: argparse.Namespace, out: Output) -> int:
    proj = load_project(args.folder)
    t0 = time.perf_counter()
    proj.select(args.sketches)   # unknown names fail before anything is printed
    out.line(f"build ({proj.name}): camera → pose → deformation for each sketch")
    built = proj.build(args.sketches, recompute=args.recompute)
    for r in built.reports:
        out.line(_report_line(r))
    sph = built.sphere
    names = list(built.models)
    out.line(f"view sphere: {sph.n_keys} key viewpoints, rule {sph.kind!r}, sharpness "
             f"{sph.sharpness:g}")
    keys = []
    for n, m in built.models.items():
        keys.append({"sketch": n, "viewpoint": m.viewpoint.tolist(),
                     "deformed": m.deformation is not None})
        out.line(f"  {n:<12} key viewpoint {vec(m.viewpoint)}"
                 + ("  + key deformation" if m.deformation is not None else ""))
    V = sph.viewpoints
    if len(names) > 1:
        ang = np.degrees(np.arccos(np.clip(V @ V.T, -1, 1)))
        np.fill_diagonal(ang, np.inf)
        out.line(f"  nearest key viewpoints are {ang.min():.1f}° apart")
    if args.obj:
        folder = Path(args.obj)
        folder.mkdir(parents=True, exist_ok=True)
        ch = proj.character()
        files = []
        for k, (n, m) in zip(keys, built.models.items(), strict=True):
            k["obj"] = str(write_obj(folder / f"{n}.obj", m.mesh(proj.rig()), ch.faces))
            files.append(k["obj"])
        out.line(f"wrote {len(files)} key models (posed and deformed meshes, OBJ) to {folder}")
    out.data.update(project=str(proj.root), results=[r.to_dict() for r in built.reports],
                    view_sphere={"keys": keys, "kind": sph.kind,
                                 "sharpness": sph.sharpness},
                    seconds=time.perf_counter() - t0)
    # a sketch with point marks is matched by its deformation: a pose residual left for the
    # deformation to absorb (a stretched limb the skeleton cannot reach) is not a failure
    deformed = {n for n, m in built.models.items() if m.deformation is not None}
    checked = [r for r in built.reports if not (r.stage == "pose" and r.sketch in deformed)]
    return _check(proj, checked, args.max_rms, out)


# ------------------------------------------------------------------------------------------
# output: render, sheet
# ------------------------------------------------------------------------------------------
def render(args: argparse.Namespace, out: Output) -> int:
    formats = [f.strip() for f in args.format.split(",") if f.strip()]
    bad = [f for f in formats if f not in ("mp4", "gif", "png")]
    if bad or not formats:
        raise InputError(f"--format {args.format!r}: use mp4, gif and/or png, comma-separated")
    for opt, v in (("--fps", args.fps), ("--duration", args.duration)):
        if v is not None and not (np.isfinite(v) and v > 0):
            raise InputError(f"{opt} must be a positive number, got {v:g}")
    if args.frames is not None and args.frames < 1:
        raise InputError(f"--frames must be ≥ 1, got {args.frames}")
    proj = load_project(args.folder)
    built = proj.build()
    out_dir = Path(args.out) if args.out else proj.root / "render"
    written = render_animation(proj, built, out_dir, preset=args.preset, size=args.size,
                               fps=args.fps, duration=args.duration, frames=args.frames,
                               style=args.style, formats=formats)
    out.data.update(project=str(proj.root), **written)
    out.line(f"rendered {written['frames']} frames ({written['size'][0]}×"
             f"{written['size'][1]}, {written['fps']:g} fps, {written['style']}) of "
             f"{written['seconds_of_animation']:.2f} s along "
             f"{'the ' + args.preset + ' preset' if args.preset else 'the camera path'} in "
             f"{written['render_seconds']:.1f} s")
    for k in ("mp4", "gif", "png"):
        if k in written:
            out.line(f"  wrote {written[k]}")
    return EXIT_OK


def sheet(args: argparse.Namespace, out: Output) -> int:
    if not 16 <= args.panel <= 4096:
        raise InputError(f"--panel must be 16–4096 pixels, got {args.panel}")
    if args.out and Path(args.out).suffix.lower() != ".png":
        raise InputError(f"--out {args.out}: the match sheet is a PNG; give a path ending "
                          "in .png")
    proj = load_project(args.folder)
    built = proj.build()
    path = Path(args.out) if args.out else proj.root / "render" / "match_sheet.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    info = render_sheet(proj, built, path, panel=args.panel)
    out.data.update(project=str(proj.root), **info,
                    results=[r.to_dict() for r in built.reports])
    out.line(f"wrote the match sheet of {info['panels']} sketches: {path}")
    for r in built.reports:
        out.line(_report_line(r))
    return EXIT_OK


def export(args: argparse.Namespace, out: Output) -> int:
    if args.fps is not None and not (np.isfinite(args.fps) and args.fps > 0):
        raise InputError(f"--fps must be a positive number, got {args.fps:g}")
    path = check_export_path(args.out)      # before the build, so a bad path fails at once
    proj = load_project(args.folder)
    rep = export_project(proj, path, args.form, fps=args.fps,
                         max_influences=args.max_influences)
    data = rep.to_dict()
    out.line(f"exported the {rep.form} form: {rep.vertices} vertices, {rep.morph_targets} "
             f"morph targets, {rep.samples} samples, {rep.bytes / 1e6:.2f} MB in "
             f"{rep.seconds:.1f} s")
    for f in rep.files:
        out.line(f"  wrote {f}")
    if "skin" in rep.details:
        sk = rep.details["skin"]
        out.line(f"  skin: {sk['max_influences']} joints a vertex, {sk['max_mm']:.2f} mm at "
                 f"worst ({sk['rms_mm']:.2f} mm RMS) from vdanim's lattice over "
                 f"{sk['poses']} poses")
    if "max_error_mm" in rep.details:
        out.line(f"  every sample reproduces vdanim's frame to "
                 f"{rep.details['max_error_mm']:.2g} mm")
    for w in rep.warnings:
        out.line(f"  warning: {w}")
    if args.viewer:
        data["viewer"] = str(write_viewer(path))
        out.line(f"  wrote {data['viewer']} (open it in a browser)")
    if args.blender_addon:
        data["blender_addon"] = str(write_blender_addon(path.parent / "vdanim_import.zip"))
        out.line(f"  wrote {data['blender_addon']} (Blender: Edit > Preferences > Add-ons > "
                 "Install from Disk)")
    out.data.update(project=str(proj.root), **data)
    return EXIT_OK


# ------------------------------------------------------------------------------------------
# not yet (no command now); the demo; the editor
# ------------------------------------------------------------------------------------------
def not_yet(args: argparse.Namespace, out: Output) -> int:
    """A planned command: exit 3 saying what to use meanwhile (``args.what``,
    ``args.instead``)."""
    raise NotAvailableError(f"{args.what} is not available yet in vdanim; {args.instead}")


def demo(args: argparse.Namespace, out: Output) -> int:
    return run_demo(json_output=out.json, out_dir=args.out, camera_only=args.camera_only,
                    frames=args.frames, size=args.size, example=args.example, out=out)


def edit(args: argparse.Namespace, out: Output) -> int:
    """``vdanim edit``: serve the editor until Ctrl-C (:func:`vdanim.editor.serve`)."""
    if args.port is not None and not 1 <= args.port <= 65535:
        raise InputError(f"--port must be 1–65535, got {args.port}")
    load_project(args.folder)   # a missing or broken project fails before anything starts
    serve(args.folder, args.port, open_browser=not args.no_browser,
          say=(lambda line: None) if out.json else print)
    return EXIT_OK
