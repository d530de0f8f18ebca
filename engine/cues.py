"""The two sensory cues as inputs s(x, t) to the heading field.

Both are Gaussians over heading direction with an amplitude and a width; the width is the cue's
imprecision (the paper tunes widths and amplitudes after van Beers et al.).

* visual: a bump at the target's direction, as seen by the camera;
* proprioceptive: a bump at the robot's own heading (wheel odometry), minus a dip at each
  direction where an infrared sensor sees an obstacle close by, so the proprioceptive cue carries
  the obstacle-free directions. The dip deepens as the obstacle gets nearer.

What travels through each cue's delay line is the raw sample (``VisualSample``,
``ProprioSample``); the input profiles are built from whatever sample comes out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.heading_space import HeadingSpace


@dataclass(frozen=True)
class CueParams:
    amplitude: float
    width_deg: float

    def __post_init__(self) -> None:
        if not self.width_deg > 0:
            raise ValueError(f"width_deg: must be > 0, got {self.width_deg}")
        if not np.isfinite(self.amplitude):
            raise ValueError(f"amplitude: must be finite, got {self.amplitude}")


@dataclass(frozen=True)
class VisualSample:
    """Direction of the target in the start frame (degrees), as the camera reports it."""

    target_deg: float


@dataclass(frozen=True)
class ProprioSample:
    """Own heading from odometry (degrees) and, per infrared sensor, its direction (degrees) and
    the distance (m) of the obstacle it detects (inf for none). Plain tuples: a handful of
    numbers handled one by one every step."""

    heading_deg: float
    obstacle_deg: tuple[float, ...]
    obstacle_m: tuple[float, ...]


@dataclass(frozen=True)
class CueModel:
    """How samples become field input."""

    visual: CueParams = CueParams(amplitude=6.0, width_deg=10.0)
    proprio: CueParams = CueParams(amplitude=4.5, width_deg=15.0)
    # the dip at a blocked direction: full amplitude at contact, none from obstacle_range_m on
    obstacle: CueParams = CueParams(amplitude=8.0, width_deg=20.0)
    obstacle_range_m: float = 0.08

    def visual_input(self, space: HeadingSpace, sample: VisualSample | None) -> np.ndarray:
        if sample is None:
            return np.zeros(space.size)
        return space.bump(sample.target_deg, self.visual.width_deg, self.visual.amplitude)

    def proprio_input(self, space: HeadingSpace, sample: ProprioSample | None) -> np.ndarray:
        if sample is None:
            return np.zeros(space.size)
        profile = space.bump(sample.heading_deg, self.proprio.width_deg, self.proprio.amplitude)
        for direction, distance in zip(sample.obstacle_deg, sample.obstacle_m):
            if distance < self.obstacle_range_m:
                nearness = 1.0 - distance / self.obstacle_range_m  # 1 at contact, 0 at the range
                profile -= space.bump(direction, self.obstacle.width_deg, self.obstacle.amplitude * nearness)
        return profile
