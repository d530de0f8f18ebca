"""Locking down a running ``viser.ViserServer`` (viser 1.1.1, websockets 16) that serves the
therapist console. Nothing in viser's files changes: ``lock_down`` hooks the one server object
it is given (instance attributes, and the websockets ``Server`` viser made inside it).

    server = viser.ViserServer(host="127.0.0.1", port=8080, verbose=False)
    guard = lock_down(server, allowed_origins=same_origin())   # right after construction

What ``lock_down`` makes hold, and the viser internals it hooks (line numbers: viser 1.1.1's
``viser/_viser.py`` and ``viser/infra/_infra.py``, websockets 16.1's ``asyncio/server.py``):

1. **No share URL, whatever a client sends.** viser answers a client's ``ShareUrlRequest`` (and
   ``ShareUrlDisconnect``) with server-level handlers registered in ``ViserServer.__init__``
   (``_viser.py:1337-1348``) that call ``self.request_share_url`` on its thread pool; that
   makes a ``ViserTunnel`` to share.viser.studio (``_viser.py:1545``), which starts an
   ``mp.Manager`` process and an ``mp.Process`` (or a thread) running ``_connect_job``
   (``_tunnel.py:52, 109-137``) that opens the outbound TLS connection. Three layers stop it:
   those two handlers are taken out of ``server._websock_server._incoming_handlers``; the
   dispatcher ``WebsockServer._handle_incoming_message`` (``_infra.py:314``, looked up per
   message by ``ws_handler``'s ``handle_incoming``, ``_infra.py:609-615``) is wrapped on the
   instance to drop both message types before any handler, and so is each client
   connection's own dispatcher (``WebsockClientConnection``, the same method); and
   ``server.request_share_url`` / ``server.disconnect_share_url`` become instance no-ops
   (``request_share_url`` returns None). A tunnel that already exists (``share=True`` at
   construction, ``_viser.py:1386-1388``) is closed. The client's share button is hidden too
   (a ``ThemeConfigurationMessage`` with ``show_share_button=False``: the app's own theme, if it
   set one, with only that flag changed; ``hide_share_button=False`` leaves the theme alone).
   Only the deprecated ``share=True`` constructor argument runs before ``lock_down`` can: don't
   pass it.

2. **Messages over ``max_message_bytes`` are refused.** viser's ``serve(..., max_size=50 MiB)``
   (``_infra.py:839-845``) lives inside a coroutine of its server thread, already running when
   ``ViserServer()`` returns. ``lock_down`` finds the websockets ``Server`` that call made (the
   ``serve_future`` local of that suspended ``start_server`` coroutine, ``_infra.py:861``; a
   ``gc`` scan as the fallback) and replaces its ``process_request`` (viser's
   ``viser_http_server``, ``_infra.py:848-850``; read afresh for every connection at
   ``websockets/asyncio/server.py:357``) by a wrapper that sets the new connection's
   ``protocol.max_message_size`` (and ``max_fragment_size``) before any frame is read. A bigger
   message or frame is refused by websockets' parser as soon as its header says so: the
   connection is closed with 1009 (message too big); the server serves on.

3. **Foreign origins are refused on the WebSocket handshake.** The same wrapper calls
   ``allowed_origins(origin, host)`` with the handshake's ``Origin`` and ``Host`` headers
   (``None`` where a header is missing: a non-browser client sends no ``Origin``, and the
   callback decides); False (or an exception in it, or a repeated ``Origin``/``Host`` header)
   answers the handshake with HTTP 403. Plain HTTP requests (viser's static client page) pass
   on to viser unchanged. ``same_origin()`` is a ready callback.

4. **Closing one client, and its address.** ``Guard.disconnect(client_id)`` closes that client's
   websocket from the server side (the ``ServerConnection`` in
   ``WebsockServer._live_connections``, ``_infra.py:446, 607``; the close runs on viser's event
   loop, the transport is aborted if the client does not finish the closing handshake within
   ``close_grace_s``), and from the moment it is called the server drops whatever that client
   still sends. ``Guard.address_of(client_id)`` is the remote IP of its websocket (recorded by
   an infra-level ``on_client_connect`` callback, ``_infra.py:518``, so it is still known in the
   app's disconnect callbacks; behind a reverse proxy it is the proxy's address).
   ``TokenAttempts`` is the pure, thread-safe wrong-token counter to use with them.

   Connections that were open (or half-open) when ``lock_down`` ran never passed these checks,
   so they are closed (``close_existing=False`` only applies the new size limit to them).

5. **What a not-yet-unlocked client receives.** On connect viser replays its *broadcast*
   buffer (everything sent through ``server.scene``, ``server.gui``, ``server.initial_camera``
   and ``server.gui.configure_theme``, i.e. the global state) and then a ``ReplayDoneMessage``;
   later broadcasts reach every connected client, unlocked or not. On a bare viser 1.1.1 server
   that replay is (checked by ``tests/test_viser_guard.py``): ``FrameMessage`` for
   ``/WorldAxes`` and ``SetSceneNodeVisibilityMessage`` hiding it, an empty
   ``BackgroundImageMessage``, ``SetOrientationMessage`` for the root (``set_up_direction
   ("+z")``), the control panel's four placement messages (``GuiSetPanelPosition/Width/Height/
   CollapsedMessage``), ``SetGuiPanelLabelMessage(label=None)``, and, from ``lock_down``, the
   ``ThemeConfigurationMessage`` hiding the share button. None of it is the app's data.
   After that a client gets only what is sent to it alone (``client.gui``, ``client.scene``,
   ``client.camera``: viser's per-client buffer). viser itself sends nothing about other
   clients. The app (``app/web/viser_console.py``) adds, globally, only the initial camera
   (``SetCameraUpDirection/Fov/LookAt/PositionMessage`` through ``server.initial_camera``),
   set once to the default arena's framing; a view aims its own client's camera at its
   session's arena (``ConsoleView._fit_camera``), so a locked client, or another therapist's,
   learns nothing of it. Its token box, button and messages are ``client.gui``
   (sent once the client's first ``ViewerCameraMessage`` makes viser call the app's
   ``on_client_connect``), with ``client.camera`` aiming: that client's only. Anything added
   later to ``server.scene``/``server.gui`` would go to locked clients too.

6. **Names, numbers and deadlines.** Every request (the page and the handshake) whose ``Host``
   names no host of ``allowed_hosts`` gets HTTP 400 (a page on a DNS-rebound name reaches
   nothing); the page's responses forbid framing (``X-Frame-Options: DENY``, CSP
   ``frame-ancestors 'none'``). A TCP connection accepted past ``max_connections`` open ones, or
   past ``max_per_address`` from its address, is closed at once, before it sends anything
   (``Server.start_connection_handler``, called from ``ServerConnection.connection_made``,
   ``websockets/asyncio/server.py:225``): the console cannot use up the process's file
   descriptors, whether its connections handshake or not. A connection the app has not
   ``admit``-ted within ``admit_within_s`` of its handshake (no right token) is closed (1008).

7. **Malformed messages close the client.** A GUI update whose value is not of its element's
   kind (a bool or a string for a slider's number: viser would cast it with ``type(old)(new)``),
   and any message a handler raises on (an unknown prop, a wrong type), closes that client with
   1003 (one log line a second at most), where viser would log a traceback per message.

Not covered: a client can still send any other well-formed message type (camera, GUI updates
for *its own* or global GUI elements, 512 KiB upload chunks to upload buttons that exist) --
each under ``max_message_bytes``; a bare TCP connection that sends no request is closed by
websockets' own 10 s opening timeout.
"""

