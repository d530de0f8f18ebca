"""The feature space of the robot's field: heading directions in degrees.

The paper's field has 36 neurons covering 0-180 degrees in 5-degree steps (neuron j sits at
j * 5 degrees), bounded at both ends; 0 degrees is the +x axis of the robot's starting frame,
angles counter-clockwise. A circular space (``circular=True``) covers the whole turn, so its
last cell neighbours its first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np


class Bump(NamedTuple):
    """A Gaussian input over heading: ``amplitude * exp(-d^2 / (2 width^2))`` about ``center_deg``."""

    center_deg: float
    width_deg: float
    amplitude: float


_UNIT_BUMPS_KEPT = 8  # unit bump profiles a space keeps (see HeadingSpace.bump)


def wrap_deg(angle: float | np.ndarray) -> float | np.ndarray:
    """Angle in degrees wrapped to [-180, 180)."""
    return (angle + 180.0) % 360.0 - 180.0


@dataclass(frozen=True)
class HeadingSpace:
    size: int = 36
    start_deg: float = 0.0
    step_deg: float = 5.0
    circular: bool = False

    def __post_init__(self) -> None:
        if self.size < 2:
            raise ValueError(f"size: must be >= 2, got {self.size}")
        if not self.step_deg > 0:
            raise ValueError(f"step_deg: must be > 0, got {self.step_deg}")
        if self.circular and not math.isclose(self.size * self.step_deg, 360.0):
            raise ValueError(f"a circular space must cover 360 degrees, got {self.size} x {self.step_deg}")
        if not self.circular and (self.size - 1) * self.step_deg >= 360.0:
            raise ValueError("a bounded space must cover less than a full turn")

    @cached_property
    def angles_deg(self) -> np.ndarray:
        return self.start_deg + self.step_deg * np.arange(self.size)

    @property
    def end_deg(self) -> float:
        return self.start_deg + self.step_deg * (self.size - 1)

    @cached_property
    def _middle(self) -> float:
        return 0.5 * (self.start_deg + self.end_deg)

    def cells(self, width_deg: float) -> float:
        """A width in degrees expressed in cells (kernel sigmas are in cells)."""
        return width_deg / self.step_deg

    def gaussian(self, center_deg: float | np.ndarray, width_deg: float | np.ndarray, amplitude: float | np.ndarray) -> np.ndarray:
        """``amplitude * exp(-d^2 / (2 width^2))`` over the cells; batched over leading axes.

        ``d`` is the angular distance wrapped to [-180, 180), so a heading of 350 degrees sits
        10 degrees below a bounded field's 0-degree edge and only its tail shows.
        """
        center = np.asarray(center_deg, dtype=float)[..., None]
        distance = (self.angles_deg - center + 180.0) % 360.0 - 180.0
        return np.asarray(amplitude, dtype=float)[..., None] * np.exp(
            -0.5 * (distance / np.asarray(width_deg, dtype=float)[..., None]) ** 2
        )

    def offsets(self, center_deg: float) -> np.ndarray:
        """Signed angular distance (degrees, wrapped to [-180, 180)) of every cell from
        ``center_deg``; a new array. The closed loop asks for several of these every step, so a
        bounded field skips the wrap where no cell lies half a turn away."""
        if self.circular:
            d = self.angles_deg - center_deg
            d += 180.0
            d %= 360.0
            d -= 180.0
            return d
        center = (center_deg - self._middle + 180.0) % 360.0 - 180.0 + self._middle  # nearest turn
        d = self.angles_deg - center
        if not self.end_deg - 180.0 <= center <= self.start_deg + 180.0:
            d += 180.0
            d %= 360.0
            d -= 180.0
        return d

    def distances(self, center_deg: float | np.ndarray) -> np.ndarray:
        """|angular distance| (degrees, 0..180) of every cell from ``center_deg`` (batched over
        leading axes of an array of centres); a new array."""
        if np.ndim(center_deg):
            d = self.angles_deg - np.asarray(center_deg, dtype=float)[..., None]
            d += 180.0
            d %= 360.0
            d -= 180.0
        else:
            d = self.offsets(float(center_deg))
        return np.abs(d, out=d)

    def bump(self, center: float, width: float, amplitude: float) -> np.ndarray:
        """:meth:`gaussian` for one bump (plain floats); a new array.

        The closed loop asks for several bumps a step, often about the same centre (the heading
        cue and the exploration's bump or dip at it), and a robot standing still asks for the
        same ones step after step: the unit profile of the last few (centre, width) pairs is
        kept, so such a bump costs one multiplication. The values are the same either way."""
        key = (center, width)
        cache = self._unit_bumps
        unit = cache.get(key)
        if unit is None:
            unit = self.offsets(center)
            unit *= unit
            unit *= -0.5 / (width * width)
            np.exp(unit, out=unit)
            if len(cache) >= _UNIT_BUMPS_KEPT:
                cache.clear()
            cache[key] = unit
        return unit * amplitude

    @cached_property
    def _unit_bumps(self) -> dict[tuple[float, float], np.ndarray]:
        return {}

    def index_of(self, angle_deg: float) -> int:
        """The cell nearest to a heading (clamped to a bounded field's range)."""
        index = round((wrap_deg(angle_deg - self.start_deg) % 360.0) / self.step_deg)
        if self.circular:
            return int(index % self.size)
        if index > self.size - 1:
            # headings beyond the range go to the nearer edge
            beyond_end = index - (self.size - 1)
            before_start = round(360.0 / self.step_deg) - index
            index = self.size - 1 if beyond_end <= before_start else 0
        return int(index)

    def contains(self, angle_deg: float) -> bool:
        """Whether a heading lies within the field's range (always, for a circular field)."""
        return self.circular or (angle_deg - self.start_deg) % 360.0 <= self.end_deg - self.start_deg + 1e-9

    def value_at(self, u: np.ndarray, angle_deg: float) -> float | None:
        """u interpolated linearly at a heading; None outside a bounded field's range."""
        x = ((angle_deg - self.start_deg) % 360.0) / self.step_deg
        i = int(math.floor(x))
        f = x - i
        if self.circular:
            return float(u[i % self.size] * (1.0 - f) + u[(i + 1) % self.size] * f)
        if i >= self.size - 1:
            return float(u[-1]) if i == self.size - 1 and f < 1e-9 else None
        return float(u[i] * (1.0 - f) + u[i + 1] * f)

    def peak_heading(self, u: np.ndarray) -> float | None:
        """Heading read out of one field state, None if no cell is above 0.

        The centroid (weighted by activation) of the supra-threshold bump that holds the highest
        activation, taken over a window symmetric about the maximum, as wide as the bump reaches
        on its shorter side: a bump cut off by a bounded field's border would otherwise pull the
        readout away from the border. On a circular field the bump may wrap round.
        """
        best = int(np.argmax(u))
        if u[best] <= 0:
            return None
        n = self.size
        limit = n // 2 if self.circular else n
        left = 0
        while left < limit:
            j = best - left - 1
            if j < 0 and not self.circular:
                break
            if u[j % n] <= 0:
                break
            left += 1
        right = 0
        while right < limit:
            j = best + right + 1
            if j > n - 1 and not self.circular:
                break
            if u[j % n] <= 0:
                break
            right += 1
        reach = min(left, right)
        offsets = np.arange(-reach, reach + 1)
        weights = u[(best + offsets) % n]
        heading = self.angles_deg[best] + self.step_deg * float(np.dot(weights, offsets) / weights.sum())
        if self.circular:
            heading = self.start_deg + (heading - self.start_deg) % 360.0
        return heading
