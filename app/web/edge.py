"""Guards at the edge, before any route runs.

``EdgeGuard`` (ASGI middleware):
* the Host allow-list (``serve`` on loopback: only loopback's names, so a page on a DNS-rebound
  name reaches nothing);
* the Origin allow-list, on every WebSocket handshake (refused with HTTP 403) and every request
  that is not GET/HEAD/OPTIONS (403). Default: the server's own origin, i.e. an Origin whose
  host:port is the request's Host. A request without Origin comes from no browser page (a
  script, curl) and carries no one else's cookie, so it passes;
* request bodies capped (1 MB by default): a Content-Length over the cap is answered 413
  before anything is read, and a chunked body is cut off at the cap;
* security headers on every response: a CSP without inline script (and ``frame-ancestors
  'none'``), X-Frame-Options, nosniff, Referrer-Policy (a play code is in the page's path).

``GuardedH11Protocol`` (uvicorn's HTTP protocol, per connection):
* a connection that has not sent a whole request head within ``HEAD_TIMEOUT_S`` is closed (uvicorn
  itself times out only idle keep-alive connections, not ones that never speak);
* past ``max_connections`` open connections a new one gets one 503 line and is closed, so the
  process never runs out of file descriptors (and never logs a storm of "Too many open files").
"""

from __future__ import annotations

import asyncio
import logging
import resource
from typing import Any, Awaitable, Callable
from urllib.parse import urlsplit

import warnings

from starlette.exceptions import HTTPException
from uvicorn.protocols.http.h11_impl import H11Protocol

# uvicorn 0.56 (pinned) warns, on import, that its websockets protocol will give way to a sans-io
# one; GuardedWebSocketProtocol subclasses it for the short close handshake: our notice, not users'
warnings.filterwarnings("ignore", message="The `websockets` implementation is deprecated")
from uvicorn.protocols.websockets.websockets_impl import WebSocketProtocol  # noqa: E402

Scope = dict[str, Any]
Message = dict[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]

MAX_BODY_BYTES = 1_000_000
HEAD_TIMEOUT_S = 10.0
CLOSE_TIMEOUT_S = 0.25
FD_RESERVE = 160  # descriptors kept for the database, the workers' pipes, the viser console, files
SAFE_METHODS = ("GET", "HEAD", "OPTIONS")
CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
    "connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'self'; object-src 'none'"
)
SECURITY_HEADERS = [
    (b"content-security-policy", CSP.encode()),
    (b"x-frame-options", b"DENY"),
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
]


# the names a server on loopback answers to (its Host allow-list: a DNS-rebound name is refused)
LOOPBACK = ("127.0.0.1", "localhost", "::1", "[::1]")


def host_allowed(host: str | None, allowed: set[str]) -> bool:
    """Whether a request's Host header (with or without its port; None: none sent) names one of
    ``allowed`` (lower-case names)."""
    host = (host or "").strip().lower()
    name = host.rsplit(":", 1)[0] if not host.endswith("]") else host
    return name in allowed or host in allowed


def origin_allowed(origin: str | None, host: str | None, allowed: tuple[str, ...] = ()) -> bool:
    """Whether a request with this Origin (None: none sent) to this Host may act."""
    if origin is None:
        return True
    origin = origin.strip().rstrip("/")
    if origin.lower() in (a.lower().rstrip("/") for a in allowed):
        return True
    if origin == "null" or not host:
        return False
    netloc = urlsplit(origin).netloc.lower()
    return bool(netloc) and netloc == host.strip().lower()


def _header(scope: Scope, name: bytes) -> str | None:
    for key, value in scope.get("headers", ()):
        if key == name:
            return value.decode("latin-1")
    return None


class EdgeGuard:
    """See the module's docstring."""

    def __init__(self, app: Callable, *, allowed_origins: tuple[str, ...] = (), max_body_bytes: int = MAX_BODY_BYTES, allowed_hosts: tuple[str, ...] | None = None) -> None:
        self.app = app
        self.allowed_origins = tuple(allowed_origins)
        self.max_body_bytes = max_body_bytes
        self.allowed_hosts = None if allowed_hosts is None else {h.lower() for h in allowed_hosts if h}

    def _host_allowed(self, scope: Scope) -> bool:
        return self.allowed_hosts is None or host_allowed(_header(scope, b"host"), self.allowed_hosts)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = scope["type"]
        if kind in ("http", "websocket") and not self._host_allowed(scope):
            if kind == "websocket":
                await send({"type": "websocket.close", "code": 1008, "reason": "unknown host"})
            else:
                await _plain(send, 400, "unknown Host: this server answers only to its own names")
            return
        if kind == "websocket":
            if not origin_allowed(_header(scope, b"origin"), _header(scope, b"host"), self.allowed_origins):
                await send({"type": "websocket.close", "code": 1008, "reason": "origin not allowed"})  # -> HTTP 403
                return
            await self.app(scope, receive, send)
            return
        if kind != "http":
            await self.app(scope, receive, send)
            return

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                names = {key.lower() for key, _ in message.get("headers", ())}
                message = {**message, "headers": [*message.get("headers", ()), *(h for h in SECURITY_HEADERS if h[0] not in names)]}
            await send(message)

        if scope["method"] not in SAFE_METHODS and not origin_allowed(_header(scope, b"origin"), _header(scope, b"host"), self.allowed_origins):
            await _plain(send_with_headers, 403, "origin not allowed: this server takes requests only from its own pages")
            return
        length = _header(scope, b"content-length")
        if length is not None:
            try:
                too_big = int(length) > self.max_body_bytes
            except ValueError:
                await _plain(send_with_headers, 400, "Content-Length is not a number")
                return
            if too_big:
                await _plain(send_with_headers, 413, f"request body too large ({length} bytes; the limit is {self.max_body_bytes})")
                return
        started = False

        async def send_tracked(message: Message) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send_with_headers(message)

        try:
            await self.app(scope, self._capped(receive), send_tracked)
        except BodyTooLarge as error:  # a chunked body past the cap: cut off where it crossed it
            if not started:
                await _plain(send_with_headers, 413, error.detail)

    def _capped(self, receive: Receive) -> Receive:
        seen = 0
        limit = self.max_body_bytes

        async def capped() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    raise BodyTooLarge(limit)
            return message

        return capped