from __future__ import annotations

import asyncio
import collections
import dataclasses
import gc
import http
import inspect
import logging
import math
import threading
import time
from typing import Any, Callable, Literal
from urllib.parse import urlsplit

import viser
import websockets.asyncio.server
from viser import _messages
from websockets.http11 import Request, Response
from websockets.protocol import State

from app.web.edge import host_allowed

__all__ = ["Guard", "TokenAttempts", "Verdict", "lock_down", "same_origin"]

log = logging.getLogger(__name__)

OriginCheck = Callable[[str | None, str | None], bool]

SHARE_MESSAGES: tuple[type, ...] = (_messages.ShareUrlRequest, _messages.ShareUrlDisconnect)
"""Client->server message types that would start (or stop) viser's share-URL tunnel."""

POLICY_VIOLATION = 1008  # the close code disconnect() sends by default
UNSUPPORTED_DATA = 1003  # a malformed message
_FULL_BODY = b"too many console connections\n"
FULL_RESPONSE = b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: %d\r\nConnection: close\r\n\r\n%s" % (len(_FULL_BODY), _FULL_BODY)


# --------------------------------------------------------------------------- origin helper
_DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}


def same_origin(*extra_origins: str, allow_missing: bool = True) -> OriginCheck:
    """An ``allowed_origins`` callback: True when the ``Origin`` names the same host and port as
    the ``Host`` header (scheme http/https; a Host without a port matches the scheme's default
    port), or is one of ``extra_origins`` (exact ``scheme://host[:port]`` strings, compared
    without case); a missing Origin (a non-browser client) is ``allow_missing``. A missing Host
    refuses every Origin but the extra ones."""
    extras = {o.strip().rstrip("/").lower() for o in extra_origins}

    def check(origin: str | None, host: str | None) -> bool:
        if origin is None:
            return allow_missing
        if origin.strip().rstrip("/").lower() in extras:
            return True
        if host is None:
            return False
        try:
            o = urlsplit(origin.strip())
            h = urlsplit("//" + host.strip())
            o_port, h_port = o.port, h.port
        except ValueError:
            return False
        scheme = (o.scheme or "").lower()
        if scheme not in ("http", "https") or not o.hostname or not h.hostname:
            return False
        default = _DEFAULT_PORTS[scheme]
        return o.hostname.lower() == h.hostname.lower() and (o_port or default) == (h_port or default)

    return check


