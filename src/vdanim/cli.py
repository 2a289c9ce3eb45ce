"""The ``vdanim`` command: one subcommand per stage of the paper, each printing what it did
and how well (residuals in pixels). See ``docs/cli.md``.

Exit codes (scripts may rely on them):

====  ======================================================================================
0     success
1     a stage ran but failed its check (a residual above ``--max-rms``); results are kept
2     bad input: usage, a missing or broken project/marks/image file, degenerate marks
3     the feature is not available yet (``export``, ``edit``)
4     a dependency is missing (the renderer's OpenGL/moderngl, Pillow, ffmpeg)
5     internal error (a bug in vdanim: rerun with ``--debug`` and report the traceback)
130   interrupted (Ctrl-C)
141   the output pipe was closed (``vdanim … | head``)
====  ======================================================================================

Errors are one line on stderr — what went wrong, where, and what to do — unless ``--debug``
is given, which shows the traceback. With ``--json`` every command prints one JSON object on
stdout (``{"command": …, "ok": …, …}``), also on error (``"error"``, ``"exit_code"``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vdanim import __version__, interrupt
from vdanim.errors import VdanimError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
EXIT_NOT_AVAILABLE, EXIT_MISSING_DEPENDENCY, EXIT_INTERNAL = 3, 4, 5
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141   #: 128 + SIGPIPE, as a shell reports a command killed by a closed pipe

#: default check of the stage commands: RMS residual, pixels
DEFAULT_MAX_RMS = 5.0

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT",
           "EXIT_NOT_AVAILABLE", "EXIT_MISSING_DEPENDENCY", "EXIT_INTERNAL",
           "render_animation", "render_sheet"]


class NotAvailableError(VdanimError):
    """The feature is planned but not built yet (exit code 3)."""


class MissingDependencyError(VdanimError):
    """A package or system library the command needs is missing (exit code 4)."""


class _Out:
    """Collects the command's result; prints text lines as they come (unless --json)."""

    def __init__(self, command: str, json_mode: bool) -> None:
        self.command = command
        self.json = json_mode
        self.data: dict[str, Any] = {"command": command}

    def line(self, text: str = "") -> None:
        if not self.json:
            print(text, flush=True)

    def finish(self, code: int) -> int:
        if self.json:
            self.data["ok"] = code == EXIT_OK
            self.data["exit_code"] = code
            print(json.dumps(self.data, indent=2, default=_json_default))
        return code

    def finish_error(self, code: int, message: str) -> int:
        self.data["error"] = message
        return self.finish(code)


