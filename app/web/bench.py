"""The web server's load benchmark: N recorded live sessions, each watched by one WebSocket
client, in the multi-process mode (engine workers, one per core) and the single-process mode
(the engine in the web process), and optionally with one client flooding another session with
commands.

The server runs in its own process (as ``bindbot serve`` would); the watching clients run in
this one, on one asyncio loop; the flooding client in a third process of its own, so its sending
does not slow the watchers' reading. Every frame carries ``sent_at`` (when its engine worker
built it); a frame's latency is its arrival time minus that, so it counts the worker, the pipe
to the web process, the fan-out, the socket and the client's parsing.

    run_server_bench(200, seconds=10, engine_workers=None) -> {"sessions": 200, "fps_per_client": {...}, ...}
    compare_modes([100, 200, 300], seconds=10, flood=True) -> [one row per (N, mode)]
"""

from __future__ import annotations

import asyncio
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

BENCH_LEVEL = "hidden-treasure"  # the robot searches: it drives (and its trail grows) for a while
ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _serve(port: int, sessions: int, database: str, engine_workers: int | None, flood: bool) -> None:
    """The server process: an app with ``sessions`` recorded live sessions already driving (and
    one more for the flooder)."""

    from app.web.live import Limits
    from app.web.main import Settings, create_app
    from app.web.main import server as web_server
    from game.levels import builtin_level
    from game.profiles import builtin_profile

    total = sessions + (1 if flood else 0)
    limits = Limits(max_live_sessions=max(total, 1), max_live_per_therapist=max(total, 1))
    app = create_app(Settings(database_url=database, limits=limits, engine_workers=engine_workers))
    server = web_server(app, "127.0.0.1", port)

    async def main() -> None:
        task = asyncio.create_task(server.serve())
        while not server.started:
            await asyncio.sleep(0.05)
        live, store = app.state.live, app.state.store
        level, profile = builtin_level(BENCH_LEVEL), builtin_profile("typical")
        codes: list[str] = []
        for index in range(total):
            recorder = await asyncio.to_thread(store.start_session, level, profile, index, source="bench")
            session = await live.start(level, profile, seed=index, session_id=recorder.session_id)
            await live.command(session, {"go": True})
            codes.append(session.code)
        print(json.dumps({"codes": codes[:sessions], "flood": codes[sessions] if flood else None}), flush=True)
        await task

    asyncio.run(main())


class _Stamp(msgspec.Struct):
    """All a bench client reads of a message: the rest is skipped unparsed (the clients share the
    machine with the server, so they must cost little)."""

    type: str
    sent_at: float = 0.0
    state: str = ""


_DECODE = msgspec.json.Decoder(_Stamp).decode
_RESET, _GO = json.dumps({"reset": True}), json.dumps({"go": True})


async def _client(url: str, seconds: float, latencies: list[float], counts: list[int], running: list[int], index: int, start_at: float) -> None:
    from websockets.asyncio.client import connect

    async with connect(url, max_size=2**22, compression=None) as ws:
        while time.time() < start_at:
            frame = _DECODE(await ws.recv(decode=False))
            if frame.type == "frame" and frame.state in ("reached", "timeout"):
                await ws.send(_RESET)
                await ws.send(_GO)
        end = start_at + seconds
        while True:
            message = await ws.recv(decode=False)
            now = time.time()
            if now >= end:
                return
            frame = _DECODE(message)
            if frame.type != "frame":
                continue
            counts[index] += 1
            latencies.append(now - frame.sent_at)
            if frame.state == "running":
                running[index] += 1
            if frame.state in ("reached", "timeout"):  # keep the robots driving
                await ws.send(_RESET)
                await ws.send(_GO)


async def _clients(port: int, codes: list[str], seconds: float, start_at: float) -> tuple[list[float], list[int], list[int]]:
    latencies: list[float] = []
    counts = [0] * len(codes)
    running = [0] * len(codes)
    await asyncio.gather(*(_client(f"ws://127.0.0.1:{port}/ws/play/{code}", seconds, latencies, counts, running, i, start_at) for i, code in enumerate(codes)))
    return latencies, counts, running


def flood(port: int, code: str, until: float) -> None:
    """The flooding client (its own process): commands as fast as the socket takes them, never
    reading; when the server closes it (for breaking the rate limit) it tries again a second
    later, as a page that reloads itself would."""
    from websockets.sync.client import connect

    sent = closed = 0
    while time.time() < until:
        try:
            with connect(f"ws://127.0.0.1:{port}/ws/play/{code}", compression=None) as ws:
                while time.time() < until:
                    ws.send('{"stop": true}')
                    sent += 1
        except Exception:
            closed += 1
            time.sleep(1.0)
    print(json.dumps({"sent": sent, "disconnected": closed}), flush=True)


