"""The WebSocket stream against a real uvicorn on a free port: frame rate, commands taking
effect in the next frames, error frames that leave the stream going, and a slow reader that
does not hold up anyone else."""

from __future__ import annotations

import asyncio
import base64
import json
import os
import socket
import time

import pytest
from websockets.sync.client import connect

from app.web.engine_worker import Game, Outbox
from app.web.live import LiveSessions
from game.levels import builtin_level
from game.profiles import builtin_profile
from game.session import PlaySession
from support import add_therapist, live_server

# timing-sensitive (at least 25 frames a second, a lag under 0.5 s):
# `make test` runs the serial tests alone, after the parallel run (the Makefile)
pytestmark = pytest.mark.serial


@pytest.fixture
def server(tmp_path):
    url = f"sqlite:///{tmp_path / 'ws.db'}"
    add_therapist(url, "ana")
    with live_server(url) as running:
        yield running


@pytest.fixture
def session(server):
    client = server.login("ana")
    started = client.post("/api/sessions", json={"level": "reach-the-star", "seed": 1}).json()
    started["client"] = client
    yield started
    client.close()


def frames(ws, n: int, timeout: float = 5.0):
    """The next ``n`` frames (other messages are returned alongside)."""
    got, others = [], []
    deadline = time.monotonic() + timeout
    while len(got) < n:
        message = json.loads(ws.recv(timeout=max(deadline - time.monotonic(), 0.01)))
        (got if message["type"] == "frame" else others).append(message)
    return got, others


def reply(ws, timeout: float = 5.0) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        message = json.loads(ws.recv(timeout=max(deadline - time.monotonic(), 0.01)))
        if message["type"] != "frame":
            return message


def test_hello_then_at_least_25_frames_a_second(server, session):
    with connect(f"{server.ws_url}/ws/play/{session['code']}") as ws:
        hello = json.loads(ws.recv(timeout=5))
        assert hello["type"] == "hello" and hello["level"]["name"] == "reach-the-star"
        assert len(hello["field_angles_deg"]) == 72 and "profile" not in hello
        frames(ws, 3)  # warm
        began = time.monotonic()
        got, _ = frames(ws, 60, timeout=10)
        rate = 60 / (time.monotonic() - began)
        assert rate >= 25, rate
        frame = got[-1]
        assert set(frame["field"]) >= {"u", "visual", "proprio"} and len(frame["field"]["u"]) == 72
        assert {"robot", "trail", "items", "events", "score", "state"} <= set(frame)
        numbers = [f["frame"] for f in got]
        assert numbers == sorted(numbers)


def test_commands_take_effect_in_the_next_frames(server, session):
    with connect(f"{server.ws_url}/ws/play/{session['code']}") as ws:
        frames(ws, 2)
        ws.send(json.dumps({"ref": 1, "command": {"place": {"kind": "box", "x": 0.3, "y": -0.2}}}))
        ack = reply(ws)
        assert ack["type"] == "ack" and ack["ref"] == 1 and ack["events"][0]["type"] == "item_changed"
        placed = ack["events"][0]["item"]["id"]
        got, _ = frames(ws, 2)
        assert any(item["id"] == placed for item in got[-1]["items"])
        start = got[-1]["robot"]
        ws.send(json.dumps({"go": True}))
        got, _ = frames(ws, 3)
        assert got[-1]["state"] == "running"
        got, _ = frames(ws, 20)
        moved = got[-1]["robot"]
        assert (moved["x"], moved["y"]) != (start["x"], start["y"])
        assert len(got[-1]["trail"]) + got[-1]["trail_from"] == got[-1]["trail_total"]
        ws.send(json.dumps({"stop": True}))
        got, _ = frames(ws, 3)
        assert got[-1]["state"] == "stopped"
        # a place that breaks the level's rules is refused and changes nothing
        ws.send(json.dumps({"place": {"kind": "box", "x": 0.0, "y": 0.0}}))
        refused = reply(ws)
        assert refused["type"] == "refused" and "start" in refused["reason"]


