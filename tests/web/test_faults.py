"""Faults against a real uvicorn with real engine worker processes: another program locking the
SQLite file, a full disk (a real tmpfs when this machine lets us mount one), a read-only store,
and a SIGKILLed engine worker. In each: the stream and /api/health keep going, a command is
either acknowledged and recorded or refused and not applied, and the record has every event
in order with no number skipped or used twice."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import httpx
import pytest
from websockets.sync.client import connect

from support import add_therapist, live_server, wait_until

# timing-sensitive (frame gaps and /api/health under 100 ms while the lock is held):
# `make test` runs the serial tests alone, after the parallel run (the Makefile)
pytestmark = pytest.mark.serial

LOCK_SCRIPT = """
import sqlite3, sys, time
connection = sqlite3.connect(sys.argv[1], isolation_level=None, timeout=30)
connection.execute("BEGIN IMMEDIATE")
print("locked", flush=True)
time.sleep(float(sys.argv[2]))
connection.execute("ROLLBACK")
print("released", flush=True)
"""


class FrameClock(threading.Thread):
    """A play-code watcher that notes when each frame arrives."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.url, self.arrivals, self.frames = url, [], []
        self.stopping = threading.Event()
        self.ready = threading.Event()

    def run(self) -> None:
        with connect(self.url) as ws:
            while not self.stopping.is_set():
                try:
                    message = json.loads(ws.recv(timeout=1))
                except TimeoutError:
                    continue
                if message["type"] == "frame":
                    self.arrivals.append(time.monotonic())
                    self.frames.append(message)
                    self.ready.set()

    def max_gap(self, start: float, end: float) -> float:
        times = [t for t in self.arrivals if start <= t <= end]
        assert len(times) > 10, "no frames in the window"
        return max(b - a for a, b in zip(times, times[1:]))


class HealthProbe(threading.Thread):
    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.url, self.samples = url, []
        self.stopping = threading.Event()

    def run(self) -> None:
        with httpx.Client(base_url=self.url, timeout=5) as client:
            while not self.stopping.is_set():
                began = time.monotonic()
                answer = client.get("/api/health").json()
                self.samples.append((began, time.monotonic() - began, answer))
                time.sleep(0.05)

    def worst(self, start: float, end: float) -> float:
        return max(latency for began, latency, _ in self.samples if start <= began <= end)

    def kinds(self) -> set[str]:
        return {answer["store"]["kind"] for _, _, answer in self.samples}


def command(ws, data: dict, timeout: float = 5.0) -> dict:
    ws.send(json.dumps({"ref": 1, "command": data}))
    deadline = time.monotonic() + timeout
    while True:
        message = json.loads(ws.recv(timeout=max(deadline - time.monotonic(), 0.01)))
        if message["type"] in ("ack", "error", "refused"):
            return message


def recorded_events(path: Path, session_id: int) -> list[tuple[int, str, dict]]:
    with sqlite3.connect(path) as db:
        rows = db.execute("SELECT seq, type, data FROM events WHERE session_id = ? ORDER BY seq", (session_id,)).fetchall()
    return [(seq, kind, json.loads(data)) for seq, kind, data in rows]


def health(server) -> dict:
    return httpx.get(f"{server.url}/api/health", timeout=5).json()


@contextmanager
def playing(server, level: str = "free-play") -> Iterator[tuple[dict, object, httpx.Client]]:
    """A live session with a target far away (the robot drives for a while) and a play-code
    socket to command it."""
    client = server.login("ana")
    session = client.post("/api/sessions", json={"level": level, "seed": 4}).json()
    with connect(f"{server.ws_url}/ws/play/{session['code']}") as ws:
        assert command(ws, {"place": {"kind": "target", "x": 0.8, "y": 0.8}})["type"] == "ack"
        assert command(ws, {"go": True})["type"] == "ack"
        yield session, ws, client
    client.close()


REST_PLACE = {"place": {"kind": "box", "x": 0.65, "y": 0.95, "width": 0.05, "height": 0.05}}


