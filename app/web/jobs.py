"""Slow work off the web process: comparisons (two headless games) and the summary and progress
pictures (matplotlib) run in a pool of processes, at most ``per_user`` at a time for one
therapist, so one therapist's clicks cannot hold up everyone's pictures or the live sessions.

The functions below are what the pool runs; they take and return plain data.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import tempfile
import threading
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Callable

from app.web.live import Refused

PER_USER = 2
PARENT_CHECK_S = 1.0


def _end_with_parent(parent_pid: int) -> None:
    """Each pool worker's initializer: the worker ends once the web process is gone. A SIGKILLed
    server cannot shut its pool down, and a spawned worker would otherwise wait on its queue for
    ever (with its resource tracker), one pair more after every crash."""

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_CHECK_S)
        os._exit(0)

    threading.Thread(target=watch, name="end-with-parent", daemon=True).start()


class Jobs:
    def __init__(self, workers: int | None = None, per_user: int = PER_USER) -> None:
        self.workers = workers or max(1, min(4, os.cpu_count() or 1))
        self.per_user = per_user
        self._pool: ProcessPoolExecutor | None = None
        self._running: Counter[str] = Counter()

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:  # made on first use: most servers never draw a picture
            self._pool = ProcessPoolExecutor(
                self.workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_end_with_parent,
                initargs=(os.getpid(),),
            )
        return self._pool

    async def run(self, user: str, function: Callable[..., Any], *args: Any) -> Any:
        """``function(*args)`` in the pool; 429 while ``user`` already has ``per_user`` running."""
        if self._running[user] >= self.per_user:
            raise Refused(
                f"you already have {self.per_user} comparisons or pictures being made (one asked by a page since closed or "
                "reloaded still counts until it is done, a few seconds); wait for them and try again",
                status=429,
            )
        self._running[user] += 1
        try:
            return await asyncio.wrap_future(self._executor().submit(function, *args))
        finally:
            self._running[user] -= 1

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None


# ---------------------------------------------------------------------- what the pool runs
def _png(draw: Callable[[Path], None]) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "picture.png"
        draw(path)
        return path.read_bytes()


def summary_png(result: Any) -> bytes:
    from game.summary import session_figure

    return _png(lambda path: session_figure(path, result))


def summary_png_of_record(record: dict[str, Any]) -> bytes:
    """A finished session's picture: replayed from its record (exact: the engine is deterministic)."""
    from game.replay import replay_record

    return summary_png(replay_record(record))


def progress_png(data: dict[str, Any]) -> bytes:
    from game.summary import progress_figure

    return _png(lambda path: progress_figure(path, data))


def comparison(level: dict[str, Any], profile_a: dict[str, Any], profile_b: dict[str, Any], seed: int, picture: bool) -> dict[str, Any]:
    """Play ``level`` under both profiles (go at t = 0, until reached or the time limit)."""
    import base64

    from app.web.routes.compare import result_json
    from game.compare import compare
    from game.profiles import parse_profile
    from game.script import parse_script

    script = parse_script({"level": level, "seed": seed, "timeline": [{"t": 0.0, "go": True}], "until": "reached"})
    pair = compare(script, parse_profile(profile_a, "profile_a"), parse_profile(profile_b, "profile_b"))
    answer = {"summary": pair.summary(), "a": result_json(pair.a), "b": result_json(pair.b), "picture": None}
    if pair.a.arm is not None:  # an arm level: its geometry, to draw each side's arm as the live view does
        answer["arm"] = pair.a.arm
    if picture:
        from game.summary import comparison_figure

        answer["picture"] = base64.b64encode(_png(lambda path: comparison_figure(path, pair))).decode("ascii")
    return answer