def test_a_malformed_command_gets_an_error_frame_and_the_stream_goes_on(server, session):
    with connect(f"{server.ws_url}/ws/play/{session['code']}") as ws:
        frames(ws, 2)
        ws.send(json.dumps({"ref": "a", "command": {"place": {"kind": "target", "x": "left", "y": 0.1}}}))
        error = reply(ws)
        assert error["type"] == "error" and error["ref"] == "a" and error["field"] == "command.place.x"
        ws.send("this is not json")
        assert "not JSON" in reply(ws)["error"]
        ws.send(json.dumps({"go": True, "stop": True}))
        assert "exactly one" in reply(ws)["error"]
        ws.send(json.dumps({"profile": "proprio-delayed"}))  # a child may not change the profile
        assert reply(ws)["field"] == "command.profile"
        ws.send(json.dumps({"place": {"kind": "box", "x": 0.1, "y": 0.1, "pad": "x" * 5000}}))
        assert "too large" in reply(ws)["error"]
        ws.send(json.dumps({"profile": "\u00e9" * 3000}, ensure_ascii=False))  # 3,000 characters, 6,000 bytes
        assert "too large" in reply(ws)["error"]
        ws.send(b"\x00\x01")
        assert "JSON text" in reply(ws)["error"]
        got, _ = frames(ws, 10)
        assert got[-1]["state"] == "ready" and "profile" not in got[-1]  # a child sees no profile


def test_commands_per_second_are_limited_and_a_flooder_is_disconnected(server, session):
    from websockets.exceptions import ConnectionClosed

    with connect(f"{server.ws_url}/ws/play/{session['code']}") as ws:
        sent_at = time.monotonic()
        for _ in range(30):
            ws.send(json.dumps({"stop": True}))
        replies, last_reply_at = [], sent_at
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline:
            try:
                message = json.loads(ws.recv(timeout=0.5))
            except TimeoutError:
                break
            if message["type"] in ("ack", "error"):
                replies.append(message)
                last_reply_at = time.monotonic()
        acks = [r for r in replies if r["type"] == "ack"]
        limited = [r for r in replies if r["type"] == "error" and "too many commands" in r["error"]]
        # the burst of 20, plus what refilled (20 a second) while the server read the 30, which a
        # loaded machine can stretch past 50 ms; then one error for the run of refusals
        refilled = int(20 * (last_reply_at - sent_at)) + 1
        assert 20 <= len(acks) <= min(20 + refilled, 29) and len(limited) == 1, (len(acks), refilled)
        frames(ws, 3)  # still streaming
        # past 40 refusals within 10 s the socket is closed with 4429
        with pytest.raises(ConnectionClosed) as closed:
            for _ in range(200):
                ws.send(json.dumps({"stop": True}))
            while True:
                ws.recv(timeout=5)
        assert closed.value.rcvd.code == 4429


def test_therapist_socket_needs_the_owner_and_may_change_the_profile(server, session):
    from websockets.exceptions import ConnectionClosed

    with connect(f"{server.ws_url}/ws/sessions/{session['id']}") as ws:  # no cookie
        assert json.loads(ws.recv(timeout=5))["error"] == "log in first"
        with pytest.raises(ConnectionClosed) as closed:
            ws.recv(timeout=5)
        assert closed.value.rcvd.code == 4401
    cookie = f"bindbot_session={session['client'].cookies['bindbot_session']}"
    with connect(f"{server.ws_url}/ws/sessions/{session['id']}", additional_headers={"Cookie": cookie}) as ws:
        hello = json.loads(ws.recv(timeout=5))
        assert hello["role"] == "therapist" and hello["profile"]["name"] == "typical"
        ws.send(json.dumps({"profile": "visual-delayed"}))
        assert reply(ws)["events"][0]["type"] == "profile_changed"
        got, _ = frames(ws, 2)
        assert got[-1]["profile"] == "visual-delayed"
        # ending the session sends a last frame, "closed", and closes the socket
        session["client"].post(f"/api/sessions/{session['id']}/end")
        last = None
        with pytest.raises(ConnectionClosed):
            while True:
                last = json.loads(ws.recv(timeout=5))
        assert last["type"] == "closed"
    with connect(f"{server.ws_url}/ws/play/{session['code']}") as ws:
        assert json.loads(ws.recv(timeout=5))["error"] == "no game with this code"