# --------------------------------------------------------------------------- the guard
class Guard:
    """What ``lock_down`` returns: the hooks' state and the per-client controls. Thread-safe."""

    def __init__(
        self,
        server: viser.ViserServer,
        *,
        max_message_bytes: int,
        allowed_origins: OriginCheck,
        close_grace_s: float,
        allowed_hosts: tuple[str, ...] | None = None,
        max_connections: int | None = None,
        max_per_address: int | None = None,
        admit_within_s: float | None = None,
    ) -> None:
        self.server = server
        self.max_message_bytes = max_message_bytes
        self.allowed_origins = allowed_origins
        self.close_grace_s = close_grace_s
        self.allowed_hosts = None if allowed_hosts is None else {h.lower() for h in allowed_hosts if h}
        self.max_connections = max_connections
        self.max_per_address = max_per_address
        self.admit_within_s = admit_within_s
        self._ws_server: Any = None  # websockets' Server (set by lock_down)
        self._admitted: set[int] = set()
        self._deadlines: dict[int, asyncio.Task] = {}  # on viser's loop only
        self._warned_at: dict[str, float] = {}  # a warning's kind -> when it was last logged
        self._websock = server._websock_server
        self._loop: asyncio.AbstractEventLoop = self._websock._background_event_loop  # type: ignore
        self._lock = threading.Lock()
        self._addresses: dict[int, str | None] = {}
        self._closing: set[int] = set()
        self.refused_handshakes = 0
        """Handshakes answered 403 (origin refused)."""
        self.dropped_share_messages = 0
        """ShareUrlRequest / ShareUrlDisconnect messages dropped."""
        self.closed_at_lock_down = 0
        """Connections that were open when lock_down ran and were closed by it."""
        self.refused_hosts = 0
        """Requests answered 400 (a Host not allowed)."""
        self.refused_full = 0
        """Connections closed as they were accepted (too many open)."""
        self.closed_malformed = 0
        """Clients closed for a malformed message."""

    # ---------------------------------------------------------------- per client
    def address_of(self, client_id: int) -> str | None:
        """The remote IP of this client's websocket (known from its connect until the end of its
        disconnect callbacks), or None for an unknown client."""
        with self._lock:
            if client_id in self._addresses:
                return self._addresses[client_id]
        connection = self._websock._live_connections.get(client_id)
        return _peer_ip(connection) if connection is not None else None

    def disconnect(
        self, client_id: int, *, code: int = POLICY_VIOLATION, reason: str = "", delay_s: float = 0.0
    ) -> bool:
        """Close this client's websocket from the server side, after ``delay_s`` seconds (on
        viser's event loop: nothing waits here, no thread is held). Whatever the client sends
        from now on is dropped. False if no such client is connected. Callable from any thread,
        viser's callbacks included."""
        connection = self._websock._live_connections.get(client_id)
        if connection is None:
            return False
        with self._lock:
            self._closing.add(client_id)
        try:
            asyncio.run_coroutine_threadsafe(self._close(connection, code, reason, delay_s), self._loop)
        except RuntimeError:  # the server's loop is closed: the connection is gone anyway
            return False
        return True

    def is_closing(self, client_id: int) -> bool:
        with self._lock:
            return client_id in self._closing

    def admit(self, client_id: int) -> None:
        """This client may stay past ``admit_within_s`` (it gave the right token)."""
        with self._lock:
            self._admitted.add(client_id)

    def is_connected(self, client_id: int) -> bool:
        return client_id in self._websock._live_connections and not self.is_closing(client_id)

    async def _close(self, connection: Any, code: int, reason: str, delay_s: float) -> None:
        if delay_s > 0:
            await asyncio.sleep(delay_s)
        try:
            await asyncio.wait_for(connection.close(code, reason), timeout=self.close_grace_s)
        except Exception:  # a timeout, or the connection already broken
            pass
        finally:
            if connection.state is not State.CLOSED:
                connection.transport.abort()

    # ---------------------------------------------------------------- hooks
    def _process_request(self, original: Callable | None) -> Callable:
        def process_request(connection: Any, request: Request) -> Any:
            # the size limit for every connection, before any frame is parsed
            protocol = connection.protocol
            protocol.max_message_size = self.max_message_bytes
            if protocol.max_fragment_size is None or protocol.max_fragment_size > self.max_message_bytes:
                protocol.max_fragment_size = self.max_message_bytes
            refused = self._check_host(connection, request)
            if refused is None and _wants_websocket(request):
                refused = self._check_origin(connection, request)
            if refused is not None:
                return refused
            response = original(connection, request) if original is not None else None
            if isinstance(response, Response):  # the page: never inside another site's frame
                response.headers["X-Frame-Options"] = "DENY"
                response.headers["Content-Security-Policy"] = "frame-ancestors 'none'"
            return response

        process_request.__wrapped__ = original  # type: ignore[attr-defined]
        return process_request

    def _check_host(self, connection: Any, request: Request) -> Response | None:
        if self.allowed_hosts is None:
            return None
        hosts = request.headers.get_all("Host")
        if len(hosts) == 1 and host_allowed(hosts[0], self.allowed_hosts):
            return None
        with self._lock:
            self.refused_hosts += 1
        return connection.respond(http.HTTPStatus.BAD_REQUEST, "unknown Host: this server answers only to its own names\n")

    def _start_connection(self, original: Callable) -> Callable:
        """Every accepted TCP connection, before it has sent anything: past max_connections
        open ones, or max_per_address from its address (this one included), it is closed at once
        (a connection that never sends a request would otherwise hold its descriptor for
        websockets' 10 s opening timeout, and be opened again)."""

        def start_connection_handler(connection: Any) -> None:
            original(connection)
            open_now = list(self._ws_server.handlers)
            peer = _peer_ip(connection)
            full = self.max_connections is not None and len(open_now) > self.max_connections
            if not full and self.max_per_address is not None and peer is not None:
                full = sum(_peer_ip(other) == peer for other in open_now) > self.max_per_address
            if full:
                with self._lock:
                    self.refused_full += 1
                self._warn("full", "viser connection refused: too many connections (from %s)", peer)
                # one line that says why (a browser's console shows it), then closed: its handler
                # sees the connection lost and ends
                connection.transport.write(FULL_RESPONSE)
                connection.transport.close()

        start_connection_handler.__wrapped__ = original  # type: ignore[attr-defined]
        return start_connection_handler

    def _check_origin(self, connection: Any, request: Request) -> Response | None:
        origins = request.headers.get_all("Origin")
        hosts = request.headers.get_all("Host")
        ok = False
        if len(origins) <= 1 and len(hosts) <= 1:
            try:
                ok = bool(self.allowed_origins(origins[0] if origins else None, hosts[0] if hosts else None))
            except Exception:
                log.exception("allowed_origins raised: handshake refused")
                ok = False
        if ok:
            return None
        with self._lock:
            self.refused_handshakes += 1
        peer = _peer_ip(connection)
        log.warning("viser handshake refused: Origin %r, Host %r, from %s", origins, hosts, peer)
        return connection.respond(http.HTTPStatus.FORBIDDEN, "Forbidden: origin not allowed.\n")

    def _filter_dispatch(self, original: Callable, *, count: bool, handlers: dict) -> Callable:
        # viser hands each message to the server's dispatcher and to the client connection's:
        # both are filtered, only the server's counts
        async def dispatch(client_id: Any, message: Any) -> None:
            if isinstance(message, SHARE_MESSAGES):
                if count:
                    with self._lock:
                        self.dropped_share_messages += 1
                return
            with self._lock:
                closing = client_id in self._closing
            if closing:
                return
            if isinstance(message, _messages.GuiUpdateMessage) and not _value_fits(handlers, message):
                self._malformed(client_id, "a value of the wrong kind")
                return
            try:
                await original(client_id, message)
            except Exception as error:  # viser's handlers assert and cast: a bad message raises
                self._malformed(client_id, f"{type(error).__name__} in {type(message).__name__}")

        dispatch.__wrapped__ = original  # type: ignore[attr-defined]
        return dispatch

    def _malformed(self, client_id: Any, what: str) -> None:
        with self._lock:
            self.closed_malformed += 1
        self._warn("malformed", "viser client %s closed: a malformed message (%s)", client_id, what)
        self.disconnect(client_id, code=UNSUPPORTED_DATA, reason="malformed message")

    def _warn(self, kind: str, message: str, *args: Any) -> None:
        """A warning of this kind at most once a second (a flood must not flood the log)."""
        now = time.monotonic()
        with self._lock:
            if now - self._warned_at.get(kind, -math.inf) < 1.0:
                return
            self._warned_at[kind] = now
        log.warning(message, *args)

    async def _on_infra_connect(self, conn: Any) -> None:
        connection = self._websock._live_connections.get(conn.client_id)
        with self._lock:
            self._addresses[conn.client_id] = _peer_ip(connection) if connection is not None else None
        conn._handle_incoming_message = self._filter_dispatch(conn._handle_incoming_message, count=False, handlers=conn._incoming_handlers)
        if self.admit_within_s is not None:
            self._deadlines[conn.client_id] = asyncio.get_running_loop().create_task(self._admission_deadline(conn.client_id))

    async def _admission_deadline(self, client_id: int) -> None:
        await asyncio.sleep(self.admit_within_s or 0.0)
        self._deadlines.pop(client_id, None)
        with self._lock:
            admitted = client_id in self._admitted
        if not admitted:
            self.disconnect(client_id, reason="no access token in time")

    async def _on_infra_disconnect(self, conn: Any) -> None:
        # registered after ViserServer's own: runs after the app's disconnect callbacks
        deadline = self._deadlines.pop(conn.client_id, None)
        if deadline is not None:
            deadline.cancel()
        with self._lock:
            self._addresses.pop(conn.client_id, None)
            self._closing.discard(conn.client_id)
            self._admitted.discard(conn.client_id)


