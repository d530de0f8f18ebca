"""Guards at the edge, attacked as an outside tester would, against a real uvicorn: foreign
origins, cross-site POSTs, huge bodies, the login limiter under a concurrent burst, the owner's
place among the watchers, per-therapist caps, the shared command budget, idle connections, a
small file table, and what a play code reveals."""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from app.web.bench import free_port
from app.web.live import Limits
from support import PASSWORD, add_therapist, live_server

# timing-sensitive (a 413 within 2 s, slowloris closed in 1.5 s, the login burst's memory, the fd limit):
# `make test` runs the serial tests alone, after the parallel run (the Makefile)
pytestmark = pytest.mark.serial

ROOT = Path(__file__).resolve().parents[2]


def serve_process(port: int, url: str, *args: str, prelude: str = "") -> subprocess.Popen:
    """``bindbot serve`` in a process of its own (``prelude``: Python run first, e.g. a lower
    file limit), returned once /api/health answers."""
    code = f"{prelude}; import sys; from app.cli.main import main; sys.exit(main(sys.argv[1:]))"
    server = subprocess.Popen(
        [sys.executable, "-c", code, "serve", "--port", str(port), "--viser-port", "0", "--database", url, *args],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    deadline = time.monotonic() + 30
    while True:
        try:
            httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=1)
            return server
        except httpx.HTTPError:
            if server.poll() is not None:
                raise AssertionError(f"the server did not start: {server.stderr.read()}")
            assert time.monotonic() < deadline, "the server did not start"
            time.sleep(0.1)


@pytest.fixture
def server(tmp_path):
    url = f"sqlite:///{tmp_path / 'security.db'}"
    add_therapist(url, "ana")
    add_therapist(url, "ben")
    with live_server(url, engine_workers=0, limits=Limits(max_live_per_therapist=3, max_play_sockets_per_session=2, commands_per_second=1.0)) as running:
        yield running


def test_security_headers_are_on_every_response(server):
    for path in ("/therapist", "/play/ABCDEFGH", "/api/health", "/static/play.js", "/api/me", "/nope"):
        headers = httpx.get(server.url + path).headers
        assert "script-src 'self'" in headers["content-security-policy"] and "frame-ancestors 'none'" in headers["content-security-policy"], path
        assert "unsafe-inline" not in headers["content-security-policy"]
        assert headers["x-frame-options"] == "DENY" and headers["x-content-type-options"] == "nosniff", path
        assert headers["referrer-policy"] == "no-referrer", path


def test_a_foreign_origin_websocket_and_a_cross_origin_post_get_403(server):
    ana = server.login("ana")
    session = ana.post("/api/sessions", json={"level": "reach-the-star"}).json()
    cookie = f"bindbot_session={ana.cookies['bindbot_session']}"
    foreign = f"http://127.0.0.1:{free_port()}"  # another port of the same host: same-site, not same-origin
    for path in (f"/ws/sessions/{session['id']}", f"/ws/play/{session['code']}"):
        with pytest.raises(InvalidStatus) as refused:
            connect(f"{server.ws_url}{path}", origin=foreign, additional_headers={"Cookie": cookie})
        assert refused.value.response.status_code == 403, path
    # the page's own origin is fine
    with connect(f"{server.ws_url}/ws/play/{session['code']}", origin=server.url) as ws:
        assert json.loads(ws.recv(timeout=5))["type"] == "hello"
    # a no-cors POST from another port carrying the cookie cannot end the session
    ended = ana.post(f"/api/sessions/{session['id']}/end", headers={"Origin": foreign})
    assert ended.status_code == 403
    assert ended.json()["error"].startswith("origin not allowed")  # the edge's replies have the shape of every error
    assert ana.get(f"/api/sessions/{session['id']}").json()["live"] is not None
    assert ana.post("/api/children", json={"code": "C-1"}, headers={"Origin": "null"}).status_code == 403
    assert ana.post("/api/children", json={"code": "C-1"}, headers={"Origin": server.url}).status_code == 201
    ana.close()


def test_a_50_mb_body_is_refused_before_it_is_read(server):
    with socket.create_connection(("127.0.0.1", server.port), timeout=5) as sock:
        sock.sendall(
            f"POST /api/login HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\nContent-Type: application/json\r\n"
            f"Content-Length: {50 * 1024 * 1024}\r\n\r\n".encode()
        )
        began = time.monotonic()
        head = sock.recv(4096).decode("latin-1")  # answered with no byte of the body sent
        assert head.startswith("HTTP/1.1 413"), head
        assert time.monotonic() - began < 2
    # a chunked body is cut off at the cap too
    def chunks():
        for _ in range(60):
            yield b"x" * 100_000

    answer = httpx.post(f"{server.url}/api/login", content=chunks(), headers={"Content-Type": "application/json"})
    assert answer.status_code == 413 and "too large" in answer.json()["error"]


