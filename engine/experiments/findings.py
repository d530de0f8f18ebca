"""A finding: the paper's claim, what we measured, and whether the data reproduce it."""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Finding:
    experiment: str
    claim: str  # the paper's claim, as the figures show it
    check: str  # the test applied to the data
    measured: str  # the numbers the check used
    reproduced: bool

    def as_dict(self) -> dict:
        return asdict(self)
