"""The viser console's access control, end to end: the REAL app (uvicorn in a thread, its
lifespan starting ``ViserConsole`` on a free port) and real websocket clients that speak viser
1.1.1's protocol the way its browser client does.

What the browser sends (``viser/client/src``): a ``ViewerCameraMessage`` first (viser calls the
app's ``on_client_connect`` only after it), a text box's value as
``GuiUpdateMessage{uuid, updates: {value: <text>}}`` (``ControlPanel/Generated.tsx``'s
``setValue``) and a button click as ``GuiUpdateMessage{uuid, updates: {value: true}}``
(``components/Button.tsx``). What the server sends: batches of
[8-byte msgpack size][8-byte zstd size][zstd msgpack {"messages": [...]}][binary], each message a
dict with a "type" (see tests/web/test_viser_guard.py).
"""

from __future__ import annotations

import asyncio
import json
import multiprocessing
import multiprocessing.process
import os
import socket
import subprocess
import threading
import time
from typing import Any, Callable, Iterator

import msgspec
import pytest
import viser
import viser._viser
import websockets
import websockets.exceptions
import zstandard

from app.web.bench import free_port

from support import add_therapist, live_server

try:
    import psutil
except ImportError:  # pragma: no cover - psutil is optional: fall back on /proc
    psutil = None

SUBPROTOCOL = f"viser-v{viser.__version__}"
THERAPIST = "alice"
CAMERA = {
    "type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [0.0, 0.0, 1.0],
    "fov": 1.0, "near": 0.01, "far": 100.0, "image_height": 600, "image_width": 800,
    "look_at": [0.0, 0.0, 0.0], "up_direction": [0.0, 0.0, 1.0],
}


# --------------------------------------------------------------------------- protocol helpers
def encode(message: dict) -> bytes:
    return msgspec.msgpack.encode(message)


def decode_batch(raw: bytes) -> list[dict]:
    size, compressed = int.from_bytes(raw[:8], "little"), int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16 : 16 + compressed], max_output_size=size)
    return msgspec.msgpack.decode(inner)["messages"]


def as_text(message: dict) -> str:
    return json.dumps(message, default=lambda value: value.decode("latin-1") if isinstance(value, bytes) else repr(value))


class Client:
    """One viser websocket client: every message the server sends it, in order, collected in the
    background; ``gui(label)`` finds the GUI element of that label it was sent."""

    def __init__(self, ws) -> None:
        self.ws = ws
        self.messages: list[dict] = []
        self.raw_bytes = 0
        self._reader = asyncio.get_running_loop().create_task(self._read())

    @classmethod
    async def open(cls, port: int, *, host: str = "127.0.0.1", camera: bool = True, **kwargs) -> "Client":
        kwargs.setdefault("open_timeout", 3)
        kwargs.setdefault("max_size", None)
        ws = await websockets.connect(f"ws://{host}:{port}", subprotocols=[SUBPROTOCOL], **kwargs)
        client = cls(ws)
        if camera:  # what the browser sends first: viser then calls the app's on_client_connect
            await client.send(CAMERA)
        return client

    async def _read(self) -> None:
        try:
            async for raw in self.ws:
                self.raw_bytes += len(raw)
                self.messages += decode_batch(raw)
        except websockets.exceptions.ConnectionClosed:
            pass

    async def send(self, message: dict) -> None:
        await self.ws.send(encode(message))

    async def until(self, predicate: Callable[[], Any], timeout: float = 4.0, what: str = "condition") -> Any:
        deadline = time.monotonic() + timeout
        while True:
            found = predicate()
            if found:
                return found
            if time.monotonic() > deadline:
                raise AssertionError(f"{what} not reached in {timeout} s; got {[m['type'] for m in self.messages]}")
            await asyncio.sleep(0.01)

    def find_gui(self, label: str, message_type: str | None = None) -> dict | None:
        for message in self.messages:
            props = message.get("props")
            if isinstance(props, dict) and props.get("label") == label and (message_type is None or message["type"] == message_type):
                return message
        return None

    async def gui(self, label: str, message_type: str | None = None, timeout: float = 4.0) -> dict:
        return await self.until(lambda: self.find_gui(label, message_type), timeout, f"GUI {label!r}")

    def markdown_updates(self, uuid: str) -> list[str]:
        return [
            m["updates"]["_markdown"] for m in self.messages
            if m["type"] == "GuiUpdateMessage" and m.get("uuid") == uuid and "_markdown" in m.get("updates", {})
        ]

    async def closed(self, timeout: float = 4.0) -> int | None:
        """Wait for the server to close this connection; the close code it sent."""
        await asyncio.wait_for(asyncio.shield(self._reader), timeout)
        await asyncio.wait_for(self.ws.wait_closed(), timeout)
        return self.ws.close_code

    async def close(self) -> None:
        try:
            await asyncio.wait_for(self.ws.close(), 2)
        except Exception:
            self.ws.transport.abort()
        self._reader.cancel()
        try:
            await self._reader
        except (asyncio.CancelledError, Exception):
            pass


