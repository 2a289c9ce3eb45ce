"""Local-server safety for the editor, as Jupyter does it: neither another user of the machine
nor a web page open in the same browser can drive it.

- It binds 127.0.0.1 only (:mod:`vdanim.editor.app`).
- A random token (:func:`new_token`, 256 bits) is printed in the URL; the first load
  (``/?token=…``) trades it for an ``HttpOnly; SameSite=Strict`` cookie and redirects to the
  bare URL, and every later request needs that cookie (or the ``X-Vdanim-Token`` header, for
  scripts). Compared in constant time.
- The ``Host`` header must be ``127.0.0.1:PORT`` or ``localhost:PORT``: a DNS-rebinding page
  (``evil.example`` resolving to 127.0.0.1) sends its own host name and is refused.
- A request that changes something (POST) must say ``Content-Type: application/json``: an
  HTML form on another site can only send form encodings, and anything else would need a CORS
  pre-flight, which this server never answers with ``Access-Control-*`` headers.
- Request bodies are limited (:data:`MAX_BODY_BYTES`, checked on ``Content-Length`` and
  while reading), so a huge body is refused before it is read, with 413.

Every refusal is a JSON ``{"error": message}`` with a 4xx status and changes nothing.
"""

from __future__ import annotations

import json
import secrets
from collections.abc import Awaitable, Callable, Iterable
from http.cookies import CookieError, SimpleCookie
from typing import Any
from urllib.parse import parse_qs

__all__ = ["COOKIE", "HEADER", "MAX_BODY_BYTES", "new_token", "Guard"]

#: the cookie that carries the token after the first load
COOKIE = "vdanim_editor_token"
#: the header a script may send the token in instead
HEADER = "x-vdanim-token"
#: the largest request body accepted (a marks file import is the largest legitimate one)
MAX_BODY_BYTES = 16 << 20

Scope = dict[str, Any]
Receive = Callable[[], Awaitable[dict[str, Any]]]
Send = Callable[[dict[str, Any]], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]


def new_token() -> str:
    """A fresh random token (URL-safe text, 32 random bytes)."""
    return secrets.token_urlsafe(32)


class _BodyTooLarge(Exception):
    pass


async def _json_reply(send: Send, status: int, message: str,
                      headers: Iterable[tuple[bytes, bytes]] = ()) -> None:
    body = json.dumps({"error": message}).encode()
    await send({"type": "http.response.start", "status": status, "headers": [
        (b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
        (b"cache-control", b"no-store"), (b"x-content-type-options", b"nosniff"),
        *headers]})
    await send({"type": "http.response.body", "body": body})


class Guard:
    """ASGI middleware in front of the editor's app: the Host check, the token, the JSON
    content type of POSTs and the body limit (see the module docstring).

    token: the server's token. port: the port it serves on (None: any port of 127.0.0.1 and
    localhost, for tests that do not know it). max_body: bytes.
    """

    def __init__(self, app: ASGIApp, token: str, port: int | None, *,
                 max_body: int = MAX_BODY_BYTES) -> None:
        if not isinstance(token, str) or len(token) < 16:
            raise ValueError("the editor's token must be a string of ≥ 16 characters")
        self.app = app
        self.token = token
        self.port = port
        self.max_body = int(max_body)

    def host_ok(self, host: str) -> bool:
        """Whether a ``Host`` header names this server (127.0.0.1 or localhost, its port)."""
        name, sep, port = host.strip().lower().rpartition(":")
        if not sep:
            return False
        if name not in ("127.0.0.1", "localhost"):
            return False
        return self.port is None or port == str(self.port)

    def _token_ok(self, given: str | None) -> bool:
        return isinstance(given, str) and secrets.compare_digest(given.encode(),
                                                                self.token.encode())

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "lifespan":
            await self.app(scope, receive, send)
            return
        if scope["type"] != "http":   # the editor has no websockets
            if scope["type"] == "websocket":
                await send({"type": "websocket.close", "code": 1008})
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1")
                   for k, v in scope.get("headers", [])}
        if not self.host_ok(headers.get("host", "")):
            await _json_reply(send, 403, f"refused: the Host header {headers.get('host', '')!r}"
                              " is not this editor's (open it at 127.0.0.1 or localhost)")
            return
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        cookie = SimpleCookie()
        try:
            cookie.load(headers.get("cookie", ""))
        except CookieError:   # a malformed Cookie header carries no token
            cookie = SimpleCookie()
        from_cookie = cookie[COOKIE].value if COOKIE in cookie else None
        method = scope.get("method", "GET")
        path = scope.get("path", "/")
        given_query = (query.get("token") or [None])[0]
        if method == "GET" and path == "/" and given_query is not None:
            if not self._token_ok(given_query):
                await _json_reply(send, 403, "refused: wrong token; use the URL `vdanim edit` "
                                  "printed")
                return
            # trade the token for a cookie and drop it from the address bar
            await send({"type": "http.response.start", "status": 303, "headers": [
                (b"location", b"/"), (b"cache-control", b"no-store"),
                (b"content-length", b"0"),
                (b"set-cookie", f"{COOKIE}={self.token}; HttpOnly; SameSite=Strict; Path=/"
                 .encode())]})
            await send({"type": "http.response.body", "body": b""})
            return
        if not (self._token_ok(from_cookie) or self._token_ok(headers.get(HEADER))):
            await _json_reply(send, 401, "refused: no valid token; open the URL `vdanim edit` "
                              "printed (it carries the token)")
            return
        if method not in ("GET", "HEAD", "POST"):
            await _json_reply(send, 405, f"method {method} is not used by the editor")
            return
        if method == "POST":
            ctype = headers.get("content-type", "").split(";")[0].strip().lower()
            if ctype != "application/json":
                await _json_reply(send, 415, "refused: a request that changes the project must "
                                  f"be Content-Type: application/json, got {ctype or 'none'!r}")
                return
        length = headers.get("content-length")
        if length is not None:
            try:
                n = int(length)
            except ValueError:
                await _json_reply(send, 400, f"bad Content-Length {length!r}")
                return
            if n > self.max_body:
                await _json_reply(send, 413, f"refused: the request body ({n} bytes) is larger "
                                  f"than the editor accepts ({self.max_body} bytes)")
                return
        seen = 0
        limit = self.max_body
        started = False

        async def limited_receive() -> dict[str, Any]:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    raise _BodyTooLarge
            return message

        async def tracked_send(message: dict[str, Any]) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                message = dict(message)
                message["headers"] = [*message.get("headers", []),
                                      (b"x-content-type-options", b"nosniff"),
                                      (b"referrer-policy", b"no-referrer")]
            await send(message)

        try:
            await self.app(scope, limited_receive, tracked_send)
        except _BodyTooLarge:
            if not started:
                await _json_reply(send, 413, f"refused: the request body is larger than the "
                                  f"editor accepts ({limit} bytes)")
