"""The editor's JSON API: one handler per endpoint, each checking its request (every field
by name and type, :class:`Body`) and calling the session's operations
(:mod:`vdanim.editor.ops`, :mod:`vdanim.editor.tools`, :mod:`vdanim.editor.shot`); the
routes are :mod:`vdanim.editor.app`'s.

A handler returns a JSON-safe dict, a :class:`Binary` (float32 arrays,
:mod:`vdanim.editor.binary`) or a :class:`File`. A request it refuses raises
:class:`~vdanim.errors.InputError` (400), :class:`NotFound` (404) or
:class:`~vdanim.editor.history.ConflictError` (409), and nothing is saved: every check comes
before :meth:`Session.edit`, which saves only when its change succeeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from vdanim.editor import ops, shot, tools, views
from vdanim.editor.history import apply_parts
from vdanim.editor.requests import Binary, Body, File, NotFound, Request, kind_name
from vdanim.editor.session import VIEW_DIRECTIONS, Session
from vdanim.errors import InputError
from vdanim.project.schema import BLEND_MODES, CAMERA_MODELS, SHARPENINGS

__all__ = ["Body", "Binary", "File", "NotFound", "Request", "ROUTES"]


# -- helpers -------------------------------------------------------------------------------
def _sketch(session: Session, req: Request) -> str:
    name = req.params["name"]
    known = [s.name for s in session.project.sketches]
    if name not in known:
        raise NotFound(f"the project has no sketch named {name!r} (sketches: "
                       f"{', '.join(known) or 'none'})")
    return name


def _joint(session: Session, name: Any, what: str = "joint") -> str:
    sk = session.project.character().skeleton
    if not isinstance(name, str):
        raise InputError(f"{what} must be a joint name (a string), got {kind_name(name)}")
    if name not in sk.names:
        raise NotFound(f"the character has no joint named {name!r}")
    return name


def _point(b: Body, key: str = "point") -> Any:
    """A point mark's point: a vertex index, a surface point name or {face, barycentric}."""
    v = b.raw(key, required=True)
    if isinstance(v, bool):
        raise InputError(f"{b._name(key)} must be a vertex index, a surface point name or "
                         "{face, barycentric}, got true/false")
    if isinstance(v, int):
        if v < 0:
            raise InputError(f"{b._name(key)} is a negative vertex index")
        return v
    if isinstance(v, str):
        return v
    p = Body(v, ("face", "barycentric"), b._name(key))
    face = p.int_("face", required=True)
    bary = p.vec("barycentric", 3)
    assert face is not None and bary is not None
    return (face, bary)


def _mark_key(session: Session, b: Body, kind: str) -> Any:
    if kind == "point":
        return _point(b)
    name = b.str_("name", required=True)
    ch = session.project.character()
    if kind == "joint":
        return _joint(session, name, f"{b.where}.name")
    if name not in ch.skeleton.names and name not in ch.surface_points.names:
        raise NotFound(f"{b.where}.name {name!r} is neither a joint nor a surface point of the "
                       "character")
    return name


def _state(session: Session, name: str) -> dict[str, Any]:
    return {"sketch": views.sketch_state(session, name),
            "history": session.history.summary()}


def _mesh_reply(session: Session, pose: Any, deformation: Any, meta: dict[str, Any]
                ) -> Binary:
    return Binary(views.mesh_arrays(session.project.rig(), pose, deformation), meta)


# -- the project -----------------------------------------------------------------------------
def get_project(session: Session, req: Request) -> dict[str, Any]:
    return views.project_state(session)


def get_character(session: Session, req: Request) -> Binary:
    return Binary(views.character_arrays(session.project))


def post_undo(session: Session, req: Request) -> dict[str, Any]:
    Body(req.body, ())
    label = session.step("undo")
    return {"undone": label, "project": views.project_state(session)}


def post_redo(session: Session, req: Request) -> dict[str, Any]:
    Body(req.body, ())
    label = session.step("redo")
    return {"redone": label, "project": views.project_state(session)}


# -- a sketch --------------------------------------------------------------------------------
def get_sketch(session: Session, req: Request) -> dict[str, Any]:
    return _state(session, _sketch(session, req))