class Lock:
    """The locked screen's three elements on one client: the token box, the Unlock button and the
    message line below them (the markdown added after the button)."""

    def __init__(self, client: Client, box: dict, button: dict, message: dict) -> None:
        self.client, self.box, self.button, self.message = client, box, button, message

    @classmethod
    async def of(cls, client: Client) -> "Lock":
        box = await client.gui("Access token", "GuiTextMessage")
        button = await client.gui("Unlock", "GuiButtonMessage")

        def message_line():
            after = client.messages[client.messages.index(button) + 1 :]
            return next((m for m in after if m["type"] == "GuiMarkdownMessage"), None)

        message = await client.until(message_line, what="the message line")
        return cls(client, box, button, message)

    async def try_token(self, token: str) -> None:
        """Type the token into the box and click Unlock, as the browser does."""
        await self.client.send({"type": "GuiUpdateMessage", "uuid": self.box["uuid"], "updates": {"value": token}})
        await asyncio.sleep(0.06)  # the browser's 50 ms message throttle: the click comes after
        await self.client.send({"type": "GuiUpdateMessage", "uuid": self.button["uuid"], "updates": {"value": True}})

    def said(self) -> list[str]:
        return self.client.markdown_updates(self.message["uuid"])


# --------------------------------------------------------------------------- the app
@pytest.fixture
def app_server(tmp_path) -> Iterator:
    """The real app with its viser console (engine in-process: starts fast), one therapist."""
    database_url = f"sqlite:///{tmp_path / 'v.db'}"
    add_therapist(database_url, THERAPIST)
    with live_server(database_url, viser_port=free_port(), engine_workers=0) as server:
        console = server.app.state.console
        assert console is not None and console.server.get_port() > 0
        yield server


def viser_port(server) -> int:
    return server.app.state.console.server.get_port()


def run(coroutine, timeout: float = 9.0):
    async def bounded():
        return await asyncio.wait_for(coroutine, timeout)

    return asyncio.run(bounded())


# --------------------------------------------------------------------------- outbound spy
class Outbound:
    """Records (and blocks) every outbound connection attempt and process start in this process:
    the app runs here, in a thread."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.calls: list[tuple] = []
        record = self.calls.append

        def spy(name):
            def wrapper(*args, **kwargs):
                record((name, args[:3]))
                raise OSError(f"blocked by test: {name}")

            return wrapper

        monkeypatch.setattr(socket, "getaddrinfo", spy("getaddrinfo"))
        monkeypatch.setattr(socket, "create_connection", spy("create_connection"))
        monkeypatch.setattr(socket.socket, "connect", spy("socket.connect"))
        monkeypatch.setattr(socket.socket, "connect_ex", spy("socket.connect_ex"))
        monkeypatch.setattr(subprocess.Popen, "__init__", spy("Popen"))
        monkeypatch.setattr(multiprocessing.process.BaseProcess, "start", spy("Process.start"))
        monkeypatch.setattr(multiprocessing, "Manager", spy("Manager"))
        monkeypatch.setattr(os, "fork", spy("os.fork"))
        if hasattr(os, "posix_spawn"):
            monkeypatch.setattr(os, "posix_spawn", spy("os.posix_spawn"))
        monkeypatch.setattr(viser._viser, "ViserTunnel", spy("ViserTunnel"))
        original_start = threading.Thread.start

        def thread_start(thread):
            target = getattr(thread, "_target", None)
            if getattr(target, "__module__", "") == "viser._tunnel":
                record(("tunnel thread", target.__name__))
            return original_start(thread)

        monkeypatch.setattr(threading.Thread, "start", thread_start)


def child_processes() -> set[int]:
    """This process's descendants (psutil if installed, else /proc)."""
    if psutil is not None:
        return {p.pid for p in psutil.Process().children(recursive=True)}
    parents: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as stat:
                fields = stat.read().rsplit(")", 1)[1].split()
            parents[int(entry)] = int(fields[1])
        except (OSError, IndexError, ValueError):
            continue
    found, frontier = set(), {os.getpid()}
    while frontier:
        frontier = {pid for pid, ppid in parents.items() if ppid in frontier} - found
        found |= frontier
    return found