def test_a_server_stopping_tells_every_watcher_why_and_records_the_session_as_ended(tmp_path):
    """Ctrl-C (uvicorn's should_exit): uvicorn would close the sockets with 1012 before the app's
    shutdown; bindbot's server first ends the live sessions, so the child's and the therapist's
    sockets each get the last frame and "closed" with why "server", then a normal close."""
    from websockets.exceptions import ConnectionClosed

    from game.store import Store

    url = f"sqlite:///{tmp_path / 'stop.db'}"
    add_therapist(url, "ana")
    with live_server(url) as running:
        client = running.login("ana")
        started = client.post("/api/sessions", json={"level": "reach-the-star", "seed": 1}).json()
        cookie = f"bindbot_session={client.cookies['bindbot_session']}"
        with connect(f"{running.ws_url}/ws/play/{started['code']}") as child, \
                connect(f"{running.ws_url}/ws/sessions/{started['id']}", additional_headers={"Cookie": cookie}) as owner:
            frames(child, 2)
            frames(owner, 2)
            child.send(json.dumps({"go": True}))
            reply(child)
            running.server.should_exit = True  # what Ctrl-C does
            for ws in (child, owner):
                last = None
                with pytest.raises(ConnectionClosed) as closed:
                    while True:
                        last = json.loads(ws.recv(timeout=10))
                assert last == {"type": "closed", "reason": "the server is shutting down", "why": "server"}
                assert closed.value.rcvd.code == 1000
        client.close()
    store = Store(url)
    try:
        (listed,) = store.for_therapist("ana").list_sessions()
        record = store.for_therapist("ana").show_session(listed["id"])
        assert listed["state"] == "finished" and record["summary"]["ended_because"] == "server"
    finally:
        store.close()


def _stalled_client(port: int, path: str) -> socket.socket:
    """A WebSocket client that completes the handshake and then never reads again."""
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        (f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
         f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode()
    )
    assert b"101" in sock.recv(256)
    return sock


def test_a_slow_reader_does_not_delay_another_client(server, session):
    client = session["client"]
    other = client.post("/api/sessions", json={"level": "hidden-treasure"}).json()
    # two stalled readers: one on the same session as the measured client, one on another
    stalled = [_stalled_client(server.port, f"/ws/play/{session['code']}"), _stalled_client(server.port, f"/ws/play/{other['code']}")]
    try:
        with connect(f"{server.ws_url}/ws/play/{session['code']}") as ws:
            ws.send(json.dumps({"go": True}))
            frames(ws, 5)
            time.sleep(1.0)  # let the stalled readers' buffers fill
            frames(ws, 40)  # drain what queued meanwhile
            began = time.monotonic()
            got, _ = frames(ws, 60, timeout=10)
            rate = 60 / (time.monotonic() - began)
            lag = [time.time() - f["sent_at"] for f in got[-5:]]
        assert rate >= 25, rate
        assert max(lag) < 0.5, lag
        watchers = server.app.state.live.get(session["id"]).watchers
        assert all(w.queue.qsize() <= w.queue.maxsize for w in watchers)
    finally:
        for sock in stalled:
            sock.close()


def test_a_watchers_queue_drops_stale_frames_and_resyncs():
    async def run() -> None:
        live_sessions = LiveSessions(engine_workers=0)  # the worker as a thread, over its pipe
        live_sessions.open(None)
        try:
            live = await live_sessions.start(builtin_level("reach-the-star"), builtin_profile("typical"))
            watcher = live_sessions.watch(live, "play")
            first = json.loads(await asyncio.wait_for(watcher.next_frame(), 5))
            assert first["full"] is True  # a new watcher starts from a full frame
            for n in range(10):  # a reader that stalls: the loop keeps offering
                watcher.offer(json.dumps({"n": n}))
            assert watcher.dropped == 1 and watcher.resync
            frame = json.loads(await asyncio.wait_for(watcher.next_frame(), 5))
            assert frame.get("n") in (0, 1, 2) or frame["full"] is True
            while frame.get("type") != "frame" or not frame["full"]:  # the queued ones, then a full one
                frame = json.loads(await asyncio.wait_for(watcher.next_frame(), 5))
            assert frame["trail_from"] == 0
        finally:
            await live_sessions.close()

    asyncio.run(run())


def _same(a, b, where="frame"):
    """Equal, floats to their last rounded digit (numpy and Python round ties differently)."""
    if isinstance(a, float) or isinstance(b, float):
        assert abs(a - b) <= 1.1e-3, (where, a, b)
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), (where, len(a), len(b))
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert set(a) == set(b), (where, set(a) ^ set(b))
        for key in a:
            _same(a[key], b[key], f"{where}.{key}")
    else:
        assert a == b, (where, a, b)