def get_sketch_mesh(session: Session, req: Request) -> Binary:
    name = _sketch(session, req)
    res = session.results(name)
    return _mesh_reply(session, res.pose, res.deformation, {"generation": session.generation})


def get_sketch_image(session: Session, req: Request) -> File:
    name = _sketch(session, req)
    spec = session.sketch_spec(name)
    if spec.image is None:
        raise NotFound(f"sketch {name!r} has no image")
    path = session.project.path(spec.image, f"sketch {name!r} image")
    if not path.is_file():
        raise NotFound(f"sketch {name!r}: its image {spec.image} is missing")
    media = "image/png" if path.suffix.lower() == ".png" else "image/jpeg"
    return File(path, media)


def post_marks(session: Session, req: Request) -> dict[str, Any]:
    name = _sketch(session, req)
    b = Body(req.body, ("put", "delete", "label"))
    put, delete = [], []
    for i, item in enumerate(b.items("put")):
        m = Body(item, ("kind", "name", "point", "xy"), f"body.put[{i}]")
        kind = m.str_("kind", required=True, choices=ops.MARK_KINDS)
        assert kind is not None
        xy = m.vec("xy", 2)
        assert xy is not None
        put.append((kind, _mark_key(session, m, kind), (xy[0], xy[1])))
    for i, item in enumerate(b.items("delete")):
        m = Body(item, ("kind", "name", "point"), f"body.delete[{i}]")
        kind = m.str_("kind", required=True, choices=ops.MARK_KINDS)
        assert kind is not None
        delete.append((kind, _mark_key(session, m, kind)))
    if not put and not delete:
        raise InputError("body: give marks to put or delete")
    label = b.str_("label") or (f"move {put[0][1]}" if len(put) == 1 and not delete
                                else f"edit {len(put) + len(delete)} marks")
    ops.set_marks(session, name, put, delete, label)
    return _state(session, name)


def post_drag(session: Session, req: Request) -> Binary:
    name = _sketch(session, req)
    b = Body(req.body, ("kind", "name", "point", "xy"))
    kind = b.str_("kind", required=True, choices=ops.MARK_KINDS)
    assert kind is not None
    key = _mark_key(session, b, kind)
    xy = b.vec("xy", 2)
    assert xy is not None
    out = ops.drag_preview(session, name, kind, key, (xy[0], xy[1]))
    cam = out["camera"]
    arrays = views.mesh_arrays(session.project.rig(), out["pose"], out["deformation"])
    meta: dict[str, Any] = {"residuals_px": out["residuals"],
                            "joints_px": cam.project(arrays["joints"]).tolist()}
    if kind == "rigid":   # only a rigid mark moves the camera
        meta["camera"] = views.camera_json(cam, session.sketch_spec(name).size,
                                           arrays["lattice"])
    return Binary(arrays, meta)


def post_options(session: Session, req: Request) -> dict[str, Any]:
    name = _sketch(session, req)
    b = Body(req.body, ("camera_model", "robust", "threshold", "refine_camera", "decay",
                        "chains", "scale", "view", "stretch"))
    opts: dict[str, Any] = {}
    if b.has("camera_model"):
        opts["camera_model"] = b.str_("camera_model", choices=CAMERA_MODELS)
    if b.has("scale"):
        opts["scale"] = b.num("scale", positive=True)
    for k in ("robust", "refine_camera"):
        if b.has(k):
            opts[k] = b.bool_(k)
    if b.has("threshold"):
        opts["threshold"] = b.num("threshold", positive=True)
    if b.has("decay"):
        d = b.raw("decay")
        if not (d is None or isinstance(d, bool)):
            d = b.num("decay", positive=True)
        opts["decay"] = d
    if b.has("chains"):
        v = b.raw("chains")
        if v is not None and (not isinstance(v, list) or not all(
                isinstance(c, list) and len(c) >= 2 and all(isinstance(j, str) for j in c)
                for c in v)):
            raise InputError("body.chains must be null or a list of chains, each a list of ≥ 2 "
                             "joint names (root first)")
        for c in v or []:
            for j in c:
                _joint(session, j, "body.chains joint")
        opts["chains"] = None if not v else v
    if b.has("view"):   # a named view, a viewpoint [x, y, z], or null (no hint)
        v = b.raw("view")
        if isinstance(v, list):
            vp = b.vec("view", 3)
            assert vp is not None
            if math.hypot(*vp) < 1e-9:
                raise InputError("body.view: a viewpoint [x, y, z] must not be all 0")
            opts["view"] = list(vp)
        else:
            opts["view"] = b.str_("view", choices=tuple(VIEW_DIRECTIONS))
    if b.has("stretch"):   # true, false, or null (on for an 'auto' sketch with joint marks)
        v = b.raw("stretch")
        opts["stretch"] = None if v is None else b.bool_("stretch")
    if not opts:
        raise InputError("body: give at least one option to change")
    ops.set_options(session, name, opts)
    return _state(session, name)