def test_60_concurrent_wrong_logins_run_a_bounded_number_of_checks(server):
    limiter = server.app.state.login_limiter
    before = limiter.checks_run

    def wrong(_):
        return httpx.post(f"{server.url}/api/login", json={"username": "ana", "password": "wrong password!"}, timeout=30).status_code

    with ThreadPoolExecutor(60) as pool:
        codes = list(pool.map(wrong, range(60)))
    ran = limiter.checks_run - before
    assert ran <= 5, ran  # reserved before argon2: the account's 5 from this address, no more
    assert codes.count(401) == ran and codes.count(429) == 60 - ran, codes


def test_a_wrong_password_on_one_account_leaves_another_account_able_to_log_in(server):
    for _ in range(6):
        httpx.post(f"{server.url}/api/login", json={"username": "ana", "password": "wrong password!"})
    assert httpx.post(f"{server.url}/api/login", json={"username": "ana", "password": PASSWORD}).status_code == 429
    assert httpx.post(f"{server.url}/api/login", json={"username": "ben", "password": PASSWORD}).status_code == 200


def test_login_memory_stays_bounded_under_60_concurrent_wrong_logins(tmp_path):
    """In a server process of its own (its memory measured alone): 60 concurrent wrong logins
    for 60 accounts, so only the bounded concurrency keeps argon2's 64 MiB a check in check."""
    url = f"sqlite:///{tmp_path / 'memory.db'}"
    add_therapist(url, "ana")
    port = free_port()
    server = serve_process(port, url, "--engine-workers", "0", prelude="pass")
    try:
        def rss_mb() -> float:
            status = Path(f"/proc/{server.pid}/status").read_text()
            return int(re.search(r"VmHWM:\s+(\d+) kB", status).group(1)) / 1024

        # one check first: the hasher's own first allocation is not the burst's
        httpx.post(f"http://127.0.0.1:{port}/api/login", json={"username": "warm", "password": "not it at all"})
        baseline = rss_mb()

        def wrong(k: int) -> int:
            return httpx.post(f"http://127.0.0.1:{port}/api/login", json={"username": f"user{k}", "password": "wrong password!"}, timeout=60).status_code

        with ThreadPoolExecutor(60) as pool:
            codes = list(pool.map(wrong, range(60)))
        peak = rss_mb()
    finally:
        server.terminate()
        server.wait(10)
    print(f"login burst: peak RSS {peak:.0f} MB, baseline {baseline:.0f} MB, answers {sorted(set(codes))}")
    assert peak - baseline < 200, (baseline, peak)
    assert set(codes) <= {401, 429}


def test_the_owner_can_always_watch_and_play_sockets_are_capped(server):
    ana = server.login("ana")
    session = ana.post("/api/sessions", json={"level": "reach-the-star"}).json()
    cookie = f"bindbot_session={ana.cookies['bindbot_session']}"
    players = [connect(f"{server.ws_url}/ws/play/{session['code']}") for _ in range(2)]
    try:
        for ws in players:
            assert json.loads(ws.recv(timeout=5))["type"] == "hello"
        with connect(f"{server.ws_url}/ws/play/{session['code']}") as third:  # past the cap of 2
            assert "limit" in json.loads(third.recv(timeout=5))["error"]
            with pytest.raises(ConnectionClosed) as closed:
                third.recv(timeout=5)
            assert closed.value.rcvd.code == 4503
        with connect(f"{server.ws_url}/ws/sessions/{session['id']}", additional_headers={"Cookie": cookie}) as owner:
            assert json.loads(owner.recv(timeout=5))["role"] == "therapist"
    finally:
        for ws in players:
            ws.close()
        ana.close()


def test_live_sessions_are_capped_per_therapist(server):
    ana, ben = server.login("ana"), server.login("ben")
    for _ in range(3):
        assert ana.post("/api/sessions", json={}).status_code == 201
    refused = ana.post("/api/sessions", json={})
    assert refused.status_code == 429 and "per therapist" in refused.json()["detail"]
    assert ben.post("/api/sessions", json={}).status_code == 201  # others are not held up
    assert len(ana.get("/api/sessions").json()) == 3  # the refused start recorded nothing
    ana.close()
    ben.close()


def test_rest_commands_share_the_sockets_budget(server):
    ana = server.login("ana")
    session = ana.post("/api/sessions", json={"level": "free-play"}).json()
    codes = [ana.post(f"/api/sessions/{session['id']}/commands", json={"stop": True}).status_code for _ in range(25)]
    assert codes[:20] == [200] * 20 and codes.count(429) >= 3, codes
    with connect(f"{server.ws_url}/ws/play/{session['code']}") as ws:
        json.loads(ws.recv(timeout=5))
        ws.send(json.dumps({"stop": True}))
        while True:
            message = json.loads(ws.recv(timeout=5))
            if message["type"] != "frame":
                break
        assert "too many commands" in message["error"]  # the session's budget was spent over REST
    ana.close()