def _value_fits(handlers: dict, message: Any) -> bool:
    """Whether a GUI update's ``value`` is of the kind its element holds (a number for a number,
    not a bool or a string; a string for a string; a bool for a bool; a list of as many for a
    tuple), looked up in the GUI APIs whose handlers take the message; True when unknown."""
    if "value" not in message.updates:
        return True
    for callback in handlers.get(_messages.GuiUpdateMessage, ()):
        handle = getattr(getattr(callback, "__self__", None), "_gui_input_handle_from_uuid", {}).get(message.uuid)
        if handle is not None:
            return _same_kind(handle._impl.value, message.updates["value"])
    return True


def _same_kind(current: Any, new: Any) -> bool:
    if isinstance(current, bool):
        return isinstance(new, bool)
    if isinstance(current, (int, float)):
        return isinstance(new, (int, float)) and not isinstance(new, bool)
    if isinstance(current, str):
        return isinstance(new, str)
    if isinstance(current, tuple):
        return isinstance(new, (list, tuple)) and len(new) == len(current) and all(_same_kind(a, b) for a, b in zip(current, new))
    return True


def _peer_ip(connection: Any) -> str | None:
    try:
        peer = connection.remote_address
    except Exception:
        return None
    if isinstance(peer, (tuple, list)) and peer:
        return str(peer[0])
    return str(peer) if peer else None