def post_view(session: Session, req: Request) -> dict[str, Any]:
    name = _sketch(session, req)
    b = Body(req.body, ("view",))
    view = b.str_("view", required=True, choices=tuple(VIEW_DIRECTIONS))
    assert view is not None
    ops.set_view(session, name, view)
    return _state(session, name)


def post_rigid(session: Session, req: Request) -> dict[str, Any]:
    """Toggle a joint's mark between the camera's (rigid) and the posing ones."""
    name = _sketch(session, req)
    b = Body(req.body, ("joint", "rigid", "xy"))
    joint = _joint(session, b.raw("joint", required=True), "body.joint")
    rigid = b.bool_("rigid")
    spec = session.sketch_spec(name)
    xy = b.vec("xy", 2, required=False)
    have = spec.joint_marks.get(joint) if rigid else spec.rigid_marks.get(joint)
    if xy is None:
        xy = have
    if xy is None:
        raise InputError(f"joint {joint!r} has no mark on sketch {name!r} yet: give its xy")
    src, dst = ("joint", "rigid") if rigid else ("rigid", "joint")
    delete = [(src, joint)] if have is not None else []
    ops.set_marks(session, name, [(dst, joint, (xy[0], xy[1]))], delete,
                  f"{joint} {'rigid' if rigid else 'posed'}")
    return _state(session, name)


def post_import(session: Session, req: Request) -> dict[str, Any]:
    name = _sketch(session, req)
    b = Body(req.body, ("filename", "content", "replace"))
    filename = b.str_("filename", required=True)
    content = b.str_("content", required=True)
    assert filename is not None and content is not None
    up = ops.import_marks(session, name, filename, content, b.bool_("replace"))
    return {**_state(session, name), "read": up.count}


def post_recover(session: Session, req: Request) -> dict[str, Any]:
    name = _sketch(session, req)
    Body(req.body, ())
    ops.recover(session, name)
    return _state(session, name)


def post_camera_adjust(session: Session, req: Request) -> dict[str, Any]:
    name = _sketch(session, req)
    b = Body(req.body, ("yaw", "pitch", "dolly", "zoom", "commit"))
    cam = ops.camera_preview(session, name, b.num("yaw", default=0.0, lo=-180, hi=180),
                             b.num("pitch", default=0.0, lo=-89, hi=89),
                             b.num("dolly", default=1.0, lo=0.05, hi=20),
                             b.num("zoom", default=1.0, lo=0.05, hi=20))
    if b.bool_("commit"):
        ops.camera_commit(session, name, cam)
        return _state(session, name)
    res = session.results(name)
    rig = session.project.rig()
    sk = rig.skeleton
    return {"camera": views.camera_json(cam, res.spec.size, rig.posed_lattice(res.pose)),
            "joints_px": cam.project(sk.joint_positions(res.pose)).tolist(),
            "viewpoint": cam.viewpoint(res.pose.root).tolist()}


def post_camera_alternative(session: Session, req: Request) -> dict[str, Any]:
    """Pick one of the camera's mirror views (its index in the report's alternatives)."""
    name = _sketch(session, req)
    b = Body(req.body, ("index",))
    index = b.int_("index", required=True)
    assert index is not None
    ops.pick_alternative(session, name, index)
    return _state(session, name)


def post_camera_reset(session: Session, req: Request) -> dict[str, Any]:
    name = _sketch(session, req)
    Body(req.body, ())
    ops.camera_reset(session, name)
    return _state(session, name)