def test_a_play_code_sees_no_profile_titles_or_therapist_notes(server):
    ana = server.login("ana")
    level = {"name": "kims-room", "title": "Find the star", "description": "Kim startles at loud noises; note for me", "arena": {"xmin": -0.5, "ymin": -0.3, "xmax": 1.0, "ymax": 1.0}, "items": [{"kind": "target", "x": 0.5, "y": 0.5}]}
    profile = {"name": "kims-late-vision", "visual_delay_s": 0.8}
    session = ana.post("/api/sessions", json={"level": level, "profile": profile}).json()
    info = httpx.get(f"{server.url}/api/play/{session['code']}").json()
    texts = [json.dumps(info)]
    with connect(f"{server.ws_url}/ws/play/{session['code']}") as ws:
        texts.append(ws.recv(timeout=5))  # hello
        ws.send(json.dumps({"go": True}))
        for _ in range(15):
            texts.append(ws.recv(timeout=5))
        ana.post(f"/api/sessions/{session['id']}/commands", json={"tune": {"window_s": 1.0}})
        for _ in range(15):
            texts.append(ws.recv(timeout=5))
    seen = "\n".join(texts)
    assert "Find the star" in seen  # the title is what the child's page shows
    for secret in ("kims-late-vision", "startles", "visual_delay_s", "profile_changed", "window_s"):
        assert secret not in seen, secret
    ana.close()


def test_connections_that_never_send_a_request_are_closed(server, monkeypatch):
    import app.web.edge as edge

    monkeypatch.setattr(edge, "HEAD_TIMEOUT_S", 0.5)
    silent = socket.create_connection(("127.0.0.1", server.port), timeout=5)
    half = socket.create_connection(("127.0.0.1", server.port), timeout=5)
    half.sendall(b"GET /api/health HTTP/1.1\r\nHost: x\r\n")  # a head that never ends (slowloris)
    try:
        time.sleep(1.5)
        for sock in (silent, half):
            assert sock.recv(100) == b""  # closed by the server
    finally:
        silent.close()
        half.close()
    assert httpx.get(f"{server.url}/api/health").status_code == 200


def test_running_out_of_file_descriptors_refuses_new_connections_without_a_log_storm(tmp_path):
    """A server with a 256-file limit and 400 idle connections: past its cap new connections get
    one 503 line and are closed; the log has a handful of lines, not thousands; once the idle
    ones are gone it serves again."""
    url = f"sqlite:///{tmp_path / 'fds.db'}"
    add_therapist(url, "ana")
    port = free_port()
    server = serve_process(port, url, "--engine-workers", "1", prelude="import resource; resource.setrlimit(resource.RLIMIT_NOFILE, (256, 256))")
    sockets = []
    try:
        refused = 0
        for _ in range(400):
            sock = socket.create_connection(("127.0.0.1", port), timeout=5)
            sockets.append(sock)
        for sock in sockets[-100:]:
            sock.settimeout(2)
            try:
                if sock.recv(64).startswith(b"HTTP/1.1 503"):
                    refused += 1
            except (TimeoutError, ConnectionError):
                pass
        assert refused >= 50, refused
        for sock in sockets:
            sock.close()
        sockets = []
        time.sleep(0.5)
        assert httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=5).json()["status"] == "ok"
    finally:
        for sock in sockets:
            sock.close()
        server.terminate()
        try:
            _, stderr = server.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            server.kill()
            _, stderr = server.communicate()
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) < 30, lines[:40]
    assert "Too many open files" not in stderr or stderr.count("Too many open files") < 5


def test_an_unknown_host_name_is_refused_on_loopback(tmp_path):
    """DNS rebinding: a page on evil.example whose name now points at 127.0.0.1 sends its own
    Host and Origin, which agree; the server on loopback answers only to loopback's names."""
    url = f"sqlite:///{tmp_path / 'hosts.db'}"
    add_therapist(url, "ana")
    with live_server(url, engine_workers=0, allowed_hosts=("127.0.0.1", "localhost", "::1")) as server:
        rebound = {"Host": f"evil.example:{server.port}", "Origin": f"http://evil.example:{server.port}"}
        assert httpx.get(f"{server.url}/api/health", headers=rebound).status_code == 400
        assert httpx.post(f"{server.url}/api/login", json={"username": "ana", "password": PASSWORD}, headers=rebound).status_code == 400
        with pytest.raises(InvalidStatus):
            connect(f"{server.ws_url}/ws/play/ABCDEFGH", additional_headers={"Host": f"evil.example:{server.port}"})
        assert httpx.get(f"http://localhost:{server.port}/api/health").status_code == 200
        assert httpx.get(f"{server.url}/api/health").status_code == 200