def places(k: int) -> dict:
    """The k-th box of a test: in a row along the top wall, far from the robot's way."""
    return {"place": {"kind": "box", "x": round(-0.4 + 0.1 * k, 3), "y": 0.9, "width": 0.05, "height": 0.05}}


def check_record(path: Path, session_id: int, acked: list[dict], refused: list[dict]) -> list[tuple[int, str, dict]]:
    """Every event numbered 0..n-1 once; every acknowledged command's events recorded, no
    refused command's."""
    events = recorded_events(path, session_id)
    assert [seq for seq, _, _ in events] == list(range(len(events))), "an event number is missing or repeated"
    commands = [_signature(data["command"]) for _, _, data in events if "command" in data]
    for sent in acked:
        assert _signature(sent) in commands, f"acknowledged but not recorded: {sent}"
    for sent in refused:
        assert _signature(sent) not in commands, f"refused but recorded: {sent}"
    return events


def _signature(command: dict) -> tuple:
    """A command as sent or as recorded (the record spells out the defaults, e.g. angle_deg)."""
    (key, value), = command.items()
    if isinstance(value, dict):
        return (key, *(value.get(name) for name in ("kind", "id", "x", "y")))
    return (key, value)


# ---------------------------------------------------------------------------------- a lock
def test_an_external_sqlite_lock_held_10_s_stalls_no_frame_and_loses_no_event(tmp_path):
    path = tmp_path / "locked.db"
    url = f"sqlite:///{path}"
    add_therapist(url, "ana")
    with live_server(url, engine_workers=1) as server, playing(server) as (session, ws, client):
        clock = FrameClock(f"{server.ws_url}/ws/play/{session['code']}")
        probe = HealthProbe(server.url)
        clock.start()
        probe.start()
        clock.ready.wait(5)
        time.sleep(0.5)
        locker = subprocess.Popen([sys.executable, "-c", LOCK_SCRIPT, str(path), "10"], stdout=subprocess.PIPE, text=True)
        assert locker.stdout.readline().strip() == "locked"
        began = time.monotonic()
        acked, refused, replies = [], [], []
        for k in range(5):  # commands while the lock is held: each answered promptly
            sent = time.monotonic()
            answer = command(ws, places(k))
            replies.append((answer["type"], time.monotonic() - sent, answer.get("store")))
            (acked if answer["type"] == "ack" else refused).append(places(k))
            time.sleep(1.5)
        assert locker.stdout.readline().strip() == "released"
        ended = time.monotonic()
        locker.wait(5)
        wait_until(lambda: health(server)["status"] == "ok", what="the store to recover")
        after = {"place": {"kind": "box", "x": 0.4, "y": 0.9, "width": 0.05, "height": 0.05}}
        assert command(ws, after)["type"] == "ack"  # the session recovered with the store
        acked.append(after)
        time.sleep(0.3)
        clock.stopping.set()
        probe.stopping.set()
        clock.join(5)
        probe.join(5)
        gap = clock.max_gap(began, ended)
        worst_health = probe.worst(began, ended)
        assert client.post(f"/api/sessions/{session['id']}/end").status_code == 200
    print(f"lock: max frame gap {gap * 1000:.0f} ms, worst /api/health {worst_health * 1000:.0f} ms, replies {replies}")
    assert gap < 0.100, gap
    assert worst_health < 0.100, worst_health
    assert refused, "no command was refused during the lock: the test did not hit it"
    assert all(latency < 2.0 for _, latency, _ in replies), replies  # refused promptly, not after the lock
    assert {kind for kind, _, store in replies if kind == "error"} <= {"error"} and any(store == "locked" for *_, store in replies)
    assert "locked" in probe.kinds()  # the condition was shown, typed
    events = check_record(path, session["id"], acked, refused)
    assert events[-1][1] == "ended"
    _shown_as_recorded(clock.frames, events, refused)