def run_server_bench(sessions: int, seconds: float = 10.0, *, engine_workers: int | None = None, flood_client: bool = False) -> dict[str, Any]:
    """Start a server with ``sessions`` live sessions, watch each with one client for
    ``seconds`` and return frames per second per client and the frame latency."""
    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        database = f"sqlite:///{Path(tmp) / 'bench.db'}"
        code = f"from app.web.bench import _serve; _serve({port}, {sessions}, {database!r}, {engine_workers!r}, {flood_client!r})"
        env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        server = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=ROOT, env=env)
        flooder = None
        try:
            line = server.stdout.readline() if server.stdout else ""
            if not line:
                raise RuntimeError("the benchmark server did not start")
            started = json.loads(line)
            start_at = time.time() + 2.0  # everyone connected and warm before measuring
            cpu = _CpuMeter(server.pid, start_at, seconds)
            if flood_client:
                script = f"from app.web.bench import flood; flood({port}, {started['flood']!r}, {start_at + seconds!r})"
                flooder = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, cwd=ROOT, env=env)
            latencies, counts, running = asyncio.run(_clients(port, started["codes"], seconds, start_at))
            cpu.join()
            flooded = json.loads(flooder.communicate(timeout=30)[0] or "{}") if flooder is not None else None
        finally:
            if flooder is not None and flooder.poll() is None:
                flooder.kill()
            server.terminate()
            try:
                server.wait(timeout=20)
            except subprocess.TimeoutExpired:
                server.kill()
    lat_ms = np.array(latencies) * 1000.0
    fps = np.array(counts) / seconds
    return {
        "sessions": sessions,
        "mode": "single process" if engine_workers == 0 else f"{engine_workers or os.cpu_count()} engine workers",
        "clients": sessions,
        "seconds": seconds,
        "cores": os.cpu_count(),
        "fps_per_client": {"mean": round(float(fps.mean()), 2), "min": round(float(fps.min()), 2), "max": round(float(fps.max()), 2)},
        "latency_ms": {
            "p50": round(float(np.percentile(lat_ms, 50)), 2),
            "p99": round(float(np.percentile(lat_ms, 99)), 2),
            "max": round(float(lat_ms.max()), 2),
        },
        "frames": int(sum(counts)),
        # the share of frames whose robot was driving (stepping 50 times a second): the load is real
        "running_share": round(sum(running) / max(sum(counts), 1), 3),
        "flood": flooded,
        # cores kept busy during the measurement: the server (web process + engine workers) and
        # this process's clients; their sum near the machine's cores means it was saturated
        "cpu_cores_busy": cpu.result,
    }


class _CpuMeter:
    """CPU seconds per second of the server's process tree and of this process, over the
    measured window (read at its start and end by a thread)."""

    def __init__(self, server_pid: int, start_at: float, seconds: float) -> None:
        import threading

        self.result: dict[str, float] = {}
        self._thread = threading.Thread(target=self._run, args=(server_pid, start_at, seconds), daemon=True)
        self._thread.start()

    @staticmethod
    def _times(pid: int) -> tuple[float, float]:
        import psutil

        me = psutil.Process()
        server = psutil.Process(pid)
        tree = [server, *server.children(recursive=True)]
        total = 0.0
        for process in tree:
            try:
                times = process.cpu_times()
                total += times.user + times.system
            except psutil.Error:
                pass
        mine = me.cpu_times()
        return total, mine.user + mine.system

    def _run(self, pid: int, start_at: float, seconds: float) -> None:
        time.sleep(max(start_at - time.time(), 0.0))
        server0, clients0 = self._times(pid)
        time.sleep(seconds)
        server1, clients1 = self._times(pid)
        self.result = {"server": round((server1 - server0) / seconds, 2), "clients": round((clients1 - clients0) / seconds, 2)}

    def join(self) -> None:
        self._thread.join(timeout=30)


def compare_modes(sessions: list[int], seconds: float = 10.0, *, flood_at: int | None = None) -> list[dict[str, Any]]:
    """For each N: the multi-process mode and the single-process mode, one after the other on
    the same machine; with ``flood_at``, also that N with a flooding client (multi-process)."""
    rows = []
    for n in sessions:
        rows.append(run_server_bench(n, seconds, engine_workers=None))
        rows.append(run_server_bench(n, seconds, engine_workers=0))
    if flood_at is not None:
        rows.append(run_server_bench(flood_at, seconds, engine_workers=None, flood_client=True))
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table (for the docs and the closing note)."""
    lines = ["| sessions | mode | flood | fps per client (mean / min) | latency p50 / p99 / max (ms) | driving | cores busy (server + clients) |", "|---:|---|---|---|---|---:|---|"]
    for row in rows:
        flooded = "—" if row["flood"] is None else f"{row['flood']['sent']} sent, {row['flood']['disconnected']} disconnects"
        fps, lat = row["fps_per_client"], row["latency_ms"]
        busy = row.get("cpu_cores_busy") or {}
        lines.append(f"| {row['sessions']} | {row['mode']} | {flooded} | {fps['mean']} / {fps['min']} | {lat['p50']} / {lat['p99']} / {lat['max']} | {row['running_share']:.0%} | {busy.get('server', '?')} + {busy.get('clients', '?')} |")
    return "\n".join(lines)