def _json_default(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(f"not JSON-serialisable: {type(v).__name__}")


def _vec(v: Sequence[float]) -> str:
    return "(" + ", ".join(f"{c:+.3f}" for c in v) + ")"


# ------------------------------------------------------------------------------------------
# project set-up: new, add-sketch, mark, status
# ------------------------------------------------------------------------------------------
def _cmd_new(args: argparse.Namespace, out: _Out) -> int:
    from vdanim.project import create_project

    proj = create_project(args.folder, args.character, skeleton=args.skeleton, name=args.name)
    ch = proj.character()
    out.data.update(project=str(proj.root), character=proj.character_spec.source,
                    joints=ch.skeleton.n_joints, vertices=ch.n_vertices,
                    lattice_vertices=ch.lattice.n_vertices, lattice_cells=ch.lattice.n_cells)
    out.line(f"created {proj.file}")
    out.line(f"  character {proj.character_spec.source}: {ch.skeleton.n_joints} joints, "
             f"{ch.n_vertices} vertices; lattice {ch.lattice.n_cells} cells, "
             f"{ch.lattice.n_vertices} vertices")
    out.line(f"  next: vdanim add-sketch {args.folder} SKETCH.png")
    return EXIT_OK


def _cmd_add_sketch(args: argparse.Namespace, out: _Out) -> int:
    from vdanim.project import load_project

    proj = load_project(args.folder)
    s = proj.add_sketch(args.image, args.name, camera_model=args.camera_model,
                        scale=args.scale, refine_camera=args.refine_camera)
    proj.save()
    out.data.update(project=str(proj.root), sketch=s.name, image=s.image, size=list(s.size),
                    camera_model=s.camera_model, refine_camera=s.refine_camera)
    out.line(f"added sketch {s.name!r}: {s.image}, {s.size[0]}×{s.size[1]} px, "
             f"{s.camera_model} camera"
             + ("; camera refined with the pose" if s.refine_camera else ""))
    out.line(f"  next: vdanim mark {args.folder} {s.name} MARKS.json")
    return EXIT_OK


def _cmd_mark(args: argparse.Namespace, out: _Out) -> int:
    from vdanim.project import load_project, read_marks_file

    proj = load_project(args.folder)
    update = read_marks_file(args.marks)
    if args.refine_camera is not None:   # the flag wins over the marks file's field
        update = dataclasses.replace(update, refine_camera=args.refine_camera)
    s = proj.set_marks(args.sketch, update, replace_all=args.replace)
    ch = proj.character()
    known = set(ch.skeleton.names) | set(ch.surface_points.names)
    unknown = sorted(n for n in (*s.rigid_marks, *s.joint_marks) if n not in known)
    if unknown:
        from vdanim.project import ProjectError

        raise ProjectError(f"{args.marks}: {', '.join(map(repr, unknown))} "
                           f"{'is not a joint' if len(unknown) == 1 else 'are not joints'} "
                           "or surface points of the character; fix the names (see "
                           f"`vdanim status {args.folder} --joints`)")
    scaled = update.image_size is not None and tuple(update.image_size) != tuple(s.size)
    new = ([(f"rigid mark {n!r}", s.rigid_marks[n]) for n in update.rigid]
           + [(f"joint mark {n!r}", s.joint_marks[n]) for n in update.joints]
           + [(f"point mark {i}", xy) for i, (_, xy) in
              enumerate(s.point_marks[len(s.point_marks) - len(update.points):])])
    w, h = s.size
    outside = [(what, xy) for what, xy in new if not (0 <= xy[0] <= w and 0 <= xy[1] <= h)]
    if outside:
        from vdanim.project import ProjectError

        what, xy = outside[0]
        more = f" (and {len(outside) - 1} more)" if len(outside) > 1 else ""
        how = (f", rescaled from image_size {update.image_size[0]}×{update.image_size[1]},"
               if scaled else "")
        raise ProjectError(
            f"{args.marks}: {what} at ({xy[0]:g}, {xy[1]:g}) px{how}{more} is outside the "
            f"{w}×{h} px sketch {s.name!r}; marks are pixels of the sketch (x right, y down "
            "from its top-left corner) — if you clicked on a resized copy, give that copy's "
            "size as \"image_size\"; nothing was saved")
    proj.save()
    out.data.update(project=str(proj.root), sketch=s.name, read=update.count,
                    rigid_marks=len(s.rigid_marks), joint_marks=len(s.joint_marks),
                    point_marks=len(s.point_marks), rescaled=scaled,
                    refine_camera=s.refine_camera)
    out.line(f"sketch {s.name!r}: read {update.count} marks from {args.marks}"
             + (f" (rescaled from {update.image_size[0]}×{update.image_size[1]} px)"
                if scaled else "")
             + ("; replaced the old marks" if args.replace else ""))
    out.line(f"  now {len(s.rigid_marks)} rigid, {len(s.joint_marks)} joint, "
             f"{len(s.point_marks)} point marks; {s.camera_model} camera"
             + (" refined with the pose" if s.refine_camera else ""))
    return EXIT_OK


def _cmd_status(args: argparse.Namespace, out: _Out) -> int:
    from vdanim.project import load_project

    proj = load_project(args.folder)
    ch = proj.character()
    rows = []
    out.line(f"project {proj.name!r} ({proj.root}): character {proj.character_spec.source}, "
             f"{len(proj.sketches)} sketch(es)")
    for s in proj.sketches:
        cached = {st: bool(list((proj.cache_dir / s.name).glob(f"{st}-{key}.*")))
                  for st, key in (("camera", proj.camera_key(s)), ("pose", proj.pose_key(s)),
                                  ("deformation", proj.deformation_key(s)))}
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
        extra = f"viewpoint {_vec(i['viewpoint'])}"
        if i.get("rejected"):
            extra += f"  rejected {', '.join(i['rejected'])}"
        if i.get("hand_corrected"):
            extra += "  (hand-set camera)"
        if i.get("ambiguous"):
            extra += "  AMBIGUOUS (mirror solution fits as well)"
        head = f"{i['model']} camera from {i['marks']} rigid marks"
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
                      f"{_vec(rc['viewpoint'])}")
    else:
        if i.get("note"):
            return f"  {r.sketch:<12} deformation: {i['note']}{tag}"
        head = f"deformation from {i['marks']} point marks"
        extra = (f"{i['iterations']} iterations, lattice moved ≤ "
                 f"{1000 * i['max_offset_m']:.1f} mm")
    return (f"  {r.sketch:<12} {head}: rms {r.rms_px:.2f} px, max {r.max_px:.2f} px   "
            f"{extra}{tag}")


