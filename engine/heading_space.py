"""The feature space of the robot's field: heading directions in degrees.

The paper's field has 36 neurons covering 0-180 degrees in 5-degree steps (neuron j sits at
j * 5 degrees); 0 degrees is the +x axis of the robot's starting frame, angles counter-clockwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


def wrap_deg(angle: float | np.ndarray) -> float | np.ndarray:
    """Angle in degrees wrapped to [-180, 180)."""
    return (angle + 180.0) % 360.0 - 180.0


@dataclass(frozen=True)
class HeadingSpace:
    size: int = 36
    start_deg: float = 0.0
    step_deg: float = 5.0

    def __post_init__(self) -> None:
        if self.size < 2:
            raise ValueError(f"size: must be >= 2, got {self.size}")
        if not self.step_deg > 0:
            raise ValueError(f"step_deg: must be > 0, got {self.step_deg}")

    @cached_property
    def angles_deg(self) -> np.ndarray:
        return self.start_deg + self.step_deg * np.arange(self.size)

    @property
    def end_deg(self) -> float:
        return self.start_deg + self.step_deg * (self.size - 1)

    def cells(self, width_deg: float) -> float:
        """A width in degrees expressed in cells (kernel sigmas are in cells)."""
        return width_deg / self.step_deg

    def gaussian(self, center_deg: float | np.ndarray, width_deg: float | np.ndarray, amplitude: float | np.ndarray) -> np.ndarray:
        """``amplitude * exp(-d^2 / (2 width^2))`` over the cells; batched over leading axes.

        ``d`` is the angular distance wrapped to [-180, 180), so a heading of 350 degrees sits
        10 degrees below the field's 0-degree edge and only its tail shows.
        """
        center = np.asarray(center_deg, dtype=float)[..., None]
        distance = (self.angles_deg - center + 180.0) % 360.0 - 180.0
        return np.asarray(amplitude, dtype=float)[..., None] * np.exp(
            -0.5 * (distance / np.asarray(width_deg, dtype=float)[..., None]) ** 2
        )

    def bump(self, center: float, width: float, amplitude: float) -> np.ndarray:
        """:meth:`gaussian` for one cue (plain floats), computed in place: the closed loop builds
        two or more of these every step."""
        middle = 0.5 * (self.start_deg + self.end_deg)
        center = (center - middle + 180.0) % 360.0 - 180.0 + middle
        g = self.angles_deg - center
        if not self.end_deg - 180.0 <= center <= self.start_deg + 180.0:
            # some cells lie more than half a turn away on the line: wrap their distances
            g += 180.0
            g %= 360.0
            g -= 180.0
        g *= g
        g *= -0.5 / (width * width)
        np.exp(g, out=g)
        g *= amplitude
        return g

    def index_of(self, angle_deg: float) -> int:
        """The cell nearest to a heading (clamped to the field's range)."""
        index = round((wrap_deg(angle_deg - self.start_deg) % 360.0) / self.step_deg)
        if index > self.size - 1:
            # headings beyond the range go to the nearer edge
            beyond_end = index - (self.size - 1)
            before_start = round(360.0 / self.step_deg) - index
            index = self.size - 1 if beyond_end <= before_start else 0
        return int(index)

    def peak_heading(self, u: np.ndarray) -> float | None:
        """Heading read out of one field state, None if no cell is above 0.

        The centroid (weighted by activation) of the supra-threshold bump that holds the highest
        activation, taken over a window symmetric about the maximum, as wide as the bump reaches
        on its shorter side: a bump cut off by the field's border would otherwise pull the
        readout away from the border.
        """
        best = int(np.argmax(u))
        if u[best] <= 0:
            return None
        left = 0
        while best - left > 0 and u[best - left - 1] > 0:
            left += 1
        right = 0
        while best + right < self.size - 1 and u[best + right + 1] > 0:
            right += 1
        reach = min(left, right)
        weights = u[best - reach : best + reach + 1]
        return float(np.dot(weights, self.angles_deg[best - reach : best + reach + 1]) / weights.sum())
