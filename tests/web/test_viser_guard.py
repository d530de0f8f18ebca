"""app/web/viser_guard.py against a real viser 1.1.1 server (127.0.0.1, a free port) and real
websocket clients speaking viser's protocol: client->server msgpack dicts with a "type";
server->client batches of [8-byte msgpack size][8-byte zstd size][zstd msgpack][binary]."""

from __future__ import annotations

import asyncio
import multiprocessing
import multiprocessing.process
import os
import socket
import subprocess
import threading
import time
import urllib.error
import urllib.request

import msgspec
import psutil
import pytest
import viser
import viser._viser
import websockets
import websockets.exceptions
import websockets.protocol
import zstandard
from viser import _messages

from app.web.viser_guard import TokenAttempts, lock_down, same_origin

SUBPROTOCOL = f"viser-v{viser.__version__}"


# --------------------------------------------------------------------------- protocol helpers
def encode(message: dict) -> bytes:
    return msgspec.msgpack.encode(message)


def decode_batch(raw: bytes) -> list[dict]:
    size, compressed = int.from_bytes(raw[:8], "little"), int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16 : 16 + compressed], max_output_size=size)
    return msgspec.msgpack.decode(inner)["messages"]


def connect(port: int, **kwargs):
    kwargs.setdefault("open_timeout", 3)
    kwargs.setdefault("max_size", None)
    return websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], **kwargs)


async def read_replay(ws, timeout: float = 3.0) -> list[dict]:
    """Everything the server sends up to and including its end-of-replay marker."""
    messages: list[dict] = []
    deadline = time.monotonic() + timeout
    while not any(m["type"] == "ReplayDoneMessage" for m in messages):
        raw = await asyncio.wait_for(ws.recv(), max(0.01, deadline - time.monotonic()))
        messages += decode_batch(raw)
    return messages