class BodyTooLarge(HTTPException):
    """Raised from the capped ``receive``: an HTTPException, so FastAPI's body parsing passes
    it on as the 413 it is (it turns other errors while reading a body into a 400)."""

    def __init__(self, limit: int) -> None:
        super().__init__(413, f"request body too large (the limit is {limit} bytes)")


def error_body(message: str, **extra: Any) -> dict[str, Any]:
    """The one shape of an error reply: ``error``, a readable sentence (``detail`` carries the
    same, as FastAPI's own errors do), and what else the reply says (``field``, ``store``)."""
    return {"detail": message, "error": message, **extra}


async def _plain(send: Send, status: int, text: str) -> None:
    import json

    body = json.dumps(error_body(text)).encode()
    await send({"type": "http.response.start", "status": status, "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()), (b"connection", b"close")]})
    await send({"type": "http.response.body", "body": body})


# ---------------------------------------------------------------------------------- connections
def raise_fd_limit() -> int:
    """Raise this process's soft limit of open files to its hard limit; returns the new soft limit."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    target = hard if hard != resource.RLIM_INFINITY else max(soft, 65536)
    if target > soft:
        try:
            resource.setrlimit(resource.RLIMIT_NOFILE, (target, hard))
            soft = target
        except (ValueError, OSError):
            pass
    return soft


def connection_cap() -> int:
    soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
    return max(16, soft - FD_RESERVE)


class GuardedH11Protocol(H11Protocol):
    """uvicorn's h11 protocol with a deadline for the first request head and a connection cap."""

    max_connections: int | None = None  # set by ``guarded_protocol``
    refused = 0

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        cap = self.max_connections
        if cap is not None and len(self.connections) > cap:
            type(self).refused += 1
            transport.write(b"HTTP/1.1 503 Service Unavailable\r\ncontent-type: text/plain\r\ncontent-length: 37\r\nconnection: close\r\n\r\ntoo many connections; try again later")
            transport.close()
            return
        self._head_timer = self.loop.call_later(HEAD_TIMEOUT_S, self._head_timeout)

    def _head_timeout(self) -> None:
        # no request head came (a connection upgraded to a WebSocket belongs to another protocol now)
        if self.cycle is None and self.transport.get_protocol() is self and not self.transport.is_closing():
            self.transport.close()

    def handle_websocket_upgrade(self, event) -> None:  # type: ignore[no-untyped-def]
        timer = getattr(self, "_head_timer", None)
        if timer is not None:
            timer.cancel()
        super().handle_websocket_upgrade(event)

    def connection_lost(self, exc: Exception | None) -> None:
        timer = getattr(self, "_head_timer", None)
        if timer is not None:
            timer.cancel()
        super().connection_lost(exc)


def guarded_protocol(max_connections: int | None) -> type[GuardedH11Protocol]:
    """A protocol class for uvicorn's ``http=`` with this connection cap."""
    return type("BindbotH11Protocol", (GuardedH11Protocol,), {"max_connections": max_connections})


class GuardedWebSocketProtocol(WebSocketProtocol):
    """uvicorn's websockets protocol, waiting at most CLOSE_TIMEOUT_S for a client to answer the
    server's close (websockets waits 10 s): a client that does not read (a flooder we closed)
    is cut off at once instead of being read, and discarded, for ten more seconds."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.close_timeout = CLOSE_TIMEOUT_S


class OncePerSecond(logging.Filter):
    """Lets through at most one record a second per message: a fault that repeats (a full file
    table, a dropped client) is said, not shouted."""

    def __init__(self) -> None:
        super().__init__()
        self._last: dict[str, float] = {}

    def filter(self, record: logging.LogRecord) -> bool:
        import time

        key = f"{record.name}:{record.msg}"[:200]
        now = time.monotonic()
        if now - self._last.get(key, -10.0) < 1.0:
            return False
        self._last[key] = now
        if len(self._last) > 1000:
            self._last.clear()
        return True