# --------------------------------------------------------------------------- 1. share URL
def test_locked_client_share_url_request_connects_nowhere_and_starts_nothing(app_server, monkeypatch):
    console = app_server.app.state.console
    guard = console.guard
    before = child_processes()

    async def scenario():
        client = await Client.open(viser_port(app_server))
        lock = await Lock.of(client)  # the locked screen: not unlocked, no token sent
        assert client.find_gui("Live session") is None
        outbound = Outbound(monkeypatch)  # from here on our client only sends
        await client.send({"type": "ShareUrlRequest"})
        await client.send({"type": "ShareUrlDisconnect"})
        await client.send({"type": "ShareUrlRequest"})
        await client.until(lambda: guard.dropped_share_messages >= 3, what="the share messages dropped")
        await asyncio.sleep(0.4)  # what a thread-pool handler would have started by now
        assert console.server.request_share_url(verbose=False) is None
        await asyncio.sleep(0.1)
        calls = list(outbound.calls)
        # (the control: the spy does catch viser's own share URL, stopped at the tunnel it makes)
        with pytest.raises(OSError, match="blocked by test"):
            viser.ViserServer.request_share_url(console.server, verbose=False)
        caught = list(outbound.calls[len(calls):])
        monkeypatch.undo()
        assert calls == []
        assert caught and caught[0][0] == "ViserTunnel", caught
        assert guard.dropped_share_messages == 3
        # the connection is served on, still locked
        await client.ws.ping()
        await lock.try_token("wrong")
        await client.until(lambda: any("wrong token" in s for s in lock.said()), what="the wrong-token answer")
        assert not console.views
        await client.close()

    run(scenario())
    assert child_processes() == before
    assert getattr(console.server, "_share_tunnel", None) is None


# --------------------------------------------------------------------------- 2. tokens
def test_sixth_wrong_token_closes_the_connection_a_fresh_one_still_unlocks(app_server):
    console = app_server.app.state.console
    token = console.token_for(THERAPIST)

    async def scenario():
        port = viser_port(app_server)
        client = await Client.open(port)
        lock = await Lock.of(client)
        for n in range(1, 6):
            await lock.try_token(f"not-the-token-{n}")
            await client.until(lambda: f"*wrong token* ({n} of 5)" in lock.said(), what=f"wrong try {n}")
            assert client.ws.close_code is None  # tries 1-5: still open
            await client.ws.ping()
        assert client.find_gui("Live session") is None
        await lock.try_token("not-the-token-6")
        code = await client.closed()
        assert code == 1008
        assert client.ws.close_reason == "too many wrong tokens"
        assert client.find_gui("Live session") is None
        assert not console.views

        fresh = await Client.open(port)
        fresh_lock = await Lock.of(fresh)
        # viser's page reconnects at once, so the closed one's message was never read: the new one says it
        assert any("wrong tokens tried from this address lately" in s and "copy the token" in s for s in fresh_lock.said()), fresh_lock.said()
        await fresh_lock.try_token(token)
        await fresh.gui("Live session", "GuiDropdownMessage")
        assert not any("*wrong token* (" in s for s in fresh_lock.said())  # no try counted on the fresh one
        removed = {m["uuid"] for m in fresh.messages if m["type"] == "GuiRemoveMessage"}
        assert {fresh_lock.box["uuid"], fresh_lock.button["uuid"]} <= removed
        assert len(console.views) == 1
        await fresh.close()

    run(scenario())