def _check(reports: Sequence[Any], max_rms: float, out: _Out) -> int:
    bad = [r for r in reports if r.rms_px > max_rms]
    out.data["max_rms_px"] = max_rms
    out.data["failed"] = [f"{r.sketch}:{r.stage}" for r in bad]
    if bad:
        for r in bad:
            out.line(f"  CHECK FAILED: {r.sketch} {r.stage} rms {r.rms_px:.2f} px > "
                     f"{max_rms:g} px (check those marks, or pass --max-rms)")
        return EXIT_FAILED
    return EXIT_OK


def _run_stage(stage: str) -> Callable[[argparse.Namespace, _Out], int]:
    def run(args: argparse.Namespace, out: _Out) -> int:
        from vdanim.project import load_project

        proj = load_project(args.folder)
        t0 = time.perf_counter()
        reports = []
        sketches = proj.select(args.sketches)
        out.line(f"{stage} ({proj.name}):")
        for s in sketches:
            _, rep = getattr(proj, stage)(s.name, recompute=args.recompute)
            reports.append(rep)
            out.line(_report_line(rep))
        out.data.update(project=str(proj.root), stage=stage,
                        results=[r.to_dict() for r in reports],
                        seconds=time.perf_counter() - t0)
        return _check(reports, args.max_rms, out)

    return run


def _cmd_build(args: argparse.Namespace, out: _Out) -> int:
    from vdanim.project import load_project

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
        out.line(f"  {n:<12} key viewpoint {_vec(m.viewpoint)}"
                 + ("  + key deformation" if m.deformation is not None else ""))
    V = sph.viewpoints
    if len(names) > 1:
        ang = np.degrees(np.arccos(np.clip(V @ V.T, -1, 1)))
        np.fill_diagonal(ang, np.inf)
        out.line(f"  nearest key viewpoints are {ang.min():.1f}° apart")
    if args.obj:
        from vdanim.io.meshfile import write_obj

        folder = Path(args.obj)
        folder.mkdir(parents=True, exist_ok=True)
        ch = proj.character()
        files = []
        for k, (n, m) in zip(keys, built.models.items(), strict=True):
            k["obj"] = str(write_obj(folder / f"{n}.obj", m.mesh(ch), ch.faces))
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
    return _check(checked, args.max_rms, out)


# ------------------------------------------------------------------------------------------
# output: render, sheet
# ------------------------------------------------------------------------------------------
def _need_render() -> Any:
    import importlib

    try:
        importlib.import_module("PIL")
        render = importlib.import_module("vdanim.render")
    except ImportError as exc:
        raise MissingDependencyError(
            f"rendering needs the render dependencies ({exc}); install them with "
            "`pip install moderngl imageio imageio-ffmpeg pillow`") from None
    return render


