"""The shot built in the background: the project's build (every sketch's model, the view
sphere, the camera path and the timeline) runs in a thread of its own, never under the
session's lock, so the other endpoints answer while it runs.

- Its **inputs are read under the lock**: the session's project at that moment (re-read when
  ``project.json`` changed on disk) and its generation (:attr:`Session.generation`, bumped
  by every change of ``project.json``), copied into a project object of the build's own
  that shares the loaded character, rig and cache (immutable once built).
- It **builds outside the lock**, telling :meth:`ShotBuilder.progress` of each sketch.
- Its **result is written under the lock, only when its inputs are still the session's**: the
  generation it read is compared with the session's again (``project.json`` checked on disk
  first); a build whose inputs changed meanwhile is discarded (counted in ``discarded``) and
  a new one starts for the current inputs if a caller waits for it (else when next asked:
  edits in a row do not keep the machine building shots nobody looks at).

A failed build is kept like a result (its error, for that generation), so a shot that cannot
be built is not built again by every request that asks for it until the project changes.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from vdanim.camerapath import CameraPath
from vdanim.editor.session import Session
from vdanim.project import Project
from vdanim.project.pipeline import BuildResult
from vdanim.timeline import Timeline

__all__ = ["Shot", "ShotBuilder", "builder_of", "build_shot"]


@dataclass
class Shot:
    """The project's build, camera path and timeline at one generation of project.json."""

    generation: int
    built: BuildResult
    path: CameraPath
    timeline: Timeline


def build_shot(project: Project, generation: int,
               progress: Callable[[int, int, str], None] | None = None) -> Shot:
    """Build the shot of ``project`` (every sketch through the project's cache, then the
    camera path and the timeline) — the work the builder's thread does."""
    built = project.build(progress=progress)
    path = project.camera_path(shot=True)
    return Shot(generation, built, path, project.timeline(built, path))


@dataclass
class _Job:
    generation: int
    started: float
    done: int = 0
    total: int = 0
    sketch: str = ""


class ShotBuilder:
    """The shot of one session, built in a background thread (one build at a time).

    :meth:`get` answers at once (the shot, or None while it is being built, starting the
    build); :meth:`wait` blocks until the shot of the current inputs is there. Neither may
    be called while holding the session's lock (the build's result is written under it).
    """

    def __init__(self, session: Session) -> None:
        self.session = session
        self.cond = threading.Condition()   # guards the fields below; never held while building
        self.job: _Job | None = None
        self.thread: threading.Thread | None = None
        self.generation: int | None = None  # of the kept result (shot or error)
        self.shot: Shot | None = None
        self.error: BaseException | None = None
        self.seconds: float | None = None   # how long the kept result took to build
        self.discarded = 0                  # builds whose inputs changed before they finished
        self.builds = 0                     # builds started
        self.waiting = 0                    # callers blocked in wait()

    # -- asking for the shot ---------------------------------------------------------------
    def _current(self) -> int:
        with self.session.lock:
            self.session.project   # noqa: B018 - re-reads project.json when it changed on disk
            return self.session.generation

    def get(self) -> Shot | None:
        """The shot of the project as it is now, or None while it is being built (a build is
        started when none runs for these inputs). Raises the build's error when the build of
        these inputs failed."""
        gen = self._current()
        with self.cond:
            if self.generation == gen:
                if self.error is not None:
                    raise self.error
                return self.shot
            self._start(gen)
            return None

    def wait(self, timeout: float | None = None) -> Shot:
        """The shot of the project as it is now, building it (or waiting for the build that
        runs) first. Raises the build's error, or :class:`TimeoutError` after ``timeout``
        seconds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            shot = self.get()
            if shot is not None:
                return shot
            with self.cond:
                self.waiting += 1
                try:
                    while self.job is not None:
                        left = None if deadline is None else deadline - time.monotonic()
                        if left is not None and left <= 0:
                            raise TimeoutError("the shot is still being built")
                        self.cond.wait(left)
                finally:
                    self.waiting -= 1

    def progress(self) -> dict[str, Any]:
        """JSON: the build's state — ``building`` (with ``done`` of ``total`` sketches, the
        one being built, seconds so far), ``done`` or ``failed`` (with its ``error``) for the
        kept result, or ``idle`` — and which generation of project.json it is for."""
        with self.cond:
            out: dict[str, Any] = {"builds": self.builds, "discarded": self.discarded}
            if self.job is not None:
                j = self.job
                out.update(state="building", generation=j.generation, done=j.done,
                           total=j.total, sketch=j.sketch,
                           seconds=round(time.monotonic() - j.started, 3))
            elif self.generation is None:
                out.update(state="idle")
            else:
                out.update(state="failed" if self.error is not None else "done",
                           generation=self.generation, seconds=self.seconds)
                if self.error is not None:
                    out["error"] = " ".join(str(self.error).split()) or type(self.error).__name__
            return out

    # -- the build ---------------------------------------------------------------------
    def _start(self, gen: int) -> None:
        """Start a build for generation ``gen`` unless one runs (its inputs are checked when
        it ends). Called with ``cond`` held."""
        if self.job is not None:
            return
        self.job = _Job(gen, time.monotonic())
        self.builds += 1
        self.thread = threading.Thread(target=self._run, name="vdanim-editor-shot",
                                       daemon=True)
        self.thread.start()

    def _snapshot(self) -> tuple[int, Project]:
        """The build's inputs, read under the session's lock: the generation and a project
        object of the build's own (the same project.json; the loaded character, rig and
        cache shared, so nothing is loaded again)."""
        with self.session.lock:
            proj = self.session.project
            gen = self.session.generation
            snap = Project.from_dict(proj.to_dict(), proj.root, str(proj.file))
            snap.share_character(proj)
            return gen, snap

    def _run(self) -> None:
        with self.cond:
            assert self.job is not None
            job = self.job
        t0 = time.monotonic()

        def progress(done: int, total: int, sketch: str) -> None:
            with self.cond:
                job.done, job.total, job.sketch = done, total, sketch

        gen = job.generation
        shot: Shot | None = None
        error: BaseException | None = None
        try:
            gen, project = self._snapshot()
            with self.cond:
                job.generation = gen
            shot = build_shot(project, gen, progress)
        except Exception as exc:   # kept and raised to whoever asks for this shot
            error = exc
        seconds = round(time.monotonic() - t0, 3)
        again = False
        with self.session.lock:    # the result written under the lock, if still current
            try:
                self.session.project   # noqa: B018 - notices an edit made on disk meanwhile
            except Exception:          # unreadable now: the requests will say so themselves
                pass
            current = self.session.generation
            with self.cond:
                if current == gen:
                    self.generation, self.shot, self.error = gen, shot, error
                    self.seconds = seconds
                else:
                    self.discarded += 1
                    again = True
                self.job = None
                if again and self.waiting:   # the inputs moved on: build them for the waiters
                    self._start(current)
                self.cond.notify_all()


def builder_of(session: Session) -> ShotBuilder:
    """The session's shot builder (made on first use)."""
    with session.lock:
        b = session.cache.get("shot_builder")
        if not isinstance(b, ShotBuilder):
            b = session.cache["shot_builder"] = ShotBuilder(session)
        return b
