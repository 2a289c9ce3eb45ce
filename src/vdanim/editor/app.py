"""The editor's web server: the Starlette app (the API of :mod:`vdanim.editor.api`, the page
built from ``web/editor`` into ``static/``) behind the local-server guard
(:mod:`vdanim.editor.security`), and :func:`serve`, which ``vdanim edit`` runs: uvicorn on
127.0.0.1 only, the URL with its token printed, a browser opened when there is one.
"""

from __future__ import annotations

import json
import socket
import sys
import webbrowser
from collections.abc import Callable
from pathlib import Path
from typing import Any

import uvicorn
from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request as StarletteRequest
from starlette.responses import FileResponse, Response
from starlette.routing import Route

from vdanim.editor import api
from vdanim.editor.binary import MEDIA_TYPE, pack
from vdanim.editor.history import ConflictError
from vdanim.editor.security import MAX_BODY_BYTES, Guard, new_token
from vdanim.editor.session import Session
from vdanim.errors import VdanimError

__all__ = ["STATIC_DIR", "DEFAULT_PORT", "create_app", "serve", "static_ready"]

#: where the set-up (`make web-build`, `npm run build` in web/editor) puts the built page
STATIC_DIR = Path(__file__).resolve().parent / "static"
#: the port `vdanim edit` tries first (another free one when it is taken)
DEFAULT_PORT = 8765

_NO_STORE = {"cache-control": "no-store"}
_PAGE_POLICY = ("default-src 'self'; img-src 'self' blob: data:; media-src 'self' blob:; "
                "style-src 'self' 'unsafe-inline'; script-src 'self'; connect-src 'self'; "
                "frame-ancestors 'none'; base-uri 'none'; form-action 'none'")


def static_ready(static_dir: Path = STATIC_DIR) -> bool:
    """Whether the page has been built (``static/index.html`` exists)."""
    return (static_dir / "index.html").is_file()


def _json(status: int, data: Any) -> Response:
    body = json.dumps(data, allow_nan=False, default=_jsonable).encode()
    return Response(body, status, media_type="application/json", headers=_NO_STORE)


def _jsonable(v: Any) -> Any:
    if hasattr(v, "tolist"):
        return v.tolist()
    raise TypeError(f"not JSON-serialisable: {type(v).__name__}")


def _error(status: int, message: str) -> Response:
    return _json(status, {"error": " ".join(message.split())})


def _endpoint(session: Session, handler: Callable[..., Any]) -> Callable[..., Any]:
    async def run(request: StarletteRequest) -> Response:
        body: Any = None
        if request.method == "POST":
            raw = await request.body()
            try:
                body = json.loads(raw) if raw.strip() else {}
            except (ValueError, UnicodeDecodeError) as exc:
                return _error(400, f"malformed JSON in the request body: {exc}")
        req = api.Request(dict(request.path_params), dict(request.query_params), body)
        try:
            out = await run_in_threadpool(handler, session, req)
        except api.NotFound as exc:
            return _error(404, str(exc))
        except ConflictError as exc:
            return _error(409, str(exc))
        except VdanimError as exc:
            return _error(400, str(exc))
        except Exception as exc:   # a bug: a message, never a traceback to the page
            msg = " ".join(str(exc).split()) or type(exc).__name__
            print(f"vdanim edit: internal error in {request.url.path}: "
                  f"{type(exc).__name__}: {msg}", file=sys.stderr)
            return _error(500, f"internal error: {type(exc).__name__}: {msg} (a bug in vdanim; "
                          "please report it)")
        if isinstance(out, api.Binary):
            return Response(pack(out.arrays, out.meta), media_type=MEDIA_TYPE,
                            headers=_NO_STORE)
        if isinstance(out, api.File):
            return FileResponse(out.path, media_type=out.media_type, headers=_NO_STORE)
        return _json(200, out)
    return run


def create_app(session: Session, token: str, port: int | None, *,
               static_dir: Path = STATIC_DIR, max_body: int = MAX_BODY_BYTES) -> Guard:
    """The editor's ASGI app for ``session``, behind the guard (``token``; ``port``: the one
    served on, checked in the Host header — None accepts any port, for tests)."""
    routes = [Route(path, _endpoint(session, h), methods=[m]) for m, path, h in api.ROUTES]

    async def page(request: StarletteRequest) -> Response:
        if not static_ready(static_dir):
            return Response(
                "<!doctype html><title>vdanim editor</title><p>The editor's page is not built. "
                "Run <code>make web-build</code> (or <code>cd web && npm ci && npm run "
                "build</code>) and reload.</p>", 503, media_type="text/html",
                headers={**_NO_STORE, "content-security-policy": _PAGE_POLICY})
        return FileResponse(static_dir / "index.html", media_type="text/html",
                            headers={**_NO_STORE, "content-security-policy": _PAGE_POLICY})

    async def asset(request: StarletteRequest) -> Response:
        rel = request.path_params["path"]
        base = (static_dir / "assets").resolve()
        path = (base / rel).resolve()
        if not path.is_relative_to(base) or not path.is_file():
            return _error(404, f"no such file: /assets/{rel}")
        return FileResponse(path)

    async def not_found(request: StarletteRequest, exc: Exception) -> Response:
        return _error(404, f"no such endpoint: {request.method} {request.url.path}")

    async def not_allowed(request: StarletteRequest, exc: Exception) -> Response:
        return _error(405, f"{request.method} is not allowed on {request.url.path}")

    app = Starlette(routes=[Route("/", page, methods=["GET"]),
                            Route("/assets/{path:path}", asset, methods=["GET"]), *routes],
                    exception_handlers={404: not_found, 405: not_allowed})
    return Guard(app, token, port, max_body=max_body)


def _bind(port: int) -> socket.socket:
    """A listening socket on 127.0.0.1:``port`` (0: a free port)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", port))
    sock.listen(64)
    return sock


def serve(folder: str | Path, port: int | None = None, *, open_browser: bool = True,
          token: str | None = None, say: Callable[[str], None] = print) -> None:
    """Serve the editor for the project in ``folder`` until Ctrl-C: on 127.0.0.1 only, at
    ``port`` (None: :data:`DEFAULT_PORT`, or a free one when it is taken; an explicit port
    that is taken is an error), printing the URL with its token and opening it in a browser
    unless ``open_browser`` is False or there is none."""
    session = Session(folder)
    say(f"vdanim edit: loading {session.project.root} (character and lattice) …")
    session.project.rig()
    if port is None:
        try:
            sock = _bind(DEFAULT_PORT)
        except OSError:
            sock = _bind(0)
    else:
        try:
            sock = _bind(port)
        except OSError as exc:
            raise VdanimError(f"cannot listen on 127.0.0.1:{port} ({exc.strerror or exc}); "
                              "pick another --port, or leave it out for a free one") from None
    real_port = sock.getsockname()[1]
    token = token or new_token()
    app = create_app(session, token, real_port)
    url = f"http://127.0.0.1:{real_port}/?token={token}"
    if not static_ready():
        say("vdanim edit: the page is not built yet (make web-build); the API works")
    say(f"vdanim edit: serving {session.project.name!r} at {url}")
    say("  (only this machine can reach it; the token in the URL is its key; Ctrl-C stops)")
    if open_browser:
        try:
            opened = webbrowser.get().open(url)
        except webbrowser.Error:
            opened = False
        if not opened:
            say("  no browser found here: open the URL above in one")
    config = uvicorn.Config(app, log_level="warning", access_log=False, lifespan="off",
                            timeout_graceful_shutdown=2)
    uvicorn.Server(config).run(sockets=[sock])