def _even(n: int) -> int:
    return max(2, int(n) // 2 * 2)


def render_animation(proj: Any, built: Any, out_dir: Path, *, preset: str | None = None,
                     size: tuple[int, int] | None = None, fps: float | None = None,
                     duration: float | None = None, frames: int | None = None,
                     style: str | None = None, formats: Sequence[str] = ("mp4", "gif"),
                     gif_width: int = 320, progress: bool | None = None,
                     frame_callback: Callable[[int, Any, np.ndarray], None] | None = None,
                     ) -> dict[str, Any]:
    """Render the project's animation (its camera path and timeline, or a ``preset`` path
    with one view-dependent segment) to ``out_dir``: ``animation.mp4``, ``animation.gif``
    (``gif_width`` px wide) and/or ``frames/frame_NNNN.png``. Returns what was written.

    frames: number of frames (default duration × fps). frame_callback(i, frame, image) is
    called for every rendered frame.
    """
    render = _need_render()
    from PIL import Image

    cfg = proj.render
    w, h = size or tuple(cfg["size"])
    w, h = _even(w), _even(h)
    fps = float(fps or cfg["fps"])
    style = style or cfg["style"]
    bad = [f for f in formats if f not in ("mp4", "gif", "png")]
    if bad or not formats:
        raise VdanimError(f"unknown output format {bad[0] if bad else '(none)'!r}; "
                          "use mp4, gif and/or png")
    path = proj.camera_path_object(preset, image_size=(w, h), duration=duration)
    if preset is not None and proj.timeline is not None:
        saved, proj.timeline = proj.timeline, None
        try:
            tl = proj.timeline_object(built, path)
        finally:
            proj.timeline = saved
    else:
        tl = proj.timeline_object(built, path)
    # a closed path (an orbit) loops: its last frame would repeat the first, so leave it out
    a, b = path.state(tl.start), path.state(tl.end)
    closed = bool(np.allclose(a.eye, b.eye, atol=1e-9) and np.allclose(a.target, b.target)
                  and np.allclose(tl.frame(tl.start).vertices, tl.frame(tl.end).vertices))
    span = (tl.end - tl.start) * fps
    n = frames if frames is not None else int(round(span)) + (0 if closed else 1)
    if n < 1:
        raise VdanimError(f"--frames must be ≥ 1, got {n}")
    times = np.linspace(tl.start, tl.end, n, endpoint=not closed) if n > 1 else \
        np.array([tl.start])
    ch = proj.character()
    out_dir.mkdir(parents=True, exist_ok=True)
    written: dict[str, Any] = {"frames": n, "fps": fps, "size": [w, h], "style": style,
                               "seconds_of_animation": float(tl.end - tl.start),
                               "loop": closed}
    gif_frames: list[np.ndarray] = []
    gw = _even(min(gif_width, w))
    gh = _even(round(h * gw / w))
    if "png" in formats:
        (out_dir / "frames").mkdir(exist_ok=True)
    t0 = time.perf_counter()
    with render.Renderer(w, h) as r:
        def gen():
            buf = np.empty((ch.n_vertices, 3))
            for i, t in enumerate(times):
                f = tl.frame(float(t), out=buf)
                img = r.render(f.vertices, ch.faces, f.camera, style=style)
                if frame_callback is not None:
                    frame_callback(i, f, img)
                if "gif" in formats:
                    gif_frames.append(np.asarray(Image.fromarray(img).resize(
                        (gw, gh), Image.Resampling.LANCZOS)))
                if "png" in formats:
                    render.write_png(out_dir / "frames" / f"frame_{i:04d}.png", img)
                yield img

        if "mp4" in formats:
            render.write_video(out_dir / "animation.mp4", gen(), fps, total=n,
                               progress=progress)
            written["mp4"] = str(out_dir / "animation.mp4")
        else:
            bar = render.ProgressBar(n, "rendering", enabled=progress)
            with bar:
                for _ in gen():
                    bar.update()
    if "gif" in formats:
        step = max(1, round(fps / 12.0))   # GIFs at ≤ ~12 fps stay small
        render.write_video(out_dir / "animation.gif", gif_frames[::step], fps / step,
                           progress=False)
        written["gif"] = str(out_dir / "animation.gif")
    if "png" in formats:
        written["png"] = str(out_dir / "frames")
    written["render_seconds"] = time.perf_counter() - t0
    return written


#: the match sheet's overlay: model fill opacity over the sketch, and its outline colour
#: (a warm red, so the model's line reads apart from the pencil line it should sit on)
SHEET_OVERLAY_ALPHA = 0.3
SHEET_OUTLINE = (0.86, 0.16, 0.10)
#: the clicked marks on the overlay (RGB 0–255) and the residual tick toward the model's point
SHEET_MARK = (20, 120, 60)


def render_sheet(proj: Any, built: Any, path: Path, *, panel: int = 320,
                 style: str | None = None, columns: int | None = None) -> dict[str, Any]:
    """The match sheet (paper Fig. 6): for each sketch three panels — the sketch, its key
    model rendered through the recovered camera, and the model over the sketch through that
    camera (translucent fill, red outline, the skeleton, and each clicked mark as a green
    cross with a tick to where the result puts it: the overlay an animator checks a match
    with) — and the residuals of the three stages. Writes a PNG."""
    render = _need_render()
    from PIL import Image

    from vdanim.project import ProjectError

    ch = proj.character()
    style = style or proj.render["style"]
    by_stage = {(r.sketch, r.stage): r for r in built.reports}
    entries = []
    for name, m in built.models.items():
        s = proj.sketch(name)
        where = f"{proj.file}: sketches[{proj.sketches.index(s)}]"
        if s.image:
            file = proj.path(s.image)
            if not file.is_file():
                raise ProjectError(f"{where}.image {s.image!r}: no such image file ({file}); "
                                   "put the sketch back or fix the path")
            try:
                sketch_img = render.read_png(file)
            except OSError as exc:
                raise ProjectError(f"{where}.image {s.image!r}: cannot read it as an image "
                                   f"({exc})") from None
            if sketch_img.shape[1::-1] != tuple(s.size):
                raise ProjectError(
                    f"{where}.size is {s.size[0]}×{s.size[1]} but {s.image} is "
                    f"{sketch_img.shape[1]}×{sketch_img.shape[0]} px; the marks are pixels "
                    "of the sketch: set size to the image's, or re-add the right image")
        else:
            sketch_img = np.full((s.size[1], s.size[0], 3), 255, np.uint8)
        w, h = s.size
        k = panel / max(w, h)
        rw, rh = max(2, round(w * k)), max(2, round(h * k))
        mesh = m.mesh(ch)
        # the sketch filtered down to the panel's pixels (the GL texture has no mipmaps: a
        # big sketch sampled straight into a small frame would lose its thin pencil lines)
        small = np.asarray(Image.fromarray(sketch_img).resize((rw, rh),
                                                              Image.Resampling.LANCZOS))
        with render.Renderer(rw, rh) as r:
            img = r.render(mesh, ch.faces, m.camera, style=style, image_size=(w, h))
            over = r.render(mesh, ch.faces, m.camera, style=style, background=small,
                            image_size=(w, h), overlay_alpha=SHEET_OVERLAY_ALPHA,
                            outline=True, outline_color=SHEET_OUTLINE,
                            skeleton=_overlay_skeleton(ch.skeleton, m.pose))
        over = _draw_marks(over, _mark_pairs(ch, s, m, mesh), rw / w)
        lines = []
        for stage in ("camera", "pose", "deformation"):
            rep = by_stage.get((name, stage))
            if rep is None or not rep.residuals:
                continue
            label = f"{rep.info['model']} camera" if stage == "camera" else stage
            lines.append(f"{label}: rms {rep.rms_px:.2f} px ({len(rep.residuals)} marks)")
        entries.append((sketch_img, img, over, name, lines))
    render.render_match_sheet(entries, path, columns=columns, panel_size=(panel, panel),
                              title=f"{proj.name}: each sketch, its key model through the "
                              "recovered camera, and the model over the sketch",
                              captions=("sketch", "key model", "over the sketch"))
    return {"sheet": str(path), "panels": len(entries)}


def _mark_pairs(ch: Any, s: Any, m: Any, mesh: np.ndarray) -> np.ndarray:
    """(N, 2, 2): each clicked mark of sketch ``s`` (pixels) and where model ``m`` puts it
    through its camera — rigid marks on the rest character, joint marks on the posed
    skeleton, point marks on the key model's mesh."""
    pairs = []
    cam = m.camera
    if s.rigid_marks:
        names = list(s.rigid_marks)
        x = cam.project(ch.marker_positions(names))
        pairs += [(s.rigid_marks[n], x[i]) for i, n in enumerate(names)]
    if s.joint_marks:
        names = list(s.joint_marks)
        x = cam.project(ch.marker_positions(names, m.pose))
        pairs += [(s.joint_marks[n], x[i]) for i, n in enumerate(names)]
    for p, xy in s.point_marks:
        if isinstance(p, tuple):
            X = np.asarray(p[1], float) @ mesh[ch.faces[p[0]]]
        elif isinstance(p, str):
            X = ch.marker_positions([p], m.pose, vertices=mesh)[0]
        else:
            X = mesh[p]
        pairs.append((xy, cam.project(X[None])[0]))
    return np.array([[a, b] for a, b in pairs], float).reshape(-1, 2, 2)


def _draw_marks(img: np.ndarray, pairs: np.ndarray, k: float) -> np.ndarray:
    """``img`` with each mark of ``pairs`` ((N, 2, 2) pixels of the sketch, scaled by ``k`` to
    the image's) drawn as a small cross, and a tick from it to the model's point when they
    are more than a pixel apart."""
    from PIL import Image, ImageDraw

    im = Image.fromarray(img)
    d = ImageDraw.Draw(im)
    r = 3.0
    for (mx, my), (px, py) in pairs * k - 0.5:   # PIL puts pixel centres on integers
        if np.hypot(px - mx, py - my) > 1.0:
            d.line((mx, my, px, py), fill=SHEET_MARK, width=1)
        d.line((mx - r, my, mx + r, my), fill=SHEET_MARK, width=1)
        d.line((mx, my - r, mx, my + r), fill=SHEET_MARK, width=1)
    return np.asarray(im)


def _overlay_skeleton(sk: Any, pose: Any, min_fraction: float = 0.03
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(positions, parents) of the skeleton to draw over a sketch: joints whose bone from
    their parent is shorter than ``min_fraction`` of the skeleton's size (fingers, zero-length
    hand bones) are left out with everything below them, so the body's bones stay readable."""
    X = sk.joint_positions(pose)
    R = sk.rest_positions
    size = float(np.linalg.norm(R.max(axis=0) - R.min(axis=0)))
    keep = np.ones(sk.n_joints, bool)
    for j in range(1, sk.n_joints):
        p = sk.parents[j]
        keep[j] = keep[p] and np.linalg.norm(R[j] - R[p]) >= min_fraction * size
    new = -np.ones(sk.n_joints, np.int64)
    new[keep] = np.arange(int(keep.sum()))
    parents = np.where(sk.parents[keep] >= 0, new[np.maximum(sk.parents[keep], 0)], -1)
    return X[keep], parents


def _size_arg(text: str) -> tuple[int, int]:
    try:
        if "x" in text.lower():
            a, b = text.lower().split("x")
            w, h = int(a), int(b)
        else:
            w = h = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT or N, got {text!r}"
                                         ) from None
    if w < 2 or h < 2 or w > 8192 or h > 8192:
        raise argparse.ArgumentTypeError(f"size must be 2–8192 pixels, got {text!r}")
    return w, h