def post_pose_solve(session: Session, req: Request) -> dict[str, Any]:
    name = _sketch(session, req)
    b = Body(req.body, ("chain",))
    chain = b.names("chain")
    if chain is not None:
        if len(chain) < 2:
            raise InputError("body.chain must name ≥ 2 joints (chain root first)")
        for j in chain:
            _joint(session, j, "body.chain joint")
    ops.solve_pose(session, name, chain)
    return _state(session, name)


def post_pose_joint(session: Session, req: Request) -> Any:
    name = _sketch(session, req)
    b = Body(req.body, ("joint", "target", "chain", "commit"))
    joint = _joint(session, b.raw("joint", required=True), "body.joint")
    target = b.vec("target", 3)
    chain = b.names("chain")
    for j in chain or []:
        _joint(session, j, "body.chain joint")
    assert target is not None
    pose = ops.joint_preview(session, name, joint, target, chain)
    if b.bool_("commit"):
        ops.joint_commit(session, name, pose, joint)
        return _state(session, name)
    res = session.results(name)
    return _mesh_reply(session, pose, res.deformation,
                       {"joints_px": res.view_camera.project(
                           session.project.character().skeleton.joint_positions(pose)).tolist()})


def post_pose_reset(session: Session, req: Request) -> dict[str, Any]:
    name = _sketch(session, req)
    Body(req.body, ())
    ops.pose_reset(session, name)
    return _state(session, name)


def post_deform(session: Session, req: Request) -> Any:
    name = _sketch(session, req)
    b = Body(req.body, ("anchor", "radius", "xy", "commit"))
    a = b.obj("anchor", ("face", "barycentric"), required=True)
    assert a is not None
    face = a.int_("face", required=True)
    bary = a.vec("barycentric", 3)
    xy = b.vec("xy", 2)
    radius = b.num("radius", default=0.0, lo=0.0, hi=10.0)
    assert face is not None and bary is not None and xy is not None and radius is not None
    marks = ops.brush_marks(session, name, (face, bary), radius, (xy[0], xy[1]))
    if b.bool_("commit"):
        ops.deform_commit(session, name, marks)
        return _state(session, name)
    r = ops.deform_preview(session, name, marks)
    res = session.results(name)
    return _mesh_reply(session, res.pose, r.value,
                       {"residuals_px": dict(r.residuals), "points": len(marks)})


# -- skeleton and lattice tools ---------------------------------------------------------
def post_skeleton(session: Session, req: Request) -> dict[str, Any]:
    b = Body(req.body, ("op", "name", "parent", "position", "ray", "joint", "new_name",
                        "new_parent", "children"))
    op = b.str_("op", required=True, choices=tools.SKELETON_OPS)
    args: dict[str, Any] = {}
    if op == "add":   # at a typed position, or where a click in the 3D view puts it
        args = {"name": b.str_("name", required=True),
                "parent": _joint(session, b.raw("parent", required=True), "body.parent")}
        if b.has("ray") == b.has("position"):
            raise InputError("body: give the new joint's position [x, y, z] or the ray of a "
                             "click {origin, direction}, one of the two")
        if b.has("ray"):
            r = b.obj("ray", ("origin", "direction", "facing"), required=True)
            assert r is not None
            args["ray"] = {"origin": r.vec("origin", 3), "direction": r.vec("direction", 3),
                           "facing": r.vec("facing", 3, required=False)}
        else:
            args["position"] = b.vec("position", 3)
    elif op == "move":
        args = {"joint": _joint(session, b.raw("joint", required=True), "body.joint"),
                "position": b.vec("position", 3),
                "children": b.str_("children", choices=("keep", "follow"), default="keep")}
    elif op == "reparent":
        args = {"joint": _joint(session, b.raw("joint", required=True), "body.joint"),
                "new_parent": _joint(session, b.raw("new_parent", required=True),
                                     "body.new_parent")}
    elif op == "rename":
        args = {"joint": _joint(session, b.raw("joint", required=True), "body.joint"),
                "new_name": b.str_("new_name", required=True)}
    else:
        args = {"joint": _joint(session, b.raw("joint", required=True), "body.joint")}
    out = tools.skeleton_edit(session, op or "", args)
    reply: dict[str, Any] = {"done": out["done"], "project": views.project_state(session)}
    if "placed" in out:
        reply["placed"] = {"position": out["placed"].position.tolist(), "on": out["placed"].on,
                           "depth": out["placed"].depth}
    return reply