def _wants_websocket(request: Request) -> bool:
    """Whether websockets could upgrade this request (its Upgrade header names websocket, in any
    case): a superset of what ``ServerProtocol.accept`` takes."""
    return any("websocket" in value.lower() for value in request.headers.get_all("Upgrade"))


def _find_websockets_server(websock: Any, loop: asyncio.AbstractEventLoop) -> Any:
    """The ``websockets.asyncio.server.Server`` viser's ``start_server`` made for ``websock``
    (call on its loop). First the suspended coroutine's locals, then the heap."""
    server_cls = websockets.asyncio.server.Server

    def ours(candidate: Any) -> bool:
        if not isinstance(candidate, server_cls) or candidate.loop is not loop:
            return False
        handler = getattr(candidate, "handler", None)
        try:
            return inspect.getclosurevars(handler).nonlocals.get("self") is websock
        except (TypeError, ValueError):
            return False

    for task in asyncio.all_tasks(loop):
        coro: Any = task.get_coro()
        while coro is not None:
            frame = getattr(coro, "cr_frame", None) or getattr(coro, "gi_frame", None)
            if frame is not None:
                for value in list(frame.f_locals.values()):
                    if ours(value):
                        return value
            coro = getattr(coro, "cr_await", None) or getattr(coro, "gi_yieldfrom", None)
    for candidate in gc.get_objects():
        try:
            if isinstance(candidate, server_cls) and ours(candidate):
                return candidate
        except Exception:  # an odd object on the heap: not ours
            continue
    raise RuntimeError("lock_down: viser's websockets server was not found (is the server running?)")