def test_right_token_on_the_first_try_unlocks(app_server):
    console = app_server.app.state.console
    # the token the REST API hands the therapist
    token = app_server.login(THERAPIST).get("/api/me").json()["viser_token"]
    assert token == console.token_for(THERAPIST)

    async def scenario():
        client = await Client.open(viser_port(app_server))
        lock = await Lock.of(client)
        await lock.try_token(token)
        dropdown = await client.gui("Live session", "GuiDropdownMessage")
        assert dropdown["value"] == "(no live session)"
        title = next(m for m in client.messages if m["type"] == "GuiMarkdownMessage" and "bindbot console** (" in m["props"]["_markdown"])
        assert THERAPIST in title["props"]["_markdown"]
        assert lock.said() == [] or all("wrong" not in s for s in lock.said())
        assert len(console.views) == 1
        await client.close()

    run(scenario())


def test_right_token_after_five_wrong_ones_unlocks(app_server):
    console = app_server.app.state.console
    token = console.token_for(THERAPIST)

    async def scenario():
        client = await Client.open(viser_port(app_server))
        lock = await Lock.of(client)
        for n in range(1, 6):
            await lock.try_token(f"nope-{n}")
            await client.until(lambda: f"*wrong token* ({n} of 5)" in lock.said(), what=f"wrong try {n}")
        await lock.try_token(token)
        await client.gui("Live session", "GuiDropdownMessage")
        assert client.ws.close_code is None
        await client.close()

    run(scenario())


# --------------------------------------------------------------------------- 3. origin
def test_foreign_origin_gets_403_same_origin_is_accepted(app_server):
    port = viser_port(app_server)
    console = app_server.app.state.console

    async def refused(origin: str, host: str = "127.0.0.1") -> int:
        with pytest.raises(websockets.exceptions.InvalidStatus) as error:
            client = await Client.open(port, host=host, origin=origin, camera=False)
            await client.close()
        return error.value.response.status_code

    async def scenario():
        assert await refused("http://evil.example") == 403
        assert await refused(f"http://evil.example:{port}") == 403
        assert await refused(f"http://127.0.0.1:{port + 1}") == 403
        assert await refused(app_server.url) == 403  # the app's own web pages: another origin
        assert await refused("null") == 403
        assert console.guard.refused_handshakes == 5
        # the same origin (the address the app hands out, and the loopback IP) is accepted and
        # gets the locked screen
        for host in ("localhost", "127.0.0.1"):
            client = await Client.open(port, host=host, origin=f"http://{host}:{port}")
            await Lock.of(client)
            await client.close()
        assert console.url == f"http://localhost:{port}/"
        assert console.guard.refused_handshakes == 5

    run(scenario())


# --------------------------------------------------------------------------- 4. size
def test_40_mb_message_closes_with_1009_and_the_console_serves_on(app_server):
    console = app_server.app.state.console
    token = console.token_for(THERAPIST)
    port = viser_port(app_server)

    async def scenario():
        watcher = await Client.open(port)  # an unlocked console, open throughout
        await (await Lock.of(watcher)).try_token(token)
        await watcher.gui("Live session", "GuiDropdownMessage")

        big = await Client.open(port)
        big_lock = await Lock.of(big)
        try:  # a 40 MB "token" pasted into the box
            await big.send({"type": "GuiUpdateMessage", "uuid": big_lock.box["uuid"], "updates": {"value": "x" * 40_000_000}})
        except websockets.exceptions.ConnectionClosed:
            pass
        assert await big.closed() == 1009
        assert big.find_gui("Live session") is None

        await watcher.ws.ping()  # the unlocked one is untouched
        assert watcher.ws.close_code is None
        other = await Client.open(port)  # and a new client is served: locked screen, then unlocked
        other_lock = await Lock.of(other)
        await other_lock.try_token("wrong")
        await other.until(lambda: "*wrong token* (1 of 5)" in other_lock.said(), what="the wrong-token answer")
        await other_lock.try_token(token)
        await other.gui("Live session", "GuiDropdownMessage")
        assert len(console.views) == 2
        await other.close()
        await watcher.close()

    run(scenario())


