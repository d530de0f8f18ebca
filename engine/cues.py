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
    """Direction of the target (degrees) and its distance (m, None if unknown), as the camera
    reports them."""

    target_deg: float
    distance_m: float | None = None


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
    """How samples become field input.

    Each cue's amplitude depends on the target's distance r: within reach the proprioceptive
    cue dominates, far away the visual one (the paper's Fig. 4 against its Fig. 1, after van
    Beers et al.). With ``far(r) = r^2 / (r^2 + reach_m^2)`` (0 at the body, 1/2 at reach_m,
    towards 1 beyond),

        A_visual(r)  = near_visual_amplitude  + (visual.amplitude  - near_visual_amplitude)  far(r)
        A_proprio(r) = near_proprio_amplitude + (proprio.amplitude - near_proprio_amplitude) far(r)

    so ``visual.amplitude`` and ``proprio.amplitude`` are the amplitudes for a distant target.
    An unknown distance counts as distant.
    """

    visual: CueParams = CueParams(amplitude=5.0, width_deg=10.0)
    proprio: CueParams = CueParams(amplitude=2.0, width_deg=15.0)
    near_visual_amplitude: float = 2.0
    near_proprio_amplitude: float = 5.0
    reach_m: float = 0.15
    # the dip at a blocked direction: full amplitude at contact, none from obstacle_range_m on
    obstacle: CueParams = CueParams(amplitude=8.0, width_deg=20.0)
    obstacle_range_m: float = 0.08

    def amplitudes(self, distance_m: float | None) -> tuple[float, float]:
        """(visual, proprioceptive) amplitude for a target at ``distance_m``."""
        far = 1.0 if distance_m is None else distance_m**2 / (distance_m**2 + self.reach_m**2)
        return (
            self.near_visual_amplitude + (self.visual.amplitude - self.near_visual_amplitude) * far,
            self.near_proprio_amplitude + (self.proprio.amplitude - self.near_proprio_amplitude) * far,
        )

    def visual_input(self, space: HeadingSpace, sample: VisualSample | None) -> np.ndarray:
        if sample is None:
            return np.zeros(space.size)
        amplitude = self.amplitudes(sample.distance_m)[0]
        return space.bump(sample.target_deg, self.visual.width_deg, amplitude)

    def proprio_input(
        self, space: HeadingSpace, sample: ProprioSample | None, target_distance_m: float | None = None
    ) -> np.ndarray:
        """The proprioceptive input; ``target_distance_m`` (the last perceived distance of the
        target, if any) sets its weight."""
        if sample is None:
            return np.zeros(space.size)
        amplitude = self.amplitudes(target_distance_m)[1]
        profile = space.bump(sample.heading_deg, self.proprio.width_deg, amplitude)
        for direction, distance in zip(sample.obstacle_deg, sample.obstacle_m):
            if distance < self.obstacle_range_m:
                nearness = 1.0 - distance / self.obstacle_range_m  # 1 at contact, 0 at the range
                profile -= space.bump(direction, self.obstacle.width_deg, self.obstacle.amplitude * nearness)
        return profile