def lock_down(
    server: viser.ViserServer,
    *,
    max_message_bytes: int = 1_000_000,
    allowed_origins: OriginCheck,
    hide_share_button: bool = True,
    close_existing: bool = True,
    close_grace_s: float = 1.0,
    timeout_s: float = 5.0,
    allowed_hosts: tuple[str, ...] | None = None,
    max_connections: int | None = None,
    max_per_address: int | None = None,
    admit_within_s: float | None = None,
) -> Guard:
    """Lock down this running ``ViserServer`` (see the module docstring for what holds and how).

    ``max_message_bytes``: the largest client message (and frame) taken; bigger closes the
    connection with 1009. Keep it above viser's 512 KiB upload chunks (and above
    ``client.get_render`` answers, if the app uses them).
    ``allowed_origins(origin, host)``: called on every WebSocket handshake with its ``Origin`` and
    ``Host`` headers (``None`` when missing); False answers HTTP 403. See ``same_origin``.
    ``hide_share_button``: also send a theme that hides the client's share button.
    ``close_existing``: close the connections open when this runs (they passed no checks).
    ``close_grace_s``: how long ``Guard.disconnect`` waits for the closing handshake before
    aborting the TCP connection. ``timeout_s``: how long to wait for viser's event loop.
    ``allowed_hosts`` (None: any), ``max_connections``, ``max_per_address`` (None: no cap) and
    ``admit_within_s`` (None: no deadline): see 6 in the module docstring.

    Call it once, right after constructing the server, from any thread but viser's event loop.
    """
    if max_message_bytes <= 0:
        raise ValueError("max_message_bytes must be positive")
    websock = server._websock_server
    loop = websock._background_event_loop
    if loop is None or loop.is_closed():
        raise RuntimeError("lock_down: the viser server is not running")
    try:
        running = asyncio.get_running_loop()
    except RuntimeError:
        running = None
    if running is loop:
        raise RuntimeError("lock_down: call it from outside viser's event loop")
    if getattr(server, "_viser_guard", None) is not None:
        raise RuntimeError("lock_down: this server is already locked down")

    guard = Guard(
        server,
        max_message_bytes=max_message_bytes,
        allowed_origins=allowed_origins,
        close_grace_s=close_grace_s,
        allowed_hosts=allowed_hosts,
        max_connections=max_connections,
        max_per_address=max_per_address,
        admit_within_s=admit_within_s,
    )

    # 1. share URL: the Python API first (any thread may call it)
    def request_share_url(verbose: bool = True) -> str | None:
        log.warning("request_share_url refused: share URLs are disabled on this server")
        return None

    def disconnect_share_url() -> None:
        return None

    server.request_share_url = request_share_url  # type: ignore[method-assign]
    server.disconnect_share_url = disconnect_share_url  # type: ignore[method-assign]

    async def install() -> None:
        # everything that the loop reads per connection / per message, swapped on the loop
        ws_server = _find_websockets_server(websock, loop)
        guard._ws_server = ws_server
        ws_server.process_request = guard._process_request(ws_server.process_request)
        if max_connections is not None or max_per_address is not None:
            ws_server.start_connection_handler = guard._start_connection(ws_server.start_connection_handler)
        for message_type in SHARE_MESSAGES:
            websock._incoming_handlers.pop(message_type, None)
        dispatch = guard._filter_dispatch(websock._handle_incoming_message, count=True, handlers=websock._incoming_handlers)
        websock._handle_incoming_message = dispatch
        websock.on_client_connect(guard._on_infra_connect)
        websock.on_client_disconnect(guard._on_infra_disconnect)
        # connections that predate the hooks: new limit; closed unless told otherwise
        for connection in list(ws_server.handlers):
            protocol = connection.protocol
            protocol.max_message_size = max_message_bytes
            if protocol.max_fragment_size is None or protocol.max_fragment_size > max_message_bytes:
                protocol.max_fragment_size = max_message_bytes
            if not close_existing:
                continue
            guard.closed_at_lock_down += 1
            if connection.state is State.OPEN:
                for client_id, live in list(websock._live_connections.items()):
                    if live is connection:
                        guard._closing.add(client_id)
                loop.create_task(guard._close(connection, POLICY_VIOLATION, "server locked down", 0.0))
            else:
                connection.transport.abort()

    asyncio.run_coroutine_threadsafe(install(), loop).result(timeout=timeout_s)

    tunnel = getattr(server, "_share_tunnel", None)
    if tunnel is not None:  # made by share=True at construction
        try:
            tunnel.close()
        finally:
            server._share_tunnel = None

    if hide_share_button:
        _hide_share_button(server)
    server._viser_guard = guard  # type: ignore[attr-defined]
    return guard