# --------------------------------------------------------------------------- 5. nothing before unlocking
LOCKED_TYPES = {
    # viser's connect replay on a bare server, and lock_down's theme
    "FrameMessage", "SetSceneNodeVisibilityMessage", "BackgroundImageMessage", "SetOrientationMessage",
    "GuiSetPanelPositionMessage", "GuiSetPanelWidthMessage", "GuiSetPanelHeightMessage",
    "GuiSetPanelCollapsedMessage", "SetGuiPanelLabelMessage", "ThemeConfigurationMessage",
    # the console's initial camera (the default arena), then the end of the replay
    "SetCameraUpDirectionMessage", "SetCameraFovMessage", "SetCameraLookAtMessage", "SetCameraPositionMessage",
    "ReplayDoneMessage",
    # the locked screen: note, token box, Unlock, message line
    "GuiMarkdownMessage", "GuiUpdateMessage", "GuiTextMessage", "GuiButtonMessage",
}


def _check_nothing_of_the_session(client: Client, live: dict) -> None:
    types = [m["type"] for m in client.messages]
    assert "ReplayDoneMessage" in types and client.find_gui("Access token") is not None
    assert set(types) <= LOCKED_TYPES, set(types) - LOCKED_TYPES
    everything = "\n".join(as_text(m) for m in client.messages)
    for secret in (live["code"], THERAPIST, "reach-the-star", f"#{live['id']}", live["viser_token"]):
        assert secret not in everything, secret
    scene_names = {m["name"] for m in client.messages if "name" in m}
    assert scene_names <= {"/WorldAxes", ""}, scene_names
    for node in ("/robot", "/trail", "/items", "/floor", "/walls", "/field", "/ghost"):
        assert node not in everything, node
    # the one label a locked client has: its own token box; no dropdown, no plot, no session list
    assert not any(m["type"] in ("GuiDropdownMessage", "GuiUplotMessage", "GuiSliderMessage") for m in client.messages)


def test_locked_client_receives_nothing_of_a_live_session(app_server):
    http = app_server.login(THERAPIST)
    response = http.post("/api/sessions", json={"level": "reach-the-star"})
    assert response.status_code == 201, response.text
    live = response.json()
    assert live["level"] == "reach-the-star" and live["code"] and live["viser_token"]
    # the robot running: frames flow while the locked client listens
    assert http.post(f"/api/sessions/{live['id']}/commands", json={"go": True}).status_code == 200

    async def scenario():
        client = await Client.open(viser_port(app_server))
        await asyncio.sleep(1.5)
        _check_nothing_of_the_session(client, live)
        await client.close()
        return client

    client = run(scenario())
    print("locked client's message types:", sorted({m["type"] for m in client.messages}))


def _owner_drawing_then_a_locked_client(app_server) -> tuple[dict, Client, Client]:
    """The therapist's own console unlocked and drawing a reach-the-star session, then a second
    client that connects and stays locked for 1.5 s: (the session, owner, locked)."""
    http = app_server.login(THERAPIST)
    live = http.post("/api/sessions", json={"level": "reach-the-star"}).json()
    assert http.post(f"/api/sessions/{live['id']}/commands", json={"go": True}).status_code == 200

    async def scenario():
        port = viser_port(app_server)
        owner = await Client.open(port)
        await (await Lock.of(owner)).try_token(live["viser_token"])
        await owner.until(
            lambda: any(m.get("name") == "/robot" for m in owner.messages), timeout=6, what="the unlocked console drawing the robot"
        )
        # (the control: the owner's console does show the session)
        assert any(f"#{live['id']}" in as_text(m) and "reach-the-star" in as_text(m) for m in owner.messages)
        locked = await Client.open(port)
        await asyncio.sleep(1.5)
        await locked.close()
        await owner.close()
        return owner, locked

    owner, locked = run(scenario())
    return live, owner, locked