def post_lattice_rebuild(session: Session, req: Request) -> dict[str, Any]:
    b = Body(req.body, ("resolution",))
    tools.lattice_rebuild(session, b.int_("resolution", required=True, lo=2) or 0)
    return {"project": views.project_state(session)}


def post_lattice_move(session: Session, req: Request) -> dict[str, Any]:
    b = Body(req.body, ("indices", "positions", "copies"))
    idx = b.items("indices")
    if not idx or not all(isinstance(i, int) and not isinstance(i, bool) for i in idx):
        raise InputError("body.indices must be a non-empty list of lattice vertex indices")
    pos = b.items("positions")
    pts = [Body({"p": p}, ("p",), f"body.positions[{k}]").vec("p", 3)
           for k, p in enumerate(pos)]
    tools.lattice_move(session, idx, pts, b.bool_("copies", default=True))
    return {"project": views.project_state(session)}


def post_lattice_cell_bone(session: Session, req: Request) -> dict[str, Any]:
    b = Body(req.body, ("cells", "bone"))
    cells = b.items("cells")
    if not cells or not all(isinstance(i, int) and not isinstance(i, bool) for i in cells):
        raise InputError("body.cells must be a non-empty list of lattice cell indices")
    bone = _joint(session, b.raw("bone", required=True), "body.bone")
    tools.lattice_cell_bone(session, cells, bone)
    return {"project": views.project_state(session)}


def post_lattice_locate(session: Session, req: Request) -> dict[str, Any]:
    b = Body(req.body, ("point",))
    p = b.vec("point", 3)
    assert p is not None
    return tools.locate_cell(session, p)


# -- view sphere, timeline, render -------------------------------------------------------
def _wait(req: Request) -> bool:
    """``?wait=1``: answer when the shot is built (scripts); else at once, with the build's
    progress while it runs (the page polls)."""
    w = req.query.get("wait", "0")
    if w not in ("0", "1", "true", "false"):
        raise InputError(f"query wait must be 1 or 0, got {w!r}")
    return w in ("1", "true")


def get_viewsphere(session: Session, req: Request) -> dict[str, Any]:
    return shot.sphere_json(session, _wait(req))


def get_viewsphere_meshes(session: Session, req: Request) -> Binary:
    return Binary(shot.sphere_arrays(session))


def post_viewsphere(session: Session, req: Request) -> dict[str, Any]:
    b = Body(req.body, ("sharpness", "sharpening", "mode"))
    new: dict[str, Any] = {}
    if b.has("sharpness"):
        new["sharpness"] = b.num("sharpness", positive=True, hi=1e6)
    if b.has("sharpening"):
        new["sharpening"] = b.str_("sharpening", choices=SHARPENINGS)
    if b.has("mode"):
        new["mode"] = b.str_("mode", choices=BLEND_MODES)
    if not new:
        raise InputError("body: give sharpness, sharpening or mode")

    def change(proj: Any) -> None:
        proj.view_sphere = {**proj.view_sphere, **new}
    session.edit("view sphere", change)
    return {"project": views.project_state(session)}


def get_timeline(session: Session, req: Request) -> dict[str, Any]:
    return shot.timeline_json(session, _wait(req))


def post_timeline(session: Session, req: Request) -> dict[str, Any]:
    b = Body(req.body, ("camera_path", "timeline"))
    if not (b.has("camera_path") or b.has("timeline")):
        raise InputError("body: give camera_path and/or timeline (an object, or null for the "
                         "default)")
    from_file = {k: b.raw(k) for k in ("camera_path", "timeline") if b.has(k)}
    for k, v in from_file.items():
        if v is not None and not isinstance(v, dict):
            raise InputError(f"body.{k} must be an object or null, got {kind_name(v)}")

    def change(proj: Any) -> None:
        apply_parts(proj, from_file)
    session.edit("timeline", change)
    return shot.timeline_json(session, _wait(req))


