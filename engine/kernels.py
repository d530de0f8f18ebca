"""Interaction kernels w(x - y) of a neural field, sampled into an interaction matrix.

Conventions (COSIVINA / cedar, see tests/data/dft-cross-validation/README.md):
* each Gaussian component is sampled on integer offsets -R..R and divided by the sum of its
  samples (so it sums to 1) before its amplitude is applied;
* the cut-off is R = min(ceil(5 sigma), floor((N - 1) / 2)) for a circular field and
  min(ceil(5 sigma), N - 1) for a bounded (zero-padded) one; a Mexican hat uses one R, taken
  from its larger sigma, for both components;
* global inhibition adds ``global_strength * sum_y f(u(y))`` to every cell, so it is a constant
  added to every matrix entry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CUTOFF_FACTOR = 5.0


@dataclass(frozen=True)
class GaussKernel:
    """Local excitation: ``amplitude * g(sigma)``, g normalised to sum 1 (sigma in cells)."""

    sigma: float
    amplitude: float

    def __post_init__(self) -> None:
        if not self.sigma > 0:
            raise ValueError(f"kernel.sigma: must be > 0, got {self.sigma}")

    @property
    def widest_sigma(self) -> float:
        return self.sigma

    def sample(self, offsets: np.ndarray) -> np.ndarray:
        return self.amplitude * normalised_gaussian(offsets, self.sigma)


@dataclass(frozen=True)
class MexicanHatKernel:
    """Excitation minus wider inhibition, each component normalised separately."""

    sigma_exc: float
    amplitude_exc: float
    sigma_inh: float
    amplitude_inh: float

    def __post_init__(self) -> None:
        if not self.sigma_exc > 0:
            raise ValueError(f"kernel.sigma_exc: must be > 0, got {self.sigma_exc}")
        if not self.sigma_inh > 0:
            raise ValueError(f"kernel.sigma_inh: must be > 0, got {self.sigma_inh}")

    @property
    def widest_sigma(self) -> float:
        return max(self.sigma_exc, self.sigma_inh)

    def sample(self, offsets: np.ndarray) -> np.ndarray:
        return self.amplitude_exc * normalised_gaussian(
            offsets, self.sigma_exc
        ) - self.amplitude_inh * normalised_gaussian(offsets, self.sigma_inh)


LocalKernel = GaussKernel | MexicanHatKernel


def normalised_gaussian(offsets: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian sampled at ``offsets`` and divided by the sum of its samples."""
    g = np.exp(-0.5 * (offsets / sigma) ** 2)
    return g / g.sum()


def cutoff_radius(sigma: float, size: int, circular: bool) -> int:
    """Half-width R of the sampled kernel (offsets -R..R)."""
    limit = (size - 1) // 2 if circular else size - 1
    return int(min(math.ceil(CUTOFF_FACTOR * sigma), limit))


def interaction_matrix(
    kernel: LocalKernel | None,
    size: int,
    *,
    circular: bool,
    global_strength: float = 0.0,
) -> np.ndarray:
    """Matrix W with ``(W @ f)[i] = sum_j w(i - j) f[j] + global_strength * sum_j f[j]``."""
    if size < 1:
        raise ValueError(f"size: must be >= 1, got {size}")
    index = np.arange(size)
    diff = index[:, None] - index[None, :]
    if circular:
        # shortest signed distance on the ring, in [-size/2, size/2)
        diff = (diff + size // 2) % size - size // 2
    weights = np.zeros((size, size))
    if kernel is not None:
        radius = cutoff_radius(kernel.widest_sigma, size, circular)
        offsets = np.arange(-radius, radius + 1, dtype=float)
        values = kernel.sample(offsets)
        inside = np.abs(diff) <= radius
        weights[inside] = values[diff[inside] + radius]
    if global_strength:
        weights += global_strength
    return weights
