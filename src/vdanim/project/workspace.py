"""The project folder as one object (:class:`Project`): its validated ``project.json``
(:mod:`vdanim.project.schema`), saving it, adding sketches and editing marks, the character
and its rig, and the stages run through the cache (:mod:`vdanim.project.pipeline`).
Creating, loading and locked editing are :mod:`vdanim.project.folder`'s.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
import shutil
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from vdanim import __version__
from vdanim.atomic import atomic_write_bytes, atomic_write_text, remove_stale
from vdanim.camera import Camera
from vdanim.camerapath import CameraPath
from vdanim.character import Character
from vdanim.deform import KeyDeformation
from vdanim.errors import VdanimError
from vdanim.io import lattice_npz, load_character
from vdanim.io.files import read_regular, resolve_inside
from vdanim.io.image import MAX_IMAGE_BYTES, check_image
from vdanim.io.lattice_npz import load_lattice, save_lattice
from vdanim.lattice import Lattice, build_lattice
from vdanim.pose import Pose
from vdanim.project import scene
from vdanim.project.cache import StageCache, character_fingerprint
from vdanim.project.checks import check_marks
from vdanim.project.marks import MarksUpdate
from vdanim.project.pipeline import (
    BuildResult,
    StageReport,
    run_build,
    run_camera,
    run_deformation,
    run_model,
    run_pose,
)
from vdanim.project.schema import (
    CACHE_DIR,
    CAMERA_MODELS,
    DEFAULT_CAMERA_MODEL,
    FORMAT,
    IMAGE_SUFFIXES,
    LATTICE_OPTIONS,
    NAME_PATTERN,
    PROJECT_FILE,
    SCHEMA_VERSION,
    SKETCH_DIR,
    CharacterSpec,
    Fields,
    ProjectError,
    SketchSpec,
    check_camera_path,
    check_render,
    check_timeline,
    check_view_sphere,
    kind_of,
    point_to_json,
    short,
)
from vdanim.rig import Rig
from vdanim.sketch import ViewDependentModel
from vdanim.timeline import Timeline

__all__ = ["Project", "MAX_LATTICE_BYTES"]

#: the largest lattice file (``character.lattice_file``) read
MAX_LATTICE_BYTES = 1 << 30


class Project:
    """A project folder (``root``) and its validated ``project.json``.

    Build one with :func:`create_project` or :func:`load_project`; edit the fields (or use
    :meth:`add_sketch`, :meth:`set_marks`) and :meth:`save`. The stage methods
    (:meth:`camera`, :meth:`pose`, :meth:`deformation`, :meth:`model`, :meth:`build`) run
    the VDD pipeline through the cache.
    """

    def __init__(self, root: str | os.PathLike[str], name: str, character: CharacterSpec,
                 sketches: Sequence[SketchSpec] = (), *, view_sphere: Mapping | None = None,
                 camera_path: Mapping | None = None, timeline: Mapping | None = None,
                 render: Mapping | None = None) -> None:
        self.root = Path(root)
        self.name = name
        self.character_spec = character
        self.sketches = list(sketches)
        self.view_sphere = check_view_sphere(dict(view_sphere or {}), PROJECT_FILE)
        self.camera_path_spec = None if camera_path is None else check_camera_path(
            dict(camera_path), PROJECT_FILE)
        self.timeline_spec = None if timeline is None else check_timeline(dict(timeline),
                                                                      PROJECT_FILE)
        self.render = check_render(dict(render or {}), PROJECT_FILE)
        self._character: Character | None = None
        self._rig: Rig | None = None
        self._cache: StageCache | None = None

    # -- schema ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"format": FORMAT, "schema": SCHEMA_VERSION, "name": self.name,
                             "vdanim": __version__,
                             "character": self.character_spec.to_dict(),
                             "sketches": [s.to_dict() for s in self.sketches],
                             "view_sphere": dict(self.view_sphere)}
        if self.camera_path_spec is not None:
            d["camera_path"] = dict(self.camera_path_spec)
        if self.timeline_spec is not None:
            d["timeline"] = dict(self.timeline_spec)
        d["render"] = dict(self.render)
        return d

    @classmethod
    def from_dict(cls, data: Any, root: str | os.PathLike[str],
                  file: str = PROJECT_FILE) -> Project:
        """Validate ``data`` (the parsed project.json); errors name the field."""
        if not isinstance(data, Mapping):
            raise ProjectError(f"{file}: the file must hold a JSON object, got {kind_of(data)}")
        if data.get("format") != FORMAT:
            raise ProjectError(f"{file}: format is {short(data.get('format'))}, expected "
                               f"{FORMAT!r}: this is not a vdanim project file")
        schema = data.get("schema")
        if not isinstance(schema, int) or isinstance(schema, bool) or schema < 1:
            raise ProjectError(f"{file}: schema is {short(schema)}; expected a version "
                               f"number (this vdanim writes {SCHEMA_VERSION})")
        if schema > SCHEMA_VERSION:
            by = data.get("vdanim")
            raise ProjectError(
                f"{file}: the project uses schema {schema}"
                + (f" (written by vdanim {by})" if isinstance(by, str) else "")
                + f", but this vdanim ({__version__}) reads schema {SCHEMA_VERSION} at most; "
                "upgrade vdanim to open it")
        f = Fields(data, "", file, ("format", "schema", "vdanim", "name", "character",
                                     "sketches", "view_sphere", "camera_path", "timeline",
                                     "render"))
        name = f.str_("name", Path(root).resolve().name) or "project"
        character = CharacterSpec.from_dict(f.raw("character", required=True), file)
        sk = f.raw("sketches", []) or []
        if not isinstance(sk, list):
            f.fail(f"sketches must be a list, got {kind_of(sk)}")
        sketches = [SketchSpec.from_dict(s, f"sketches[{i}]", file) for i, s in enumerate(sk)]
        seen: set[str] = set()
        for i, s in enumerate(sketches):
            if s.name in seen:
                f.fail(f"sketches[{i}].name {s.name!r} is used twice; sketch names are unique")
            seen.add(s.name)
        cp = f.raw("camera_path")
        tl = f.raw("timeline")
        proj = cls(root, name, character, sketches,
                   view_sphere=check_view_sphere(f.raw("view_sphere", {}) or {}, file),
                   camera_path=None if cp is None else check_camera_path(cp, file),
                   timeline=None if tl is None else check_timeline(tl, file),
                   render=check_render(f.raw("render", {}) or {}, file))
        proj._check_timeline_names(file)
        return proj

    def _check_timeline_names(self, file: str) -> None:
        names = {s.name for s in self.sketches}
        for n in self.view_sphere.get("sketches") or ():
            if n not in names:
                raise ProjectError(f"{file}: view_sphere.sketches names the sketch {n!r}, "
                                   "which the project does not have")
        if self.timeline_spec is None:
            return
        for i, seg in enumerate(self.timeline_spec["segments"]):
            refs = [(f"keyframes[{j}].sketches", n) for j, kf in enumerate(seg.get("keyframes")
                                                                           or [])
                    for n in kf["sketches"]]
            refs += [(f"keys[{j}].sketch", k["sketch"]) for j, k in enumerate(seg.get("keys")
                                                                              or [])
                     if k.get("sketch") is not None]
            for where, n in refs:
                if n not in names:
                    raise ProjectError(f"{file}: timeline.segments[{i}].{where} names the "
                                       f"sketch {n!r}, which the project does not have")

    # -- files ---------------------------------------------------------------------------
    @property
    def file(self) -> Path:
        return self.root / PROJECT_FILE

    @property
    def cache_dir(self) -> Path:
        return self.root / CACHE_DIR

    def save(self) -> Path:
        """Write ``project.json`` atomically: the whole text is built and checked first — it
        must be a project :func:`~vdanim.project.load_project` reads back (every field valid,
        every path inside the folder) — then written to a temporary file and renamed over the
        old one. Commands that change a project do it under its write lock
        (:func:`~vdanim.project.edit_project`)."""
        try:
            text = json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"
        except ValueError as exc:    # NaN or inf somewhere
            raise ProjectError(f"{self.file}: not saved: {exc}") from None
        try:
            Project.from_dict(json.loads(text), self.root, str(self.file))
        except VdanimError as exc:
            raise ProjectError(f"{self.file}: not saved, the project would not load back: "
                               f"{exc}") from None
        return atomic_write_text(self.file, text)

    def path(self, relative: str, what: str = "a path") -> Path:
        """A path of the project, given relative to its folder (as project.json holds them),
        as an absolute path inside the folder; :class:`ProjectError` naming ``what`` for an
        absolute path, a ``..`` part or a symbolic link that leaves the folder."""
        return resolve_inside(self.root, relative, what=f"{self.file}: {what} {relative!r}",
                              error=ProjectError)

    # -- sketches and marks --------------------------------------------------------------
    def sketch(self, name: str) -> SketchSpec:
        for s in self.sketches:
            if s.name == name:
                return s
        known = ", ".join(s.name for s in self.sketches) or "none yet"
        raise ProjectError(f"the project has no sketch named {name!r} (sketches: {known}); "
                           "add it with `vdanim add-sketch`")

    def select(self, names: Iterable[str] | None) -> list[SketchSpec]:
        """The named sketches (all of them for None or empty), in project order."""
        names = list(names or [])
        if not names:
            if not self.sketches:
                raise ProjectError(f"{self.file}: the project has no sketches; add one with "
                                   "`vdanim add-sketch`")
            return list(self.sketches)
        return [self.sketch(n) for n in names]

    def add_sketch(self, image: str | os.PathLike[str], name: str | None = None, *,
                   camera_model: str = DEFAULT_CAMERA_MODEL, scale: float | None = None,
                   refine_camera: bool = False, view: str | list[float] | None = None,
                   view_tolerance_deg: float = 30.0, stretch: bool | None = None,
                   silhouette: bool = False) -> SketchSpec:
        """Add a sketch image (PNG/JPEG, decoded whole first): copied into ``sketches/``
        (atomically) unless it is in the project already. Call :meth:`save` afterwards (or
        change the project in :func:`~vdanim.project.edit_project`, which saves it)."""
        src = Path(image)
        if src.suffix.lower() not in IMAGE_SUFFIXES:
            raise ProjectError(f"{src}: a sketch must be a PNG or JPEG image (.png, .jpg)")
        try:   # decoded whole before anything is saved: a damaged image never gets in
            size = check_image(src)
        except VdanimError as exc:
            raise ProjectError(str(exc)) from None
        name = name or src.stem
        if not NAME_PATTERN.match(name):
            raise ProjectError(f"sketch name {name!r}: use letters, digits, '_', '-' or '.'")
        if any(s.name == name for s in self.sketches):
            raise ProjectError(f"the project already has a sketch named {name!r}; pick another "
                               "with --name")
        if camera_model not in CAMERA_MODELS:
            raise ProjectError(f"camera model {camera_model!r}: choose one of "
                               + ", ".join(CAMERA_MODELS))
        if camera_model == "orthographic" and scale is None:
            raise ProjectError("an orthographic camera needs --scale (pixels per metre)")
        sketch_dir = self.root / SKETCH_DIR
        try:
            inside = src.resolve().is_relative_to(self.root.resolve())
        except OSError:
            inside = False
        if inside:
            rel = src.resolve().relative_to(self.root.resolve()).as_posix()
        else:   # the project holds its sketches: copied in, never referenced outside
            sketch_dir.mkdir(exist_ok=True)
            dest = sketch_dir / f"{name}{src.suffix.lower()}"
            atomic_write_bytes(dest, read_regular(src, what=str(src),
                                                  max_bytes=MAX_IMAGE_BYTES,
                                                  error=ProjectError))
            rel = dest.relative_to(self.root).as_posix()
        if not isinstance(refine_camera, bool):
            raise ProjectError(f"refine_camera must be True or False, got {refine_camera!r}")
        spec = SketchSpec(name=name, size=size, image=rel, camera_model=camera_model,
                          scale=scale, refine_camera=refine_camera, view=view,
                          view_tolerance_deg=view_tolerance_deg, stretch=stretch,
                          silhouette=bool(silhouette))
        spec.sketch()   # checks the options (a view hint, its tolerance) before it is added
        self.sketches.append(spec)
        return spec

    def set_marks(self, name: str, update: MarksUpdate, *, replace_all: bool = False,
                  source: str = "marks") -> SketchSpec:
        """Merge (or with ``replace_all``, replace) a sketch's marks and options with
        ``update``; marks given for another ``image_size`` are scaled to the sketch's pixels.
        The result is checked against the character and the sketch
        (:func:`vdanim.project.checks.check_marks`; ``source`` starts the messages, e.g. the
        marks file) before anything changes. Call :meth:`save` afterwards."""
        s = self.sketch(name)
        sx = sy = 1.0
        if update.image_size is not None and tuple(update.image_size) != tuple(s.size):
            sx = s.size[0] / update.image_size[0]
            sy = s.size[1] / update.image_size[1]

        def scaled(xy: tuple[float, float]) -> tuple[float, float]:
            return (xy[0] * sx, xy[1] * sy)

        rigid = {} if replace_all else dict(s.rigid_marks)
        joints = {} if replace_all else dict(s.joint_marks)
        rigid.update({k: scaled(v) for k, v in update.rigid.items()})
        joints.update({k: scaled(v) for k, v in update.joints.items()})
        points = [] if replace_all else list(s.point_marks)
        new_pts = [(p, scaled(xy)) for p, xy in update.points]
        new_keys = {json.dumps(point_to_json(p)) for p, _ in new_pts}
        points = [pm for pm in points if json.dumps(point_to_json(pm[0])) not in new_keys]
        points += new_pts
        kw: dict[str, Any] = {"rigid_marks": rigid, "joint_marks": joints,
                              "point_marks": points}
        if replace_all:   # a replacing file that names no camera model means the default
            kw["camera_model"] = DEFAULT_CAMERA_MODEL
        for attr in ("chains", "camera_model", "scale", "decay", "robust", "threshold",
                     "refine_camera", "view", "view_tolerance_deg", "stretch", "noise_px",
                     "silhouette"):
            v = getattr(update, attr)
            if v is not None:
                kw[attr] = v
        model = kw.get("camera_model", s.camera_model)
        if model not in ("orthographic", "auto") and "scale" not in kw:
            kw["scale"] = None    # a known scale is only the orthographic (or auto) camera's
        new = replace(s, **kw)
        if new.camera_model == "orthographic" and new.scale is None:
            raise ProjectError(f"sketch {name!r}: an orthographic camera needs a scale "
                               "(pixels per metre) in the marks file")
        if new.threshold is not None and not new.robust:
            raise ProjectError(f"sketch {name!r}: a threshold is the robust camera fit's "
                               "inlier threshold (pixels): set robust to true, or drop it")
        try:
            new.sketch()      # the options checked together (a view hint, a scale's model)
        except VdanimError as exc:
            raise ProjectError(f"{source}: sketch {name!r}: {exc}") from None
        check_marks(self.character(), new, source)
        self.sketches[self.sketches.index(s)] = new
        return new

    # -- the character and its rig ---------------------------------------------------------
    def character(self) -> Character:
        """The :class:`~vdanim.character.Character` (loaded once), with the project's surface
        points added."""
        if self._character is None:
            spec = self.character_spec
            src = spec.source
            bundled = src.strip().lower().startswith("mannequin")
            path = None if bundled else self.path(src, "character.source")
            skel = (None if spec.skeleton is None
                    else self.path(spec.skeleton, "character.skeleton"))
            try:
                ch = load_character(src) if path is None else load_character(path, skeleton=skel)
            except VdanimError as exc:
                raise ProjectError(f"{self.file}: character.source {src!r}: {exc}") from None
            for pname, (face, bary) in spec.surface_points.items():
                try:
                    ch = ch.add_surface_point(pname, face, bary)
                except VdanimError as exc:
                    raise ProjectError(
                        f"{self.file}: character.surface_points[{pname!r}]: {exc}") from None
            self._character = ch
        return self._character

    def rig(self) -> Rig:
        """The character's :class:`~vdanim.rig.Rig` (built once): its lattice from
        ``cache/lattice-<key>.npz`` when the character and the lattice settings are those it
        was built for, else built with the project's lattice settings (and cached)."""
        if self._rig is None:
            ch = self.character()
            if self.character_spec.lattice_file is not None:
                self._rig = self._lattice_file_rig(ch)
                return self._rig
            lat = self._cached_lattice(ch)
            if lat is None:
                try:
                    rig = Rig.build(ch, **self.character_spec.lattice)
                except (VdanimError, TypeError) as exc:
                    raise ProjectError(f"{self.file}: character.lattice: {exc}") from None
                self._store_lattice(rig.lattice)
            else:
                rig = Rig.from_lattice(ch, lat)
            self._rig = rig
        return self._rig

    def _lattice_file_rig(self, ch: Character) -> Rig:
        """The rig carried by the project's own lattice file (``character.lattice_file``)."""
        rel = self.character_spec.lattice_file
        path = self.path(rel, "character.lattice_file")
        try:
            return Rig.from_lattice(ch, load_lattice(path))
        except (VdanimError, OSError) as exc:
            raise ProjectError(f"{self.file}: character.lattice_file {rel!r}: {exc}") from None

    def set_character_spec(self, spec: CharacterSpec) -> None:
        """Change the ``character`` field (the editor's skeleton and lattice tools, undo):
        the loaded character, rig and cache are dropped, to be loaded again for it."""
        if not isinstance(spec, CharacterSpec):
            raise ProjectError(f"a character spec must be a CharacterSpec, got "
                               f"{type(spec).__name__}")
        self.character_spec = spec
        self._character = self._rig = self._cache = None

    def share_character(self, other: Project) -> bool:
        """Take ``other``'s loaded character, rig and cache when both projects have the same
        character (the same ``character`` field, lattice file included) in the same folder:
        a project read afresh (:func:`~vdanim.project.edit_project`) then needs no second
        load of the character and its lattice. Returns whether they were shared."""
        if not isinstance(other, Project) or other._character is None:
            return False
        if other.character_spec.to_dict() != self.character_spec.to_dict():
            return False
        if self.root.resolve() != other.root.resolve():
            return False
        self._character, self._rig, self._cache = other._character, other._rig, other._cache
        return True

    def _cached_lattice(self, ch: Character) -> Lattice | None:
        path = self.cache.lattice_file()
        if not path.is_file():
            return None
        try:
            lat = load_lattice(path)
            lat.check_skeleton(ch.skeleton)
            return lat
        except (VdanimError, OSError, ValueError, KeyError):
            path.unlink(missing_ok=True)   # unreadable: rebuild it
            return None

    def _store_lattice(self, lat: Lattice) -> None:
        try:
            self.cache_dir.mkdir(exist_ok=True)
            remove_stale(self.cache_dir)   # the temporaries of a killed write
            for old in self.cache_dir.glob("lattice-*.npz"):
                old.unlink(missing_ok=True)
            save_lattice(lat, self.cache.lattice_file())
        except OSError:
            pass   # a read-only project still works, it only rebuilds the lattice each time

    def lattice_settings(self) -> dict[str, Any]:
        """What the character's lattice is built from, for the cache keys: the lattice format
        (:data:`vdanim.io.lattice_npz.LATTICE_VERSION`) and every option of
        :func:`vdanim.lattice.build_lattice` the project may set, its default where the
        project sets none — so a new lattice format or new defaults rebuild the lattice and
        every result that depends on it."""
        params = inspect.signature(build_lattice).parameters
        options = {k: params[k].default for k in LATTICE_OPTIONS if k in params}
        options.update(self.character_spec.lattice)
        out: dict[str, Any] = {"version": lattice_npz.LATTICE_VERSION, "options": options}
        rel = self.character_spec.lattice_file
        if rel is not None:   # a hand-edited lattice: its bytes are what the results depend on
            data = read_regular(self.path(rel, "character.lattice_file"),
                                what=f"character.lattice_file {rel!r}",
                                max_bytes=MAX_LATTICE_BYTES, error=ProjectError)
            out["file"] = {"path": rel, "sha256": hashlib.sha256(data).hexdigest()}
        return out

    @property
    def cache(self) -> StageCache:
        """The project's :class:`~vdanim.project.cache.StageCache` (the character is loaded
        for its fingerprint on first use)."""
        if self._cache is None:
            ch = self._character if self._character is not None else self.character()
            self._cache = StageCache(self.cache_dir,
                                     character_fingerprint(ch, self.lattice_settings()))
        return self._cache

    def cached_stages(self, name: str) -> dict[str, bool]:
        """{stage: whether its result for the sketch's current marks is in the cache}."""
        s = self.sketch(name)
        keys = {"camera": self.cache.camera_key(s), "pose": self.cache.pose_key(s),
                "deformation": self.cache.deformation_key(s)}
        return {st: self.cache.has(s.name, st, k) for st, k in keys.items()}

    def clear_cache(self) -> None:
        """Delete every cached result (they are rebuilt on demand)."""
        shutil.rmtree(self.cache_dir, ignore_errors=True)

    # -- stages (the stage engine through the cache: vdanim.project.pipeline) --------------
    def camera(self, name: str, *, recompute: bool = False) -> tuple[Camera, StageReport]:
        """The sketch's camera (paper §4.2) and its report: residuals of the rigid marks."""
        return run_camera(self, name, recompute)

    def pose(self, name: str, *, recompute: bool = False) -> tuple[Pose, StageReport]:
        """The sketch's pose (Algorithm 1) and its report: residuals of the joint marks.

        With ``refine_camera``, camera and pose fitted together
        (:func:`vdanim.posing.fit_camera_and_pose`, from the camera stage's camera): the
        residuals are those of every mark, and ``info["refined_camera"]`` holds the refined
        camera, its RMS and its viewpoint (see :meth:`final_camera`)."""
        pose, rep, _ = run_pose(self, name, recompute)
        return pose, rep

    def final_camera(self, name: str, *, recompute: bool = False) -> Camera:
        """The camera the sketch's model uses: the pose stage's refined camera with
        ``refine_camera``, else the camera stage's."""
        return run_pose(self, name, recompute)[2]

    def deformation(self, name: str, *, recompute: bool = False
                    ) -> tuple[KeyDeformation | None, StageReport]:
        """The sketch's key deformation (Algorithm 2, or None without point marks) and its
        report: residuals of the point marks."""
        return run_deformation(self, name, recompute)

    def model(self, name: str, *, recompute: bool = False
              ) -> tuple[ViewDependentModel, list[StageReport]]:
        """The sketch's :class:`~vdanim.sketch.ViewDependentModel` and the three reports."""
        return run_model(self, name, recompute)

    def build(self, names: Iterable[str] | None = None, *, recompute: bool = False,
              progress: Callable[[int, int, str], None] | None = None) -> BuildResult:
        """Every (or the named) sketch's model and the :class:`~vdanim.viewsphere.ViewSphere`
        over them; ``progress(done, total, sketch)`` is told of each sketch
        (:func:`~vdanim.project.pipeline.run_build`)."""
        return run_build(self, names, recompute, progress)

    # -- the shot (vdanim.project.scene) ---------------------------------------------------
    def camera_path(self, preset: str | None = None, *,
                    image_size: Sequence[int] | None = None,
                    duration: float | None = None, shot: bool = False) -> CameraPath:
        """The :class:`~vdanim.camerapath.CameraPath` of ``camera_path_spec`` (or of
        ``preset`` with its defaults), aimed at the root's rest position unless a target is
        given; with ``shot``, the timeline's own ``camera_path`` when it has one."""
        return scene.camera_path(self, preset, image_size=image_size, duration=duration,
                                 shot=shot)

    def timeline(self, built: BuildResult, path: CameraPath, *, default: bool = False
                 ) -> Timeline:
        """The :class:`~vdanim.timeline.Timeline` of ``timeline_spec`` (default, or with
        ``default=True``: one view-dependent segment over the whole camera path with every
        built model)."""
        return scene.timeline(self, built, path, default=default)
