"""The editor's view sphere, timeline and render job: the project's build
(:meth:`vdanim.project.Project.build`, in the background: :mod:`vdanim.editor.shotbuild`),
its view sphere as data for the browser's live orbit
(:func:`vdanim.export.viewsphere_data.view_sphere_data`, read by ``vdanim-three``), its
timeline's frames for play and scrub, and the animation rendered to video in a background
thread with its progress (:func:`vdanim.project.output.render_animation`).
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from vdanim.editor.session import Session
from vdanim.editor.shotbuild import Shot, builder_of
from vdanim.editor.views import camera_json
from vdanim.errors import InputError, VdanimError
from vdanim.export.viewsphere_data import view_sphere_data
from vdanim.project.output import render_animation

__all__ = ["Shot", "shot", "ready_shot", "build_status", "sphere_json", "sphere_arrays",
           "RenderJob", "RENDER_FILES"]

#: the files of the render folder the page may fetch
RENDER_FILES = {"animation.mp4": "video/mp4", "animation.gif": "image/gif"}


def shot(session: Session) -> Shot:
    """The project's shot (built once per change of project.json, in the background:
    :class:`~vdanim.editor.shotbuild.ShotBuilder`), waiting for its build without holding
    the session's lock. Errors of the build (a sketch without marks …) are the project's own
    messages."""
    return builder_of(session).wait()


def ready_shot(session: Session, wait: bool) -> Shot | None:
    """The shot when it is built (or, with ``wait``, once it is), else None: its build is
    running, started if it was not (see :func:`build_status`)."""
    return shot(session) if wait else builder_of(session).get()


def build_status(session: Session) -> dict[str, Any]:
    """JSON: the shot's build (:meth:`~vdanim.editor.shotbuild.ShotBuilder.progress`)."""
    return builder_of(session).progress()


def sphere_json(session: Session, wait: bool = True) -> dict[str, Any]:
    """JSON: the view sphere's data (keys, hull triangles, sharpness, sharpening), the sketch
    of each key, the blend mode, and the root (the orbit's centre); and the build's state
    (``build``). Without ``wait``, while the shot is being built: only the build's state."""
    s = ready_shot(session, wait)
    if s is None:
        return {"build": build_status(session)}
    sphere = s.built.sphere
    proj = session.project
    return {"data": view_sphere_data(sphere), "sketches": list(s.built.sphere_models),
            "mode": proj.view_sphere["mode"],
            "root": proj.character().skeleton.rest_positions[0].tolist(),
            "build": build_status(session)}


def sphere_arrays(session: Session) -> dict[str, np.ndarray]:
    """The vertex mode's key meshes (K, V, 3) and base mesh (V, 3) (paper Eq. 5), for the
    browser's live blend (``vdanim-three``'s ``blendVertices``)."""
    km = shot(session).built.sphere.vertex_blender()
    out = {"keys": km.meshes}
    if km.base is not None:
        out["base"] = km.base
    return out


def timeline_json(session: Session, wait: bool = True) -> dict[str, Any]:
    """JSON: the camera path and timeline specs as the project holds them, the build's state
    (``build``), and the start, end and segments of the timeline they make (or the error
    that stops it). Without ``wait``, while the shot is being built: no start, end or
    segments yet (``build.state`` is ``building``, with its progress)."""
    proj = session.project
    out: dict[str, Any] = {"camera_path": proj.camera_path_spec,
                           "timeline": proj.timeline_spec, "render": dict(proj.render),
                           "sketches": [s.name for s in proj.sketches]}
    try:
        s = ready_shot(session, wait)
    except VdanimError as exc:
        out["error"] = str(exc)
        out["build"] = build_status(session)
        return out
    out["build"] = build_status(session)
    if s is None:
        return out
    out.update(start=s.timeline.start, end=s.timeline.end,
               segments=[{"kind": type(seg).__name__, "start": float(seg.start),
                          "end": float(seg.end)} for seg in s.timeline.segments])
    return out


def frame_arrays(session: Session, t: float) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """One frame of the timeline at ``t`` s: the mesh (V, 3) and its camera (P, for the
    page's own projection), and JSON about it (with the camera's clip matrix,
    :func:`vdanim.editor.views.camera_json`, for the page to draw the frame through)."""
    s = shot(session)
    f = s.timeline.frame(float(t))
    cam = f.camera
    size = tuple(cam.image_size or s.path.image_size)
    return ({"vertices": f.vertices, "P": cam.P},
            {"time": f.time, "segment": f.segment, "kind": f.kind,
             "viewpoint": f.viewpoint.tolist(), "model": cam.model,
             "image_size": list(size),
             "clip": camera_json(cam, (int(size[0]), int(size[1])), f.vertices)["clip"]})


def _frame_count(s: Shot, fps: float) -> int:
    """How many frames :func:`~vdanim.project.output.render_animation` writes at ``fps``
    (its rule: duration × fps, plus the last frame unless the path is closed — a loop's last
    frame would repeat its first), for the progress bar before the first frame is done."""
    tl = s.timeline
    a, b = s.path.state(tl.start), s.path.state(tl.end)
    closed = bool(np.allclose(a.eye, b.eye, atol=1e-9) and np.allclose(a.target, b.target)
                  and np.allclose(tl.frame(tl.start).vertices, tl.frame(tl.end).vertices))
    return int(round((tl.end - tl.start) * fps)) + (0 if closed else 1)


class RenderJob:
    """One render of the animation to ``render/`` in a background thread, with its
    progress (frames done of frames)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.thread: threading.Thread | None = None
        self.state: dict[str, Any] = {"state": "idle"}

    def status(self) -> dict[str, Any]:
        with self.lock:
            return dict(self.state)

    def start(self, session: Session, formats: tuple[str, ...], fps: float | None,
              size: tuple[int, int] | None) -> dict[str, Any]:
        """Start rendering (refused while a render runs)."""
        with self.lock:
            if self.thread is not None and self.thread.is_alive():
                raise InputError("a render is running already; wait for it to finish")
            self.state = {"state": "starting", "done": 0, "frames": None,
                          "started": time.time()}
            self.thread = threading.Thread(target=self._run, name="vdanim-editor-render",
                                           args=(session, formats, fps, size), daemon=True)
            self.thread.start()
            return dict(self.state)

    def _run(self, session: Session, formats: tuple[str, ...], fps: float | None,
             size: tuple[int, int] | None) -> None:
        try:
            s = shot(session)
            proj = session.project
            rate = float(fps or proj.render["fps"])
            n = _frame_count(s, rate)
            with self.lock:
                self.state.update(state="rendering", frames=n)

            def progress(i: int, frame: Any, image: Any) -> None:
                with self.lock:
                    self.state["done"] = i + 1

            written = render_animation(proj, s.built, proj.root / "render", size=size, fps=fps,
                                       formats=formats, progress=False,
                                       frame_callback=progress)
            with self.lock:
                self.state.update(state="done", done=written["frames"],
                                  frames=written["frames"],
                                  files=[k for k in ("mp4", "gif") if k in written],
                                  seconds=written["render_seconds"])
        except Exception as exc:   # reported to the page; the server keeps running
            with self.lock:
                self.state.update(state="failed", error=" ".join(str(exc).split())
                                  or type(exc).__name__)
