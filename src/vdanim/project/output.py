"""The project's output: the animation along its camera path (MP4, GIF, PNG frames) and the
match sheet (each sketch, its key model through the recovered camera, and the model over the
sketch). Render jobs of the app layer — the CLI and the demo call them — over the renderer
(:mod:`vdanim.render`), which knows nothing of projects.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from PIL import Image, ImageDraw

from vdanim.atomic import remove_stale, staged
from vdanim.errors import InputError, MissingDependencyError, VdanimError
from vdanim.io.image import read_image
from vdanim.project.pipeline import BuildResult, sketch_outline
from vdanim.project.schema import ProjectError

if TYPE_CHECKING:
    from vdanim.project.workspace import Project
    from vdanim.timeline import Timeline

__all__ = ["render_animation", "render_sheet", "SHEET_OVERLAY_ALPHA", "SHEET_OUTLINE",
           "SHEET_MARK"]


def _need_render() -> Any:
    """The renderer package, or :class:`MissingDependencyError` when its OpenGL/video
    packages are missing (imported here, not at the top: the rest of the project — and the
    CLI's commands that do not render — works without them)."""
    try:
        render = importlib.import_module("vdanim.render")
    except ImportError as exc:
        raise MissingDependencyError(
            f"rendering needs the render dependencies ({exc}); install them with "
            "`pip install moderngl imageio imageio-ffmpeg pillow`") from None
    return render


def _even(n: int) -> int:
    return max(2, int(n) // 2 * 2)


def render_animation(proj: Project, built: BuildResult, out_dir: Path, *, preset: str | None = None,
                     size: tuple[int, int] | None = None, fps: float | None = None,
                     duration: float | None = None, frames: int | None = None,
                     style: str | None = None, formats: Sequence[str] = ("mp4", "gif"),
                     gif_width: int = 320, progress: bool | None = None,
                     frame_callback: Callable[[int, Any, np.ndarray], None] | None = None,
                     orbit: bool = False, name: str = "animation",
                     timeline: Timeline | None = None) -> dict[str, Any]:
    """Render the project's animation (its timeline along the timeline's camera path; or,
    with a ``preset`` path or ``orbit``, the view sphere alone — one view-dependent segment
    — along that path or the project's ``camera_path``) to ``out_dir``: ``NAME.mp4``,
    ``NAME.gif`` (``gif_width`` px wide) and/or ``frames/frame_NNNN.png`` (``name`` default
    "animation"). Returns what was written.

    frames: number of frames (default duration × fps). frame_callback(i, frame, image) is
    called for every rendered frame. timeline: a timeline built by the caller
    (``proj.timeline(built, proj.camera_path(shot=True, image_size=size))``, to inspect it
    while it renders, e.g. :meth:`~vdanim.timeline.Timeline.blend`) rendered instead.
    """
    render = _need_render()
    cfg = proj.render
    w, h = size or tuple(cfg["size"])
    w, h = _even(w), _even(h)
    fps = float(fps or cfg["fps"])
    style = style or cfg["style"]
    bad = [f for f in formats if f not in ("mp4", "gif", "png")]
    if bad or not formats:
        raise InputError(f"unknown output format {bad[0] if bad else '(none)'!r}; "
                          "use mp4, gif and/or png")
    if not name or "/" in name or "\\" in name or name.startswith("."):
        raise InputError(f"the output name must be a plain file name, got {name!r}")
    if timeline is not None:
        tl, path = timeline, timeline.camera
    else:
        sphere_only = preset is not None or orbit
        path = proj.camera_path(preset, image_size=(w, h), duration=duration,
                                shot=not sphere_only)
        tl = proj.timeline(built, path, default=sphere_only)
    # a closed path (an orbit) loops: its last frame would repeat the first, so leave it out
    a, b = path.state(tl.start), path.state(tl.end)
    closed = bool(np.allclose(a.eye, b.eye, atol=1e-9) and np.allclose(a.target, b.target)
                  and np.allclose(tl.frame(tl.start).vertices, tl.frame(tl.end).vertices))
    span = (tl.end - tl.start) * fps
    n = frames if frames is not None else int(round(span)) + (0 if closed else 1)
    if n < 1:
        raise InputError(f"--frames must be ≥ 1, got {n}")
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
    remove_stale(out_dir)   # a killed render's temporaries; finishes its half-done commit
    t0 = time.perf_counter()
    # the outputs are made under temporary names and replaced together at the end (the
    # frames as one folder): an interrupted render leaves the old set, a shorter one leaves no
    # stale frames (atomic.staged)
    with staged() as stage, render.Renderer(w, h) as r:
        frames_dir = stage.path(out_dir / "frames", folder=True) if "png" in formats else None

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
                if frames_dir is not None:
                    render.write_png(frames_dir / f"frame_{i:04d}.png", img)
                yield img

        if "mp4" in formats:
            render.write_video(stage.path(out_dir / f"{name}.mp4"), gen(), fps, total=n,
                               progress=progress)
            written["mp4"] = str(out_dir / f"{name}.mp4")
        else:
            bar = render.ProgressBar(n, "rendering", enabled=progress)
            with bar:
                for _ in gen():
                    bar.update()
        if "gif" in formats:
            step = max(1, round(fps / 12.0))   # GIFs at ≤ ~12 fps stay small
            render.write_video(stage.path(out_dir / f"{name}.gif"), gif_frames[::step],
                               fps / step, progress=False)
            written["gif"] = str(out_dir / f"{name}.gif")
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


def render_sheet(proj: Project, built: BuildResult, path: Path, *, panel: int = 320,
                 style: str | None = None, columns: int | None = None) -> dict[str, Any]:
    """The match sheet (paper Fig. 6): for each sketch three panels — the sketch, its key
    model rendered through the recovered camera, and the model over the sketch through that
    camera (translucent fill, red outline, the skeleton, and each clicked mark as a green
    cross with a tick to where the result puts it: the overlay an animator checks a match
    with) — and the residuals of the three stages. Writes a PNG."""
    render = _need_render()
    ch = proj.character()
    style = style or proj.render["style"]
    by_stage = {(r.sketch, r.stage): r for r in built.reports}
    entries = []
    for name, m in built.models.items():
        s = proj.sketch(name)
        where = f"{proj.file}: sketches[{proj.sketches.index(s)}]"
        if s.image:
            file = proj.path(s.image, f"sketches[{proj.sketches.index(s)}].image")
            if not file.is_file():
                raise ProjectError(f"{where}.image {s.image!r}: no such image file ({file}); "
                                   "put the sketch back or fix the path")
            try:
                sketch_img = read_image(file)
            except VdanimError as exc:
                raise ProjectError(f"{where}.image {s.image!r}: {exc}") from None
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
        mesh = m.mesh(proj.rig())
        # the sketch filtered down to the panel's pixels (the GL texture has no mipmaps: a
        # big sketch sampled straight into a small frame would lose its thin pencil lines)
        small = np.asarray(Image.fromarray(sketch_img).resize((rw, rh),
                                                              Image.Resampling.LANCZOS))
        dinfo = by_stage[name, "deformation"].info if (name, "deformation") in by_stage else {}
        if s.silhouette and "iou" in dinfo:   # the outline the fit followed, under the model's
            small = render.draw_figure_edge(small, _figure_mask(proj, s))
        with render.Renderer(rw, rh) as r:
            img = r.render(mesh, ch.faces, m.camera, style=style, image_size=(w, h))
            over = r.render(mesh, ch.faces, m.camera, style=style, background=small,
                            image_size=(w, h), overlay_alpha=SHEET_OVERLAY_ALPHA,
                            outline=True, outline_color=SHEET_OUTLINE,
                            skeleton=_overlay_skeleton(ch.skeleton, m.pose))
        over = _draw_marks(over, _mark_pairs(ch, s, m, mesh), rw / w)
        lines = []
        pose_rep = by_stage.get((name, "pose"))
        refined = None if pose_rep is None else pose_rep.info.get("refined_camera")
        for stage in ("camera", "pose", "deformation"):
            rep = by_stage.get((name, stage))
            if rep is None:
                continue
            if not rep.residuals:
                lines += [f"warning: {w}" for w in rep.warnings]
                continue
            label = f"{rep.info['model']} camera" if stage == "camera" else stage
            lines.append(f"{label}: rms {rep.rms_px:.2f} px ({len(rep.residuals)} marks)")
            if stage == "camera" and rep.info.get("viewpoint_words") and not refined:
                lines.append(f"seen from the {rep.info['viewpoint_words']}")
            if stage == "pose" and refined and refined.get("viewpoint_words"):
                lines.append(f"seen from the {refined['viewpoint_words']} (camera refined "
                             "with the pose)")
            if rep.info.get("bone_scales"):   # the most changed bones first
                most = sorted(rep.info["bone_scales"].items(), key=lambda kv: -abs(
                    np.log(kv[1])))[:4]
                lines.append("bones stretched: " + ", ".join(f"{k} x{v:.2f}" for k, v in most))
            lines += [f"warning: {w}" for w in rep.warnings]
        if s.silhouette and "iou" in dinfo:
            lines.append(render.silhouette_line(
                dinfo["iou"], dinfo["iou_before"],
                dinfo.get("silhouette", {}).get("residual_mean_px")))
        entries.append((sketch_img, img, over, name, lines))
    render.render_match_sheet(entries, path, columns=columns, panel_size=(panel, panel),
                              title=f"{proj.name}: each sketch, its key model through the "
                              "recovered camera, and the model over the sketch",
                              captions=("sketch", "key model", "over the sketch"))
    return {"sheet": str(path), "panels": len(entries)}


def _figure_mask(proj: Any, s: Any) -> np.ndarray:
    """The figure a silhouette sketch's fit followed: its mask file, or the sketch segmented
    as the fit segments it (seeded by the joint marks)."""
    # scikit-image loads ~0.5 s: only a sheet with a silhouette sketch pays for it
    from vdanim.silhouette import find_figure

    outline = sketch_outline(proj, s)
    if outline.mask is not None:
        return outline.mask
    seeds = np.array(list(s.joint_marks.values()), float) if s.joint_marks else None
    return find_figure(outline.image, image_size=tuple(s.size), seeds=seeds).mask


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