def _hide_share_button(server: viser.ViserServer) -> None:
    """Broadcast the current theme (the app's, or viser's defaults) with the share button off."""
    buffer = server._websock_server._broadcast_buffer
    with buffer.buffer_lock:
        themes = [
            (i, m)
            for i, m in buffer.message_from_id.items()
            if isinstance(m, _messages.ThemeConfigurationMessage)
        ]
    if themes:
        latest = max(themes, key=lambda item: item[0])[1]
        if latest.show_share_button:
            server._websock_server.queue_message(dataclasses.replace(latest, show_share_button=False))
    else:
        server.gui.configure_theme(show_share_button=False)


# --------------------------------------------------------------------------- token attempts
@dataclasses.dataclass(frozen=True)
class Verdict:
    """``TokenAttempts.wrong``'s answer. ``action``: "retry" (let the client try again),
    "close" (too many wrong tries on this connection: close it), "slow" (too many from this
    address: wait ``delay_s`` before answering, then close; ``Guard.disconnect(client_id,
    delay_s=verdict.delay_s)`` does both without holding a thread)."""

    action: Literal["retry", "close", "slow"]
    delay_s: float
    connection_tries: int  # wrong tries on this connection, this one included
    address_tries: int  # wrong tries from this address within the window, this one included

    @property
    def should_close(self) -> bool:
        return self.action != "retry"


