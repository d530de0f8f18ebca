"""The reach field's space and its inputs: a grid over azimuth x distance from the shoulder, the
2-D Gaussian a sense's sample makes on it.

A sense's input is a Gaussian centred on its sample, as wide along azimuth and distance as the
sense's standard deviation there times ``tuning`` (the same factor for both senses, so the field
weighs each by 1/variance whatever the factor: for two equal Gaussians the summed input peaks at
their precision-weighted mean, van Beers' model, per direction). The factor is 10: at the
reach-integration target the narrowest standard deviation (0.40 cm) makes an input 4 cm wide,
3 or more cells (2 degrees, 1.3 cm there, by 1 cm). Near full extension the proprioceptive SD
falls to 0.08 cm, where an input would be narrower than a cell; no input is put there (the
experiment's target is at (-0.20, 0.30) m, and the game's reach field has the visual input only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ReachSpace:
    azimuth_start_deg: float = 10.0
    # 2 degrees (1.3 cm at the reach-integration target) by 1 cm: every sense's input spans 3 or
    # more cells, and the read-out's centroid is sub-cell precise
    azimuth_step_deg: float = 2.0
    azimuth_cells: int = 81  # 10..170 degrees
    distance_start_m: float = 0.10
    distance_step_m: float = 0.01
    distance_cells: int = 57  # 0.10..0.66 m

    @property
    def shape(self) -> tuple[int, int]:
        return (self.azimuth_cells, self.distance_cells)

    def azimuths_deg(self) -> np.ndarray:
        return self.azimuth_start_deg + self.azimuth_step_deg * np.arange(self.azimuth_cells)

    def distances_m(self) -> np.ndarray:
        return self.distance_start_m + self.distance_step_m * np.arange(self.distance_cells)

    def to_xy(self, cell: np.ndarray) -> np.ndarray:
        """Fractional cells ``(..., 2)`` (azimuth, distance) to table positions ``(..., 2)``."""
        a = np.radians(self.azimuth_start_deg + self.azimuth_step_deg * cell[..., 0])
        d = self.distance_start_m + self.distance_step_m * cell[..., 1]
        return np.stack([d * np.cos(a), d * np.sin(a)], axis=-1)


def gaussian_input(space: ReachSpace, x: float, y: float, sd_azimuth_m: float, sd_distance_m: float, amplitude: float, tuning: float) -> np.ndarray:
    """A sense's sample at (x, y) as an input over the grid (separable: azimuth as arc length at
    the sample's distance)."""
    a0, d0 = math.atan2(y, x), math.hypot(x, y)
    arc = d0 * (np.radians(space.azimuths_deg()) - a0)
    along_a = np.exp(-0.5 * (arc / (tuning * sd_azimuth_m)) ** 2)
    along_d = np.exp(-0.5 * ((space.distances_m() - d0) / (tuning * sd_distance_m)) ** 2)
    return amplitude * np.outer(along_a, along_d)