async def until(predicate, timeout: float = 3.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError("condition not reached in time")
        await asyncio.sleep(0.01)


async def closed_code(ws, timeout: float = 3.0) -> int | None:
    """Wait for the server to close this connection; the close code it sent (None if none came)."""
    with pytest.raises(websockets.exceptions.ConnectionClosed):
        deadline = time.monotonic() + timeout
        while True:
            await asyncio.wait_for(ws.recv(), max(0.01, deadline - time.monotonic()))
    return ws.close_code


def new_client_id(server: viser.ViserServer, known: set[int]) -> int:
    deadline = time.monotonic() + 3
    while time.monotonic() < deadline:
        fresh = set(server._websock_server._live_connections) - known
        if fresh:
            return fresh.pop()
        time.sleep(0.01)
    raise AssertionError("no new client")


# --------------------------------------------------------------------------- fixtures
@pytest.fixture
def bare_server():
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


@pytest.fixture
def guarded(bare_server):
    """(server, guard, the (origin, host) pairs the origin callback was asked about)."""
    asked: list[tuple[str | None, str | None]] = []
    policy = same_origin()

    def allowed(origin, host):
        asked.append((origin, host))
        return policy(origin, host)

    guard = lock_down(bare_server, allowed_origins=allowed)
    return bare_server, guard, asked


class Outbound:
    """Records every outbound connection attempt and process start in this process."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.calls: list[tuple] = []
        record = self.calls.append

        def spy(name, original):
            def wrapper(*args, **kwargs):
                record((name, args[:2]))
                raise OSError(f"blocked by test: {name}")

            return wrapper

        monkeypatch.setattr(socket, "getaddrinfo", spy("getaddrinfo", socket.getaddrinfo))
        monkeypatch.setattr(socket, "create_connection", spy("create_connection", socket.create_connection))
        monkeypatch.setattr(socket.socket, "connect", spy("socket.connect", socket.socket.connect))
        monkeypatch.setattr(socket.socket, "connect_ex", spy("socket.connect_ex", socket.socket.connect_ex))
        monkeypatch.setattr(subprocess.Popen, "__init__", spy("Popen", subprocess.Popen.__init__))
        monkeypatch.setattr(multiprocessing.process.BaseProcess, "start", spy("Process.start", None))
        monkeypatch.setattr(multiprocessing, "Manager", spy("Manager", None))
        monkeypatch.setattr(os, "fork", spy("fork", None))
        monkeypatch.setattr(viser._viser, "ViserTunnel", spy("ViserTunnel", None))
        original_start = threading.Thread.start

        def thread_start(thread):
            target = getattr(thread, "_target", None)
            if getattr(target, "__module__", "") == "viser._tunnel":
                record(("tunnel thread", target.__name__))
            return original_start(thread)

        monkeypatch.setattr(threading.Thread, "start", thread_start)


def children() -> set[int]:
    return {p.pid for p in psutil.Process().children(recursive=True)}


# --------------------------------------------------------------------------- 1. share URL
def test_share_url_request_reaches_viser_unguarded(bare_server, monkeypatch):
    """Controls: this test's ShareUrlRequest really reaches viser's request_share_url when the
    server is not locked down (here a stub, so nothing is started), and the Outbound spy does
    catch viser's real request_share_url (stopped at the tunnel it would make)."""
    called = threading.Event()
    bare_server.request_share_url = lambda verbose=True: called.set()

    async def scenario():
        async with connect(bare_server.get_port()) as ws:
            await read_replay(ws)
            await ws.send(encode({"type": "ShareUrlRequest"}))
            await until(called.is_set)

    asyncio.run(scenario())
    outbound = Outbound(monkeypatch)
    with pytest.raises(OSError, match="blocked by test"):
        viser.ViserServer.request_share_url(bare_server, verbose=False)
    assert outbound.calls == [("ViserTunnel", ("share.viser.studio", bare_server.get_port()))]


def test_share_url_request_starts_nothing(guarded, monkeypatch):
    server, guard, _ = guarded
    assert _messages.ShareUrlRequest not in server._websock_server._incoming_handlers
    before = children()

    async def scenario():
        async with connect(server.get_port()) as ws:
            await read_replay(ws)
            outbound = Outbound(monkeypatch)  # from here on our client only sends
            await ws.send(encode({"type": "ShareUrlRequest"}))
            await ws.send(encode({"type": "ShareUrlDisconnect"}))
            await ws.send(encode({"type": "ShareUrlRequest"}))
            await until(lambda: guard.dropped_share_messages == 3)
            await asyncio.sleep(0.3)  # what a pool thread would have started by now
            assert server.request_share_url() is None
            assert server.request_share_url(verbose=False) is None
            server.disconnect_share_url()
            await asyncio.sleep(0.1)
            assert outbound.calls == []
            monkeypatch.undo()
            # the connection is still served
            await ws.send(encode({"type": "ShareUrlRequest"}))
            await until(lambda: guard.dropped_share_messages == 4)

    asyncio.run(scenario())
    assert children() - before == set()  # nothing new (an earlier test's process may end meanwhile)
    assert server._share_tunnel is None


def test_share_button_hidden(guarded):
    server, _, _ = guarded

    async def scenario():
        async with connect(server.get_port()) as ws:
            return await read_replay(ws)

    themes = [m for m in asyncio.run(scenario()) if m["type"] == "ThemeConfigurationMessage"]
    assert themes and themes[-1]["show_share_button"] is False


# --------------------------------------------------------------------------- 2. message size
def test_big_message_closes_the_connection_and_the_server_serves_on(guarded):
    server, guard, _ = guarded
    port = server.get_port()
    labels: list[int] = []
    server._websock_server.register_handler(
        _messages.SetGuiPanelLabelMessage, lambda _cid, m: labels.append(len(m.label))
    )
    assert guard.max_message_bytes == 1_000_000

    async def scenario():
        # (no ``async with``: the server has closed it, and websockets' client close() on a
        # connection lost mid-send trips over its own closed transport)
        ws = await connect(port)
        await read_replay(ws)
        await ws.send(encode({"type": "SetGuiPanelLabelMessage", "label": "x" * 900_000}))  # under: taken
        await until(lambda: labels == [900_000])
        try:
            await ws.send(encode({"type": "SetGuiPanelLabelMessage", "label": "x" * 40_000_000}))
        except websockets.exceptions.ConnectionClosed:
            pass
        assert await closed_code(ws) == 1009  # message too big
        assert ws.state is websockets.protocol.State.CLOSED
        async with connect(port) as second:
            await read_replay(second)
            await second.send(encode({"type": "SetGuiPanelLabelMessage", "label": "y" * 10}))
            await until(lambda: labels == [900_000, 10])

    asyncio.run(scenario())
    assert 40_000_000 not in labels


def test_just_over_the_limit_is_refused_with_1009(guarded):
    server, _, _ = guarded

    async def scenario():
        ws = await connect(server.get_port())  # (closed by the server: see the test above)
        await read_replay(ws)
        try:
            await ws.send(b"\0" * 1_000_001)
        except websockets.exceptions.ConnectionClosed:
            pass
        return await closed_code(ws)

    assert asyncio.run(scenario()) == 1009


# --------------------------------------------------------------------------- 3. origin
def test_foreign_origin_gets_403_same_origin_is_accepted(guarded):
    server, guard, asked = guarded
    port = server.get_port()
    host = f"127.0.0.1:{port}"

    async def refused(origin):
        with pytest.raises(websockets.exceptions.InvalidStatus) as error:
            async with connect(port, origin=origin):
                pass
        return error.value.response.status_code

    async def scenario():
        assert await refused("http://evil.example") == 403
        assert await refused(f"http://127.0.0.1:{port + 1}") == 403
        assert await refused(f"https://localhost:{port}") == 403
        async with connect(port, origin=f"http://127.0.0.1:{port}") as ws:
            await read_replay(ws)
        async with connect(port) as ws:  # no Origin: a non-browser client, the callback said yes
            await read_replay(ws)

    asyncio.run(scenario())
    assert ("http://evil.example", host) in asked
    assert (f"http://127.0.0.1:{port}", host) in asked
    assert (None, host) in asked
    assert guard.refused_handshakes == 3


def test_missing_origin_is_up_to_the_callback(bare_server):
    lock_down(bare_server, allowed_origins=same_origin(allow_missing=False))

    async def scenario():
        with pytest.raises(websockets.exceptions.InvalidStatus) as error:
            async with connect(bare_server.get_port()):
                pass
        assert error.value.response.status_code == 403

    asyncio.run(scenario())


def test_plain_http_page_still_served(guarded):
    server, _, _ = guarded
    with urllib.request.urlopen(f"http://127.0.0.1:{server.get_port()}/", timeout=3) as response:
        assert response.status == 200 and b"<html" in response.read(2000).lower()


def test_same_origin_helper():
    check = same_origin("https://console.example.org")
    assert check("http://localhost:8080", "localhost:8080")
    assert check("http://LOCALHOST:8080", "localhost:8080")
    assert check("https://a.example", "a.example")
    assert check("https://a.example:443", "a.example")
    assert check("http://a.example", "a.example:80")
    assert check("https://console.example.org", "internal:9000")
    assert check(None, "localhost:8080")
    assert not check("http://localhost:8081", "localhost:8080")
    assert not check("http://evil.example", "localhost:8080")
    assert not check("null", "localhost:8080")
    assert not check("file://", "localhost:8080")
    assert not check("http://localhost:8080", None)
    assert not check("http://a.example:99999", "a.example")
    assert not same_origin(allow_missing=False)(None, "localhost:8080")


# --------------------------------------------------------------------------- 4. disconnect
def test_disconnect_closes_that_client_only(guarded):
    server, guard, _ = guarded
    port = server.get_port()

    async def scenario():
        async with connect(port) as first, connect(port) as second:
            await read_replay(first)
            await read_replay(second)
            ids = sorted(server._websock_server._live_connections)
            assert len(ids) == 2
            assert guard.address_of(ids[0]) == "127.0.0.1" and guard.address_of(ids[1]) == "127.0.0.1"
            assert guard.disconnect(ids[0]) is True
            assert await closed_code(first) == 1008
            await until(lambda: ids[0] not in server._websock_server._live_connections)
            assert guard.address_of(ids[0]) is None
            await second.ping()  # the other client is untouched
            assert ids[1] in server._websock_server._live_connections
        assert guard.disconnect(12345) is False
        assert guard.address_of(12345) is None

    asyncio.run(scenario())


def test_disconnect_later_drops_what_the_client_still_sends(guarded):
    server, guard, _ = guarded
    seen: list[str] = []
    server._websock_server.register_handler(
        _messages.SetGuiPanelLabelMessage, lambda _cid, m: seen.append(m.label)
    )

    async def scenario():
        known = set(server._websock_server._live_connections)
        async with connect(server.get_port()) as ws:
            await read_replay(ws)
            client_id = new_client_id(server, known)
            await ws.send(encode({"type": "SetGuiPanelLabelMessage", "label": "before"}))
            await until(lambda: seen == ["before"])
            started = time.monotonic()
            assert guard.disconnect(client_id, delay_s=0.4, reason="too many wrong tokens")
            await ws.send(encode({"type": "SetGuiPanelLabelMessage", "label": "after"}))
            assert await closed_code(ws) == 1008
            assert time.monotonic() - started >= 0.35
            assert ws.close_reason == "too many wrong tokens"

    asyncio.run(scenario())
    assert seen == ["before"]


def test_address_known_in_app_disconnect_callback(guarded):
    server, guard, _ = guarded
    addresses: list[str | None] = []
    server.on_client_disconnect(lambda client: addresses.append(guard.address_of(client.client_id)))

    async def scenario():
        async with connect(server.get_port()) as ws:
            await read_replay(ws)
            # viser counts a client as connected after its first camera message
            await ws.send(encode({
                "type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [0.0, 0.0, 1.0],
                "fov": 1.0, "near": 0.01, "far": 100.0, "image_height": 600, "image_width": 800,
                "look_at": [0.0, 0.0, 0.0], "up_direction": [0.0, 0.0, 1.0],
            }))
            await until(lambda: len(server.get_clients()) == 1)
        await until(lambda: addresses != [])

    asyncio.run(scenario())
    assert addresses == ["127.0.0.1"]


def test_connections_open_before_lock_down_are_closed(bare_server):
    async def scenario():
        async with connect(bare_server.get_port()) as early:
            await read_replay(early)
            guard = await asyncio.to_thread(lock_down, bare_server, allowed_origins=same_origin())
            assert await closed_code(early) == 1008
            assert guard.closed_at_lock_down == 1

    asyncio.run(scenario())


def test_lock_down_twice_refused(guarded):
    server, _, _ = guarded
    with pytest.raises(RuntimeError):
        lock_down(server, allowed_origins=same_origin())


# --------------------------------------------------------------------------- 5. pre-unlock replay
def test_what_a_new_client_receives(guarded):
    """A bare server's connect replay: viser's defaults and the guard's theme, nothing else."""
    server, _, _ = guarded

    async def scenario():
        async with connect(server.get_port()) as ws:
            return await read_replay(ws)

    types = [m["type"] for m in asyncio.run(scenario())]
    assert set(types) == {
        "FrameMessage", "SetSceneNodeVisibilityMessage", "BackgroundImageMessage", "SetOrientationMessage",
        "GuiSetPanelPositionMessage", "GuiSetPanelWidthMessage", "GuiSetPanelHeightMessage",
        "GuiSetPanelCollapsedMessage", "SetGuiPanelLabelMessage", "ThemeConfigurationMessage",
        "ReplayDoneMessage",
    }
    assert types[-1] == "ReplayDoneMessage"


# --------------------------------------------------------------------------- TokenAttempts
class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_sixth_wrong_try_on_one_connection_closes():
    attempts = TokenAttempts()
    verdicts = [attempts.wrong(1, "10.0.0.1") for _ in range(6)]
    assert [v.action for v in verdicts] == ["retry"] * 5 + ["close"]
    assert verdicts[-1].should_close and verdicts[-1].connection_tries == 6
    assert not verdicts[4].should_close
    attempts.right(1)
    assert attempts.connection_tries(1) == 0
    assert attempts.wrong(1, "10.0.0.1").action == "retry"


def test_twenty_first_wrong_try_from_one_address_slows():
    clock = Clock()
    attempts = TokenAttempts(clock=clock)
    actions = []
    for connection in range(5):  # 5 connections x 4 tries: none closes on its own count
        for _ in range(4):
            actions.append(attempts.wrong(connection, "10.0.0.1").action)
            clock.now += 1
    assert actions == ["retry"] * 20
    verdict = attempts.wrong(99, "10.0.0.1")
    assert verdict.action == "slow" and verdict.delay_s == 2.0 and verdict.should_close
    assert verdict.address_tries == 21
    assert attempts.wrong(100, "10.0.0.2").action == "retry"  # another address: unaffected
    assert attempts.wrong(101, "10.0.0.1").action == "slow"  # every further try from it
    clock.now += 601  # the window has passed
    assert attempts.wrong(102, "10.0.0.1").action == "retry"
    assert attempts.address_tries("10.0.0.1") == 1


def test_address_window_slides():
    clock = Clock()
    attempts = TokenAttempts(clock=clock)
    for i in range(20):
        attempts.wrong(i, "10.0.0.1")
        clock.now += 40  # 20 tries over 800 s: never more than 20 within 600 s
    assert attempts.wrong(50, "10.0.0.1").action == "retry"
    assert attempts.address_tries("10.0.0.1") <= 16
    assert attempts.wrong(51, None).action == "retry"  # no address: counted per connection only


def test_token_attempts_thread_safe():
    attempts = TokenAttempts(per_connection=10**9, per_address=10**9)
    barrier = threading.Barrier(8)

    def hammer():
        barrier.wait()
        for _ in range(2000):
            attempts.wrong("shared", "10.0.0.9")

    threads = [threading.Thread(target=hammer) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert attempts.connection_tries("shared") == 16000
    assert attempts.address_tries("10.0.0.9") == 16000


# --------------------------------------------------------------------------- names, numbers, deadlines
def test_a_rebound_host_gets_400_on_the_page_and_the_handshake_and_the_page_is_never_framed(bare_server):
    """On loopback the console answers only to loopback's names: a page on a DNS-rebound name
    (Origin and Host both evil.example, so "same origin") reaches nothing."""
    guard = lock_down(bare_server, allowed_origins=same_origin(), allowed_hosts=("127.0.0.1", "localhost"))
    port = bare_server.get_port()
    rebound = urllib.request.Request(f"http://127.0.0.1:{port}/", headers={"Host": f"evil.example:{port}"})
    with pytest.raises(urllib.error.HTTPError) as error:
        urllib.request.urlopen(rebound, timeout=3)
    assert error.value.code == 400
    with urllib.request.urlopen(f"http://localhost:{port}/", timeout=3) as page:
        assert page.headers["X-Frame-Options"] == "DENY" and "frame-ancestors 'none'" in page.headers["Content-Security-Policy"]

    async def scenario():
        with pytest.raises(websockets.exceptions.InvalidStatus) as refused:
            async with connect(port, origin=f"http://evil.example:{port}", additional_headers={"Host": f"evil.example:{port}"}):
                pass
        assert refused.value.response.status_code == 400
        async with connect(port, origin=f"http://127.0.0.1:{port}") as ws:
            await read_replay(ws)

    asyncio.run(scenario())
    assert guard.refused_hosts == 2


def test_connections_past_the_caps_are_closed_as_accepted_whether_they_handshake_or_not(bare_server):
    """Reviews held 1080 console sockets open (then 1200 that never sent a request) and the web
    game ran out of file descriptors: the console's connections are capped as they are
    accepted, in all and per address, handshaken or not."""
    guard = lock_down(bare_server, allowed_origins=same_origin(), max_connections=5, max_per_address=3)
    port = bare_server.get_port()

    def bare() -> socket.socket:
        return socket.create_connection(("127.0.0.1", port), timeout=3)  # sends nothing

    async def refused() -> None:
        with pytest.raises((websockets.exceptions.InvalidStatus, websockets.exceptions.InvalidMessage, websockets.exceptions.ConnectionClosed, OSError, EOFError)):
            async with connect(port) as ws:
                await read_replay(ws)

    async def scenario():
        silent = [bare() for _ in range(3)]  # the address's three places, taken by bare sockets
        await asyncio.sleep(0.2)
        extra = bare()  # a fourth: told why and closed by the server at once, its descriptor freed
        said = b""
        while chunk := extra.recv(1024):
            said += chunk
        assert said.startswith(b"HTTP/1.1 503") and b"too many console connections" in said
        extra.close()
        await refused()
        silent.pop().close()
        await asyncio.sleep(0.2)
        async with connect(port) as ws:  # room again
            await read_replay(ws)
            await refused()  # (two bare ones and this one: the address is full again)
        for sock in silent:
            sock.close()
        await asyncio.sleep(0.2)
        held = [await connect(port).__aenter__() for _ in range(3)]
        await refused()
        for ws in held:
            await ws.close()

    asyncio.run(scenario())
    assert guard.refused_full == 4


def test_a_connection_not_admitted_in_time_is_closed_an_admitted_one_stays(bare_server):
    guard = lock_down(bare_server, allowed_origins=same_origin(), admit_within_s=0.5)
    port = bare_server.get_port()

    async def scenario():
        async with connect(port) as idle, connect(port) as admitted:
            await read_replay(idle)
            await read_replay(admitted)
            ids = sorted(bare_server._websock_server._live_connections)
            guard.admit(ids[-1])  # the newer one
            assert await closed_code(idle, timeout=3) == 1008
            await asyncio.sleep(0.7)
            assert admitted.state is websockets.protocol.State.OPEN

    asyncio.run(scenario())


def test_a_malformed_gui_update_closes_its_client_with_one_log_line(guarded, caplog):
    """A slider sent a bool or a string (viser would cast it: true became 1.0, "2.5" 2.5) and an
    update of a prop the element has not (viser asserts: a traceback per message) close the
    client (1003); a number is taken."""
    server, guard, _ = guarded
    port = server.get_port()
    seen: list[float] = []

    def on_connect(client):
        slider = client.gui.add_slider("delay", min=0.0, max=3.0, step=0.05, initial_value=0.0)
        slider.on_update(lambda _: seen.append(slider.value))

    server.on_client_connect(on_connect)

    async def slider_uuid(ws) -> str:
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline:
            for message in decode_batch(await asyncio.wait_for(ws.recv(), 3)):
                if message["type"] == "GuiSliderMessage":
                    return message["uuid"]
        raise AssertionError("no slider")

    async def send(updates) -> int | None:
        async with connect(port) as ws:
            await ws.send(encode({"type": "ViewerCameraMessage", "wxyz": [1, 0, 0, 0], "position": [0, 0, 1], "image_height": 600, "image_width": 800, "fov": 1.0, "near": 0.01, "far": 100.0, "look_at": [0, 0, 0], "up_direction": [0, 0, 1]}))
            uuid = await slider_uuid(ws)
            await ws.send(encode({"type": "GuiUpdateMessage", "uuid": uuid, "updates": updates}))
            try:
                return await closed_code(ws, timeout=1.5)
            except BaseException:  # not closed: still open
                return None

    async def scenario():
        assert await send({"value": 1.5}) is None
        for bad in ({"value": True}, {"value": "2.5"}, {"bogus": 1}):
            assert await send(bad) == 1003, bad

    with caplog.at_level("WARNING", logger="app.web.viser_guard"):
        asyncio.run(scenario())
    assert seen == [1.5] and guard.closed_malformed == 3
    assert sum("malformed" in r.getMessage() for r in caplog.records) <= 3