class TokenAttempts:
    """Wrong-token counting, per connection and per address. Pure logic (no I/O), thread-safe.

    ``wrong(client_id, address)``: tries 1..``per_connection`` on one connection are "retry",
    later ones "close"; once more than ``per_address`` wrong tries came from one address within
    ``window_s`` seconds, every further one from it (on any connection) is "slow" (with
    ``slow_delay_s``) until the window has passed: tries made while slowed count too. An address
    of None is not counted per address. ``right(client_id)`` clears that connection's count
    (the address's stays); ``forget(client_id)`` drops it (call it on disconnect).
    """

    def __init__(
        self,
        *,
        per_connection: int = 5,
        per_address: int = 20,
        window_s: float = 600.0,
        slow_delay_s: float = 2.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.per_connection = per_connection
        self.per_address = per_address
        self.window_s = window_s
        self.slow_delay_s = slow_delay_s
        self._clock = clock
        self._lock = threading.Lock()
        self._by_client: dict[Any, int] = {}
        # the newest per_address + 1 wrong tries' times: enough to tell "more than per_address"
        self._by_address: dict[str, collections.deque[float]] = {}
        self._calls = 0

    def wrong(self, client_id: Any, address: str | None) -> Verdict:
        now = self._clock()
        with self._lock:
            tries = self._by_client.get(client_id, 0) + 1
            self._by_client[client_id] = tries
            from_address = 0
            if address is not None:
                times = self._by_address.get(address)
                if times is None:
                    times = self._by_address[address] = collections.deque(maxlen=self.per_address + 1)
                times.append(now)
                self._expire(times, now)
                from_address = len(times)
            self._calls += 1
            if self._calls % 256 == 0:
                self._prune(now)
        if from_address > self.per_address:
            return Verdict("slow", self.slow_delay_s, tries, from_address)
        if tries > self.per_connection:
            return Verdict("close", 0.0, tries, from_address)
        return Verdict("retry", 0.0, tries, from_address)

    def right(self, client_id: Any) -> None:
        with self._lock:
            self._by_client.pop(client_id, None)

    forget = right

    def connection_tries(self, client_id: Any) -> int:
        with self._lock:
            return self._by_client.get(client_id, 0)

    def address_tries(self, address: str) -> int:
        now = self._clock()
        with self._lock:
            times = self._by_address.get(address)
            if times is None:
                return 0
            self._expire(times, now)
            return len(times)

    def _expire(self, times: collections.deque[float], now: float) -> None:
        while times and times[0] <= now - self.window_s:
            times.popleft()

    def _prune(self, now: float) -> None:
        for address in [a for a, t in self._by_address.items() if not t or t[-1] <= now - self.window_s]:
            del self._by_address[address]
