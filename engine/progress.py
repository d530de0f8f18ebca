"""One progress bar for long work: tqdm on a terminal, nothing otherwise."""

from __future__ import annotations

from typing import Protocol


class Progress(Protocol):
    def update(self, n: int = 1) -> object: ...

    def close(self) -> object: ...


class _Silent:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def progress_bar(total: int, show: bool, label: str, unit: str = "it") -> Progress:
    if not show:
        return _Silent()
    from tqdm import tqdm

    return tqdm(total=total, desc=label, unit=unit, leave=False)
