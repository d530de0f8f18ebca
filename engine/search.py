"""Searching for a target the robot has no percept of: scan, then move on, then scan again.

A scan turns the robot on the spot (counter-clockwise) through one full revolution, so the camera
sweeps the whole arena from there, and on to a random heading inside the field's range (the
directions the robot can represent, where targets are expected). Then the robot explores: it
follows its field's decision, which without vision is its own heading, so it drives straight on
(avoiding obstacles) for ``explore_s`` before the next scan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SearchParams:
    scan_rate: float = 1.5  # rad/s while scanning
    explore_s: float = 3.0


class Search:
    def __init__(self, params: SearchParams, rng: np.random.Generator, heading_range_deg: tuple[float, float]) -> None:
        self.params = params
        self.heading_range_deg = heading_range_deg
        self.rng = rng
        self.active = False
        self._scan_left = 0.0
        self._explore_left = 0.0

    def stop(self) -> None:
        """A percept arrived: the next search starts with a fresh scan."""
        self.active = False

    def turn_rate(self, dt: float, heading_deg: float) -> float | None:
        """This step's scan turn rate, or None while exploring (follow the field's decision)."""
        if not self.active:
            self.active = True
            self._start_scan(heading_deg)
        if self._scan_left > 0:
            self._scan_left -= self.params.scan_rate * dt
            if self._scan_left <= 0:
                self._explore_left = self.params.explore_s
            return self.params.scan_rate
        self._explore_left -= dt
        if self._explore_left <= 0:
            self._start_scan(heading_deg)
        return None

    def _start_scan(self, heading_deg: float) -> None:
        goal = float(self.rng.uniform(*self.heading_range_deg))
        self._scan_left = 2 * math.pi + math.radians((goal - heading_deg) % 360.0)
