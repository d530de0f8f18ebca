"""`bindbot serve` stopped with Ctrl-C in a real process: twice in a row (a forced stop), and
with its records locked by another program. Either way the process and all its children end,
no traceback is logged, the watchers are told the server is stopping, and what could not be
recorded as ended is said so and marked interrupted at the next start."""

from __future__ import annotations

import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import httpx
import psutil
from websockets.sync.client import connect

from support import PASSWORD, add_therapist

ROOT = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class Served:
    """`bindbot serve` in a process of its own, with one therapist and some live sessions."""

    def __init__(self, tmp_path: Path, sessions: int = 3, *, own_group: bool = False) -> None:
        self.db = tmp_path / "served.db"
        self.url = f"sqlite:///{self.db}"
        add_therapist(self.url, "ana")
        self.port = _free_port()
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        self.process = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "serve", "--port", str(self.port), "--viser-port", "0", "--engine-workers", "1", "--database", self.url],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            start_new_session=own_group,  # as a service manager starts it, which signals the whole group
        )
        base = f"http://127.0.0.1:{self.port}"
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(f"{base}/api/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert self.process.poll() is None and time.monotonic() < deadline, self.process.stderr.read()
            time.sleep(0.1)
        self.client = httpx.Client(base_url=base, timeout=20)
        self.client.post("/api/login", json={"username": "ana", "password": PASSWORD}).raise_for_status()
        self.sessions = [self.client.post("/api/sessions", json={"level": "reach-the-star"}).json() for _ in range(sessions)]
        self.children = psutil.Process(self.process.pid).children(recursive=True)

    def watch(self, session: dict):
        ws = connect(f"ws://127.0.0.1:{self.port}/ws/play/{session['code']}")
        assert json.loads(ws.recv(timeout=10))["type"] == "hello"
        return ws

    def stop(self, *signals: int) -> tuple[str, str]:
        for sig in signals:
            self.process.send_signal(sig)
            time.sleep(0.1)
        out, err = self.process.communicate(timeout=60)
        self.client.close()
        _, alive = psutil.wait_procs(self.children, timeout=15)
        assert not alive, f"left behind: {[(p.pid, p.name()) for p in alive]}"
        return out, err

    def states(self) -> list[str]:
        listing = subprocess.run([sys.executable, "-m", "app.cli", "sessions", "list", "--json", "--database", self.url],
                                 env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True, timeout=120)
        assert listing.returncode == 0, listing.stderr
        return sorted(row["state"] for row in json.loads(listing.stdout))


def last_message(ws) -> dict:
    last = None
    try:
        while True:
            last = json.loads(ws.recv(timeout=15))
    except Exception:  # the socket closed after its last message
        pass
    return last


def test_a_second_ctrl_c_still_stops_every_part_of_the_server_without_a_traceback(tmp_path):
    served = Served(tmp_path)
    ws = served.watch(served.sessions[0])
    out, err = served.stop(signal.SIGINT, signal.SIGINT)
    assert served.process.returncode in (0, 130) and "Traceback" not in err, err  # 130: stopped by SIGINT
    assert last_message(ws)["type"] in ("closed", "frame")  # told, or cut by the forced stop
    assert set(served.states()) <= {"finished", "interrupted"}  # none left running


def test_ctrl_c_with_the_records_locked_says_what_was_not_recorded_and_tells_the_watchers(tmp_path):
    served = Served(tmp_path)
    ws = served.watch(served.sessions[0])
    holder = sqlite3.connect(served.db, timeout=5, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    try:
        out, err = served.stop(signal.SIGINT)  # ending each session needs a write: refused
    finally:
        holder.execute("COMMIT")
        holder.close()
    assert "3 live session(s) could not be recorded as ended" in err and "Traceback" not in err, err
    assert "recorded as ended" not in out
    assert last_message(ws) == {"type": "closed", "reason": "the server is shutting down", "why": "server"}
    assert served.states() == ["interrupted"] * 3  # the next start marks them


def test_sigterm_to_the_whole_process_group_ends_every_session_as_finished(tmp_path):
    """systemd's stop (KillMode=control-group), `timeout` or a container's init send SIGTERM to
    every process of the server's group: the engine worker died of it first, so its sessions
    were recorded "interrupted" (no summary, no stars) and the watchers were told the engine had
    crashed. The worker leaves the signal to the web process, which ends them as Ctrl-C does."""
    served = Served(tmp_path, own_group=True)
    ws = served.watch(served.sessions[0])
    os.killpg(served.process.pid, signal.SIGTERM)
    out, err = served.stop()
    assert "Traceback" not in err, err
    assert last_message(ws) == {"type": "closed", "reason": "the server is shutting down", "why": "server"}
    assert served.states() == ["finished"] * 3
    # and it says so: uvicorn raised SIGTERM again once stopped, and its default action ended the
    # process before the closing line
    assert served.process.returncode == 143 and "live sessions were recorded as ended" in out, (served.process.returncode, out)


def test_sigterm_with_the_records_locked_says_what_was_not_recorded(tmp_path):
    served = Served(tmp_path, own_group=True)
    holder = sqlite3.connect(served.db, timeout=5, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    try:
        os.killpg(served.process.pid, signal.SIGTERM)
        out, err = served.stop()
    finally:
        holder.execute("COMMIT")
        holder.close()
    assert served.process.returncode == 143 and "3 live session(s) could not be recorded as ended" in err, (served.process.returncode, err)
    assert served.states() == ["interrupted"] * 3  # the next start marks them