def _cmd_render(args: argparse.Namespace, out: _Out) -> int:
    from vdanim.project import load_project

    formats = [f.strip() for f in args.format.split(",") if f.strip()]
    bad = [f for f in formats if f not in ("mp4", "gif", "png")]
    if bad or not formats:
        raise VdanimError(f"--format {args.format!r}: use mp4, gif and/or png, comma-separated")
    for opt, v in (("--fps", args.fps), ("--duration", args.duration)):
        if v is not None and not (np.isfinite(v) and v > 0):
            raise VdanimError(f"{opt} must be a positive number, got {v:g}")
    if args.frames is not None and args.frames < 1:
        raise VdanimError(f"--frames must be ≥ 1, got {args.frames}")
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


def _cmd_sheet(args: argparse.Namespace, out: _Out) -> int:
    from vdanim.project import load_project

    if not 16 <= args.panel <= 4096:
        raise VdanimError(f"--panel must be 16–4096 pixels, got {args.panel}")
    if args.out and Path(args.out).suffix.lower() != ".png":
        raise VdanimError(f"--out {args.out}: the match sheet is a PNG; give a path ending "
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


# ------------------------------------------------------------------------------------------
# not yet: export, edit; the demo
# ------------------------------------------------------------------------------------------
def _not_yet(what: str, instead: str) -> Callable[[argparse.Namespace, _Out], int]:
    def run(args: argparse.Namespace, out: _Out) -> int:
        raise NotAvailableError(f"{what} is not available yet in vdanim; {instead}")

    return run


def _cmd_demo(args: argparse.Namespace, out: _Out) -> int:
    from vdanim.demo import run_demo

    return run_demo(json_output=out.json, out_dir=args.out, camera_only=args.camera_only,
                    frames=args.frames, size=args.size, example=args.example, out=out)


# ------------------------------------------------------------------------------------------
# parser and main
# ------------------------------------------------------------------------------------------
class _UsageError(Exception):
    """A command line argparse rejects; the message is the whole error line."""


class _Parser(argparse.ArgumentParser):
    """Usage errors in one line, like every other error, pointing at ``--help``."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(f"{self.prog}: error: {message} (see `{self.prog} --help`)")


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true", default=argparse.SUPPRESS,
                        help="print the result as one JSON object on stdout")
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the full traceback on error")
    parser = _Parser(
        prog="vdanim", description="Sketch-driven, view-dependent 3D character animation "
        "(Chaudhuri, Kalra & Banerjee 2004). Each subcommand runs one stage of the paper on "
        "a project folder; `vdanim COMMAND --help` for its options.",
        epilog="exit codes: 0 ok, 1 a stage failed its check, 2 bad input, 3 not available "
        "yet, 4 missing dependency, 5 internal error, 130 interrupted, 141 output pipe "
        "closed (docs/cli.md)")
    parser.add_argument("--debug", action="store_true", help="show full tracebacks on error")
    parser.add_argument("--json", action="store_true",
                        help="print the result as one JSON object on stdout")
    parser.add_argument("--version", action="version",
                        version=f"vdanim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def add(name: str, help_: str, func: Callable, description: str | None = None
            ) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_, description=description or help_,
                           parents=[common])
        p.set_defaults(func=func)
        return p

    def stage_opts(p: argparse.ArgumentParser) -> None:
        p.add_argument("folder", help="the project folder")
        p.add_argument("sketches", nargs="*", metavar="SKETCH", default=[],
                       help="sketch names (default: every sketch)")
        p.add_argument("--recompute", action="store_true",
                       help="run the stage again even if its result is cached")
        p.add_argument("--max-rms", type=float, default=DEFAULT_MAX_RMS, metavar="PX",
                       help="fail (exit 1) when a stage's RMS residual exceeds this "
                       f"(pixels, default {DEFAULT_MAX_RMS:g})")

    p = add("new", "create a project folder", _cmd_new)
    p.add_argument("folder", help="the folder to create (may exist, without project.json)")
    p.add_argument("--character", default="mannequin",
                   help="'mannequin' (default) or a character file: .glb/.gltf with a skin, "
                   ".obj/.ply with --skeleton, or .npz; it is copied into the project")
    p.add_argument("--skeleton", help="the skeleton JSON of an .obj/.ply mesh")
    p.add_argument("--name", help="project name (default: the folder's name)")

    p = add("add-sketch", "add a sketch image (PNG/JPEG) to a project", _cmd_add_sketch)
    p.add_argument("folder", help="the project folder")
    p.add_argument("image", help="the sketch image; copied into sketches/")
    p.add_argument("--name", help="sketch name (default: the image's file name)")
    p.add_argument("--camera-model", default="projective",
                   choices=("projective", "affine", "weak_perspective", "orthographic"),
                   help="camera to recover (default projective; affine-type for distant views)")
    p.add_argument("--scale", type=float, help="pixels per metre (orthographic only)")
    p.add_argument("--refine-camera", action="store_true",
                   help="refine the camera and the pose together on every mark (the pose "
                   "stage; for close projective views fitted to a torso)")

    p = add("mark", "set a sketch's marks from a JSON or CSV file of pixel positions",
            _cmd_mark)
    p.add_argument("folder", help="the project folder")
    p.add_argument("sketch", help="the sketch's name")
    p.add_argument("marks", help="marks file: .json ({rigid, joints, points}) or .csv "
                   "(kind,name,x,y); see docs/cli.md")
    p.add_argument("--replace", action="store_true",
                   help="drop the sketch's old marks first (default: merge, new ones win)")
    p.add_argument("--refine-camera", action=argparse.BooleanOptionalAction, default=None,
                   help="refine the camera and the pose together on every mark (saved in "
                   "project.json as refine_camera; default: leave it as it is)")

    p = add("status", "list the sketches, their marks and what is cached", _cmd_status)
    p.add_argument("folder", help="the project folder")
    p.add_argument("--joints", action="store_true",
                   help="also list the character's joint and surface point names")

    stage_opts(add("camera", "recover each sketch's camera from its rigid marks (§4.2)",
                   _run_stage("camera")))
    stage_opts(add("pose", "pose the skeleton to each sketch's joint marks (Algorithm 1)",
                   _run_stage("pose")))
    stage_opts(add("deform", "deform the mesh to each sketch's point marks (Algorithm 2)",
                   _run_stage("deformation")))
    p = add("build", "all stages for every sketch, then the view sphere (§5)", _cmd_build)
    stage_opts(p)
    p.add_argument("--obj", metavar="DIR",
                   help="also write each key model (the posed, deformed mesh) as DIR/SKETCH.obj")

    p = add("render", "render the animation (frames, MP4, GIF) along the camera path",
            _cmd_render)
    p.add_argument("folder", help="the project folder")
    p.add_argument("--out", help="output folder (default: FOLDER/render)")
    p.add_argument("--preset", choices=("orbit", "freeze_frame", "crane"),
                   help="use a preset camera path instead of the project's")
    p.add_argument("--size", type=_size_arg,
                   help="frame size WIDTHxHEIGHT (or N); odd sizes are rounded down to even "
                   "(H.264 needs even sizes)")
    p.add_argument("--fps", type=float, help="frames per second (default: the project's)")
    p.add_argument("--duration", type=float, help="seconds (preset or orbit paths)")
    p.add_argument("--frames", type=int, help="number of frames (default: duration × fps)")
    p.add_argument("--style", choices=("toon", "plain"), help="look (default: the project's)")
    p.add_argument("--format", default="mp4,gif",
                   help="comma-separated outputs: mp4, gif, png (default mp4,gif)")

    p = add("sheet", "the match sheet: each sketch, its key model, the model over the sketch",
            _cmd_sheet)
    p.add_argument("folder", help="the project folder")
    p.add_argument("--out", help="PNG path (default: FOLDER/render/match_sheet.png)")
    p.add_argument("--panel", type=int, default=320, help="panel size, pixels (default 320)")

    p = add("export", "export glTF 2.0 with the view-dependent data (not available yet)",
            _not_yet("export (glTF 2.0 with morph targets and the view-dependent runtime)",
                     "render frames and video with `vdanim render` meanwhile"))
    p.add_argument("folder", nargs="?", help="the project folder")
    p.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)

    p = add("edit", "open the web editor (not available yet)",
            _not_yet("the web editor", "write the marks as a JSON file of pixel positions "
                     "and load them with `vdanim mark`"))
    p.add_argument("folder", nargs="?", help="the project folder")
    p.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)

    p = add("demo", "run the whole paper on the bundled mannequin example", _cmd_demo,
            "Run the whole pipeline on examples/mannequin (six sketches): cameras, poses, "
            "deformations, view sphere; write an orbit animation (MP4, GIF), the match "
            "sheet and a summary to --out.")
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--frames", type=int, help="frames of the orbit (default 96)")
    p.add_argument("--size", type=int, help="frame size, pixels (default 512)")
    p.add_argument("--example", help="the example project folder (default: the bundled one)")
    p.add_argument("--camera-only", action="store_true",
                   help="only the synthetic camera-recovery showcase (§4.2), no rendering")
    return parser


def _exit_code(exc: BaseException) -> int:
    if isinstance(exc, NotAvailableError):
        return EXIT_NOT_AVAILABLE
    if isinstance(exc, MissingDependencyError):
        return EXIT_MISSING_DEPENDENCY
    try:
        from vdanim.render.gl import RenderBackendError

        if isinstance(exc, RenderBackendError):
            return EXIT_MISSING_DEPENDENCY
    except ImportError:  # pragma: no cover
        pass
    if isinstance(exc, VdanimError | OSError):
        return EXIT_BAD_INPUT
    return EXIT_INTERNAL


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    interrupt.install()
    interrupt.reset()
    try:
        return _main(argv)
    except BrokenPipeError:   # the reader went away (`vdanim … | head`): stop quietly
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return EXIT_BROKEN_PIPE


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:   # argparse: --help/--version (0)
        return int(exc.code or 0)
    except _UsageError as exc:
        print(str(exc), file=sys.stderr)
        if "--json" in argv:   # a script asked for JSON: it gets an object, error included
            words = [a for a in argv if not a.startswith("-")]
            _Out(words[0] if words else "", True).finish_error(EXIT_BAD_INPUT, str(exc))
        return EXIT_BAD_INPUT
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    if args.command in ("export", "edit"):   # their arguments are taken whole, --json too
        args.json = getattr(args, "json", False) or "--json" in args.rest
        args.debug = getattr(args, "debug", False) or "--debug" in args.rest
    out = _Out(args.command, bool(getattr(args, "json", False)))
    try:
        return out.finish(int(args.func(args, out)))
    except KeyboardInterrupt:
        msg = "interrupted; files being written were left as they were before"
        print(f"vdanim {args.command}: {msg}", file=sys.stderr)
        if out.json:
            out.finish_error(EXIT_INTERRUPTED, msg)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        raise
    except Exception as exc:  # one line, never a traceback (unless --debug)
        if getattr(args, "debug", False):
            raise
        code = _exit_code(exc)
        msg = " ".join(str(exc).split()) or type(exc).__name__
        if code == EXIT_INTERNAL:
            msg = (f"internal error: {type(exc).__name__}: {msg} (a bug in vdanim; rerun "
                   "with --debug for the traceback and report it)")
        elif isinstance(exc, OSError) and not isinstance(exc, VdanimError):
            where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
            msg = f"{exc.strerror or msg}:{where}" if exc.strerror else msg
        print(f"vdanim {args.command}: error: {msg}", file=sys.stderr)
        if out.json:
            out.finish_error(code, msg)
        return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
