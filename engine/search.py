"""Searching, when the field gives no decision: scan, move on to new ground, scan again.

No decision means no target percept, or a target the field cannot represent (its direction
outside the field's 0-180 degrees). A scan turns the robot on the spot (counter-clockwise)
through one full revolution, so the camera sweeps the arena from there; then it turns on to the
heading of the next exploration leg and drives straight on (avoiding obstacles) for
``explore_s`` before the next scan. Any decision ends the search.

The leg heads for new ground: the robot remembers, from odometry, how long it has spent in each
cell of a coarse grid, and of a ring of candidate headings takes the one whose next metre it
has visited least (ties broken at random). Without that memory a random walk keeps returning to
the same corners. When the robot sees the target but its direction lies outside the field's
range (the field cannot represent it, so no decision forms), the leg backs off: only headings
within 60 degrees of the opposite of the range's middle are candidates, which bring the target
back into the range.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SearchParams:
    scan_rate: float = 3.0  # rad/s while scanning (the e-puck turns at up to 4.9 rad/s)
    explore_s: float = 5.0
    cell_m: float = 0.1  # grid of the visit memory
    lookahead_m: float = 1.0  # how far ahead a candidate heading is judged
    candidates: int = 16  # headings considered for the next leg


BACK_OFF_SPREAD_DEG = 60.0


class Search:
    def __init__(self, params: SearchParams, rng: np.random.Generator, field_range_deg: tuple[float, float]) -> None:
        self.params = params
        self.field_range_deg = field_range_deg
        self.rng = rng
        self.active = False
        self._phase = "scan"
        self._left = 0.0  # radians still to turn (scan, turn) or seconds to drive (explore)
        self._saw_unrepresentable = False
        self._visits: defaultdict[tuple[int, int], int] = defaultdict(int)
        self._samples = np.arange(1, int(params.lookahead_m / params.cell_m) + 1) * params.cell_m

    def visit(self, x: float, y: float) -> None:
        """Record where the robot is (its odometry estimate); called every step."""
        cell = self.params.cell_m
        self._visits[(math.floor(x / cell), math.floor(y / cell))] += 1

    def stop(self) -> None:
        """A decision arrived: the next search starts with a fresh scan."""
        self.active = False

    def turn_rate(self, dt: float, x: float, y: float, heading_deg: float, target_deg: float | None = None) -> float | None:
        """This step's turn rate (rad/s) while scanning or turning to the next leg, or None while
        exploring (drive straight on). ``target_deg``: the direction of a target the robot
        perceives, None if none."""
        if not self.active:
            self.active = True
            self._begin("scan", 2 * math.pi)
        if target_deg is not None and not self._in_range(target_deg):
            self._saw_unrepresentable = True
        if self._phase == "explore":
            self._left -= dt
            if self._left > 0:
                return None
            self._begin("scan", 2 * math.pi)
        self._left -= self.params.scan_rate * dt
        if self._left <= 0:
            if self._phase == "scan":
                # the sweep is done: now pick the next leg, knowing what was seen
                goal = self._least_visited_heading(x, y, back_off=self._saw_unrepresentable)
                self._saw_unrepresentable = False
                self._begin("turn", math.radians((goal - heading_deg) % 360.0))
            else:
                self._begin("explore", self.params.explore_s)
        return self.params.scan_rate

    def _begin(self, phase: str, amount: float) -> None:
        self._phase = phase
        self._left = amount

    def _in_range(self, direction_deg: float) -> bool:
        start, end = self.field_range_deg
        return (direction_deg - start) % 360.0 <= end - start

    def _least_visited_heading(self, x: float, y: float, back_off: bool) -> float:
        p = self.params
        offset = float(self.rng.uniform(0.0, 360.0 / p.candidates))
        headings = offset + np.arange(p.candidates) * (360.0 / p.candidates)
        if back_off:
            # away from the field's range, the opposite of its middle direction: that brings a
            # target seen beyond the range back into it soonest
            start, end = self.field_range_deg
            back = 0.5 * (start + end) + 180.0
            headings = headings[np.abs((headings - back + 180.0) % 360.0 - 180.0) <= BACK_OFF_SPREAD_DEG]
        scores = []
        for heading in headings:
            c, s = math.cos(math.radians(heading)), math.sin(math.radians(heading))
            scores.append(
                sum(self._visits.get((math.floor((x + d * c) / p.cell_m), math.floor((y + d * s) / p.cell_m)), 0) for d in self._samples)
            )
        scores = np.array(scores)
        best = np.flatnonzero(scores == scores.min())
        return float(headings[best[int(self.rng.integers(len(best)))]])