def get_timeline_frame(session: Session, req: Request) -> Binary:
    t = req.query.get("t")
    try:
        tv = float(t) if t is not None else math.nan
    except ValueError:
        tv = math.nan
    if not math.isfinite(tv):
        raise InputError(f"query t must be a finite time in seconds, got {t!r}")
    arrays, meta = shot.frame_arrays(session, tv)
    return Binary(arrays, meta)


def post_render(session: Session, req: Request) -> dict[str, Any]:
    b = Body(req.body, ("formats", "fps", "size"))
    formats = b.names("formats") or ["mp4"]
    bad = [f for f in formats if f not in ("mp4", "gif")]
    if bad:
        raise InputError(f"body.formats: {bad[0]!r} is not mp4 or gif")
    size = b.vec("size", 2, required=False)
    if size is not None and not all(c == int(c) and 16 <= c <= 4096 for c in size):
        raise InputError("body.size must be [width, height], whole pixels 16–4096")
    job = session.cache.setdefault("render", shot.RenderJob())
    return job.start(session, tuple(formats), b.num("fps", positive=True, hi=240),
                     None if size is None else (int(size[0]), int(size[1])))


def get_render(session: Session, req: Request) -> dict[str, Any]:
    job = session.cache.get("render")
    return {"state": "idle"} if job is None else job.status()


def get_render_file(session: Session, req: Request) -> File:
    fname = req.params["file"]
    if fname not in shot.RENDER_FILES:
        raise NotFound(f"no render file {fname!r}; the render writes "
                       f"{', '.join(shot.RENDER_FILES)}")
    path = session.project.path(f"render/{fname}", "the render")
    if not path.is_file():
        raise NotFound(f"render/{fname} has not been rendered yet")
    return File(path, shot.RENDER_FILES[fname])


Handler = Callable[[Session, Request], Any]
#: (method, path, handler) of every endpoint
ROUTES: tuple[tuple[str, str, Handler], ...] = (
    ("GET", "/api/project", get_project),
    ("GET", "/api/character", get_character),
    ("POST", "/api/undo", post_undo),
    ("POST", "/api/redo", post_redo),
    ("GET", "/api/sketch/{name}", get_sketch),
    ("GET", "/api/sketch/{name}/mesh", get_sketch_mesh),
    ("GET", "/api/sketch/{name}/image", get_sketch_image),
    ("POST", "/api/sketch/{name}/marks", post_marks),
    ("POST", "/api/sketch/{name}/drag", post_drag),
    ("POST", "/api/sketch/{name}/options", post_options),
    ("POST", "/api/sketch/{name}/view", post_view),
    ("POST", "/api/sketch/{name}/rigid", post_rigid),
    ("POST", "/api/sketch/{name}/import", post_import),
    ("POST", "/api/sketch/{name}/camera/recover", post_recover),
    ("POST", "/api/sketch/{name}/camera/adjust", post_camera_adjust),
    ("POST", "/api/sketch/{name}/camera/reset", post_camera_reset),
    ("POST", "/api/sketch/{name}/camera/alternative", post_camera_alternative),
    ("POST", "/api/sketch/{name}/pose/solve", post_pose_solve),
    ("POST", "/api/sketch/{name}/pose/joint", post_pose_joint),
    ("POST", "/api/sketch/{name}/pose/reset", post_pose_reset),
    ("POST", "/api/sketch/{name}/deform", post_deform),
    ("POST", "/api/skeleton", post_skeleton),
    ("POST", "/api/lattice/rebuild", post_lattice_rebuild),
    ("POST", "/api/lattice/move", post_lattice_move),
    ("POST", "/api/lattice/cell-bone", post_lattice_cell_bone),
    ("POST", "/api/lattice/locate", post_lattice_locate),
    ("GET", "/api/viewsphere", get_viewsphere),
    ("GET", "/api/viewsphere/meshes", get_viewsphere_meshes),
    ("POST", "/api/viewsphere", post_viewsphere),
    ("GET", "/api/timeline", get_timeline),
    ("POST", "/api/timeline", post_timeline),
    ("GET", "/api/timeline/frame", get_timeline_frame),
    ("POST", "/api/render", post_render),
    ("GET", "/api/render", get_render),
    ("GET", "/api/render/file/{file}", get_render_file),
)