def test_locked_client_receives_nothing_while_an_unlocked_console_draws_the_session(app_server):
    """The same, with the therapist's own console open and drawing that session meanwhile (its
    scene and GUI are per-client: the locked client must see none of it)."""
    live, _, locked = _owner_drawing_then_a_locked_client(app_server)
    _check_nothing_of_the_session(locked, live)


def test_locked_client_camera_does_not_frame_a_live_sessions_arena(app_server):
    live, _, locked = _owner_drawing_then_a_locked_client(app_server)
    cameras = [m for m in locked.messages if m["type"].startswith("SetCamera")]
    # the default arena's framing (the initial camera, in the connect replay), nothing after
    assert cameras and all(m.get("initial") for m in cameras), [m for m in cameras if not m.get("initial")]


def test_wrong_tries_are_forgotten_when_the_connection_goes(app_server):
    console = app_server.app.state.console

    async def scenario():
        client = await Client.open(viser_port(app_server))
        lock = await Lock.of(client)
        await lock.try_token("wrong")
        await client.until(lambda: "*wrong token* (1 of 5)" in lock.said(), what="the wrong-token answer")
        (client_id,) = console.server.get_clients()
        assert console.attempts.connection_tries(client_id) == 1
        await client.close()
        await client.until(lambda: not console.server.get_clients(), what="the disconnect")
        await asyncio.sleep(0.2)  # the app's disconnect callback has run
        return client_id

    client_id = run(scenario())
    assert console.attempts.connection_tries(client_id) == 0


def test_a_fifth_console_of_one_therapist_is_refused_and_a_client_that_leaves_leaves_no_view(app_server):
    """One therapist's many consoles slowed everyone's redraws (a review: 30 consoles, another
    therapist's from 16 to 2 a second): at most MAX_CONSOLES_PER_THERAPIST unlock; one closed
    frees its place, and its view goes with it."""
    from app.web.viser_console import MAX_CONSOLES_PER_THERAPIST

    console = app_server.app.state.console
    token = app_server.login(THERAPIST).get("/api/me").json()["viser_token"]

    async def scenario():
        clients = []
        for _ in range(MAX_CONSOLES_PER_THERAPIST):
            client = await Client.open(viser_port(app_server))
            await (await Lock.of(client)).try_token(token)
            await client.gui("Live session", "GuiDropdownMessage")
            clients.append(client)
        extra = await Client.open(viser_port(app_server))
        lock = await Lock.of(extra)
        await lock.try_token(token)
        await extra.until(lambda: any("consoles open already" in s for s in lock.said()), what="the refusal")
        assert len(console.views) == MAX_CONSOLES_PER_THERAPIST
        await clients.pop().close()
        await extra.until(lambda: len(console.views) == MAX_CONSOLES_PER_THERAPIST - 1, what="the closed console's view dropped")
        await lock.try_token(token)
        await extra.gui("Live session", "GuiDropdownMessage")
        assert len(console.views) == MAX_CONSOLES_PER_THERAPIST
        for client in (*clients, extra):
            await client.close()

    run(scenario(), timeout=30)


def test_unlocks_at_the_same_moment_cannot_pass_the_consoles_cap_together(app_server):
    """A review unlocked 10 connections at once and got 8 to 10 consoles past the cap of 4: the
    count and the place are now taken under one lock."""
    from app.web.viser_console import MAX_CONSOLES_PER_THERAPIST

    console = app_server.app.state.console
    token = app_server.login(THERAPIST).get("/api/me").json()["viser_token"]

    async def scenario():
        clients = [await Client.open(viser_port(app_server)) for _ in range(10)]
        locks = [await Lock.of(client) for client in clients]
        await asyncio.gather(*(lock.try_token(token) for lock in locks))
        await clients[0].until(lambda: sum(any("consoles open already" in s for s in lock.said()) for lock in locks) == 10 - MAX_CONSOLES_PER_THERAPIST, timeout=15, what="the refusals")
        assert len(console.views) == MAX_CONSOLES_PER_THERAPIST
        for client in clients:
            await client.close()

    run(scenario(), timeout=40)