def _shown_as_recorded(frames: list[dict], events: list[tuple[int, str, dict]], refused: list[dict]) -> None:
    """A page saw no refused command take effect (a pending command's effect was shown, then
    taken back), and every event it saw is the one recorded under its seq (the refused command's
    seq, shown, went to the next real event, which the pages, dropping seen seqs, never showed)."""
    where = {(c["place"]["x"], c["place"]["y"]) for c in refused}
    for frame in frames:
        seen = {(item["x"], item["y"]) for item in frame.get("items", [])}
        assert not seen & where, f"frame {frame['frame']} showed a refused command's piece at {seen & where}"
    recorded = {seq: (kind, data) for seq, kind, data in events}
    for frame in frames:
        for event in frame["events"]:
            kind, data = recorded[event["seq"]]
            assert event["type"] == kind and all(event[key] == value for key, value in data.items()), (event, kind, data)


# ---------------------------------------------------------------------------------- a full disk
def _mount_tmpfs(where: Path, size: str) -> bool:
    where.mkdir()
    result = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True)
    return result.returncode == 0


def _fill(where: Path) -> Path:
    """Fill the filesystem: a file grown until the disk says no."""
    filler = where / "filler"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT)
    try:
        while True:
            os.write(fd, b"\0" * 4096)
    except OSError:  # ENOSPC: full
        pass
    finally:
        os.close(fd)
    return filler


@contextmanager
def watching_health(server) -> Iterator[HealthProbe]:
    probe = HealthProbe(server.url)
    probe.start()
    try:
        yield probe
    finally:
        probe.stopping.set()
        probe.join(5)


def _run_store_fault(server, path: Path, fault_on, fault_off, kind: str, rest_must_fail: bool = True) -> None:
    # /api/health is watched throughout: under SQLite's page limit the condition lasts only until
    # the writer's next probe (an update of the heartbeat row needs no new page; ~0.25 s after the
    # failed write), too short to be caught by polling after the fact on a loaded machine
    with playing(server) as (session, ws, client), watching_health(server) as probe:
        time.sleep(0.3)
        fault_on()
        acked, refused = [], []
        answers = []
        for k in range(30):  # until two are refused (a page with room may take a few more rows)
            answer = command(ws, places(k % 14) if k < 14 else {"place": {"kind": "box", "x": round(-0.4 + 0.1 * (k - 14), 3), "y": 0.8, "width": 0.05, "height": 0.05}})
            answers.append(answer)
            sent = places(k % 14) if k < 14 else {"place": {"kind": "box", "x": round(-0.4 + 0.1 * (k - 14), 3), "y": 0.8, "width": 0.05, "height": 0.05}}
            (acked if answer["type"] == "ack" else refused).append(sent)
            if len(refused) >= 2:
                break
            time.sleep(0.1)
        rest = client.post("/api/children", json={"code": "C-9", "nickname": "Lu"})
        rest_command = client.post(f"/api/sessions/{session['id']}/commands", json=REST_PLACE)
        wait_until(lambda: kind in probe.kinds(), what=f"/api/health to say the store is {kind}")
        snapshot_during = server.ask(session["id"])
        fault_off()
        wait_until(lambda: health(server)["status"] == "ok", what="the store to recover")
        after = {"place": {"kind": "box", "x": 0.9, "y": -0.2, "width": 0.05, "height": 0.05}}  # a spot no box took (pieces never stack)
        assert command(ws, after)["type"] == "ack"
        acked.append(after)
        snapshot = server.ask(session["id"])
        assert client.post(f"/api/sessions/{session['id']}/end").status_code == 200
    assert refused, f"no command was refused: {answers}"
    assert all(a["type"] == "error" and a["store"] == kind for a in answers if a["type"] != "ack"), answers
    if rest_must_fail:
        assert rest.status_code == 503 and rest.json()["store"]["kind"] == kind, rest.text
    else:  # SQLite's page limit fails only a write that needs a new page: a small one may fit
        assert rest.status_code in (201, 503), rest.text
    # a live command is refused while the condition stands, whatever its size
    assert rest_command.status_code == 503 and rest_command.json()["store"]["kind"] == kind, rest_command.text
    assert snapshot_during["state"] == "running"  # flagged, not dropped
    # nothing applied that is not recorded: the session has exactly the boxes that were acknowledged
    boxes = {(item["x"], item["y"]) for item in snapshot["items"] if item["kind"] == "box"}
    assert boxes == {(c["place"]["x"], c["place"]["y"]) for c in acked}, (boxes, acked)
    check_record(path, session["id"], acked, refused + [REST_PLACE])