def test_the_workers_frames_carry_what_snapshot_says():
    """A worker's frames are PlaySession.snapshot() deltas (plus the ghost's view): applied in
    order they say what a twin session's snapshot says, step for step. A play code's frame
    carries no profile and no profile events."""
    from game.session import PlaySession

    game = Game(1, PlaySession(builtin_level("hidden-treasure"), builtin_profile("typical"), 3), Outbox())
    twin = PlaySession(builtin_level("hidden-treasure"), builtin_profile("typical"), 3)
    game.audience = frozenset(("owner", "play"))
    store = {"ok": True, "kind": "ok", "message": "", "since": None}
    for g, command in ((game, {"go": True}),):
        g.command(command, False)
        g.resolve(True)
    twin.apply({"go": True})
    game.set_ghost(builtin_profile("visual-delayed"))
    header = ("type", "session", "frame", "sent_at", "full", "ghost", "pending", "store")
    events_seen = 0
    for n in range(240):
        if n in (80, 120):
            command = {"stop": True} if n == 80 else {"profile": "proprio-delayed"}
            game.command(command, False)
            game.resolve(True)
            twin.apply(command)
        game.tick(2, True)
        for _ in range(2):
            if twin.state == "running":
                twin.step()
        game.frame_no += 1
        owner, play = game.frames(False, store)
        frame, child = json.loads(owner), json.loads(play)
        assert frame["type"] == "frame" and frame["frame"] == n + 1 and frame["full"] is False
        snap = twin.snapshot(trail_from=frame["trail_from"], events_from=events_seen)
        events_seen = snap["events_total"]
        assert frame["ghost"]["state"] == game.ghost.state and frame["pending"] is False
        _same({k: v for k, v in frame.items() if k not in header}, json.loads(json.dumps(snap)))
        assert "profile" not in child and "profile" not in child["ghost"] and "store" not in child
        assert all(event["type"] != "profile_changed" for event in child["events"])
    full = json.loads(game.frame(True, store, "owner"))
    assert full["full"] is True and full["trail_from"] == 0
    _same({k: v for k, v in full.items() if k not in header}, json.loads(json.dumps(twin.snapshot())))


def test_the_sender_of_an_ended_session_waits_for_the_reply_to_the_command_being_handled():
    """A plan's "next" ends the session before its ack is made: the sender saw the session closed
    with nothing left to send and stopped, the socket was closed, and the ack was lost (in 2 of
    7 tries on the child's page, which then said "Waiting for the game to come back")."""
    import asyncio
    from types import SimpleNamespace

    from app.web.live import Watcher
    from app.web.ws import _send

    async def scenario() -> list[str]:
        sent: list[str] = []

        class Socket:
            async def send_text(self, text: str) -> None:
                sent.append(text)

        watcher = Watcher(SimpleNamespace(closed=True, closed_told=True, ended_because="next"), "play")
        watcher.offer_last('{"type":"next"}')
        watcher.answering = True  # the "next" command is still being handled
        sender = asyncio.create_task(_send(Socket(), watcher))
        await asyncio.sleep(0.1)
        assert not sender.done() and sent == ['{"type":"next"}']
        watcher.answering = False
        watcher.reply('{"type":"ack"}')
        await asyncio.wait_for(sender, 2)
        return sent

    assert asyncio.run(scenario()) == ['{"type":"next"}', '{"type":"ack"}']


def test_taking_a_command_back_keeps_the_refused_events_recorded_before_it():
    """A refused command (a piece where it may not go) records its event but changes nothing, so
    it was not in the timeline a take-back rebuilds from: the rebuilt session had fewer events
    than its record, the next event took a seq already recorded, and every later write of the
    session failed on the unique (session, seq) for good. The rebuild now gives every command
    the session was given, refused ones too."""
    outbox = Outbox()
    game = Game(1, PlaySession(builtin_level("reach-the-star"), builtin_profile("typical"), 1, recorder=outbox), outbox)

    def command(data: dict, recorded: bool) -> list[tuple[int, str]]:
        events = game.command(data, False)
        written, _ = game.outbox.take()
        if written:
            game.resolve(recorded)
        else:
            game.pending = game.held = None
        return [(event["seq"], event["type"]) for event in events]

    assert command({"remove": {"id": 99}}, recorded=True) == [(0, "refused")]
    assert command({"place": {"kind": "circle", "x": 0.3, "y": 0.3, "radius": 0.05}}, recorded=False) == [(1, "item_changed")]
    assert [(event.seq, event.type) for event in game.session.events] == [(0, "refused")]  # taken back, the refusal kept
    assert command({"go": True}, recorded=True) == [(1, "started")]  # the next seq, not 0 again
