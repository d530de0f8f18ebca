"""One progress display for long work: tqdm's bar on a terminal; elsewhere (a log, CI) either
nothing or, with ``log_every_s``, one line that often."""

from __future__ import annotations

import sys
import time
from typing import Protocol, TextIO


class Progress(Protocol):
    def update(self, n: int = 1) -> object: ...

    def note(self, text: str) -> object: ...

    def close(self) -> object: ...


class _Silent:
    def update(self, n: int = 1) -> None:
        pass

    def note(self, text: str) -> None:
        pass

    def close(self) -> None:
        pass


class _Bar:
    def __init__(self, total: int, label: str, unit: str) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=total, desc=label, unit=unit, leave=False)

    def update(self, n: int = 1) -> None:
        self._bar.update(n)

    def note(self, text: str) -> None:
        self._bar.set_postfix_str(text, refresh=False)

    def close(self) -> None:
        self._bar.close()


class PeriodicLog:
    """``label: done/total unit, rate unit/s, ETA, note`` every ``every_s`` seconds, and at the end
    of a run that printed one (a short run prints nothing)."""

    def __init__(self, total: int, label: str, unit: str, every_s: float, stream: TextIO | None = None) -> None:
        self.total, self.label, self.unit, self.every_s = total, label, unit, every_s
        self.stream = stream if stream is not None else sys.stderr
        self.done = 0
        self._note = ""
        self._started = self._last = time.monotonic()

    def update(self, n: int = 1) -> None:
        self.done += n
        if time.monotonic() - self._last >= self.every_s:
            self._print()

    def note(self, text: str) -> None:
        self._note = text

    def close(self) -> None:
        if self._last > self._started:  # a run long enough to have been logged: its last line too
            self._print()

    def _print(self) -> None:
        now = time.monotonic()
        self._last = now
        elapsed = now - self._started
        rate = self.done / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("inf")
        eta = "?" if left == float("inf") else f"{left / 60:.1f} min" if left >= 60 else f"{left:.0f} s"
        note = f", {self._note}" if self._note else ""
        print(f"{self.label}: {self.done}/{self.total} {self.unit}s, {rate:.1f} {self.unit}s/s, ETA {eta}{note}", file=self.stream, flush=True)


def progress_bar(total: int, show: bool, label: str, unit: str = "it", log_every_s: float | None = None) -> Progress:
    """A bar when ``show`` (a terminal); otherwise a line every ``log_every_s``, or nothing."""
    if show:
        return _Bar(total, label, unit)
    if log_every_s is not None:
        return PeriodicLog(total, label, unit, log_every_s)
    return _Silent()