@pytest.mark.parametrize("how", ["tmpfs", "page-limit"])
def test_a_full_disk_gives_503s_and_error_frames_and_applies_nothing_unrecorded(tmp_path, monkeypatch, how):
    """A real full filesystem (a 4 MB tmpfs filled up) where this machine lets us mount one,
    and everywhere SQLite's own page limit, which fails a growing write with the same
    SQLITE_FULL."""
    mount = tmp_path / "disk"
    mounted = how == "tmpfs" and _mount_tmpfs(mount, "4m")
    if how == "tmpfs" and not mounted:
        pytest.skip("cannot mount a tmpfs here (not root?); the page-limit case makes the same fault")
    if mounted:
        path = mount / "records.db"
        state = {}

        def fault_on():
            state["filler"] = _fill(mount)

        def fault_off():
            state["filler"].unlink()
    else:  # no mount here: SQLite's own page limit makes the same SQLITE_FULL
        faults = tmp_path / "faults.json"
        monkeypatch.setenv("BINDBOT_STORE_FAULTS", str(faults))
        path = tmp_path / "records.db"

        def fault_on():
            faults.write_text(json.dumps({"full": True}))

        def fault_off():
            faults.write_text("{}")

    url = f"sqlite:///{path}"
    try:
        add_therapist(url, "ana")
        with live_server(url, engine_workers=1) as server:
            _run_store_fault(server, path, fault_on, fault_off, "full", rest_must_fail=mounted)
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(mount)], capture_output=True)


def test_a_read_only_store_gives_503s_and_error_frames_and_applies_nothing_unrecorded(tmp_path, monkeypatch):
    """Read-only by SQLite's own query_only mode (a fault-injecting store: this test runs as
    root, for whom file modes do not stop a write, and a mount cannot be made read-only under
    an open database)."""
    faults = tmp_path / "faults.json"
    monkeypatch.setenv("BINDBOT_STORE_FAULTS", str(faults))
    path = tmp_path / "records.db"
    url = f"sqlite:///{path}"
    add_therapist(url, "ana")
    with live_server(url, engine_workers=1) as server:
        _run_store_fault(
            server, path,
            lambda: faults.write_text(json.dumps({"read_only": True})),
            lambda: faults.write_text("{}"),
            "read-only",
        )


# ---------------------------------------------------------------------------------- a killed worker
def test_a_sigkilled_engine_worker_has_its_sessions_interrupted_and_new_sessions_start(tmp_path):
    path = tmp_path / "killed.db"
    url = f"sqlite:///{path}"
    add_therapist(url, "ana")
    with live_server(url, engine_workers=1) as server, playing(server) as (session, ws, client):
        shard = server.app.state.live.shards[0]
        pid = shard.pid
        assert pid is not None and pid != os.getpid()
        os.kill(pid, signal.SIGKILL)
        messages = []
        with pytest.raises(Exception):  # the watcher is told, then the socket closes
            while True:
                messages.append(json.loads(ws.recv(timeout=5)))
        assert any(m["type"] == "error" and "interrupted" in m["error"] for m in messages), messages[-3:]
        wait_until(lambda: client.get(f"/api/sessions/{session['id']}").json()["state"] == "interrupted", what="the record to be interrupted")
        wait_until(lambda: health(server)["engine_workers"] == 1, what="a new worker")
        assert server.app.state.live.shards[0].pid != pid
        fresh = client.post("/api/sessions", json={"level": "reach-the-star"})
        assert fresh.status_code == 201, fresh.text
        with connect(f"{server.ws_url}/ws/play/{fresh.json()['code']}") as other:
            assert json.loads(other.recv(timeout=5))["type"] == "hello"
            assert command(other, {"go": True})["type"] == "ack"
        events = recorded_events(path, session["id"])
        assert [seq for seq, _, _ in events] == list(range(len(events)))
        assert events[-1][1] == "interrupted" and "stopped" in events[-1][2]["reason"]
