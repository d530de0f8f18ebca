"""Output (firing-rate) functions f[u] of a neural field, threshold at 0.

Conventions follow COSIVINA / cedar (see tests/data/dft-cross-validation/README.md):
the Heaviside step is strict (f = 1 only for u > 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

OutputKind = Literal["heaviside", "sigmoid", "abs_sigmoid"]


@dataclass(frozen=True)
class OutputFunction:
    """f[u]: ``heaviside``, logistic ``sigmoid`` or ``abs_sigmoid``, both with steepness ``beta``."""

    kind: OutputKind = "heaviside"
    beta: float = 100.0

    def __post_init__(self) -> None:
        if self.kind not in ("heaviside", "sigmoid", "abs_sigmoid"):
            raise ValueError(f"output.type: unknown output function {self.kind!r}")
        if self.kind != "heaviside" and not self.beta > 0:
            raise ValueError(f"output.beta: must be > 0, got {self.beta}")

    def __call__(self, u: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Evaluate f[u]; ``out`` (float array shaped like ``u``) avoids an allocation in hot loops."""
        if out is None:
            out = np.empty(np.shape(u), dtype=np.result_type(u, np.float32))
        if self.kind == "heaviside":
            return np.greater(u, 0.0, out=out)
        if self.kind == "sigmoid":
            # 1 / (1 + exp(-beta u)) written as 0.5 (1 + tanh(beta u / 2)): same value to
            # ~1e-16 and it cannot overflow for strongly negative u.
            np.multiply(u, 0.5 * self.beta, out=out)
            np.tanh(out, out=out)
            out *= 0.5
            out += 0.5
            return out
        # absolute sigmoid: 0.5 (1 + beta u / (1 + beta |u|))
        np.abs(u, out=out)
        out *= self.beta
        out += 1.0
        np.divide(u, out, out=out)
        out *= 0.5 * self.beta
        out += 0.5
        return out
